//! can_driver's wiring: the buses, topics and the 500 Hz loop around [`DriverCore`], generic over
//! the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the single-process
//! pipeline (`stairdog profile --single-process`, over `Local`) run the same code.
//!
//! Each tick: motor replies -> SensorFrame(k); JointCommand(k) (waited for until the tick's
//! deadline) -> safety layer -> one motion frame per motor. The bus is SocketCAN on the robot or
//! the shared-memory link to the simulator; the tick comes from an absolute-time clock on the
//! robot and from the simulator's reply batches in simulation. Nothing else differs.

use crate::bus::{CanBus, CanBusError, SocketCanBus};
use crate::config::BusKind;
use crate::shm_bus::{ShmCanBus, SimLink};
use crate::startup::StartupStep;
use crate::{
    BusFrames, CanFrame, DriverCore, JointMode, JointTarget, JointTargets, NUM_JOINTS,
    SafetyRequest,
};
use iceoryx2::prelude::SynchronousMultiplexing;
use sd_runtime::clock::{Ticker, now_ns};
use sd_runtime::episode::EpisodeStart;
use sd_runtime::wait::{self, FileDescriptorSet};
use sd_runtime::{ClockMode, Flavour, LatestSubscriber, PortError, Shell, ShellError};
use shm_types::counters::driver as counter;
use shm_types::*;
use std::cell::RefCell;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// Realtime: the command of tick k must arrive within this much of the tick start.
pub const COMMAND_DEADLINE: Duration = Duration::from_micros(1600);
/// Lockstep: wall-clock bound on waiting for the command (then it counts as missed).
const LOCKSTEP_COMMAND_TIMEOUT: Duration = Duration::from_millis(500);
/// Frames read per bus per tick at most.
const RX_CAPACITY: usize = 16;

