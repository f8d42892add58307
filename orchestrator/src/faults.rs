//! Process fault injection for `stairdog sim --fault SPEC` and what the run made of each fault.
//!
//! - `kill:SERVICE@T`: SIGKILL at sim time T seconds;
//! - `stop:SERVICE@T+D`: SIGSTOP at sim time T, SIGCONT D seconds of wall time later unless the
//!   supervisor killed it first (a stopped process can stall the lockstep clock, so the pause
//!   is measured on the wall clock; in realtime both clocks agree);
//! - `nan:TOPIC@T`: one poisoned message on TOPIC at sim time T (`crate::poison`); its
//!   consumer must reject and count it: `detected_after_ticks` is when the orchestrator saw the
//!   consumer's rejection counter grow (heartbeats come at 10 Hz: up to ~50 ticks late),
//!   `rejections` how many it counted.
//!
//! The sim clock is the simulator's ground-truth topic (one sample per tick, with its tick
//! number), so a fault lands and is measured to the tick. Per fault the report has:
//! `detected_after_ticks` (the supervisor noticed the exit or the heartbeat timeout),
//! `safe_after_ticks` / `damped_after_ticks` (the driver's first hold or damping entry, from its
//! heartbeat counters `safety_*_entry_tick`, which carry the tick of the newest entry; only
//! entries until the fault's effect ends count: the new instance's first heartbeat, or the
//! SIGCONT), and
//! `recovered_after_ms` (the restarted instance's first heartbeat, wall time after the
//! injection). Each is null when it did not happen. A fault on can_driver has no safe figure:
//! without a driver the motors' own timeout damps, which no heartbeat reports.

use crate::deploy::Deployment;
use crate::poison::PoisonTopic;
use crate::policy::Report;
use anyhow::{Result, bail};
use nix::sys::signal::Signal;
use sd_runtime::{Ipc, LatestSubscriber, Received};
use serde_json::{Value, json};
use shm_types::{GroundTruthV1, HEARTBEAT_COUNTERS, ServiceId, counters::driver, topics};
use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};
use thiserror::Error;

/// One fault to inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultSpec {
    /// SIGKILL `target` at sim time `at_s`.
    Kill { target: ServiceId, at_s: f64 },
    /// SIGSTOP `target` at sim time `at_s`, SIGCONT `for_s` wall seconds later.
    Stop {
        target: ServiceId,
        at_s: f64,
        for_s: f64,
    },
    /// Publish one poisoned message on `topic` at sim time `at_s`.
    Nan { topic: PoisonTopic, at_s: f64 },
}

/// Why a `--fault` spec was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FaultSpecParseError {
    #[error(
        "{spec:?}: expected kill:SERVICE@T, stop:SERVICE@T+D or nan:TOPIC@T (e.g. kill:estimator@3, stop:gait_planner@4+2, nan:operator_command@4)"
    )]
    Shape { spec: String },
    #[error("{spec:?}: unknown fault kind {kind:?} (expected kill, stop or nan)")]
    UnknownKind { spec: String, kind: String },
    #[error(
        "{spec:?}: unknown service {name:?} (expected can_driver, estimator, contact_terrain, gait_planner or mpc_solver)"
    )]
    UnknownService { spec: String, name: String },
    #[error(
        "{spec:?}: the simulator cannot be a fault target: it is the run's clock and its ground truth"
    )]
    NotATarget { spec: String },
    #[error("{spec:?}: time {text:?} is not a number of seconds >= 0")]
    BadTime { spec: String, text: String },
    #[error("{spec:?}: stop needs a duration: stop:SERVICE@T+D")]
    MissingDuration { spec: String },
    #[error("{spec:?}: duration {text:?} is not a number of seconds > 0")]
    BadDuration { spec: String, text: String },
    #[error("{spec:?}: kill and nan take no duration (+D is for stop)")]
    UnexpectedDuration { spec: String },
    #[error("{spec:?}: unknown topic {name:?} for nan (expected operator_command)")]
    UnknownTopic { spec: String, name: String },
}

