//! The pure safety layer between `JointCommand` and the motors.
//!
//! Whatever arrives (NaN, huge gains, nothing at all), what leaves is 12 finite, in-range
//! motor commands. Degradation is graded: a fresh valid target is used (clamped); a stale
//! one is held for a few ticks; then the joint damps. A safety request or an unhealthy leg
//! overrides at once. Works in the controller's joint convention (before direction/offset).

use serde::Deserialize;

use crate::config::ConfigValidateError;
use crate::protocol::MotorCommand;
use crate::{MOTORS_PER_LEG, NUM_JOINTS, NUM_LEGS};

/// One joint target as the planner sends it (joint convention).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTarget {
    pub q_rad: f64,
    pub dq_rad_s: f64,
    pub kp_nm_rad: f64,
    pub kd_nm_s_rad: f64,
    pub tau_ff_nm: f64,
}

/// Targets for all joints, index = leg * 3 + joint (legs FR, FL, RR, RL; abad, hip, knee).
pub type JointTargets = [JointTarget; NUM_JOINTS];

/// An override from the orchestrator / a safety monitor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SafetyRequest {
    #[default]
    None,
    /// Velocity damping only (kp 0, kd = `damping_kd_nm_s_rad`, tau 0): the robot sinks slowly.
    Damp,
    /// Zero torque (kp = kd = tau = 0).
    Passive,
}

/// What the safety layer did with one joint this tick (`u8` for fixed-layout messages).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum JointMode {
    /// Following a target that arrived for this tick (`cmd_age_ticks == 0`).
    Command = 0,
    /// Re-using an older target: the latest command re-taken at an age of 1..=`hold_ticks`, or
    /// the last good target repeated (the command is missing, older than `hold_ticks`, or this
    /// joint's value is non-finite) while that target is at most `damp_ticks` old.
    Hold = 1,
    /// Damping.
    #[default]
    Damp = 2,
    /// Zero torque.
    Passive = 3,
}

/// Safety limits. No defaults: every gain and limit must be written in the config file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// A target older than this (ticks) is no longer taken; the last good one is held.
    pub hold_ticks: u32,
    /// A joint whose last good target is older than this damps.
    pub damp_ticks: u32,
    pub damping_kd_nm_s_rad: f64,
    pub kp_max_nm_rad: f64,
    pub kd_max_nm_s_rad: f64,
    pub tau_max_nm: f64,
    pub dq_max_rad_s: f64,
    /// `[leg][abad, hip, knee] = [min, max]`, joint convention.
    pub joint_limits_rad: [[[f64; 2]; MOTORS_PER_LEG]; NUM_LEGS],
}

fn invalid(field: &str, reason: impl Into<String>) -> ConfigValidateError {
    ConfigValidateError::Invalid {
        field: format!("safety.{field}"),
        reason: reason.into(),
    }
}

impl SafetyConfig {
    /// Checks internal consistency (protocol ranges are checked by `DriverConfig`).
    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        if self.hold_ticks > self.damp_ticks {
            return Err(invalid("hold_ticks", "must not exceed damp_ticks"));
        }
        let positive = [
            ("kp_max_nm_rad", self.kp_max_nm_rad, true),
            ("kd_max_nm_s_rad", self.kd_max_nm_s_rad, true),
            ("tau_max_nm", self.tau_max_nm, false),
            ("dq_max_rad_s", self.dq_max_rad_s, false),
            ("damping_kd_nm_s_rad", self.damping_kd_nm_s_rad, false),
        ];
        for (name, v, zero_ok) in positive {
            let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0));
            if !ok {
                return Err(invalid(name, format!("must be finite and > 0, got {v}")));
            }
        }
        if self.damping_kd_nm_s_rad > self.kd_max_nm_s_rad {
            return Err(invalid("damping_kd_nm_s_rad", "exceeds kd_max_nm_s_rad"));
        }
        for (leg, joints) in self.joint_limits_rad.iter().enumerate() {
            for (j, [lo, hi]) in joints.iter().enumerate() {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(invalid(
                        &format!("joint_limits_rad[{leg}][{j}]"),
                        format!("need finite min < max, got [{lo}, {hi}]"),
                    ));
                }
            }
        }
        Ok(())
    }

    fn limits(&self, joint: usize) -> [f64; 2] {
        self.joint_limits_rad[joint / MOTORS_PER_LEG][joint % MOTORS_PER_LEG]
    }

    /// The damping command for `joint` (q inside the limits so every output is in range).
    pub fn damping_command(&self, joint: usize) -> MotorCommand {
        MotorCommand {
            q_rad: self.park_q(joint),
            dq_rad_s: 0.0,
            kp_nm_rad: 0.0,
            kd_nm_s_rad: self.damping_kd_nm_s_rad,
            tau_ff_nm: 0.0,
        }
    }

    /// The zero-torque command for `joint`.
    pub fn passive_command(&self, joint: usize) -> MotorCommand {
        MotorCommand {
            q_rad: self.park_q(joint),
            ..MotorCommand::default()
        }
    }

    fn park_q(&self, joint: usize) -> f64 {
        let [lo, hi] = self.limits(joint);
        0.0_f64.clamp(lo, hi)
    }

    /// Clamps a finite target into range; `None` if any value is non-finite.
    pub fn sanitize(&self, joint: usize, t: &JointTarget) -> Option<MotorCommand> {
        let vals = [t.q_rad, t.dq_rad_s, t.kp_nm_rad, t.kd_nm_s_rad, t.tau_ff_nm];
        if vals.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let [lo, hi] = self.limits(joint);
        Some(MotorCommand {
            q_rad: t.q_rad.clamp(lo, hi),
            dq_rad_s: t.dq_rad_s.clamp(-self.dq_max_rad_s, self.dq_max_rad_s),
            kp_nm_rad: t.kp_nm_rad.clamp(0.0, self.kp_max_nm_rad),
            kd_nm_s_rad: t.kd_nm_s_rad.clamp(0.0, self.kd_max_nm_s_rad),
            tau_ff_nm: t.tau_ff_nm.clamp(-self.tau_max_nm, self.tau_max_nm),
        })
    }
}

