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
//! - `imu_freeze@T+D`, `can_drop:BUS@T+D:P`, `can_corrupt:BUS@T+D:P`, `motor_fault:JOINT@T`:
//!   faults of the simulated hardware, passed to the simulator (`sim --fault`), which applies
//!   them itself at sim time T (D in sim time), to the tick; `crate::fault_watch` says which
//!   counter of which service must notice each.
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
use crate::fault_watch::{Watch, watch};
use crate::poison::{PoisonPorts, PoisonTopic};
use crate::policy::Report;
use anyhow::{Result, bail};
use nix::sys::signal::Signal;
use sd_runtime::{Ipc, LatestSubscriber, Received};
use serde_json::{Value, json};
use shm_types::{
    GroundTruthV1, HeartbeatV2, ServiceId, SimFaultParseError, SimFaultSpec, counters::driver,
    topics,
};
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
    /// A fault of the simulated hardware, injected by the simulator itself.
    Sim(SimFaultSpec),
    /// Every step of `target` sleeps `ms` from sim time `at_s` for `for_s` s of sim time
    /// (the service does it itself: `sd_runtime::slow`).
    Slow {
        target: ServiceId,
        at_s: f64,
        for_s: f64,
        ms: f64,
    },
}

/// Why a `--fault` spec was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FaultSpecParseError {
    #[error(
        "{spec:?}: expected kill:SERVICE@T, stop:SERVICE@T+D, slow:SERVICE@T+D:MS, nan:TOPIC@T or a simulator fault (e.g. kill:estimator@3, stop:gait_planner@4+2, slow:estimator@4+1:3, nan:operator_command@4, imu_freeze@4+1)"
    )]
    Shape { spec: String },
    #[error(
        "{spec:?}: unknown fault kind {kind:?} (expected kill, stop, nan, imu_freeze, can_drop, can_corrupt or motor_fault)"
    )]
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
    #[error("{spec:?}: slow needs a duration and a delay: slow:SERVICE@T+D:MS")]
    MissingDelay { spec: String },
    #[error("{spec:?}: delay {text:?} is not a number of milliseconds in (0, 1000]")]
    BadDelay { spec: String, text: String },
    #[error("{spec:?}: kill and nan take no duration (+D is for stop)")]
    UnexpectedDuration { spec: String },
    #[error(
        "{spec:?}: unknown topic {name:?} for nan (expected {})",
        PoisonTopic::names()
    )]
    UnknownTopic { spec: String, name: String },
    #[error(transparent)]
    Sim(#[from] SimFaultParseError),
}

impl FromStr for FaultSpec {
    type Err = FaultSpecParseError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        if SimFaultSpec::is_sim_kind(spec) {
            return Ok(FaultSpec::Sim(spec.parse()?));
        }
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
        if !["kill", "stop", "nan", "slow"].contains(&kind) {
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
        let duration = |d: &str| {
            seconds(d)
                .filter(|v| *v > 0.0)
                .ok_or(FaultSpecParseError::BadDuration {
                    spec: s(),
                    text: d.into(),
                })
        };
        if kind == "slow" {
            let (d, ms) = d
                .and_then(|d| d.split_once(':'))
                .ok_or(FaultSpecParseError::MissingDelay { spec: s() })?;
            let for_s = duration(d)?;
            let ms = seconds(ms).filter(|v| *v > 0.0 && *v <= 1000.0).ok_or(
                FaultSpecParseError::BadDelay {
                    spec: s(),
                    text: ms.into(),
                },
            )?;
            return Ok(FaultSpec::Slow {
                target,
                at_s,
                for_s,
                ms,
            });
        }
        match (kind, d) {
            ("kill", None) => Ok(FaultSpec::Kill { target, at_s }),
            ("kill", Some(_)) => Err(FaultSpecParseError::UnexpectedDuration { spec: s() }),
            (_, None) => Err(FaultSpecParseError::MissingDuration { spec: s() }),
            (_, Some(d)) => {
                let for_s = duration(d)?;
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
            FaultSpec::Sim(s) => s.fmt(f),
            FaultSpec::Slow {
                target,
                at_s,
                for_s,
                ms,
            } => write!(f, "slow:{}@{at_s}+{for_s}:{ms}", target.binary_name()),
        }
    }
}

impl FaultSpec {
    /// The service the fault hits (for `nan`, the topic's consumer).
    pub fn target(&self) -> ServiceId {
        match self {
            FaultSpec::Kill { target, .. }
            | FaultSpec::Stop { target, .. }
            | FaultSpec::Slow { target, .. } => *target,
            FaultSpec::Nan { topic, .. } => topic.consumer(),
            FaultSpec::Sim(_) => ServiceId::Sim,
        }
    }

