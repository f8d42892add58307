//! The estimator's wiring: its topics and the trigger loop around [`Estimator::step`], generic
//! over the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the single-process
//! pipeline (`stairdog profile --single-process`, over `Local`) run the same code.

use crate::Estimator;
use crate::wire::{MAX_GAIT_AGE_TICKS, to_input, to_message};
use sd_runtime::{Flavour, Flow, Shell, ShellError, Wake};
use shm_types::counters::estimator as counter;
use shm_types::{Validity, topics};
use std::time::Duration;

/// The step budget the heartbeats judge against.
pub const BUDGET: Duration = Duration::from_micros(500);

/// Runs the estimator until shutdown: ContactState(k) triggers; SensorFrame(k), TerrainEstimate(k)
/// and GaitState(k-1) are read; BodyState(k) is published.
pub fn serve<S: Flavour>(shell: &mut Shell<S>, core: &mut Estimator) -> Result<(), ShellError> {
    let mut sensor = shell.subscriber(&topics::SENSOR_FRAME)?;
    let mut contact = shell.subscriber(&topics::CONTACT_STATE)?;
    let mut terrain = shell.subscriber(&topics::TERRAIN)?;
    let mut gait = shell.subscriber(&topics::GAIT_STATE)?;
    let mut body_pub = shell.publisher(&topics::BODY_STATE)?;
    let trigger = shell.trigger(&topics::CONTACT_STATE)?;
    shell.run(&trigger, Duration::from_millis(50), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let Some(c) = contact.take(stats) else {
            return Ok(Flow::Continue);
        };
        let tick = c.header.tick;
        stats.slow_step(tick);
        // The sensor frame of the same tick is required: without it there is nothing to estimate from.
        let Some(s) = sensor.fresh(tick, 0, stats) else {
            return Ok(Flow::Continue);
        };
        let t = terrain.fresh(tick, 0, stats);
        let g = gait.fresh(tick, MAX_GAIT_AGE_TICKS, stats);
        let input = to_input(&s, &c, t.as_ref(), g.as_ref());
        let out = core.step(&input);
        stats.counters[counter::INVALID_IMU_TICKS] = out.invalid_imu_ticks_total;
        stats.counters[counter::REJECTED_UPDATES] = u64::from(out.rejected_updates);
        stats.counters[counter::STANCE_LEGS] = u64::from(out.status.stance_legs);
        let frozen_entries = u64::from(out.imu_frozen_entries);
        if frozen_entries != stats.counters[counter::IMU_FROZEN_ENTRIES] {
            stats.counters[counter::IMU_FROZEN_ENTRY_TICK] = tick;
        }
        stats.counters[counter::IMU_FROZEN_ENTRIES] = frozen_entries;
        if stats.counters[counter::IMU_FROZEN] == 1 && !out.imu_frozen {
            stats.counters[counter::IMU_THAW_TICK] = tick;
        }
        stats.counters[counter::IMU_FROZEN] = u64::from(out.imu_frozen);
        let mut msg = to_message(out, &s.header);
        // The chain's compute comes through the trigger (ContactState), not the sensor frame.
        msg.header.compute_ns = stats.chain_compute_ns(c.header.compute_ns);
        if msg.validity == Validity::Invalid.as_u8() {
            stats.counters[counter::INVALID_OUTPUT_TICKS] += 1;
        }
        body_pub.publish(msg)?;
        Ok(Flow::Continue)
    })
}