/// What the layer remembers between ticks (owned by the caller; the function stays pure).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyMemory {
    /// Last accepted (sanitized) target per joint.
    pub last_good: [Option<MotorCommand>; NUM_JOINTS],
    /// Age in ticks of the command `last_good` came from (saturating).
    pub last_good_age_ticks: [u32; NUM_JOINTS],
}

impl Default for SafetyMemory {
    fn default() -> Self {
        Self {
            last_good: [None; NUM_JOINTS],
            last_good_age_ticks: [u32::MAX; NUM_JOINTS],
        }
    }
}

/// One tick of inputs.
#[derive(Clone, Copy, Debug)]
pub struct SafetyInput<'a> {
    /// The latest command received, if any ever was.
    pub targets: Option<&'a JointTargets>,
    /// Ticks since `targets` arrived (0 = arrived for this tick).
    pub cmd_age_ticks: u32,
    pub request: SafetyRequest,
    /// False for a leg with a faulted or silent motor.
    pub leg_healthy: [bool; NUM_LEGS],
}

/// One tick of outputs: always finite and within the config's ranges.
///
/// Every joint not in `JointMode::Command` has exactly one cause this tick, checked in this
/// order: the request (`request != None`: all joints Damp / Passive, none of the joint counts
/// below), never commanded (`uncommanded_joints`), unhealthy leg (`unhealthy_damped_joints`),
/// held (`held_joints`), stale beyond `damp_ticks` (`stale_damped_joints`). So with no request,
/// `Command` joints + the four counts = `NUM_JOINTS`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyOutput {
    pub commands: [MotorCommand; NUM_JOINTS],
    pub modes: [JointMode; NUM_JOINTS],
    /// Joints of the taken command rejected as non-finite this tick.
    pub rejected_joints: u8,
    /// Joints of the taken command that needed clamping this tick.
    pub clamped_joints: u8,
    /// The request applied this tick (overrides every joint unless `None`).
    pub request: SafetyRequest,
    /// Joints in `JointMode::Hold` (re-used older target, leg healthy, no request).
    pub held_joints: u8,
    /// Joints damping because their last good target is older than `damp_ticks` (only joints
    /// that had a good target once; leg healthy, no request).
    pub stale_damped_joints: u8,
    /// Joints damping because their leg is unhealthy (only joints that had a good target
    /// once; no request).
    pub unhealthy_damped_joints: u8,
    /// Joints damping because they never had a good target (start-up: not a safety stop;
    /// whatever the leg health; no request).
    pub uncommanded_joints: u8,
}

/// Robot-level causes active in one tick: why some joint does not follow a fresh command.
/// The core keeps the previous tick's value to count entries (rising edges).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SafetyCauses {
    /// Some joint is held (`held_joints > 0`).
    pub hold: bool,
    /// Some joint damps because its target went stale (`stale_damped_joints > 0`).
    pub damp_stale: bool,
    /// Some leg damps because it is unhealthy (`unhealthy_damped_joints > 0`).
    pub damp_unhealthy: bool,
    /// A Damp request is applied.
    pub damp_request: bool,
    /// A Passive request is applied.
    pub passive_request: bool,
}

