//! Faults the simulator injects into its own stand-ins for the hardware (the IMU, the CAN
//! buses, a motor): the contract between `stairdog sim --fault SPEC` and the `sim` process,
//! which takes the same spec text (`sim --fault SPEC`) and applies it at sim time T to the
//! tick, so lockstep runs with such faults stay deterministic.
//!
//! - `imu_freeze@T+D`: the IMU stops updating for D seconds of sim time: the same values and
//!   the IMU's own sample counter frozen, as a stuck IMU would report them;
//! - `can_drop:BUS@T+D:P`: for D seconds each frame on bus BUS (both directions) is lost with
//!   probability P;
//! - `can_corrupt:BUS@T+D:P`: for D seconds each motor reply on bus BUS is corrupted with
//!   probability P (one of: a flipped data bit, a flipped id bit, a wrong length);
//! - `motor_fault:JOINT@T`: from T on the motor of JOINT reports a fault bit and produces no
//!   torque.
//!
//! BUS is 0..3 or the leg's name (FR, FL, RR, RL: one bus per leg); JOINT is `LEG_NAME`
//! (`FL_knee`) or the joint index 0..11.

use crate::{NUM_BUSES, NUM_JOINTS};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

const LEG_NAMES: [&str; NUM_BUSES] = ["FR", "FL", "RR", "RL"];
const JOINT_NAMES: [&str; 3] = ["abad", "hip", "knee"];

/// What a simulator fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimFaultKind {
    ImuFreeze { for_s: f64 },
    CanDrop { bus: usize, for_s: f64, p: f64 },
    CanCorrupt { bus: usize, for_s: f64, p: f64 },
    MotorFault { joint: usize },
}

/// One simulator fault: what, from sim time `at_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimFaultSpec {
    pub kind: SimFaultKind,
    pub at_s: f64,
}

/// Why a simulator fault spec was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SimFaultParseError {
    #[error(
        "{spec:?}: expected imu_freeze@T+D, can_drop:BUS@T+D:P, can_corrupt:BUS@T+D:P or motor_fault:JOINT@T"
    )]
    Shape { spec: String },
    #[error("{spec:?}: time {text:?} is not a number of seconds >= 0")]
    BadTime { spec: String, text: String },
    #[error("{spec:?}: duration {text:?} is not a number of seconds > 0")]
    BadDuration { spec: String, text: String },
    #[error("{spec:?}: probability {text:?} is not a number in (0, 1]")]
    BadProbability { spec: String, text: String },
    #[error("{spec:?}: unknown bus {text:?} (expected 0..3 or FR, FL, RR, RL)")]
    UnknownBus { spec: String, text: String },
    #[error("{spec:?}: unknown joint {text:?} (expected 0..11 or LEG_JOINT such as FL_knee)")]
    UnknownJoint { spec: String, text: String },
}

impl SimFaultSpec {
    /// Whether `spec` names a simulator fault kind (the rest may still be malformed).
    pub fn is_sim_kind(spec: &str) -> bool {
        let kind = spec.split([':', '@']).next().unwrap_or("");
        ["imu_freeze", "can_drop", "can_corrupt", "motor_fault"].contains(&kind)
    }

