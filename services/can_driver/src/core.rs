//! The driver's pure per-tick core: replies in, sensor frame and motor frames out.
//!
//! No I/O and no allocation after [`DriverCore::new`]: the shell drains the four buses,
//! calls [`DriverCore::step`], publishes the `SensorOut` and sends the returned frames.

use crate::config::{ConfigValidateError, DriverConfig};
use crate::protocol::{
    CanFrame, FrameDecodeError, MotorCodec, MotorCommand, MotorFeedback, MotorProtocol,
    MotorRequest,
};
use crate::safety::{
    JointMode, JointTargets, SafetyCauses, SafetyInput, SafetyMemory, SafetyRequest, apply_safety,
};
use crate::startup::{Startup, StartupStep};
use crate::{MOTORS_PER_LEG, NUM_JOINTS, NUM_LEGS};

/// One frame per motor, `[bus = leg][motor slot = abad, hip, knee]`.
pub type BusFrames = [[CanFrame; MOTORS_PER_LEG]; NUM_LEGS];

/// Cumulative counters (published in heartbeats by the shell).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DriverCounters {
    pub ticks: u64,
    /// Replies decoded and matched to a joint, per bus.
    pub frames_ok: [u64; NUM_LEGS],
    /// Frames rejected per bus (decode errors and unknown motor ids).
    pub frames_rejected: [u64; NUM_LEGS],
    /// Of `frames_rejected`: well-formed replies from a motor id not configured on that bus.
    pub frames_unknown_motor: [u64; NUM_LEGS],
    /// The most recent decode error per bus (for logs once a second).
    pub last_decode_error: [Option<FrameDecodeError>; NUM_LEGS],
    /// Joint-ticks where the command was non-finite and treated as missing.
    pub cmd_joints_rejected: u64,
    /// Joint-ticks where the command needed clamping.
    pub cmd_joints_clamped: u64,
    /// Ticks in which at least one leg was unhealthy.
    pub unhealthy_leg_ticks: u64,
    // Safety-layer entries: robot level, counted once per episode (a rising edge: the cause
    // was not active at the previous `command` call and is active now), not per tick or joint.
    // A joint that never had a good command damps as "not yet commanded": never counted.
    /// Entries into "some joint is held" (`JointMode::Hold`: a command re-used 1..=hold_ticks
    /// after it arrived, or the last good target repeated because the command is missing,
    /// stale or non-finite for that joint).
    pub safety_hold_entries: u64,
    /// Entries into "some joint damps because its last good command is older than damp_ticks".
    pub safety_damp_stale_entries: u64,
    /// Entries into "some leg damps because it is unhealthy" (with a command to override).
    pub safety_damp_unhealthy_entries: u64,
    /// Times a Damp request became active (latched: once per episode).
    pub safety_damp_request_entries: u64,
    /// Times a Passive request became active (latched: once per episode).
    pub safety_passive_request_entries: u64,
    /// Entries into "some motor reports a fault bit" (rising edges): every joint then damps
    /// (a Damp request of the driver's own) while any fault bit is set.
    pub motor_fault_entries: u64,
}

/// What the driver knows about the joints after one tick (joint convention).
///
/// A stale joint keeps its last measured values; consumers must look at `joint_stale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorOut {
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    pub tau_nm: [f64; NUM_JOINTS],
    pub temperature_c: [f64; NUM_JOINTS],
    pub fault_bits: [u8; NUM_JOINTS],
    pub mode: [u8; NUM_JOINTS],
    /// Ticks since the last good reply (0 = this tick; `u32::MAX` = never).
    pub ticks_since_reply: [u32; NUM_JOINTS],
    pub joint_stale: [bool; NUM_JOINTS],
    pub leg_healthy: [bool; NUM_LEGS],
    /// What the safety layer commanded each joint this tick.
    pub joint_mode: [JointMode; NUM_JOINTS],
    pub counters: DriverCounters,
}

impl SensorOut {
    fn initial() -> Self {
        Self {
            q_rad: [0.0; NUM_JOINTS],
            dq_rad_s: [0.0; NUM_JOINTS],
            tau_nm: [0.0; NUM_JOINTS],
            temperature_c: [0.0; NUM_JOINTS],
            fault_bits: [0; NUM_JOINTS],
            mode: [0; NUM_JOINTS],
            ticks_since_reply: [u32::MAX; NUM_JOINTS],
            joint_stale: [true; NUM_JOINTS],
            leg_healthy: [false; NUM_LEGS],
            joint_mode: [JointMode::Damp; NUM_JOINTS],
            counters: DriverCounters::default(),
        }
    }
}

