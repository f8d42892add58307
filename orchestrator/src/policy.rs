//! The supervision policy as a pure state machine: events in (a service was started, exited,
//! sent a heartbeat; time passed), actions out (restart, SIGKILL, safe stop, release, report).
//! No clock, no processes, no I/O: `now` is passed in, so the unit tests drive it with fake time.
//! `supervisor.rs` is the shell that turns real processes into events and carries out actions.
//!
//! Per service (from its `[[service]]` table):
//! - an exit is restarted per `restart` (`never`, `on_failure`, `always`), at most `max_restarts`
//!   times within `restart_window_s`; when that budget is exhausted the service is given up:
//!   safe stop (latched for the rest of the run) and one line saying so;
//! - a running service silent for more than `heartbeat_timeout_s` (hung, SIGSTOPped) is killed
//!   with SIGKILL; its exit then follows the restart policy; a started one that sends no first
//!   heartbeat within the run's `ready_timeout_s` likewise;
//! - a running chain service whose input has moved past its output, the output not moving, for
//!   longer than `chain_stall_timeout_s` is killed the same way (a stall seen in the data within
//!   ~0.1 s instead of the heartbeat's seconds), but only while the stack is settled: no service
//!   lost and none back for less than `CHAIN_SETTLE` (a restart makes healthy peers wait for
//!   their ports' connections; killing them then would cascade);
//! - while a service is lost (from the noticed exit or stall to the first heartbeat of its new
//!   instance), `on_loss = "safe_stop"` asks for a safe stop (SafetyCommand Damp to the driver);
//!   `on_loss = "degrade"` does nothing more (the others cover the loss, e.g. the planner's
//!   static force distribution for a lost MPC solver).
//!
//! The safe stop is one run-wide request: it is asked for when the first reason appears and
//! released when the last one is gone (a given-up service never goes). A lost `safe_stop`
//! service with `recover = "stay_down"` is a reason until an operator command arrives
//! (`Event::OperatorCommand`), not only until it is back: the robot stays down.

use crate::deploy::RestartPolicy;
use serde::Deserialize;
use std::collections::VecDeque;
use std::fmt;
use std::time::{Duration, Instant};

/// What the rest of the stack does while a service is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnLoss {
    /// Nothing more: the other services cover the loss.
    Degrade,
    /// The supervisor orders the driver to damp until the service is back.
    SafeStop,
}

/// What follows a loss of the service that damped the robot (a safe stop), once it is back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Recover {
    /// The safe stop is released when the service is back; the planner, seeing that the
    /// driver damped, stands the robot up again on its own.
    #[default]
    Stand,
    /// The safe stop stays on after the service is back: the robot stays down until an
    /// operator command arrives (`stairdog command`).
    StayDown,
}

/// One service's supervision settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    pub restart: RestartPolicy,
    pub max_restarts: u32,
    pub restart_window: Duration,
    /// A running instance silent for longer is killed (SIGKILL).
    pub heartbeat_timeout: Duration,
    /// A started instance without a first heartbeat for longer is killed (SIGKILL).
    pub ready_timeout: Duration,
    /// A running chain service behind its input for longer is killed (SIGKILL); `None`: off.
    pub chain_stall_timeout: Option<Duration>,
    pub on_loss: OnLoss,
    /// After a loss that damped the robot (`on_loss = "safe_stop"`).
    pub recover: Recover,
}

/// No chain-stall kill within this of a loss's end: a restarted peer's new ports make the
/// others' connections wait (iceoryx2's creation timeout is 1 s); a real stall then is still
/// caught by the heartbeat timeout.
pub const CHAIN_SETTLE: Duration = Duration::from_secs(2);

/// Something that happened to service `i`.
#[derive(Debug, Clone, PartialEq)]
pub enum ServiceEvent {
    /// A new instance was started (the first one or a restart).
    Started,
    /// A new instance could not be started at all (e.g. the binary is missing).
    StartFailed { why: String },
    /// The current instance exited; `how` describes it ("killed by signal SIGKILL").
    Exited { success: bool, how: String },
    /// A heartbeat of the current instance with its sequence number.
    Heartbeat { seq: u64 },
    /// The newest tick of a chain service's input topic and of its output topic, as the
    /// supervisor read them now.
    ChainTicks { input_tick: u64, output_tick: u64 },
}