/// Why the driver's loop stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DriverServeError {
    #[error(transparent)]
    Shell(#[from] ShellError),
    #[error(transparent)]
    Port(#[from] PortError),
    #[error("opening CAN bus {iface}")]
    BusOpen {
        iface: String,
        #[source]
        source: CanBusError,
    },
    #[error("motors did not confirm they are enabled after {attempts} start-up attempts: {joints}")]
    MotorsNotEnabled { attempts: u32, joints: String },
    #[error("waiting for commands: {0}")]
    CommandWait(String),
}

/// Where ticks come from.
enum TickSource<S: Flavour> {
    /// The simulator's reply batches.
    Sim(Rc<RefCell<SimLink<S>>>),
    /// The robot: an absolute-time 500 Hz clock.
    Clock(Ticker, u64),
}

/// Runs the driver until shutdown on the buses of `kind` (`interfaces`: their names).
pub fn serve<S: Flavour + 'static>(
    shell: &mut Shell<S>,
    core: &mut DriverCore,
    kind: BusKind,
    interfaces: &[String; crate::NUM_LEGS],
    clock: ClockMode,
) -> Result<(), DriverServeError>
where
    sd_runtime::Listener<S>: SynchronousMultiplexing,
{
    let (mut buses, mut source): (Vec<Box<dyn CanBus>>, TickSource<S>) = match kind {
        BusKind::Sim => {
            let link = Rc::new(RefCell::new(SimLink::<S>::new(
                shell.publisher(&topics::SIM_CAN_TX)?,
                shell.subscriber(&topics::SIM_CAN_RX)?,
            )));
            let buses = ShmCanBus::four(&link, interfaces).map(|b| Box::new(b) as Box<dyn CanBus>);
            (buses.into_iter().collect(), TickSource::Sim(link))
        }
        BusKind::SocketCan => {
            let mut v: Vec<Box<dyn CanBus>> = Vec::new();
            for iface in interfaces {
                v.push(Box::new(SocketCanBus::open(iface).map_err(|source| {
                    DriverServeError::BusOpen {
                        iface: iface.clone(),
                        source,
                    }
                })?));
            }
            (
                v,
                TickSource::Clock(Ticker::new(Duration::from_nanos(TICK_NS)), 0),
            )
        }
    };
    let mut imu: LatestSubscriber<ImuSampleV1, S> = shell.subscriber(&topics::SIM_IMU)?;
    let mut commands: LatestSubscriber<JointCommandV1, S> =
        shell.subscriber(&topics::JOINT_COMMAND)?;
    let mut safety_sub: LatestSubscriber<SafetyCommandV1, S> =
        shell.subscriber(&topics::SAFETY_COMMAND)?;
    let mut sensor_pub = shell.publisher(&topics::SENSOR_FRAME)?;
    let rx_doorbell = shell.trigger(&topics::SIM_CAN_RX)?;
    let cmd_doorbell = shell.trigger(&topics::JOINT_COMMAND)?;
    // The command is waited for with select to the exact deadline, not `Listener::timed_wait`:
    // that one is a socket timeout in jiffies (NOTES.md: 1 ms -> 5.8 ms) and made every tick
    // without a command last ~12 ms, so a stalled chain left the motors without frames for 5-6
    // ticks at a time: their replies went stale, the legs "unhealthy", and the driver damped
    // ~20 ticks into the stall instead of holding (docs/FAULTS.md). The WaitSet is no better
    // here: its epoll rounds timeouts up to whole ms.
    let cmd_fds = FileDescriptorSet::new();
    let _cmd_fd = cmd_fds
        .add(&cmd_doorbell)
        .map_err(|e| DriverServeError::CommandWait(format!("{e:?}")))?;
    let lockstep = clock == ClockMode::Lockstep;

    let mut replies = [[CanFrame::default(); RX_CAPACITY]; NUM_BUSES];
    let mut targets: JointTargets = [JointTarget::default(); 12];
    let mut safety = SafetyRequest::None;
    let mut missed_commands: u64 = 0;
    // Safety entries (hold, damp of any cause, motor faults) at the previous tick.
    let mut seen_entries: (u64, u64, u64) = (0, 0, 0);
    // When the newest episodes of repeated entries began (fault reports date detection so).
    let episode = || EpisodeStart::new(counter::EPISODE_QUIET_TICKS);
    let (mut rejected_episode, mut unhealthy_episode) = (episode(), episode());
    let (mut hold_episode, mut damp_episode) = (episode(), episode());
    shell.stats.state = ServiceState::Running;
    shell.heartbeat_if_due(true);

    while !shell.shutdown_requested() {
        // 1. The tick.
        let (tick, t_sensor_ns, tick_start) = match &mut source {
            TickSource::Sim(link) => {
                let header = loop {
                    if let Some(h) = link.borrow_mut().receive() {
                        break Some(h);
                    }
                    if shell.shutdown_requested() {
                        break None;
                    }
                    // Drains the doorbell; an error (EINTR) is a timeout.
                    let _ = rx_doorbell.timed_wait(|_| {}, Duration::from_millis(100));
                    shell.heartbeat_if_due(false);
                };
                let Some(h) = header else { break };
                (h.tick, h.t_sensor_ns, Instant::now())
            }
            TickSource::Clock(ticker, tick) => {
                ticker.wait();
                *tick += 1;
                shell.stats.counters[counter::MISSED_TICKS] = ticker.missed_ticks;
                (*tick, now_ns(), Instant::now())
            }
        };
        let t0 = now_ns();
        shell.stats.slow_step(tick);
        // 2. Replies -> SensorFrame(k).
        let mut n = [0usize; NUM_BUSES];
        for (bus, b) in buses.iter_mut().enumerate() {
            match b.recv(&mut replies[bus]) {
                Ok(k) => n[bus] = k,
                Err(_) => shell.stats.counters[counter::BUS_ERRORS] += 1,
            }
        }
        let sensor = core.decode([
            &replies[0][..n[0]],
            &replies[1][..n[1]],
            &replies[2][..n[2]],
            &replies[3][..n[3]],
        ]);
        let imu_now = imu.fresh(tick, if lockstep { 0 } else { 2 }, &mut shell.stats);
        let mut msg = sensor_frame(tick, t_sensor_ns, sensor, imu_now.as_ref(), missed_commands);
        msg.header.compute_ns = now_ns().saturating_sub(t0);
        let rejected: u64 = sensor.counters.frames_rejected.iter().sum();
        shell.stats.counters[counter::REJECTED_FRAMES] = rejected;
        shell.stats.counters[counter::UNHEALTHY_LEG_TICKS] = sensor.counters.unhealthy_leg_ticks;
        shell.stats.counters[counter::REJECTED_FRAMES_EPISODE_TICK] =
            rejected_episode.update(tick, rejected);
        shell.stats.counters[counter::UNHEALTHY_EPISODE_TICK] =
            unhealthy_episode.update(tick, sensor.counters.unhealthy_leg_ticks);
        sensor_pub.publish(msg)?;

        // 3. Safety requests from the orchestrator (latched until the next one).
        if let Some(s) = safety_sub.take(&mut shell.stats) {
            safety = match SafetyAction::try_from(s.action) {
                Ok(SafetyAction::Damp) => SafetyRequest::Damp,
                Ok(SafetyAction::Passive) => SafetyRequest::Passive,
                _ => SafetyRequest::None,
            };
        }

        // 4. Wait for JointCommand(k) until the deadline.
        let deadline = tick_start
            + if lockstep {
                LOCKSTEP_COMMAND_TIMEOUT
            } else {
                COMMAND_DEADLINE
            };
        let mut got_current = false;
        loop {
            let _ = commands.take(&mut shell.stats);
            if commands.latest().is_some_and(|c| c.header.tick == tick) {
                got_current = true;
                break;
            }
            let now = Instant::now();
            if now >= deadline || shell.shutdown_requested() {
                break;
            }
            wait::until(&cmd_fds, &cmd_doorbell, deadline);
        }
        let t_cmd = now_ns();
        if !got_current && core.motors_running() {
            missed_commands += 1;
            shell.stats.stale_inputs += 1;
        }
        shell.stats.counters[counter::MISSED_COMMANDS] = missed_commands;
        let (cmd, age) = match commands.latest() {
            // A command "from the future" cannot be trusted: treat it as missing.
            Some(c) if c.header.tick <= tick => {
                to_targets(c, &mut targets);
                (
                    Some(&targets),
                    u32::try_from(tick - c.header.tick).unwrap_or(u32::MAX),
                )
            }
            _ => (None, u32::MAX),
        };

        // 5. Frames: the start-up sequence first (stop + clear faults, enable) until every motor
        // confirms it is enabled, then motion. The chain's deadline counts only for commands
        // that drive the motors (the start-up's first ticks carry every process's warm-up).
        let step = core.startup_step();
        let drives_motors = step == StartupStep::Running;
        shell.stats.counters[counter::STARTUP_RETRIES] = u64::from(core.startup_retries());
        let frames: BusFrames = match step {
            StartupStep::SendBatch(i) => core.startup_frames().batches()[i],
            StartupStep::AwaitConfirmation => *core.damping_frames(),
            StartupStep::Running => *core.command(cmd, age, safety),
            StartupStep::Failed { not_enabled } => {
                send_all(
                    &mut buses,
                    core.damping_frames(),
                    &mut shell.stats.counters[counter::BUS_ERRORS],
                );
                return Err(DriverServeError::MotorsNotEnabled {
                    attempts: core.config().startup.enable_attempts,
                    joints: joint_names(not_enabled),
                });
            }
        };
        let damping = core
            .sensor()
            .joint_mode
            .iter()
            .filter(|m| **m >= JointMode::Damp)
            .count();
        shell.stats.counters[counter::DAMPING_JOINTS] = damping as u64;
        shell.stats.counters[counter::CMD_JOINTS_REJECTED] =
            core.sensor().counters.cmd_joints_rejected;
        shell.stats.counters[counter::CMD_JOINTS_CLAMPED] =
            core.sensor().counters.cmd_joints_clamped;
        let dc = &core.sensor().counters;
        for (i, v) in [
            (counter::SAFETY_HOLD_ENTRIES, dc.safety_hold_entries),
            (
                counter::SAFETY_DAMP_STALE_ENTRIES,
                dc.safety_damp_stale_entries,
            ),
            (
                counter::SAFETY_DAMP_UNHEALTHY_ENTRIES,
                dc.safety_damp_unhealthy_entries,
            ),
            (
                counter::SAFETY_DAMP_REQUEST_ENTRIES,
                dc.safety_damp_request_entries,
            ),
            (
                counter::SAFETY_PASSIVE_REQUEST_ENTRIES,
                dc.safety_passive_request_entries,
            ),
            (counter::MOTOR_FAULT_ENTRIES, dc.motor_fault_entries),
        ] {
            shell.stats.counters[i] = v;
        }
        // When the newest safety entries happened, to the tick (heartbeats come at 10 Hz).
        let damp_entries = dc.safety_damp_stale_entries
            + dc.safety_damp_unhealthy_entries
            + dc.safety_damp_request_entries
            + dc.safety_passive_request_entries;
        if dc.motor_fault_entries != seen_entries.2 {
            shell.stats.counters[counter::MOTOR_FAULT_ENTRY_TICK] = tick;
        }
        if dc.safety_hold_entries != seen_entries.0 {
            shell.stats.counters[counter::SAFETY_HOLD_ENTRY_TICK] = tick;
        }
        if damp_entries != seen_entries.1 {
            shell.stats.counters[counter::SAFETY_DAMP_ENTRY_TICK] = tick;
        }
        seen_entries = (dc.safety_hold_entries, damp_entries, dc.motor_fault_entries);
        shell.stats.counters[counter::SAFETY_HOLD_EPISODE_TICK] =
            hold_episode.update(tick, dc.safety_hold_entries);
        shell.stats.counters[counter::SAFETY_DAMP_EPISODE_TICK] =
            damp_episode.update(tick, damp_entries);
        send_all(
            &mut buses,
            &frames,
            &mut shell.stats.counters[counter::BUS_ERRORS],
        );
        if let TickSource::Sim(link) = &source {
            // The batch's compute_ns: the chain's step time that made these frames (this tick's
            // command's, else the driver's decode only) plus the driver's own since the command.
            let upstream_ns = match commands.latest() {
                Some(c) if got_current => c.header.compute_ns,
                _ => msg.header.compute_ns,
            };
            link.borrow_mut().flush(Header {
                tick,
                t_sensor_ns,
                compute_ns: upstream_ns.saturating_add(now_ns().saturating_sub(t_cmd)),
                ..Header::default()
            })?;
        }
        let t_end = now_ns();
        if got_current
            && drives_motors
            && let Some(c) = commands.latest()
        {
            let chain_ns = c
                .header
                .compute_ns
                .saturating_add(t_end.saturating_sub(t_cmd));
            if chain_ns > COMMAND_DEADLINE.as_nanos() as u64 {
                shell.stats.counters[counter::CHAIN_OVER_BUDGET_TICKS] += 1;
            }
            let max = &mut shell.stats.counters[counter::CHAIN_COMPUTE_MAX_US];
            *max = (*max).max(chain_ns / 1000);
        }
        shell.stats.record_step(t_end.saturating_sub(t0));
        shell.heartbeat_if_due(false);
    }

    // Shutdown: damping frames, then stop, as the motors expect.
    let mut errors = 0;
    let batches: Vec<BusFrames> = core.shutdown_frames().batches().to_vec();
    for frames in &batches {
        send_all(&mut buses, frames, &mut errors);
    }
    if let TickSource::Sim(link) = &source {
        let _ = link.borrow_mut().flush(Header {
            tick: shm_types::SHUTDOWN_TICK,
            ..Header::default()
        });
    }
    shell.stats.state = ServiceState::Stopping;
    shell.heartbeat_if_due(true);
    Ok(())
}