/// Fixed-size list of frame batches (start-up / shutdown sequences), sent batch by batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameSequence {
    batches: [BusFrames; 3],
    len: usize,
}

impl FrameSequence {
    /// The batches in order; send each one to all buses before the next.
    pub fn batches(&self) -> &[BusFrames] {
        &self.batches[..self.len]
    }
}

/// The driver core.
pub struct DriverCore {
    cfg: DriverConfig,
    /// Each motor's codec, `[leg][slot]` (the configured wire ranges).
    codecs: [[MotorCodec; MOTORS_PER_LEG]; NUM_LEGS],
    memory: SafetyMemory,
    /// The safety causes of the previous `command` call (for the entry counters).
    safety_causes: SafetyCauses,
    sensor: SensorOut,
    frames: BusFrames,
    startup: FrameSequence,
    /// Whether the motors have confirmed the start-up sequence.
    startup_state: Startup,
    shutdown: FrameSequence,
    damping: BusFrames,
    /// Some motor reported a fault bit at the previous `command` call.
    motor_faulted: bool,
}

impl DriverCore {
    pub fn new(cfg: DriverConfig) -> Result<Self, ConfigValidateError> {
        cfg.validate()?;
        let codecs = cfg.codecs();
        let cfg_startup = cfg.startup;
        let mut core = Self {
            cfg,
            codecs,
            memory: SafetyMemory::default(),
            safety_causes: SafetyCauses::default(),
            sensor: SensorOut::initial(),
            frames: [[CanFrame::default(); MOTORS_PER_LEG]; NUM_LEGS],
            startup: FrameSequence {
                batches: [[[CanFrame::default(); MOTORS_PER_LEG]; NUM_LEGS]; 3],
                len: 0,
            },
            startup_state: Startup::new(cfg_startup, 0),
            shutdown: FrameSequence {
                batches: [[[CanFrame::default(); MOTORS_PER_LEG]; NUM_LEGS]; 3],
                len: 0,
            },
            damping: [[CanFrame::default(); MOTORS_PER_LEG]; NUM_LEGS],
            motor_faulted: false,
        };
        let stop_clear = core.request_frames(MotorRequest::Stop { clear_faults: true });
        let zero = core.request_frames(MotorRequest::SetZero);
        let enable = core.request_frames(MotorRequest::Enable);
        core.startup.batches[0] = stop_clear;
        core.startup.len = 1;
        if core.cfg.set_zero_on_startup {
            core.startup.batches[1] = zero;
            core.startup.len = 2;
        }
        core.startup.batches[core.startup.len] = enable;
        core.startup.len += 1;
        core.startup_state = Startup::new(cfg_startup, core.startup.len);

        let damp = core.damping_batch();
        core.shutdown.batches[0] = damp;
        core.shutdown.batches[1] = core.request_frames(MotorRequest::Stop {
            clear_faults: false,
        });
        core.shutdown.len = 2;
        core.frames = damp;
        core.damping = damp;
        Ok(core)
    }

    pub fn config(&self) -> &DriverConfig {
        &self.cfg
    }

    /// Each motor's codec, `[leg][abad, hip, knee]`.
    pub fn codecs(&self) -> &[[MotorCodec; MOTORS_PER_LEG]; NUM_LEGS] {
        &self.codecs
    }

    /// Stop + clear faults, optionally set zero, then enable.
    pub fn startup_frames(&self) -> &FrameSequence {
        &self.startup
    }

    /// This tick's start-up step, judged on the replies of the last [`DriverCore::decode`]:
    /// send a batch of the sequence, send damping frames while the motors confirm, drive them
    /// ([`StartupStep::Running`], from then on always), or give up.
    pub fn startup_step(&mut self) -> StartupStep {
        self.startup_state
            .step(&self.sensor.mode, &self.sensor.ticks_since_reply)
    }

    /// Whether every motor has confirmed it is enabled.
    pub fn motors_running(&self) -> bool {
        self.startup_state.running()
    }