/// An input of the decision core.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Service(usize, ServiceEvent),
    /// Time passed (checks the heartbeat and start-up timeouts).
    Tick,
    /// The operator sent a command (`stairdog command`): a safe stop held for a
    /// `recover = "stay_down"` service is released.
    OperatorCommand,
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Start a new instance of service `i` now (report `Started` or `StartFailed` back).
    Restart(usize),
    /// SIGKILL the current instance of service `i` (its exit is reported back as usual).
    Kill(usize),
    /// Order the driver into damping (SafetyCommand Damp); `cause` is the service that asked.
    SafeStop { cause: usize },
    /// The last reason for the safe stop is gone: SafetyCommand None.
    ReleaseSafeStop,
    /// Tell the operator (one line).
    Report(usize, Report),
}

/// What happened after a noticed exit.
#[derive(Debug, Clone, PartialEq)]
pub enum AfterExit {
    /// Restarted: restart `n` of at most `max` within `window`.
    Restart { n: u32, max: u32, window: Duration },
    /// Not restarted by its policy (`restart = never`, or a clean exit with `on_failure`).
    NotRestarted { policy: RestartPolicy },
    /// `max` restarts within `window` were used up: given up, safe stop.
    BudgetExhausted { max: u32, window: Duration },
}

/// A one-line report about service `i` (the shell prefixes the name and pid).
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    Exited {
        how: String,
        next: AfterExit,
    },
    /// No heartbeat for `silent`: killed.
    Stalled {
        silent: Duration,
    },
    /// No first heartbeat `waited` after the start: killed.
    NotReady {
        waited: Duration,
    },
    /// Its input at `input_tick`, its output stuck at `output_tick` for `behind`: killed.
    ChainStalled {
        input_tick: u64,
        output_tick: u64,
        behind: Duration,
    },
    /// The restarted instance sent its first heartbeat, `down` after the loss was noticed.
    Recovered {
        down: Duration,
    },
    /// Its loss damped the robot and its policy is `recover = "stay_down"`: the safe stop
    /// stays on until an operator command.
    HeldDown,
    /// An operator command released the safe stop held for it.
    Released,
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Report::Exited { how, next } => {
                write!(f, "{how}: ")?;
                match next {
                    AfterExit::Restart { n, max, window } => write!(
                        f,
                        "restart {n} of at most {max} in {:.0} s",
                        window.as_secs_f64()
                    ),
                    AfterExit::NotRestarted { policy } => {
                        write!(f, "not restarted (restart = {})", policy.as_str())
                    }
                    AfterExit::BudgetExhausted { max, window } => write!(
                        f,
                        "restart budget exhausted ({max} restarts in {:.0} s): given up, safe stop",
                        window.as_secs_f64()
                    ),
                }
            }
            Report::Stalled { silent } => write!(
                f,
                "stalled: no heartbeat for {:.2} s: SIGKILL",
                silent.as_secs_f64()
            ),
            Report::ChainStalled {
                input_tick,
                output_tick,
                behind,
            } => write!(
                f,
                "stalled: its input is at tick {input_tick}, its output at tick {output_tick} for {:.0} ms: SIGKILL",
                behind.as_secs_f64() * 1e3
            ),
            Report::NotReady { waited } => write!(
                f,
                "no first heartbeat {:.1} s after the start: SIGKILL",
                waited.as_secs_f64()
            ),
            Report::Recovered { down } => write!(
                f,
                "back: first heartbeat of the new instance {:.0} ms after the loss",
                down.as_secs_f64() * 1e3
            ),
            Report::HeldDown => write!(
                f,
                "its loss damped the robot; recover = \"stay_down\": the robot stays down until an operator command (stairdog command --mode stand)"
            ),
            Report::Released => {
                write!(f, "operator command: the safe stop held for it is released")
            }
        }
    }
}

/// Where one service stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Not started yet.
    Idle,
    /// Started at `since`, no heartbeat yet.
    Starting { since: Instant },
    /// Heartbeats arriving; the newest at `last`.
    Running { last: Instant, seq: u64 },
    /// SIGKILL sent at `since`; waiting for the exit.
    Killing { since: Instant },
    /// Exited and not restarted by policy.
    Stopped,
    /// Restart budget exhausted.
    GaveUp,
}

#[derive(Debug, Clone)]
struct ServiceState {
    policy: Policy,
    phase: Phase,
    /// Restarts within the window (oldest first).
    restarts: VecDeque<Instant>,
    /// Since when the service is lost (noticed exit or stall), until its new first heartbeat.
    lost_since: Option<Instant>,
    /// Since when its output has been behind its input, and the output tick then.
    behind: Option<(Instant, u64)>,
}

/// The decision core for every service of a run.
#[derive(Debug, Clone)]
pub struct Supervision {
    services: Vec<ServiceState>,
    safe_stop: bool,
    /// The newest end of a loss (a restarted instance's first heartbeat).
    last_recovery: Option<Instant>,
    /// The `recover = "stay_down"` service whose loss damped the robot: the safe stop stays
    /// on for it until an operator command.
    held_down: Option<usize>,
    /// The newest operator command: a loss noticed before it is not held again.
    commanded_at: Option<Instant>,
}

