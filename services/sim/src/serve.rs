//! The simulator's wiring: its topics and the tick loop around [`SimCore::step`], generic over
//! the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the single-process
//! pipeline (`stairdog profile --single-process`, over `Local`) run the same code. It is the
//! clock of a simulated run: each tick it publishes the motors' reply frames and the IMU sample
//! for tick k, takes the driver's request frames of tick k and advances the physics by 2 ms.
//!
//! - `lockstep`: tick k+1 starts only when the driver's frames of tick k arrived (or a wall-clock
//!   timeout expired, which counts). Deterministic: same scenario and seed, same bytes in the
//!   truth log.
//! - `realtime`: ticks on wall time (absolute-time 500 Hz), like the robot.

use crate::{SimCore, SimTickOutput};
use can_driver::protocol::CanFrame;
use sd_runtime::clock::{Ticker, now_ns};
use sd_runtime::{
    ClockMode, Flavour, LatestPublisher, LatestSubscriber, Listener, LoopStats, PortError,
    Received, Shell, ShellError,
};
use shm_types::counters::sim as counter;
use shm_types::*;
use std::time::{Duration, Instant};

/// Why the loop stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum SimServeError {
    #[error(transparent)]
    Shell(#[from] ShellError),
    #[error(transparent)]
    Port(#[from] PortError),
    #[error("{what}")]
    Record {
        what: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// How the loop runs.
#[derive(Debug, Clone, Copy)]
pub struct LoopOptions {
    pub clock: ClockMode,
    /// Lockstep: wall-clock wait for the driver's frames before a tick counts as timed out.
    pub lockstep_timeout: Duration,
    /// Ticks to run (`u64::MAX`: until shutdown).
    pub max_ticks: u64,
}

/// What the loop hands to the run's records (the process's truth log and estimate tap; nothing
/// in the pipeline profile). Observation only: nothing here feeds back into the physics.
pub trait TickRecords {
    /// The driver's frames of `tick` arrived (lockstep: the chain's messages of `tick` exist).
    fn chain_done(&mut self, _tick: u64, _stats: &mut LoopStats) -> Result<(), SimServeError> {
        Ok(())
    }
    /// A tick's physics ran; `out` is its output. Called once the next tick is published (the
    /// chain runs meanwhile), and for the last tick after the loop.
    fn stepped(&mut self, out: &SimTickOutput) -> Result<(), SimServeError>;
}

/// No records (the pipeline profile).
pub struct NoRecords;

impl TickRecords for NoRecords {
    fn stepped(&mut self, _out: &SimTickOutput) -> Result<(), SimServeError> {
        Ok(())
    }
}

/// Runs the simulator for `opts.max_ticks` ticks or until shutdown; `out` holds the last tick.
pub fn serve<S: Flavour>(
    shell: &mut Shell<S>,
    core: &mut SimCore,
    opts: LoopOptions,
    records: &mut dyn TickRecords,
) -> Result<SimTickOutput, SimServeError> {
    let mut rx_pub = shell.publisher(&topics::SIM_CAN_RX)?;
    let mut imu_pub = shell.publisher(&topics::SIM_IMU)?;
    let mut truth_pub = shell.publisher(&topics::SIM_GROUND_TRUTH)?;
    let mut tx_sub: LatestSubscriber<CanFrameBatchV1, S> = shell.subscriber(&topics::SIM_CAN_TX)?;
    let tx_doorbell = shell.trigger(&topics::SIM_CAN_TX)?;
    let lockstep = opts.clock == ClockMode::Lockstep;
    let mut out = SimTickOutput::default();
    let mut tick: u64 = 0;
    let mut ticker = Ticker::new(Duration::from_nanos(TICK_NS));
    let mut rx_frames: [[CanFrame; MAX_FRAMES_PER_BUS]; NUM_BUSES] =
        [[CanFrame::default(); MAX_FRAMES_PER_BUS]; NUM_BUSES];
    // Run totals carried by the ground-truth topic.
    let mut totals = TruthCounters {
        lockstep_timeouts: 0,
        frames_dropped: 0,
        frames_corrupted: 0,
    };
    shell.stats.state = ServiceState::Running;
    shell.heartbeat_if_due(true);
    while !shell.shutdown_requested() && tick < opts.max_ticks {
        // 1. Publish tick k: IMU, replies, truth.
        let t_sensor = now_ns();
        totals.lockstep_timeouts = shell.stats.counters[counter::LOCKSTEP_TIMEOUTS];
        publish_tick(
            tick,
            t_sensor,
            &out,
            &totals,
            &mut imu_pub,
            &mut rx_pub,
            &mut truth_pub,
        )?;
        // The previous tick's records while the chain works on this one (lockstep: the chain
        // is the wall time; this takes none of it on a second core).
        if tick > 0 {
            records.stepped(&out)?;
        }
        // 2. Take the driver's frames for tick k.
        let mut rx_len = [0usize; NUM_BUSES];
        let got = if lockstep {
            // The first tick waits as long as it takes: the chain must be complete before time starts.
            let deadline = if tick == 0 {
                None
            } else {
                Some(Instant::now() + opts.lockstep_timeout)
            };
            wait_for_batch(&mut tx_sub, &tx_doorbell, tick, deadline, shell)
        } else {
            ticker.wait();
            match tx_sub.receive() {
                Received::New(b) => Some(b),
                _ => None,
            }
        };
        match got {
            Some(batch) => {
                for bus in 0..NUM_BUSES {
                    let n = usize::from(batch.count[bus]).min(MAX_FRAMES_PER_BUS);
                    for (dst, f) in rx_frames[bus].iter_mut().zip(&batch.frames[bus][..n]) {
                        *dst = CanFrame {
                            id: f.id,
                            extended: f.extended == 1,
                            len: f.len,
                            data: f.data,
                        };
                    }
                    rx_len[bus] = n;
                    shell.stats.counters[counter::FRAMES_IN] += n as u64;
                }
            }
            None if lockstep && tick > 0 => shell.stats.counters[counter::LOCKSTEP_TIMEOUTS] += 1,
            None => {}
        }
        // The chain published tick k's estimates before the driver's frames of tick k.
        records.chain_done(tick, &mut shell.stats)?;
        // 3. Physics.
        let t0 = now_ns();
        core.step(
            [
                &rx_frames[0][..rx_len[0]],
                &rx_frames[1][..rx_len[1]],
                &rx_frames[2][..rx_len[2]],
                &rx_frames[3][..rx_len[3]],
            ],
            &mut out,
        );
        shell.stats.record_step(now_ns().saturating_sub(t0));
        tick = out.tick;
        shell.stats.counters[counter::FRAMES_OUT] +=
            out.replies.iter().map(|r| r.len as u64).sum::<u64>();
        shell.stats.counters[counter::SIM_TIME_MS] = (out.sim_time_s * 1e3) as u64;
        if out.bus_stats.iter().any(|b| b.over_budget) {
            shell.stats.counters[counter::BUS_OVER_BUDGET_TICKS] += 1;
        }
        shell.stats.counters[counter::BAD_COMMANDS_TO_MOTORS] += out
            .bus_stats
            .iter()
            .map(|b| u64::from(b.bad_commands))
            .sum::<u64>();
        for b in &out.bus_stats {
            totals.frames_dropped += u64::from(b.dropped_frames);
            totals.frames_corrupted += u64::from(b.corrupted_frames);
        }
        shell.heartbeat_if_due(false);
    }
    if tick > 0 {
        records.stepped(&out)?;
    }
    Ok(out)
}

/// Lockstep: waits until the driver's batch of `tick` arrived (or the deadline / shutdown).
fn wait_for_batch<S: Flavour>(
    sub: &mut LatestSubscriber<CanFrameBatchV1, S>,
    doorbell: &Listener<S>,
    tick: u64,
    deadline: Option<Instant>,
    shell: &Shell<S>,
) -> Option<CanFrameBatchV1> {
    loop {
        if let Received::New(b) = sub.receive()
            && b.header.tick == tick
        {
            return Some(b);
        }
        if shell.shutdown_requested() || deadline.is_some_and(|d| Instant::now() >= d) {
            return None;
        }
        let _ = doorbell.timed_wait(|_| {}, Duration::from_millis(20));
    }
}

/// Run totals carried by the ground-truth topic.
struct TruthCounters {
    lockstep_timeouts: u64,
    frames_dropped: u64,
    frames_corrupted: u64,
}

fn publish_tick<S: Flavour>(
    tick: u64,
    t_sensor_ns: u64,
    out: &SimTickOutput,
    totals: &TruthCounters,
    imu_pub: &mut LatestPublisher<ImuSampleV1, S>,
    rx_pub: &mut LatestPublisher<CanFrameBatchV1, S>,
    truth_pub: &mut LatestPublisher<GroundTruthV1, S>,
) -> Result<(), PortError> {
    let header = Header {
        tick,
        t_sensor_ns,
        ..Header::default()
    };
    let mut imu = ImuSampleV1::zeroed();
    imu.header = header;
    imu.quat_wxyz = if tick == 0 {
        out.truth.base_quat_wxyz
    } else {
        out.imu.quat_wxyz
    };
    imu.gyro_body_rad_s = out.imu.gyro_body_rad_s;
    imu.accel_body_m_s2 = out.imu.accel_body_m_s2;
    imu.sample_seq = out.imu.sample_seq;
    let mut rx = CanFrameBatchV1::zeroed();
    rx.header = header;
    for (bus, r) in out.replies.iter().enumerate() {
        let frames = r.as_slice();
        let n = frames.len().min(MAX_FRAMES_PER_BUS);
        for (i, f) in frames.iter().take(n).enumerate() {
            rx.frames[bus][i] = CanFrameRaw {
                id: f.id,
                len: f.len,
                extended: u8::from(f.extended),
                _pad: [0; 2],
                data: f.data,
            };
        }
        rx.count[bus] = n as u8;
        rx.wire_time_ns[bus] = (out.bus_stats[bus].wire_time_s * 1e9) as u32;
    }
    let t = &out.truth;
    let mut g = GroundTruthV1::zeroed();
    g.header = header;
    g.sim_time_s = out.sim_time_s;
    g.base_p_world_m = t.base_pos_world_m;
    g.base_quat_wxyz = t.base_quat_wxyz;
    g.base_v_world_m_s = t.base_v_world_m_s;
    g.base_omega_body_rad_s = t.base_omega_body_rad_s;
    g.foot_force_world_n = t.foot_force_world_n;
    g.foot_p_world_m = t.foot_pos_world_m;
    g.weight_n = t.weight_n;
    g.ground_under_trunk_z_m = t.ground_under_trunk_z_m;
    g.lockstep_timeouts = totals.lockstep_timeouts;
    g.frames_dropped = totals.frames_dropped;
    g.frames_corrupted = totals.frames_corrupted;
    for leg in 0..NUM_LEGS {
        g.foot_contact[leg] = u8::from(t.foot_contact[leg]);
    }
    g.trunk_contact = u8::from(t.trunk_contact);
    g.thigh_contact_mask = crate::leg_mask(&t.thigh_contact);
    g.shin_contact_mask = crate::leg_mask(&t.shin_contact);
    g.fallen = u8::from(t.fallen());
    // The IMU first: the driver is woken by the reply batch and reads the IMU of the same tick.
    // The truth (read by nothing in the chain) after the batch, so the chain starts earlier.
    imu_pub.publish(imu)?;
    rx_pub.publish(rx)?;
    truth_pub.publish(g)?;
    Ok(())
}