    /// Start-up sequences sent beyond the first (a lost batch costs one).
    pub fn startup_retries(&self) -> u32 {
        self.startup_state.retries()
    }

    /// Damping motion frames for every motor (what is sent while the motors confirm).
    pub fn damping_frames(&self) -> &BusFrames {
        &self.damping
    }

    /// Damping motion frames, then stop. The shell may repeat the first batch for a while.
    pub fn shutdown_frames(&self) -> &FrameSequence {
        &self.shutdown
    }

    /// The latest sensor frame (same as the last `step` returned).
    pub fn sensor(&self) -> &SensorOut {
        &self.sensor
    }

    /// One tick. `replies[bus]` are the frames drained from that bus since the last tick;
    /// `cmd` is the latest command and `cmd_age_ticks` how many ticks ago it arrived.
    pub fn step(
        &mut self,
        replies: [&[CanFrame]; NUM_LEGS],
        cmd: Option<&JointTargets>,
        cmd_age_ticks: u32,
        safety: SafetyRequest,
    ) -> (&SensorOut, &BusFrames) {
        self.decode(replies);
        self.command(cmd, cmd_age_ticks, safety);
        (&self.sensor, &self.frames)
    }

    /// First half of a tick: ingest the replies, update staleness and leg health. The shell
    /// publishes the sensor frame between [`DriverCore::decode`] and [`DriverCore::command`], so
    /// the command of the same tick can be waited for.
    pub fn decode(&mut self, replies: [&[CanFrame]; NUM_LEGS]) -> &SensorOut {
        let s = &mut self.sensor;
        s.counters.ticks += 1;
        for t in &mut s.ticks_since_reply {
            *t = t.saturating_add(1);
        }
        for (bus, frames) in replies.iter().enumerate() {
            for frame in *frames {
                Self::ingest(&self.cfg, &self.codecs[bus], s, bus, frame);
            }
        }
        let timeout = self.cfg.motor_timeout_ticks;
        for leg in 0..NUM_LEGS {
            let mut healthy = true;
            for m in 0..MOTORS_PER_LEG {
                let j = leg * MOTORS_PER_LEG + m;
                s.joint_stale[j] = s.ticks_since_reply[j] >= timeout;
                healthy &= !s.joint_stale[j] && s.fault_bits[j] == 0;
            }
            s.leg_healthy[leg] = healthy;
        }
        if s.leg_healthy.iter().any(|h| !h) {
            s.counters.unhealthy_leg_ticks += 1;
        }
        &self.sensor
    }

    /// Second half of a tick: the safety layer on the latest command, then one motion frame per
    /// motor (uses the leg health of the last [`DriverCore::decode`]).
    pub fn command(
        &mut self,
        cmd: Option<&JointTargets>,
        cmd_age_ticks: u32,
        safety: SafetyRequest,
    ) -> &BusFrames {
        let s = &mut self.sensor;
        // A faulted motor (over-current, encoder, ...) leaves its leg without torque: the robot
        // cannot stand on three legs, so the whole robot damps down while the fault lasts.
        let faulted = s.fault_bits.iter().any(|&b| b != 0);
        if faulted && !self.motor_faulted {
            s.counters.motor_fault_entries += 1;
        }
        self.motor_faulted = faulted;
        let request = match safety {
            SafetyRequest::None if faulted => SafetyRequest::Damp,
            r => r,
        };
        let input = SafetyInput {
            targets: cmd,
            cmd_age_ticks,
            request,
            leg_healthy: s.leg_healthy,
        };
        let (out, memory) = apply_safety(&self.cfg.safety, &self.memory, &input);
        self.memory = memory;
        s.joint_mode = out.modes;
        s.counters.cmd_joints_rejected += u64::from(out.rejected_joints);
        s.counters.cmd_joints_clamped += u64::from(out.clamped_joints);
        let causes = out.causes();
        let entered = causes.entered_since(&self.safety_causes);
        self.safety_causes = causes;
        let c = &mut s.counters;
        c.safety_hold_entries += u64::from(entered.hold);
        c.safety_damp_stale_entries += u64::from(entered.damp_stale);
        c.safety_damp_unhealthy_entries += u64::from(entered.damp_unhealthy);
        c.safety_damp_request_entries += u64::from(entered.damp_request);
        c.safety_passive_request_entries += u64::from(entered.passive_request);

        for leg in 0..NUM_LEGS {
            for m in 0..MOTORS_PER_LEG {
                let j = leg * MOTORS_PER_LEG + m;
                let motor = self.joint_to_motor(leg, m, &out.commands[j]);
                self.frames[leg][m] = self.codecs[leg][m].encode_request(
                    self.cfg.host_id,
                    self.cfg.joints.motor_ids[leg][m],
                    &MotorRequest::Motion(motor),
                );
            }
        }
        &self.frames
    }