impl FromStr for FaultSpec {
    type Err = FaultSpecParseError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let s = || spec.to_owned();
        let (kind, rest) = spec
            .split_once(':')
            .ok_or(FaultSpecParseError::Shape { spec: s() })?;
        let (name, when) = rest
            .split_once('@')
            .ok_or(FaultSpecParseError::Shape { spec: s() })?;
        if name.is_empty() || when.is_empty() {
            return Err(FaultSpecParseError::Shape { spec: s() });
        }
        if !["kill", "stop", "nan"].contains(&kind) {
            return Err(FaultSpecParseError::UnknownKind {
                spec: s(),
                kind: kind.into(),
            });
        }
        let (t, d) = match when.split_once('+') {
            Some((t, d)) => (t, Some(d)),
            None => (when, None),
        };
        let at_s = seconds(t)
            .filter(|v| *v >= 0.0)
            .ok_or(FaultSpecParseError::BadTime {
                spec: s(),
                text: t.into(),
            })?;
        if kind == "nan" {
            let topic = PoisonTopic::from_name(name).ok_or(FaultSpecParseError::UnknownTopic {
                spec: s(),
                name: name.into(),
            })?;
            return match d {
                None => Ok(FaultSpec::Nan { topic, at_s }),
                Some(_) => Err(FaultSpecParseError::UnexpectedDuration { spec: s() }),
            };
        }
        let target = match ServiceId::from_binary_name(name) {
            Some(ServiceId::Sim) => return Err(FaultSpecParseError::NotATarget { spec: s() }),
            Some(ServiceId::Orchestrator) | None => {
                return Err(FaultSpecParseError::UnknownService {
                    spec: s(),
                    name: name.into(),
                });
            }
            Some(id) => id,
        };
        match (kind, d) {
            ("kill", None) => Ok(FaultSpec::Kill { target, at_s }),
            ("kill", Some(_)) => Err(FaultSpecParseError::UnexpectedDuration { spec: s() }),
            (_, None) => Err(FaultSpecParseError::MissingDuration { spec: s() }),
            (_, Some(d)) => {
                let for_s =
                    seconds(d)
                        .filter(|v| *v > 0.0)
                        .ok_or(FaultSpecParseError::BadDuration {
                            spec: s(),
                            text: d.into(),
                        })?;
                Ok(FaultSpec::Stop {
                    target,
                    at_s,
                    for_s,
                })
            }
        }
    }
}

fn seconds(text: &str) -> Option<f64> {
    text.parse::<f64>().ok().filter(|v| v.is_finite())
}

impl fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultSpec::Kill { target, at_s } => write!(f, "kill:{}@{at_s}", target.binary_name()),
            FaultSpec::Stop {
                target,
                at_s,
                for_s,
            } => write!(f, "stop:{}@{at_s}+{for_s}", target.binary_name()),
            FaultSpec::Nan { topic, at_s } => write!(f, "nan:{}@{at_s}", topic.name()),
        }
    }
}

impl FaultSpec {
    /// The service the fault hits (for `nan`, the topic's consumer).
    pub fn target(&self) -> ServiceId {
        match self {
            FaultSpec::Kill { target, .. } | FaultSpec::Stop { target, .. } => *target,
            FaultSpec::Nan { topic, .. } => topic.consumer(),
        }
    }

    pub fn at_s(&self) -> f64 {
        match self {
            FaultSpec::Kill { at_s, .. }
            | FaultSpec::Stop { at_s, .. }
            | FaultSpec::Nan { at_s, .. } => *at_s,
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            FaultSpec::Kill { .. } => "kill",
            FaultSpec::Stop { .. } => "stop",
            FaultSpec::Nan { .. } => "nan",
        }
    }

    /// What the report names as the target: the service, or the poisoned topic.
    fn target_name(&self) -> &'static str {
        match self {
            FaultSpec::Nan { topic, .. } => topic.name(),
            _ => self.target().binary_name(),
        }
    }
}

/// Refuses faults that cannot happen in this run: a target the deployment does not start, or
/// a time not before the end of the run.
pub fn check(faults: &[FaultSpec], d: &Deployment, duration_s: f64) -> Result<()> {
    for f in faults {
        if !d.services.iter().any(|s| s.id() == f.target()) {
            bail!(
                "--fault {f}: the deployment starts no {}",
                f.target().binary_name()
            );
        }
        if f.at_s() >= duration_s {
            bail!(
                "--fault {f}: at {} s is not before the end of the run (--duration {duration_s})",
                f.at_s()
            );
        }
    }
    Ok(())
}

/// What the supervisor must do now for a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inject {
    /// Send `signal` to `pid` (an instance of `target`).
    Signal {
        signal: Signal,
        target: ServiceId,
        pid: u32,
    },
    /// Publish one poisoned message on the topic.
    Poison(PoisonTopic),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Pending,
    /// SIGSTOPped `pid`; SIGCONT due at `until`.
    Stopped {
        pid: u32,
        until: Instant,
    },
    Done,
}

