//! estimator process: SensorFrame(k) + ContactState(k) + TerrainEstimate(k) (+ GaitState(k-1)
//! for stance phases) -> BodyState(k) with relative height. Triggered by ContactState(k).

use anyhow::{Context, Result};
use clap::Parser;
use estimator::wire::{MAX_GAIT_AGE_TICKS, to_input, to_message};
use estimator::{Estimator, EstimatorParams};
use robot::RobotParams;
use sd_runtime::{Flow, ServiceArgs, Shell, Wake};
use shm_types::*;
use std::time::Duration;

use shm_types::counters::estimator as counter;

#[derive(Parser, Debug)]
#[command(about = "stairdog state estimator process (odometry with relative height)")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("estimator", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    let config = args
        .shell
        .required_config("services/estimator/config/estimator.toml")?;
    let params =
        EstimatorParams::load(&config).with_context(|| format!("loading {}", config.display()))?;
    let mut core = Estimator::new(params, robot).context("setting up the estimator")?;
    let mut shell = Shell::start(
        ServiceId::Estimator,
        &args.shell,
        Duration::from_micros(500),
    )?;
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
        stats.counters[counter::INVALID_IMU_TICKS] = u64::from(out.invalid_imu_ticks);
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
    })?;
    Ok(())
}