/// "FR abad, FL hip" for the set bits of a 12-joint mask.
fn joint_names(mask: u16) -> String {
    (0..NUM_JOINTS)
        .filter(|j| mask & (1 << j) != 0)
        .filter_map(robot::joint_label)
        .collect::<Vec<_>>()
        .join(", ")
}

fn send_all(buses: &mut [Box<dyn CanBus>], frames: &BusFrames, errors: &mut u64) {
    for (bus, b) in buses.iter_mut().enumerate() {
        for f in &frames[bus] {
            if b.send(f).is_err() {
                *errors += 1;
            }
        }
    }
}

fn to_targets(c: &JointCommandV1, t: &mut JointTargets) {
    for (j, target) in t.iter_mut().enumerate() {
        *target = JointTarget {
            q_rad: c.q_des_rad[j],
            dq_rad_s: c.dq_des_rad_s[j],
            kp_nm_rad: c.kp_nm_rad[j],
            kd_nm_s_rad: c.kd_nm_s_rad[j],
            tau_ff_nm: c.tau_ff_nm[j],
        };
    }
}

fn sensor_frame(
    tick: u64,
    t_sensor_ns: u64,
    s: &crate::SensorOut,
    imu: Option<&ImuSampleV1>,
    missed_commands: u64,
) -> SensorFrameV1 {
    let mut m = SensorFrameV1::zeroed();
    m.header = Header {
        tick,
        t_sensor_ns,
        ..Header::default()
    };
    for j in 0..NUM_JOINTS {
        let valid = !s.joint_stale[j]
            && s.q_rad[j].is_finite()
            && s.dq_rad_s[j].is_finite()
            && s.tau_nm[j].is_finite();
        if valid {
            m.q_rad[j] = s.q_rad[j];
            m.dq_rad_s[j] = s.dq_rad_s[j];
            m.tau_nm[j] = s.tau_nm[j];
        }
        m.temperature_c[j] = if s.temperature_c[j].is_finite() {
            s.temperature_c[j]
        } else {
            0.0
        };
        m.joint_valid[j] = u8::from(valid);
        m.joint_age_ticks[j] = u16::try_from(s.ticks_since_reply[j]).unwrap_or(u16::MAX);
        m.motor_fault_bits[j] = s.fault_bits[j];
        m.motor_mode[j] = s.mode[j];
    }
    for leg in 0..NUM_LEGS {
        m.leg_healthy[leg] = u8::from(s.leg_healthy[leg]);
    }
    let worst = s
        .joint_mode
        .iter()
        .max()
        .copied()
        .unwrap_or(JointMode::Damp);
    m.driver_status = match worst {
        JointMode::Command => DriverStatus::Running,
        JointMode::Hold => DriverStatus::Holding,
        JointMode::Damp => DriverStatus::Damping,
        JointMode::Passive => DriverStatus::Passive,
    }
    .as_u8();
    if let Some(i) = imu {
        let n2: f64 = i.quat_wxyz.iter().map(|v| v * v).sum();
        if (n2 - 1.0).abs() <= 1e-3 {
            m.imu_quat_wxyz = i.quat_wxyz;
            m.imu_gyro_body_rad_s = i.gyro_body_rad_s;
            m.imu_accel_body_m_s2 = i.accel_body_m_s2;
            m.imu_valid = 1;
            // The low 32 bits: the estimator only compares successive values.
            m.imu_sample_seq = i.sample_seq as u32;
        }
    }
    m.rejected_frames = s.counters.frames_rejected.iter().sum();
    m.missed_commands = missed_commands;
    m
}