/// One fault and what became of it.
#[derive(Debug, Clone)]
struct Fault {
    spec: FaultSpec,
    stage: Stage,
    injected: Option<(u64, f64, Instant)>,
    detected_tick: Option<u64>,
    /// The fault's effect ends here (sim tick): the restarted instance's first heartbeat, or
    /// the SIGCONT. Driver entries after it are not the fault's doing (realtime jitter).
    window_end_tick: Option<u64>,
    held_tick: Option<u64>,
    damped_tick: Option<u64>,
    recovered_ms: Option<f64>,
    /// `nan`: the consumer's rejection counter at the injection, and the count since.
    rejections_at_inject: Option<u64>,
    rejections: Option<u64>,
}

/// The faults of one run: when to signal whom, and the figures.
pub struct FaultRun {
    clock: LatestSubscriber<GroundTruthV1>,
    /// Newest sim (tick, time) seen.
    now: Option<(u64, f64)>,
    faults: Vec<Fault>,
}

impl FaultRun {
    /// Subscribes to the sim clock (the ground-truth topic of the run).
    pub fn new(node: &iceoryx2::node::Node<Ipc>, faults: &[FaultSpec]) -> Result<Self> {
        Ok(FaultRun {
            clock: LatestSubscriber::new(node, &topics::SIM_GROUND_TRUTH)?,
            now: None,
            faults: faults
                .iter()
                .map(|spec| Fault {
                    spec: *spec,
                    stage: Stage::Pending,
                    injected: None,
                    detected_tick: None,
                    window_end_tick: None,
                    held_tick: None,
                    damped_tick: None,
                    recovered_ms: None,
                    rejections_at_inject: None,
                    rejections: None,
                })
                .collect(),
        })
    }

    /// The newest sim tick and time.
    fn sim_now(&mut self) -> Option<(u64, f64)> {
        if let Received::New(g) = self.clock.receive() {
            self.now = Some((g.header.tick, g.sim_time_s));
        }
        self.now
    }

    /// The injections due now. `pid_of` gives the live instance of a service (None: not
    /// running); `counters_of` a service's newest heartbeat counters (this instance's).
    pub fn poll(
        &mut self,
        pid_of: impl Fn(ServiceId) -> Option<u32>,
        counters_of: impl Fn(ServiceId) -> Option<[u64; HEARTBEAT_COUNTERS]>,
    ) -> Vec<Inject> {
        let mut out = Vec::new();
        let now = self.sim_now();
        let wall = Instant::now();
        let driver = counters_of(ServiceId::CanDriver);
        let driver = driver.as_ref();
        for f in &mut self.faults {
            let target = f.spec.target();
            let signal = |signal, pid| Inject::Signal {
                signal,
                target,
                pid,
            };
            if let (FaultSpec::Nan { topic, .. }, Some(base), Some(c)) =
                (f.spec, f.rejections_at_inject, counters_of(target))
            {
                let n = c[topic.rejection_counter()].saturating_sub(base);
                if n > 0 && f.detected_tick.is_none() {
                    f.detected_tick = now.map(|(t, _)| t);
                    // Refused: the poison's effect ends here; later driver holds are not its.
                    f.window_end_tick = f.detected_tick;
                }
                f.rejections = Some(n);
            }
            if let (Some((f0, _, _)), Some(c)) = (f.injected, driver)
                && f.spec.target() != ServiceId::CanDriver
            {
                // The newest entries' ticks: the first ones at or after the fault count.
                let hold = c[driver::SAFETY_HOLD_ENTRY_TICK];
                let damp = c[driver::SAFETY_DAMP_ENTRY_TICK];
                let within = |t: u64| t >= f0 && t > 0 && f.window_end_tick.is_none_or(|e| t <= e);
                if f.held_tick.is_none() && within(hold) {
                    f.held_tick = Some(hold);
                }
                if f.damped_tick.is_none() && within(damp) {
                    f.damped_tick = Some(damp);
                }
            }
            match f.stage {
                Stage::Pending => {
                    let (Some((tick, t_s)), Some(pid)) = (now, pid_of(f.spec.target())) else {
                        continue;
                    };
                    if t_s < f.spec.at_s() {
                        continue;
                    }
                    f.injected = Some((tick, t_s, wall));
                    match f.spec {
                        FaultSpec::Kill { .. } => {
                            out.push(signal(Signal::SIGKILL, pid));
                            f.stage = Stage::Done;
                        }
                        FaultSpec::Stop { for_s, .. } => {
                            out.push(signal(Signal::SIGSTOP, pid));
                            f.stage = Stage::Stopped {
                                pid,
                                until: wall + Duration::from_secs_f64(for_s),
                            };
                        }
                        FaultSpec::Nan { topic, .. } => {
                            let Some(c) = counters_of(target) else {
                                // No counters yet to measure against: wait for a heartbeat.
                                f.injected = None;
                                continue;
                            };
                            f.rejections_at_inject = Some(c[topic.rejection_counter()]);
                            out.push(Inject::Poison(topic));
                            f.stage = Stage::Done;
                        }
                    }
                }
                Stage::Stopped { pid, until } => {
                    // Killed (and replaced) by the supervisor first: nothing to continue.
                    if pid_of(f.spec.target()) != Some(pid) {
                        f.stage = Stage::Done;
                    } else if wall >= until {
                        out.push(signal(Signal::SIGCONT, pid));
                        f.window_end_tick = now.map(|(t, _)| t);
                        f.stage = Stage::Done;
                    }
                }
                Stage::Done => {}
            }
        }
        out
    }