impl SafetyCauses {
    /// The causes active now that were not active in `prev`.
    pub fn entered_since(&self, prev: &Self) -> Self {
        Self {
            hold: self.hold && !prev.hold,
            damp_stale: self.damp_stale && !prev.damp_stale,
            damp_unhealthy: self.damp_unhealthy && !prev.damp_unhealthy,
            damp_request: self.damp_request && !prev.damp_request,
            passive_request: self.passive_request && !prev.passive_request,
        }
    }
}

impl SafetyOutput {
    /// This tick's robot-level causes.
    pub fn causes(&self) -> SafetyCauses {
        SafetyCauses {
            hold: self.held_joints > 0,
            damp_stale: self.stale_damped_joints > 0,
            damp_unhealthy: self.unhealthy_damped_joints > 0,
            damp_request: self.request == SafetyRequest::Damp,
            passive_request: self.request == SafetyRequest::Passive,
        }
    }
}

/// The safety layer: a pure function of config, memory and this tick's input.
pub fn apply_safety(
    cfg: &SafetyConfig,
    memory: &SafetyMemory,
    input: &SafetyInput<'_>,
) -> (SafetyOutput, SafetyMemory) {
    let mut mem = *memory;
    let mut out = SafetyOutput {
        commands: [MotorCommand::default(); NUM_JOINTS],
        modes: [JointMode::Damp; NUM_JOINTS],
        rejected_joints: 0,
        clamped_joints: 0,
        request: input.request,
        held_joints: 0,
        stale_damped_joints: 0,
        unhealthy_damped_joints: 0,
        uncommanded_joints: 0,
    };
    // A command older than hold_ticks is not taken again, only held.
    let take = input
        .targets
        .filter(|_| input.cmd_age_ticks <= cfg.hold_ticks);

    for j in 0..NUM_JOINTS {
        let mut accepted = false;
        if let Some(targets) = take {
            match cfg.sanitize(j, &targets[j]) {
                Some(c) => {
                    if !same(&c, &targets[j]) {
                        out.clamped_joints += 1;
                    }
                    mem.last_good[j] = Some(c);
                    mem.last_good_age_ticks[j] = input.cmd_age_ticks;
                    accepted = true;
                }
                None => out.rejected_joints += 1,
            }
        }
        if !accepted {
            mem.last_good_age_ticks[j] = mem.last_good_age_ticks[j].saturating_add(1);
        }
        let age = mem.last_good_age_ticks[j];
        let healthy = input.leg_healthy[j / MOTORS_PER_LEG];

        // The arms' order is the causes' order documented on `SafetyOutput`.
        let damp = cfg.damping_command(j);
        let (mode, cmd) = match (input.request, mem.last_good[j]) {
            (SafetyRequest::Passive, _) => (JointMode::Passive, cfg.passive_command(j)),
            (SafetyRequest::Damp, _) => (JointMode::Damp, damp),
            (SafetyRequest::None, None) => {
                out.uncommanded_joints += 1;
                (JointMode::Damp, damp)
            }
            _ if !healthy => {
                out.unhealthy_damped_joints += 1;
                (JointMode::Damp, damp)
            }
            // Only a command that arrived for this tick is followed as such; one re-taken at
            // an age of 1..=hold_ticks is a re-used stale command (same output, held).
            (SafetyRequest::None, Some(c)) if accepted && input.cmd_age_ticks == 0 => {
                (JointMode::Command, c)
            }
            (SafetyRequest::None, Some(c)) if age <= cfg.damp_ticks => {
                out.held_joints += 1;
                (JointMode::Hold, c)
            }
            (SafetyRequest::None, Some(_)) => {
                out.stale_damped_joints += 1;
                (JointMode::Damp, damp)
            }
        };
        out.modes[j] = mode;
        out.commands[j] = cmd;
    }
    (out, mem)
}

fn same(c: &MotorCommand, t: &JointTarget) -> bool {
    c.q_rad == t.q_rad
        && c.dq_rad_s == t.dq_rad_s
        && c.kp_nm_rad == t.kp_nm_rad
        && c.kd_nm_s_rad == t.kd_nm_s_rad
        && c.tau_ff_nm == t.tau_ff_nm
}

#[cfg(test)]
#[path = "safety_tests.rs"]
mod tests;