    /// The spec's kind name (`imu_freeze`, ...).
    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            SimFaultKind::ImuFreeze { .. } => "imu_freeze",
            SimFaultKind::CanDrop { .. } => "can_drop",
            SimFaultKind::CanCorrupt { .. } => "can_corrupt",
            SimFaultKind::MotorFault { .. } => "motor_fault",
        }
    }

    /// How long it lasts (s of sim time); None: to the end of the run.
    pub fn for_s(&self) -> Option<f64> {
        match self.kind {
            SimFaultKind::ImuFreeze { for_s }
            | SimFaultKind::CanDrop { for_s, .. }
            | SimFaultKind::CanCorrupt { for_s, .. } => Some(for_s),
            SimFaultKind::MotorFault { .. } => None,
        }
    }

    /// The first tick the fault is active in (sim time T rounded up to a tick; the sim's tick k
    /// ends at k * 2 ms).
    pub fn first_tick(&self) -> u64 {
        (self.at_s / crate::TICK_S - 1e-9).ceil().max(0.0) as u64
    }

    /// The first tick it is no longer active in (u64::MAX: never ends).
    pub fn end_tick(&self) -> u64 {
        match self.for_s() {
            Some(d) => ((self.at_s + d) / crate::TICK_S - 1e-9).ceil().max(0.0) as u64,
            None => u64::MAX,
        }
    }

    /// Whether the fault is active in `tick`.
    pub fn active(&self, tick: u64) -> bool {
        (self.first_tick()..self.end_tick()).contains(&tick)
    }

    /// The target as the report names it: `imu`, `bus FL`, `FL_knee`.
    pub fn target_name(&self) -> String {
        match self.kind {
            SimFaultKind::ImuFreeze { .. } => "imu".to_owned(),
            SimFaultKind::CanDrop { bus, .. } | SimFaultKind::CanCorrupt { bus, .. } => {
                format!("bus {}", LEG_NAMES[bus])
            }
            SimFaultKind::MotorFault { joint } => joint_name(joint),
        }
    }
}

/// `FL_knee` for joint 5.
pub fn joint_name(joint: usize) -> String {
    format!("{}_{}", LEG_NAMES[joint / 3 % 4], JOINT_NAMES[joint % 3])
}

fn seconds(text: &str) -> Option<f64> {
    text.parse::<f64>().ok().filter(|v| v.is_finite())
}

fn bus_of(text: &str) -> Option<usize> {
    LEG_NAMES
        .iter()
        .position(|n| n.eq_ignore_ascii_case(text))
        .or_else(|| text.parse::<usize>().ok().filter(|b| *b < NUM_BUSES))
}

fn joint_of(text: &str) -> Option<usize> {
    if let Ok(j) = text.parse::<usize>() {
        return (j < NUM_JOINTS).then_some(j);
    }
    (0..NUM_JOINTS).find(|&j| joint_name(j).eq_ignore_ascii_case(text))
}

impl FromStr for SimFaultSpec {
    type Err = SimFaultParseError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let s = || spec.to_owned();
        let shape = || SimFaultParseError::Shape { spec: s() };
        let (head, when) = spec.split_once('@').ok_or_else(shape)?;
        let (kind, target) = match head.split_once(':') {
            Some((k, t)) => (k, Some(t)),
            None => (head, None),
        };
        // T[+D[:P]]
        let (t, rest) = match when.split_once('+') {
            Some((t, r)) => (t, Some(r)),
            None => (when, None),
        };
        let (d, p) = match rest.map(|r| r.split_once(':')) {
            Some(Some((d, p))) => (Some(d), Some(p)),
            Some(None) => (rest, None),
            None => (None, None),
        };
        let at_s = seconds(t)
            .filter(|v| *v >= 0.0)
            .ok_or(SimFaultParseError::BadTime {
                spec: s(),
                text: t.into(),
            })?;
        let duration = |d: &str| {
            seconds(d)
                .filter(|v| *v > 0.0)
                .ok_or(SimFaultParseError::BadDuration {
                    spec: s(),
                    text: d.into(),
                })
        };
        let probability = |p: &str| {
            seconds(p)
                .filter(|v| *v > 0.0 && *v <= 1.0)
                .ok_or(SimFaultParseError::BadProbability {
                    spec: s(),
                    text: p.into(),
                })
        };
        let bus = |b: &str| {
            bus_of(b).ok_or(SimFaultParseError::UnknownBus {
                spec: s(),
                text: b.into(),
            })
        };
        let kind = match (kind, target, d, p) {
            ("imu_freeze", None, Some(d), None) => SimFaultKind::ImuFreeze {
                for_s: duration(d)?,
            },
            ("can_drop", Some(b), Some(d), Some(p)) => SimFaultKind::CanDrop {
                bus: bus(b)?,
                for_s: duration(d)?,
                p: probability(p)?,
            },
            ("can_corrupt", Some(b), Some(d), Some(p)) => SimFaultKind::CanCorrupt {
                bus: bus(b)?,
                for_s: duration(d)?,
                p: probability(p)?,
            },
            ("motor_fault", Some(j), None, None) => SimFaultKind::MotorFault {
                joint: joint_of(j).ok_or(SimFaultParseError::UnknownJoint {
                    spec: s(),
                    text: j.into(),
                })?,
            },
            _ => return Err(shape()),
        };
        Ok(SimFaultSpec { kind, at_s })
    }
}

