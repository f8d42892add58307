//! The service process shell: node, signals, trigger loop, heartbeats.

use crate::ports::{LatestPublisher, LatestSubscriber, PortError, doorbell};
use crate::stats::LoopStats;
use crate::{DomainError, Ipc, cleanup_domain, clock::now_ns, open_node};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::Service;
use shm_types::topics::{self, Topic};
use shm_types::{HeartbeatV2, ServiceId, ServiceState, Validate};
use std::fmt::Debug;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use thiserror::Error;

/// The command line every service binary accepts.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// iceoryx2 prefix of the run's domain (e.g. `sd_1a2b3c_`); isolates runs from each other.
    #[arg(long, env = "STAIRDOG_PREFIX")]
    pub prefix: String,
    /// The service's TOML configuration file. Without it: $STAIRDOG_CONFIG_DIR/<service>.toml,
    /// then /etc/stairdog/<service>.toml, then the source tree's default (the first that exists).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The robot parameter file (defaults to the shipped CyberDog 2 file).
    #[arg(long)]
    pub robot_config: Option<PathBuf>,
    /// Clock mode of a simulated run: `lockstep` (deterministic, waits for each stage) or `realtime`.
    #[arg(long, value_enum, default_value_t = ClockMode::Realtime)]
    pub clock: ClockMode,
    /// Log filter (tracing EnvFilter syntax), e.g. `info` or `debug`.
    #[arg(long, default_value = "info", env = "STAIRDOG_LOG")]
    pub log: String,
    /// Run the loop thread under SCHED_FIFO at this priority (1..=99) with all memory locked.
    /// Start fails if the OS refuses (needs CAP_SYS_NICE / LimitRTPRIO, LimitMEMLOCK).
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Fault injection only (`stairdog sim --fault slow:SERVICE@T+D:MS`): every step of ticks
    /// FROM..TO sleeps US microseconds inside the step (`sd_runtime::slow`).
    #[arg(long, value_name = "FROM_TICK..TO_TICK:US")]
    pub fault_slow: Option<crate::slow::SlowStep>,
}

impl ServiceArgs {
    /// The service's config file: `--config`, else `<service>.toml` in $STAIRDOG_CONFIG_DIR,
    /// then /etc/stairdog, else `source_default` (a path relative to the repository root, e.g.
    /// `services/estimator/config/estimator.toml`). `<service>` is the binary's name.
    pub fn required_config(&self, source_default: &str) -> anyhow::Result<PathBuf> {
        let name = std::env::current_exe()
            .ok()
            .and_then(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "service".to_owned());
        Ok(crate::lookup::find_config(
            self.config.as_deref(),
            &format!("{name}.toml"),
            &crate::lookup::source_root().join(source_default),
        )?)
    }
}

/// How simulated time advances (DESIGN.md section 2).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// Each stage waits for its input; deterministic, may run faster than real time.
    Lockstep,
    /// Wall-clock 500 Hz, like the robot.
    Realtime,
}