    pub fn at_s(&self) -> f64 {
        match self {
            FaultSpec::Kill { at_s, .. }
            | FaultSpec::Stop { at_s, .. }
            | FaultSpec::Nan { at_s, .. }
            | FaultSpec::Slow { at_s, .. } => *at_s,
            FaultSpec::Sim(s) => s.at_s,
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            FaultSpec::Kill { .. } => "kill",
            FaultSpec::Stop { .. } => "stop",
            FaultSpec::Nan { .. } => "nan",
            FaultSpec::Sim(s) => s.kind_name(),
            FaultSpec::Slow { .. } => "slow",
        }
    }

    /// What the report names as the target: the service, the poisoned topic, the simulated
    /// part (`imu`, `bus FL`, `FL_knee`).
    fn target_name(&self) -> String {
        match self {
            FaultSpec::Nan { topic, .. } => topic.name().to_owned(),
            FaultSpec::Sim(s) => s.target_name(),
            _ => self.target().binary_name().to_owned(),
        }
    }

    /// The ticks a fault injected by the processes themselves is active in: `[first, end)`
    /// (end u64::MAX: to the end of the run); None for faults this process injects.
    pub fn tick_window(&self) -> Option<(u64, u64)> {
        let tick = |t_s: f64| (t_s / shm_types::TICK_S - 1e-9).ceil().max(0.0) as u64;
        match self {
            FaultSpec::Sim(s) => Some((s.first_tick(), s.end_tick())),
            FaultSpec::Slow { at_s, for_s, .. } => Some((tick(*at_s), tick(at_s + for_s))),
            _ => None,
        }
    }

    /// `slow`: the service's `--fault-slow` argument.
    pub fn slow_arg(&self) -> Option<sd_runtime::slow::SlowStep> {
        match (self, self.tick_window()) {
            (FaultSpec::Slow { ms, .. }, Some((from_tick, to_tick))) => {
                Some(sd_runtime::slow::SlowStep {
                    from_tick,
                    to_tick,
                    delay_us: (ms * 1e3).round() as u64,
                })
            }
            _ => None,
        }
    }