impl Supervision {
    /// One entry per service, in deployment order; nothing started yet.
    pub fn new(policies: Vec<Policy>) -> Self {
        Supervision {
            services: policies
                .into_iter()
                .map(|policy| ServiceState {
                    policy,
                    phase: Phase::Idle,
                    restarts: VecDeque::new(),
                    lost_since: None,
                    behind: None,
                })
                .collect(),
            safe_stop: false,
            last_recovery: None,
            held_down: None,
            commanded_at: None,
        }
    }

    /// Where service `i` stands.
    #[cfg(test)]
    pub fn phase(&self, i: usize) -> Phase {
        self.services[i].phase
    }

    /// True while a safe stop is requested.
    pub fn safe_stop_active(&self) -> bool {
        self.safe_stop
    }

    /// The service the safe stop is held for (`recover = "stay_down"`), until an operator
    /// command.
    #[cfg(test)]
    pub fn held_down(&self) -> Option<usize> {
        self.held_down
    }

    /// True while no service has been given up (the systemd watchdog is fed only then).
    pub fn healthy(&self) -> bool {
        !self.services.iter().any(|s| s.phase == Phase::GaveUp)
    }

    /// The services given up after their restart budget.
    pub fn given_up(&self) -> Vec<usize> {
        (0..self.services.len())
            .filter(|&i| self.services[i].phase == Phase::GaveUp)
            .collect()
    }

    /// Decides what to do about `event` at time `now`.
    pub fn on_event(&mut self, now: Instant, event: Event) -> Vec<Action> {
        let mut out = Vec::new();
        match event {
            Event::Tick => {
                for i in 0..self.services.len() {
                    self.check_timeouts(now, i, &mut out);
                }
            }
            Event::Service(i, e) if i < self.services.len() => self.on_service(now, i, e, &mut out),
            Event::Service(..) => {}
            Event::OperatorCommand => {
                self.commanded_at = Some(now);
                if let Some(i) = self.held_down.take() {
                    out.push(Action::Report(i, Report::Released));
                }
            }
        }
        self.update_held_down(&mut out);
        self.update_safe_stop(&mut out);
        out
    }

    /// No service lost and none back for less than `CHAIN_SETTLE`.
    fn settled(&self, now: Instant) -> bool {
        self.services.iter().all(|s| s.lost_since.is_none())
            && self
                .last_recovery
                .is_none_or(|t| now.saturating_duration_since(t) >= CHAIN_SETTLE)
    }

    fn on_service(&mut self, now: Instant, i: usize, e: ServiceEvent, out: &mut Vec<Action>) {
        let settled = self.settled(now);
        let s = &mut self.services[i];
        match e {
            ServiceEvent::Started => {
                s.phase = Phase::Starting { since: now };
                s.behind = None;
            }
            ServiceEvent::ChainTicks {
                input_tick,
                output_tick,
            } => {
                let (Some(timeout), Phase::Running { .. }) =
                    (s.policy.chain_stall_timeout, s.phase)
                else {
                    s.behind = None;
                    return;
                };
                if input_tick <= output_tick {
                    s.behind = None;
                    return;
                }
                // Behind and moving (a slow step) is not a stall: the clock starts again.
                let since = match s.behind {
                    Some((since, out_tick)) if out_tick == output_tick => since,
                    _ => {
                        s.behind = Some((now, output_tick));
                        now
                    }
                };
                let behind = now.saturating_duration_since(since);
                if behind > timeout && settled {
                    s.phase = Phase::Killing { since: now };
                    s.behind = None;
                    s.lost_since.get_or_insert(now);
                    out.push(Action::Report(
                        i,
                        Report::ChainStalled {
                            input_tick,
                            output_tick,
                            behind,
                        },
                    ));
                    out.push(Action::Kill(i));
                }
            }
            ServiceEvent::Heartbeat { seq } => match s.phase {
                Phase::Starting { .. } => {
                    s.phase = Phase::Running { last: now, seq };
                    if let Some(t) = s.lost_since.take() {
                        self.last_recovery = Some(now);
                        out.push(Action::Report(
                            i,
                            Report::Recovered {
                                down: now.saturating_duration_since(t),
                            },
                        ));
                    }
                }
                Phase::Running { seq: old, .. } if seq != old => {
                    s.phase = Phase::Running { last: now, seq };
                }
                // A repeated sample, or a heartbeat of an instance already written off.
                _ => {}
            },
            ServiceEvent::StartFailed { why } => self.on_exit(now, i, false, why, out),
            ServiceEvent::Exited { success, how } => {
                if matches!(
                    s.phase,
                    Phase::Starting { .. } | Phase::Running { .. } | Phase::Killing { .. }
                ) {
                    self.on_exit(now, i, success, how, out);
                }
            }
        }
    }