    /// Processes still stopped by a fault (to continue before a shutdown).
    pub fn stopped(&mut self) -> Vec<u32> {
        let mut v = Vec::new();
        for f in &mut self.faults {
            if let Stage::Stopped { pid, .. } = f.stage {
                v.push(pid);
                f.stage = Stage::Done;
            }
        }
        v
    }

    /// What the supervisor reported about `service`: its loss noticed, or its return.
    pub fn on_report(&mut self, service: ServiceId, report: &Report) {
        let tick = self.sim_now().map(|(t, _)| t);
        for f in self
            .faults
            .iter_mut()
            .filter(|f| f.spec.target() == service)
        {
            let Some((_, _, at)) = f.injected else {
                continue;
            };
            match report {
                Report::Exited { .. } | Report::Stalled { .. } | Report::NotReady { .. } => {
                    if f.detected_tick.is_none() {
                        f.detected_tick = tick;
                    }
                }
                Report::Recovered { .. } => {
                    if f.recovered_ms.is_none() && f.detected_tick.is_some() {
                        f.recovered_ms = Some(at.elapsed().as_secs_f64() * 1e3);
                        f.window_end_tick = tick;
                    }
                }
            }
        }
    }

    /// The `faults` array of the run summary.
    pub fn to_json(&self) -> Value {
        Value::Array(self.faults.iter().map(fault_json).collect())
    }
}

/// The readable lines for a summary's `faults` (nothing when it has none).
pub fn print_readable(summary: &Value) {
    let Some(faults) = summary.get("faults").and_then(Value::as_array) else {
        return;
    };
    let n = |f: &Value, k: &str, unit: &str| {
        f.get(k)
            .and_then(Value::as_f64)
            .map_or_else(|| "never".to_owned(), |v| format!("{v:.0} {unit}"))
    };
    for f in faults {
        let at = f.get("injected_at_s").and_then(Value::as_f64).map_or_else(
            || "not injected (the run ended first)".to_owned(),
            |t| format!("at {t:.3} s"),
        );
        println!(
            "  fault {} {} {at}: detected after {}, safe after {}, damped after {}, back after {}",
            f["kind"].as_str().unwrap_or("?"),
            f["target"].as_str().unwrap_or("?"),
            n(f, "detected_after_ticks", "ticks"),
            n(f, "safe_after_ticks", "ticks"),
            n(f, "damped_after_ticks", "ticks"),
            n(f, "recovered_after_ms", "ms"),
        );
    }
}