    /// The duration of a stop, or of a simulator fault with one.
    fn for_s(&self) -> Option<f64> {
        match self {
            FaultSpec::Stop { for_s, .. } | FaultSpec::Slow { for_s, .. } => Some(*for_s),
            FaultSpec::Sim(s) => s.for_s(),
            _ => None,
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
    /// Publish one poisoned message on the topic, stamped with the newest sim tick.
    Poison { topic: PoisonTopic, tick: u64 },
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
    /// Its loss held the robot down (`recover = "stay_down"`) until an operator command.
    held_down: bool,
    /// The counter that tells the fault was noticed (`crate::fault_watch`; None for process
    /// faults), its value at the injection, and the count since.
    watch: Option<Watch>,
    watch_base: Option<u64>,
    /// A fault the simulator or the service injects at a tick: the counter in the newest
    /// heartbeat read while the sim clock was still before that tick. Read at the injection
    /// instead, it could already hold the window's first ticks (a heartbeat published between
    /// the window's start and the poll that saw it): a clean-clone CI run counted 499 of a
    /// 500-tick window that way.
    watch_before: Option<u64>,
    counted: Option<u64>,
    /// The watched service saw the fault go (sim tick).
    ended_tick: Option<u64>,
}

impl Fault {
    /// The service whose counter tells the fault was noticed.
    fn watch_service(&self) -> ServiceId {
        self.watch.map_or(self.spec.target(), |w| w.service)
    }
}

/// The faults of one run: when to signal whom, and the figures.
pub struct FaultRun {
    clock: LatestSubscriber<GroundTruthV1>,
    /// Newest sim (tick, time) seen.
    now: Option<(u64, f64)>,
    faults: Vec<Fault>,
    /// Ports for `nan:` faults on the control chain's topics.
    poison: PoisonPorts,
}

impl FaultRun {
    /// Subscribes to the sim clock (the ground-truth topic of the run).
    pub fn new(node: &iceoryx2::node::Node<Ipc>, faults: &[FaultSpec]) -> Result<Self> {
        let poisoned: Vec<PoisonTopic> = faults
            .iter()
            .filter_map(|f| match f {
                FaultSpec::Nan { topic, .. } => Some(*topic),
                _ => None,
            })
            .collect();
        Ok(FaultRun {
            clock: LatestSubscriber::new(node, &topics::SIM_GROUND_TRUTH)?,
            now: None,
            poison: PoisonPorts::open(node, &poisoned)?,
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
                    held_down: false,
                    watch: watch(spec),
                    watch_base: None,
                    watch_before: None,
                    counted: None,
                    ended_tick: None,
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
    /// running); `heartbeat_of` a service's newest heartbeat (this instance's).
    pub fn poll(
        &mut self,
        pid_of: impl Fn(ServiceId) -> Option<u32>,
        heartbeat_of: impl Fn(ServiceId) -> Option<HeartbeatV2>,
    ) -> Vec<Inject> {
        let mut out = Vec::new();
        let now = self.sim_now();
        let wall = Instant::now();
        let driver = heartbeat_of(ServiceId::CanDriver).map(|h| h.counters);
        let driver = driver.as_ref();
        for f in &mut self.faults {
            let target = f.spec.target();
            let signal = |signal, pid| Inject::Signal {
                signal,
                target,
                pid,
            };
            if let (Some(w), Some(base), Some(hb)) =
                (f.watch, f.watch_base, heartbeat_of(f.watch_service()))
            {
                let c = &hb.counters;
                let n = w.value(&hb).saturating_sub(base);
                if n > 0 && f.detected_tick.is_none() {
                    // An entry before the injection is another episode's, not this fault's.
                    let f0 = f.injected.map_or(0, |(t, _, _)| t);
                    let entry = w.entry_tick.map(|i| c[i]).filter(|&t| t > 0 && t >= f0);
                    f.detected_tick = entry.or(now.map(|(t, _)| t));
                    if matches!(f.spec, FaultSpec::Nan { .. }) {
                        // Refused: the poison's effect ends here; later holds are not its.
                        f.window_end_tick = f.detected_tick;
                    }
                }
                if let (Some(i), Some(d)) = (w.end_tick, f.detected_tick)
                    && f.ended_tick.is_none()
                    && c[i] > d
                {
                    f.ended_tick = Some(c[i]);
                }
                f.counted = Some(n);
            }
            if let (Some((f0, _, _)), Some(c)) = (f.injected, driver)
                && f.spec.target() != ServiceId::CanDriver
            {
                // The first entries at or after the fault count: the newest episode's start
                // when it began within the window (entries repeating every few ticks: the
                // newest entry at the first heartbeat after the fault is up to a heartbeat
                // late), else the newest entry (an episode that began before the fault).
                let within = |t: u64| t >= f0 && t > 0 && f.window_end_tick.is_none_or(|e| t <= e);
                let first = |episode: usize, newest: usize| {
                    [c[episode], c[newest]].into_iter().find(|&t| within(t))
                };
                if f.held_tick.is_none() {
                    f.held_tick = first(
                        driver::SAFETY_HOLD_EPISODE_TICK,
                        driver::SAFETY_HOLD_ENTRY_TICK,
                    );
                }
                if f.damped_tick.is_none() {
                    f.damped_tick = first(
                        driver::SAFETY_DAMP_EPISODE_TICK,
                        driver::SAFETY_DAMP_ENTRY_TICK,
                    );
                }
            }
            match f.stage {
                Stage::Pending if f.spec.tick_window().is_some() => {
                    let (Some((first, end)), Some((tick, _))) = (f.spec.tick_window(), now) else {
                        continue;
                    };
                    // The simulator or the service injects it itself, at its first tick.
                    let value = f
                        .watch
                        .and_then(|w| heartbeat_of(w.service).map(|hb| w.value(&hb)));
                    if tick < first {
                        f.watch_before = value.or(f.watch_before);
                        continue;
                    }
                    f.injected = Some((first, first as f64 * shm_types::TICK_S, wall));
                    f.window_end_tick = (end != u64::MAX).then_some(end);
                    f.watch_base = Some(f.watch_before.or(value).unwrap_or(0));
                    f.stage = Stage::Done;
                }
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
                            let (Some(hb), Some(w)) = (heartbeat_of(f.watch_service()), f.watch)
                            else {
                                // No counters yet to measure against: wait for a heartbeat.
                                f.injected = None;
                                continue;
                            };
                            f.watch_base = Some(w.value(&hb));
                            out.push(Inject::Poison { topic, tick });
                            f.stage = Stage::Done;
                        }
                        FaultSpec::Sim(_) | FaultSpec::Slow { .. } => {}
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

    /// Publishes the poison of a chain topic (false: not one FaultRun has a port for).
    pub fn publish_poison(&mut self, topic: PoisonTopic, tick: u64) -> Result<bool> {
        self.poison.publish(topic, tick)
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
        // Simulator faults: the sim's own exit ends the run, it is not a detection.
        for f in self
            .faults
            .iter_mut()
            .filter(|f| f.spec.target() == service && f.watch.is_none())
        {
            let Some((_, _, at)) = f.injected else {
                continue;
            };
            match report {
                Report::Exited { .. }
                | Report::Stalled { .. }
                | Report::ChainStalled { .. }
                | Report::NotReady { .. } => {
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
                Report::HeldDown => f.held_down = true,
                Report::Released => {}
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
        "for_s": f.spec.for_s(),
        "injected_at_s": f.injected.map(|(_, t, _)| t),
        "detected_after_ticks": after(f.detected_tick),
        "safe_after_ticks": after(safe),
        "damped_after_ticks": after(f.damped_tick),
        "recovered_after_ms": f.recovered_ms.or(
            // A watched fault's end as its service saw it, in sim time.
            after(f.ended_tick).map(|t| t as f64 * shm_types::TICK_S * 1e3)),
        "rejections": match f.spec { FaultSpec::Nan { .. } => f.counted, _ => None },
        "counter": f.watch.map(|w| w.name),
        "counted": f.counted,
        "held_down": f.held_down,
    })
}

#[cfg(test)]
#[path = "faults_tests.rs"]
mod tests;