    fn on_exit(
        &mut self,
        now: Instant,
        i: usize,
        success: bool,
        how: String,
        out: &mut Vec<Action>,
    ) {
        let s = &mut self.services[i];
        // A kill for a stall or a missed start-up is a failure whatever the exit status says.
        let killed_by_us = matches!(s.phase, Phase::Killing { .. });
        s.lost_since.get_or_insert(now);
        let wanted = match s.policy.restart {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => !success || killed_by_us,
            RestartPolicy::Always => true,
        };
        let p = &s.policy;
        let mut restart = false;
        let next = if !wanted {
            s.phase = Phase::Stopped;
            AfterExit::NotRestarted { policy: p.restart }
        } else {
            while s
                .restarts
                .front()
                .is_some_and(|t| now.saturating_duration_since(*t) > p.restart_window)
            {
                s.restarts.pop_front();
            }
            if s.restarts.len() as u32 >= p.max_restarts {
                s.phase = Phase::GaveUp;
                AfterExit::BudgetExhausted {
                    max: p.max_restarts,
                    window: p.restart_window,
                }
            } else {
                s.restarts.push_back(now);
                s.phase = Phase::Idle;
                restart = true;
                AfterExit::Restart {
                    n: s.restarts.len() as u32,
                    max: p.max_restarts,
                    window: p.restart_window,
                }
            }
        };
        // The report first: it explains the restart that follows.
        out.push(Action::Report(i, Report::Exited { how, next }));
        if restart {
            out.push(Action::Restart(i));
        }
    }

    fn check_timeouts(&mut self, now: Instant, i: usize, out: &mut Vec<Action>) {
        let s = &mut self.services[i];
        match s.phase {
            Phase::Running { last, .. } => {
                let silent = now.saturating_duration_since(last);
                if silent > s.policy.heartbeat_timeout {
                    s.phase = Phase::Killing { since: now };
                    s.lost_since.get_or_insert(now);
                    out.push(Action::Report(i, Report::Stalled { silent }));
                    out.push(Action::Kill(i));
                }
            }
            Phase::Starting { since } => {
                let waited = now.saturating_duration_since(since);
                if waited > s.policy.ready_timeout {
                    s.phase = Phase::Killing { since: now };
                    s.lost_since.get_or_insert(now);
                    out.push(Action::Report(i, Report::NotReady { waited }));
                    out.push(Action::Kill(i));
                }
            }
            Phase::Idle | Phase::Killing { .. } | Phase::Stopped | Phase::GaveUp => {}
        }
    }

    /// A lost `safe_stop` service whose policy is `recover = "stay_down"` holds the safe stop
    /// (the first one; an operator command releases it, also while that loss goes on: the
    /// robot then stands up once the service is back).
    fn update_held_down(&mut self, out: &mut Vec<Action>) {
        if self.held_down.is_some() {
            return;
        }
        let commanded_at = self.commanded_at;
        self.held_down = self.services.iter().position(|s| {
            s.lost_since
                .is_some_and(|t| commanded_at.is_none_or(|c| t > c))
                && s.policy.on_loss == OnLoss::SafeStop
                && s.policy.recover == Recover::StayDown
        });
        if let Some(i) = self.held_down {
            out.push(Action::Report(i, Report::HeldDown));
        }
    }

    fn update_safe_stop(&mut self, out: &mut Vec<Action>) {
        let cause = self
            .services
            .iter()
            .position(|s| {
                s.phase == Phase::GaveUp
                    || (s.lost_since.is_some() && s.policy.on_loss == OnLoss::SafeStop)
            })
            .or(self.held_down);
        match (self.safe_stop, cause) {
            (false, Some(cause)) => {
                self.safe_stop = true;
                // Before a restart: starting a process (and cleaning its predecessor's
                // resources) takes tens of ms the driver must not wait for.
                let at = out
                    .iter()
                    .position(|a| matches!(a, Action::Restart(_)))
                    .unwrap_or(out.len());
                out.insert(at, Action::SafeStop { cause });
            }
            (true, None) => {
                self.safe_stop = false;
                out.push(Action::ReleaseSafeStop);
            }
            _ => {}
        }
    }
}

#[cfg(test)]
#[path = "policy_tests.rs"]
mod tests;