    fn ingest(
        cfg: &DriverConfig,
        codecs: &[MotorCodec; MOTORS_PER_LEG],
        s: &mut SensorOut,
        bus: usize,
        frame: &CanFrame,
    ) {
        // The envelope and the sender's id are the same for every motor of a bus; the values
        // are decoded with the sender's own codec (its configured ranges).
        let motor_id = match codecs[0].reply_motor_id(frame) {
            Ok(id) => id,
            Err(e) => {
                s.counters.frames_rejected[bus] += 1;
                s.counters.last_decode_error[bus] = Some(e);
                return;
            }
        };
        let Some(m) = cfg.joints.motor_ids[bus]
            .iter()
            .position(|&id| id == motor_id)
        else {
            s.counters.frames_rejected[bus] += 1;
            s.counters.frames_unknown_motor[bus] += 1;
            s.counters.last_decode_error[bus] =
                Some(FrameDecodeError::BadMotorId(u32::from(motor_id)));
            return;
        };
        let fb = match codecs[m].decode_feedback(frame) {
            Ok((_, fb)) => fb,
            Err(e) => {
                s.counters.frames_rejected[bus] += 1;
                s.counters.last_decode_error[bus] = Some(e);
                return;
            }
        };
        let j = bus * MOTORS_PER_LEG + m;
        let fbj = motor_to_joint(cfg, bus, m, &fb);
        s.q_rad[j] = fbj.q_rad;
        s.dq_rad_s[j] = fbj.dq_rad_s;
        s.tau_nm[j] = fbj.tau_nm;
        s.temperature_c[j] = fbj.temperature_c;
        s.fault_bits[j] = fbj.fault_bits;
        s.mode[j] = fbj.mode;
        s.ticks_since_reply[j] = 0;
        s.counters.frames_ok[bus] += 1;
    }

    fn joint_to_motor(&self, leg: usize, m: usize, c: &MotorCommand) -> MotorCommand {
        let d = f64::from(self.cfg.joints.direction[leg][m]);
        let off = self.cfg.joints.zero_offset_rad[leg][m];
        MotorCommand {
            q_rad: d * (c.q_rad - off),
            dq_rad_s: d * c.dq_rad_s,
            kp_nm_rad: c.kp_nm_rad,
            kd_nm_s_rad: c.kd_nm_s_rad,
            tau_ff_nm: d * c.tau_ff_nm,
        }
    }

    fn request_frames(&self, req: MotorRequest) -> BusFrames {
        std::array::from_fn(|leg| {
            std::array::from_fn(|m| {
                self.codecs[leg][m].encode_request(
                    self.cfg.host_id,
                    self.cfg.joints.motor_ids[leg][m],
                    &req,
                )
            })
        })
    }

    /// Damping motion frames for every motor (motor convention).
    fn damping_batch(&self) -> BusFrames {
        std::array::from_fn(|leg| {
            std::array::from_fn(|m| {
                let j = leg * MOTORS_PER_LEG + m;
                let c = self.joint_to_motor(leg, m, &self.cfg.safety.damping_command(j));
                self.codecs[leg][m].encode_request(
                    self.cfg.host_id,
                    self.cfg.joints.motor_ids[leg][m],
                    &MotorRequest::Motion(c),
                )
            })
        })
    }
}

/// Motor convention -> joint convention (`q_joint = direction * q_motor + offset`).
fn motor_to_joint(cfg: &DriverConfig, leg: usize, m: usize, fb: &MotorFeedback) -> MotorFeedback {
    let d = f64::from(cfg.joints.direction[leg][m]);
    MotorFeedback {
        q_rad: d * fb.q_rad + cfg.joints.zero_offset_rad[leg][m],
        dq_rad_s: d * fb.dq_rad_s,
        tau_nm: d * fb.tau_nm,
        ..*fb
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