fn fault_json(f: &Fault) -> Value {
    let f0 = f.injected.map(|(t, _, _)| t);
    let after = |t: Option<u64>| -> Option<u64> { Some(t?.saturating_sub(f0?)) };
    let safe = match (f.held_tick, f.damped_tick) {
        (Some(h), Some(d)) => Some(h.min(d)),
        (h, d) => h.or(d),
    };
    json!({
        "kind": f.spec.kind(),
        "target": f.spec.target_name(),
        "at_s": f.spec.at_s(),
        "for_s": match f.spec { FaultSpec::Stop { for_s, .. } => Some(for_s), _ => None },
        "injected_at_s": f.injected.map(|(_, t, _)| t),
        "detected_after_ticks": after(f.detected_tick),
        "safe_after_ticks": after(safe),
        "damped_after_ticks": after(f.damped_tick),
        "recovered_after_ms": f.recovered_ms,
        "rejections": f.rejections,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(spec: &str) -> FaultSpecParseError {
        spec.parse::<FaultSpec>().expect_err(spec)
    }

    #[test]
    fn specs_parse_into_the_typed_fault() {
        assert_eq!(
            "kill:estimator@3".parse(),
            Ok(FaultSpec::Kill {
                target: ServiceId::Estimator,
                at_s: 3.0
            })
        );
        assert_eq!(
            "stop:gait_planner@4.5+2".parse(),
            Ok(FaultSpec::Stop {
                target: ServiceId::GaitPlanner,
                at_s: 4.5,
                for_s: 2.0
            })
        );
        let f: FaultSpec = "stop:mpc_solver@0+0.25".parse().expect("spec");
        assert_eq!(f.to_string(), "stop:mpc_solver@0+0.25");
    }

    #[test]
    fn a_spec_without_kind_service_or_time_is_a_shape_error() {
        for s in [
            "estimator@3",
            "kill:estimator",
            "kill:@3",
            "kill:estimator@",
            "",
        ] {
            assert!(matches!(err(s), FaultSpecParseError::Shape { .. }), "{s}");
        }
        assert!(err("kill").to_string().contains("expected kill:SERVICE@T"));
    }

    #[test]
    fn an_unknown_kind_is_named() {
        let e = err("pause:estimator@3");
        assert!(matches!(&e, FaultSpecParseError::UnknownKind { kind, .. } if kind == "pause"));
        assert!(e.to_string().contains("expected kill, stop or nan"), "{e}");
    }

    #[test]
    fn an_unknown_service_is_named() {
        let e = err("kill:estimater@3");
        assert!(
            matches!(&e, FaultSpecParseError::UnknownService { name, .. } if name == "estimater")
        );
        assert!(matches!(
            err("kill:orchestrator@3"),
            FaultSpecParseError::UnknownService { .. }
        ));
    }

    #[test]
    fn the_simulator_is_not_a_target() {
        assert!(matches!(
            err("kill:sim@3"),
            FaultSpecParseError::NotATarget { .. }
        ));
    }

    #[test]
    fn a_bad_or_negative_time_is_refused() {
        for s in [
            "kill:estimator@soon",
            "kill:estimator@-1",
            "kill:estimator@inf",
            "stop:estimator@x+2",
        ] {
            assert!(matches!(err(s), FaultSpecParseError::BadTime { .. }), "{s}");
        }
    }

    #[test]
    fn a_stop_needs_a_positive_duration() {
        assert!(matches!(
            err("stop:gait_planner@4"),
            FaultSpecParseError::MissingDuration { .. }
        ));
        for s in [
            "stop:gait_planner@4+0",
            "stop:gait_planner@4+-1",
            "stop:gait_planner@4+",
            "stop:gait_planner@4+2s",
        ] {
            assert!(
                matches!(err(s), FaultSpecParseError::BadDuration { .. }),
                "{s}"
            );
        }
    }

    #[test]
    fn faults_the_run_cannot_have_are_refused() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
        let mut d = Deployment::load(&path).expect("sim.toml");
        let kill: FaultSpec = "kill:estimator@12".parse().expect("spec");
        assert!(check(&[kill], &d, 20.0).is_ok());
        let e = check(&[kill], &d, 10.0)
            .expect_err("after the end")
            .to_string();
        assert!(
            e.contains("not before the end of the run (--duration 10)"),
            "{e}"
        );
        d.services.retain(|s| s.name != "estimator");
        let e = check(&[kill], &d, 20.0)
            .expect_err("not started")
            .to_string();
        assert!(e.contains("the deployment starts no estimator"), "{e}");
    }

    #[test]
    fn a_nan_fault_names_a_known_topic_and_takes_no_duration() {
        assert_eq!(
            "nan:operator_command@4.5".parse(),
            Ok(FaultSpec::Nan {
                topic: PoisonTopic::OperatorCommand,
                at_s: 4.5
            })
        );
        let f: FaultSpec = "nan:operator_command@4".parse().expect("spec");
        assert_eq!(f.to_string(), "nan:operator_command@4");
        assert_eq!(f.target(), ServiceId::GaitPlanner);
        let e = err("nan:joint_commandz@4");
        assert!(
            matches!(&e, FaultSpecParseError::UnknownTopic { name, .. } if name == "joint_commandz"),
            "{e}"
        );
        assert!(matches!(
            err("nan:operator_command@4+1"),
            FaultSpecParseError::UnexpectedDuration { .. }
        ));
        assert!(matches!(
            err("nan:operator_command@-2"),
            FaultSpecParseError::BadTime { .. }
        ));
    }

    #[test]
    fn a_kill_takes_no_duration() {
        assert!(matches!(
            err("kill:estimator@3+1"),
            FaultSpecParseError::UnexpectedDuration { .. }
        ));
    }
}