impl ClockMode {
    /// The flag value.
    pub fn as_str(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

/// Shell start-up or loop failure.
#[derive(Debug, Error)]
pub enum ShellError {
    #[error(transparent)]
    Domain(#[from] DomainError),
    #[error(transparent)]
    Port(#[from] PortError),
    #[error("cannot install the signal handler: {0}")]
    Signal(String),
    #[error("waiting for the trigger: {0}")]
    WaitSet(String),
    #[error(transparent)]
    Realtime(#[from] crate::realtime::RealtimeSetupError),
}

/// Why the loop closure was called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The trigger topic rang its doorbell.
    Input,
    /// No trigger within the timeout.
    Timeout,
}

/// What the loop should do next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Stop,
}

/// One service's shell: a process of its own ([`Shell::start`], over [`Ipc`]) or a thread of
/// one process ([`Shell::in_thread`], e.g. over [`crate::Local`]).
pub struct Shell<S: Service = Ipc> {
    service: ServiceId,
    node: Node<S>,
    shutdown: Arc<AtomicBool>,
    heartbeat: LatestPublisher<HeartbeatV2, S>,
    /// The parent process at start (a process shell stops once re-parented); None in a thread.
    parent_pid: Option<i32>,
    /// Loop statistics, published in heartbeats.
    pub stats: LoopStats,
    last_heartbeat_ns: u64,
}

impl Shell<Ipc> {
    /// Sets up logging, the signal handler, cleans stale resources of the domain, and opens the node.
    pub fn start(
        service: ServiceId,
        args: &ServiceArgs,
        budget: Duration,
    ) -> Result<Shell, ShellError> {
        init_logging(&args.log);
        let shutdown = Arc::new(AtomicBool::new(false));
        let flag = shutdown.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .map_err(|e| ShellError::Signal(e.to_string()))?;
        let (cleaned, failed) = cleanup_domain(&args.prefix)?;
        if cleaned + failed > 0 {
            tracing::warn!(
                cleaned,
                failed,
                "removed stale iceoryx2 resources of dead processes"
            );
        }
        let node = open_node(&args.prefix, service.binary_name())?;
        if let Some(p) = args.rt_priority {
            crate::realtime::make_current_thread_realtime(p)?;
            tracing::info!(priority = p, "SCHED_FIFO, memory locked");
        }
        let mut shell = Shell::in_thread(service, node, shutdown, budget)?;
        shell.parent_pid = Some(nix::unistd::getppid().as_raw());
        shell.stats.slow = args.fault_slow;
        Ok(shell)
    }
}

impl<S: Service> Shell<S> {
    /// The shell of a service running as a thread: `node` is the thread's own (iceoryx2's
    /// local nodes and ports stay on the thread that made them), `shutdown` the process's stop
    /// flag. No logging set-up, signal handler or stale-resource cleanup: the process owns those.
    pub fn in_thread(
        service: ServiceId,
        node: Node<S>,
        shutdown: Arc<AtomicBool>,
        budget: Duration,
    ) -> Result<Shell<S>, ShellError> {
        let heartbeat = LatestPublisher::new(&node, &topics::heartbeat(service))?;
        Ok(Shell {
            service,
            node,
            shutdown,
            heartbeat,
            parent_pid: None,
            stats: LoopStats::new(budget.as_nanos() as u64),
            last_heartbeat_ns: 0,
        })
    }

    /// The iceoryx2 node (for ports this shell has no helper for).
    pub fn node(&self) -> &Node<S> {
        &self.node
    }

    /// Which service this is.
    pub fn service(&self) -> ServiceId {
        self.service
    }

    /// A publisher on a topic of the run.
    pub fn publisher<T: Debug + ZeroCopySend + Copy + crate::HasHeader + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<LatestPublisher<T, S>, ShellError> {
        Ok(LatestPublisher::new(&self.node, topic)?)
    }

    /// A subscriber on a topic of the run.
    pub fn subscriber<T: Debug + ZeroCopySend + Copy + crate::HasHeader + Validate + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<LatestSubscriber<T, S>, ShellError> {
        Ok(LatestSubscriber::new(&self.node, topic)?)
    }

    /// A doorbell listener for a topic, to pass to [`Shell::run`] as the trigger.
    pub fn trigger<T>(&self, topic: &Topic<T>) -> Result<Listener<S>, ShellError> {
        Ok(doorbell(&self.node, topic)?)
    }

    /// True once SIGINT/SIGTERM arrived.
    pub fn shutdown_requested(&self) -> bool {
        self.shutdown.load(Ordering::SeqCst)
    }

    /// A clone of the shutdown flag (for loops that do not use [`Shell::run`]).
    pub fn shutdown_flag(&self) -> Arc<AtomicBool> {
        self.shutdown.clone()
    }

    /// Publishes a heartbeat if one is due (wall clock, [`topics::HEARTBEAT_HZ`]), or now if `force`.
    pub fn heartbeat_if_due(&mut self, force: bool) {
        let now = now_ns();
        let period_ns = (1e9 / topics::HEARTBEAT_HZ) as u64;
        if force || now.saturating_sub(self.last_heartbeat_ns) >= period_ns {
            self.last_heartbeat_ns = now;
            // The orchestrator died (we were re-parented): stop cleanly rather than run orphaned.
            if self
                .parent_pid
                .is_some_and(|p| nix::unistd::getppid().as_raw() != p)
            {
                self.shutdown.store(true, Ordering::SeqCst);
            }
            let mut hb = self.stats.to_heartbeat(self.service);
            hb.header.tick = self.stats.cycles;
            // A failed heartbeat is not worth stopping a control loop for; the orchestrator sees it missing.
            let _ = self.heartbeat.publish(hb);
        }
    }

    /// The trigger loop: waits for `trigger` (or `timeout`), calls `step`, measures it, publishes
    /// heartbeats, and returns on shutdown, when `step` says [`Flow::Stop`], or with the error of
    /// a failed publish (a control process that cannot publish must stop and be restarted).
    pub fn run<F>(
        &mut self,
        trigger: &Listener<S>,
        timeout: Duration,
        mut step: F,
    ) -> Result<(), ShellError>
    where
        F: FnMut(Wake, &mut LoopStats) -> Result<Flow, PortError>,
    {
        self.stats.state = ServiceState::Running;
        self.heartbeat_if_due(true);
        while !self.shutdown_requested() {
            // One doorbell: the listener's own blocking wait (it drains every pending
            // notification, so the next wait blocks until the next sample). No WaitSet: it
            // allocates per wait, and a generic one needs the flavour's multiplexing bound.
            // A failed wait (EINTR after SIGSTOP/SIGCONT) is a timeout: the loop goes on.
            let wake = match trigger.timed_wait(|_| {}, timeout) {
                Ok(n) if n > 0 => Wake::Input,
                _ => Wake::Timeout,
            };
            let t0 = now_ns();
            self.stats.begin_step(t0);
            let flow = step(wake, &mut self.stats);
            let flow = match flow {
                Ok(f) => f,
                Err(e) => {
                    self.stats.state = ServiceState::Stopping;
                    self.heartbeat_if_due(true);
                    return Err(e.into());
                }
            };
            if wake == Wake::Input {
                self.stats.record_step(now_ns().saturating_sub(t0));
            }
            self.heartbeat_if_due(false);
            if flow == Flow::Stop {
                break;
            }
        }
        self.stats.state = ServiceState::Stopping;
        self.heartbeat_if_due(true);
        Ok(())
    }
}

fn init_logging(filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(filter)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Plain lines without ANSI colours: the orchestrator prefixes and forwards them.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .without_time()
        .with_target(false)
        .try_init();
}