impl fmt::Display for SimFaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = self.at_s;
        match self.kind {
            SimFaultKind::ImuFreeze { for_s } => write!(f, "imu_freeze@{at}+{for_s}"),
            SimFaultKind::CanDrop { bus, for_s, p } => write!(f, "can_drop:{bus}@{at}+{for_s}:{p}"),
            SimFaultKind::CanCorrupt { bus, for_s, p } => {
                write!(f, "can_corrupt:{bus}@{at}+{for_s}:{p}")
            }
            SimFaultKind::MotorFault { joint } => write!(f, "motor_fault:{joint}@{at}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(spec: &str) -> SimFaultSpec {
        spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"))
    }

    #[test]
    fn every_kind_parses_and_round_trips_through_its_text() {
        let cases = [
            ("imu_freeze@4+1.5", SimFaultKind::ImuFreeze { for_s: 1.5 }),
            (
                "can_drop:FL@4+1:0.2",
                SimFaultKind::CanDrop {
                    bus: 1,
                    for_s: 1.0,
                    p: 0.2,
                },
            ),
            (
                "can_corrupt:3@4+2:1",
                SimFaultKind::CanCorrupt {
                    bus: 3,
                    for_s: 2.0,
                    p: 1.0,
                },
            ),
            (
                "motor_fault:FL_knee@4",
                SimFaultKind::MotorFault { joint: 5 },
            ),
            ("motor_fault:11@4", SimFaultKind::MotorFault { joint: 11 }),
        ];
        for (text, kind) in cases {
            let f = ok(text);
            assert_eq!(f, SimFaultSpec { kind, at_s: 4.0 }, "{text}");
            assert_eq!(ok(&f.to_string()), f, "{text} -> {f}");
            assert!(SimFaultSpec::is_sim_kind(text));
        }
        assert!(!SimFaultSpec::is_sim_kind("kill:estimator@4"));
        assert_eq!(ok("motor_fault:5@1").target_name(), "FL_knee");
        assert_eq!(ok("can_drop:2@1+1:0.5").target_name(), "bus RR");
    }

    #[test]
    fn the_active_window_is_whole_ticks_from_t_to_t_plus_d() {
        let f = ok("imu_freeze@4+1");
        assert_eq!((f.first_tick(), f.end_tick()), (2000, 2500));
        assert!(!f.active(1999) && f.active(2000) && f.active(2499) && !f.active(2500));
        let m = ok("motor_fault:0@0.0031");
        assert_eq!(m.first_tick(), 2);
        assert!(m.active(u64::MAX - 1));
    }

    #[test]
    fn malformed_specs_are_refused_with_the_reason() {
        let err = |s: &str| s.parse::<SimFaultSpec>().expect_err(s);
        for s in [
            "imu_freeze@4",
            "imu_freeze:x@4+1",
            "can_drop:0@4+1",
            "motor_fault:0@4+1",
            "motor_fault@4",
            "can_drop:0",
        ] {
            assert!(matches!(err(s), SimFaultParseError::Shape { .. }), "{s}");
        }
        assert!(matches!(
            err("can_drop:0@4+1:1.5"),
            SimFaultParseError::BadProbability { .. }
        ));
        assert!(matches!(
            err("can_drop:0@4+1:0"),
            SimFaultParseError::BadProbability { .. }
        ));
        assert!(matches!(
            err("can_drop:4@4+1:0.5"),
            SimFaultParseError::UnknownBus { .. }
        ));
        assert!(matches!(
            err("motor_fault:FL_ankle@4"),
            SimFaultParseError::UnknownJoint { .. }
        ));
        assert!(matches!(
            err("imu_freeze@-1+1"),
            SimFaultParseError::BadTime { .. }
        ));
        assert!(matches!(
            err("imu_freeze@1+0"),
            SimFaultParseError::BadDuration { .. }
        ));
    }
}
