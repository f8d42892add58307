//! Starts the processes of a deployment in dependency order, forwards their output with a name
//! prefix, watches exits and heartbeats, restarts per policy, and stops everything cleanly.

use crate::chain_watch::ChainWatch;
use crate::cpu_latency::CpuLatency;
use crate::deploy::{Deployment, ServiceSpec, chain_position, find_binary};
use crate::faults::{FaultRun, FaultSpec, Inject};
use crate::notify::Notifier;
use crate::operator::{OperatorDesk, Request};
use crate::placement::Placement;
use crate::policy::{Action, Event, Report, ServiceEvent, Supervision};
use crate::runfile::RunFile;
use anyhow::{Context, Result, bail};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use sd_runtime::ClockMode;
use sd_runtime::{
    Ipc, LatestPublisher, LatestSubscriber, cleanup_domain, clock::now_ns, open_node,
    remove_domain_files,
};
use shm_types::{
    HEARTBEAT_COUNTERS, HeartbeatV2, SafetyAction, SafetyCommandV1, ServiceId, Zeroed, counters,
    topics,
};
use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A supervised child process.
pub struct Managed {
    pub spec: ServiceSpec,
    pub id: ServiceId,
    child: Option<Child>,
    pub pid: u32,
    pub total_restarts: u32,
    heartbeat: LatestSubscriber<HeartbeatV2>,
    pub last_heartbeat: Option<(HeartbeatV2, Instant)>,
    /// The last counters of every earlier instance (oldest first): a restart must not erase
    /// what happened before it.
    retired_counters: Vec<[u64; HEARTBEAT_COUNTERS]>,
    pub last_exit: Option<String>,
    extra_args: Vec<String>,
    /// The newest error line the process printed (its own one-line reason when it fails).
    last_error: Arc<std::sync::Mutex<Option<String>>>,
}

/// Why supervision ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SuperviseEnd {
    /// SIGINT / SIGTERM to the orchestrator.
    Interrupted,
    /// The watched service exited with status 0 (e.g. the simulator finished its run).
    Finished(String),
    /// The watched service (`finish_on`) failed.
    Failed(String),
}

/// One running deployment.
pub struct Supervisor {
    pub deployment: Deployment,
    pub prefix: String,
    /// Kept alive for the ports below (they belong to this node).
    _node: iceoryx2::node::Node<Ipc>,
    pub services: Vec<Managed>,
    /// The operator command: published at 10 Hz, replaced by `stairdog command`.
    operator: OperatorDesk,
    safety: LatestPublisher<SafetyCommandV1>,
    shutdown: Arc<AtomicBool>,
    runfile: Option<RunFile>,
    quiet: bool,
    /// The decision core (restarts, kills, safe stop); this file only carries out its actions.
    policy: Supervision,
    /// Actions decided but not yet carried out.
    pending: Vec<Action>,
    /// When the safe stop was last (re-)published, while it is active.
    last_safety: Option<Instant>,
    /// Faults to inject (`stairdog sim --fault`).
    faults: Option<FaultRun>,
    /// systemd notifications (`stairdog up`).
    notifier: Option<Notifier>,
    /// The chain topics' newest ticks, when a service has a `chain_stall_timeout_s`.
    chain: Option<ChainWatch>,
    /// The CPUs each service starts on (lockstep: one CPU claimed for the whole stack).
    placement: Placement,
    /// The CPU wake-up latency limit held while the run lasts (realtime).
    cpu_latency: CpuLatency,
}

/// How often the supervision loop looks at the processes: an exit is noticed within this.
const POLL: Duration = Duration::from_millis(5);
/// Re-publishing period of an active safe stop (a late subscriber, e.g. a restarted driver,
/// gets the latest sample only when the publisher sends again), as the operator command's.
const REFRESH: Duration = crate::operator::REFRESH;

/// A fresh, short, unique iceoryx2 prefix for one run.
pub fn new_prefix() -> String {
    let mix = (now_ns() ^ (u64::from(std::process::id()) << 20)) & 0xff_ffff;
    format!("sd{mix:06x}_")
}

impl Supervisor {
    /// Opens the run's domain and the orchestrator's ports. Nothing is started yet.
    pub fn new(
        deployment: Deployment,
        prefix: String,
        shutdown: Arc<AtomicBool>,
        quiet: bool,
    ) -> Result<Self> {
        // Clean leftovers of a crashed run with the same prefix first, and say so: whoever
        // restarts a crashed stack should know it had crashed.
        let (cleaned, failed) = cleanup_domain(&prefix)?;
        if cleaned + failed > 0 {
            eprintln!(
                "[stairdog] removed the stale iceoryx2 resources of {cleaned} dead process(es) \
                 of an earlier run with prefix {prefix}{}",
                if failed > 0 {
                    format!("; {failed} could not be removed")
                } else {
                    String::new()
                }
            );
        }
        let node = open_node(&prefix, "orchestrator")?;
        let operator = OperatorDesk::new(&node, &deployment)?;
        let safety = LatestPublisher::new(&node, &topics::SAFETY_COMMAND)?;
        let policies: Vec<_> = deployment
            .services
            .iter()
            .map(|s| s.policy(&deployment.run))
            .collect();
        let chain = policies
            .iter()
            .any(|p| p.chain_stall_timeout.is_some())
            .then(|| ChainWatch::new(&node))
            .transpose()?;
        let policy = Supervision::new(policies);
        let placement = Placement::new(&deployment, quiet)?;
        let cpu_latency = CpuLatency::for_run(
            deployment.run.cpu_latency_limit_us,
            deployment.run.clock == ClockMode::Realtime,
            quiet,
        );
        let mut services = Vec::new();
        for spec in &deployment.services {
            let id = spec.id();
            services.push(Managed {
                spec: spec.clone(),
                id,
                child: None,
                pid: 0,
                total_restarts: 0,
                heartbeat: LatestSubscriber::new(&node, &topics::heartbeat(id))?,
                last_heartbeat: None,
                retired_counters: Vec::new(),
                last_exit: None,
                extra_args: Vec::new(),
                last_error: Arc::default(),
            });
        }
        Ok(Supervisor {
            deployment,
            prefix,
            _node: node,
            services,
            operator,
            safety,
            shutdown,
            runfile: None,
            quiet,
            policy,
            pending: Vec::new(),
            last_safety: None,
            faults: None,
            notifier: None,
            chain,
            placement,
            cpu_latency,
        })
    }

    /// What this run did about the CPU wake-up latency limit (held for its lifetime, refused,
    /// or not asked).
    pub fn cpu_latency(&self) -> &CpuLatency {
        &self.cpu_latency
    }

    /// The CPU a pinned lockstep run's whole stack runs on.
    pub fn lockstep_cpu(&self) -> Option<usize> {
        self.placement.lockstep_cpu()
    }

    /// Adds command-line arguments for one service (used by `stairdog sim`).
    pub fn add_args(&mut self, service: ServiceId, args: &[String]) {
        for m in &mut self.services {
            if m.id == service {
                m.extra_args.extend_from_slice(args);
            }
        }
    }

    /// Tells systemd (when it started us) READY=1 after the start and WATCHDOG=1 while healthy.
    pub fn notify_systemd(&mut self) {
        self.notifier = Some(Notifier::from_env());
    }

    /// Injects `faults` during supervision, on the simulator's clock.
    pub fn inject(&mut self, faults: &[FaultSpec]) -> Result<()> {
        if !faults.is_empty() {
            self.faults = Some(FaultRun::new(&self._node, faults)?);
        }
        Ok(())
    }

    /// The `faults` array of the run summary (None: no faults were asked for).
    pub fn fault_report(&self) -> Option<serde_json::Value> {
        self.faults.as_ref().map(FaultRun::to_json)
    }

    /// Sends the fault signals due now.
    fn poll_faults(&mut self) {
        let Some(faults) = &mut self.faults else {
            return;
        };
        let services = &self.services;
        let pid_of = |id: ServiceId| {
            services
                .iter()
                .find(|m| m.id == id && m.child.is_some())
                .map(|m| m.pid)
        };
        let heartbeat_of = |id: ServiceId| {
            services
                .iter()
                .find(|m| m.id == id)
                .and_then(|m| m.last_heartbeat.as_ref())
                .map(|(hb, _)| *hb)
        };
        for inject in faults.poll(pid_of, heartbeat_of) {
            match inject {
                Inject::Signal {
                    signal,
                    target,
                    pid,
                } => {
                    let _ = kill(Pid::from_raw(pid as i32), signal);
                    eprintln!(
                        "[stairdog] fault: {} to {} (pid {pid})",
                        signal.as_str(),
                        target.binary_name(),
                    );
                }
                Inject::Poison { topic, tick } => {
                    self.publish_poison(topic, tick);
                    eprintln!("[stairdog] fault: a poisoned {} published", topic.name());
                }
            }
        }
    }

    /// Publishes one poisoned message on `topic` (`nan:` faults).
    fn publish_poison(&mut self, topic: crate::poison::PoisonTopic, tick: u64) {
        match topic {
            crate::poison::PoisonTopic::OperatorCommand => {
                let good = self.operator.current();
                // The good command follows at the next refresh, not at once.
                let _ = self
                    .operator
                    .publish_message(crate::poison::PoisonTopic::poison_operator(good));
            }
            // The chain topics' ports belong to the fault run.
            _ => {
                if let Some(f) = &mut self.faults {
                    let _ = f.publish_poison(topic, tick);
                }
            }
        }
    }

    /// Re-publishes the operator command at 10 Hz (and the safe stop while active).
    fn refresh_operator(&mut self) {
        self.operator.refresh();
        if self.policy.safe_stop_active() && self.last_safety.is_none_or(|t| t.elapsed() >= REFRESH)
        {
            self.publish_safety(SafetyAction::Damp);
        }
    }

    /// Publishes the operator command in force.
    pub fn publish_operator(&mut self) -> Result<()> {
        self.operator.publish()
    }

    /// Adopts a command of `stairdog command` (within the robot's range); an adopted one also
    /// releases a safe stop held for a `recover = "stay_down"` service.
    fn poll_operator_requests(&mut self) {
        match self.operator.poll_request() {
            Request::Nothing => {}
            Request::Adopted(c) => {
                eprintln!(
                    "[stairdog] operator command: {}",
                    crate::operator::describe(&c)
                );
                self.feed(Event::OperatorCommand);
            }
            Request::Refused(why) => eprintln!("[stairdog] operator command refused: {why}"),
        }
    }

    /// Orders the driver into a safe state now (or releases it: `SafetyAction::None`).
    pub fn publish_safety(&mut self, action: SafetyAction) {
        self.last_safety = (action != SafetyAction::None).then(Instant::now);
        let mut c = SafetyCommandV1::zeroed();
        c.action = action.as_u8();
        let _ = self.safety.publish(c);
    }

    fn log(&self, msg: &str) {
        if !self.quiet {
            eprintln!("[stairdog] {msg}");
        }
    }

    fn spawn(&mut self, i: usize) -> Result<()> {
        let d = &self.deployment;
        let m = &self.services[i];
        let bin = find_binary(&m.spec.name)?;
        let mut cmd = Command::new(&bin);
        cmd.arg("--prefix")
            .arg(&self.prefix)
            .arg("--clock")
            .arg(d.run.clock.as_str());
        cmd.arg("--robot-config")
            .arg(d.resolve(&d.run.robot_config));
        if let Some(c) = &m.spec.config {
            cmd.arg("--config").arg(d.resolve(c));
        }
        if let Some(p) = m.spec.rt_priority {
            cmd.arg("--rt-priority").arg(p.to_string());
        }
        // The simulated motors speak the wire the driver is configured for (its per-motor
        // ranges): the sim reads the driver's own config file.
        if m.spec.name == "sim"
            && let Some(c) = d
                .services
                .iter()
                .find(|s| s.name == "can_driver")
                .and_then(|s| s.config.as_ref())
        {
            cmd.arg("--driver-config").arg(d.resolve(c));
        }
        cmd.args(&m.spec.args).args(&m.extra_args);
        // systemd's notification socket is the orchestrator's alone.
        cmd.env_remove("NOTIFY_SOCKET")
            .env_remove("WATCHDOG_USEC")
            .env_remove("WATCHDOG_PID");
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = self
            .placement
            .spawn(i, &mut cmd)
            .with_context(|| format!("cannot start {}", bin.display()))?;
        let name = m.spec.name.clone();
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let name = name.clone();
            let quiet = self.quiet;
            let last_error = self.services[i].last_error.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    // `sd_runtime::service_main` prints a failed start as "<name>: error: ...".
                    let error = line.contains("ERROR") || line.contains(": error: ");
                    if error && let Ok(mut e) = last_error.lock() {
                        *e = Some(line.clone());
                    }
                    if !quiet || error || line.contains("WARN") {
                        eprintln!("[{name}] {line}");
                    }
                }
            });
        }
        let pid = child.id();
        let m = &mut self.services[i];
        m.pid = pid;
        m.child = Some(child);
        if let Some((hb, _)) = m.last_heartbeat.take() {
            m.retired_counters.push(hb.counters);
        }
        self.log(&format!("started {} (pid {pid})", name));
        Ok(())
    }

    /// Starts every service in order, each once the previous is ready (first heartbeat).
    /// On any failure everything started so far is stopped again.
    pub fn start_all(&mut self) -> Result<()> {
        self.publish_operator()?;
        self.runfile = Some(RunFile::write(
            &self.prefix,
            &self
                .services
                .iter()
                .map(|m| m.spec.name.clone())
                .collect::<Vec<_>>(),
            // Absolute: `stairdog command` may run from anywhere.
            self.deployment
                .planner_config()
                .map(|p| p.canonicalize().unwrap_or(p)),
        )?);
        for i in 0..self.services.len() {
            if let Err(e) = self.spawn(i).and_then(|()| {
                self.feed(Event::Service(i, ServiceEvent::Started));
                self.wait_ready(i)
            }) {
                self.stop_all();
                return Err(e);
            }
        }
        // A first start decides nothing (no loss, no timeout checked yet).
        debug_assert!(self.pending.is_empty(), "{:?}", self.pending);
        self.pending.clear();
        let n = self.services.len();
        if let Some(notifier) = &mut self.notifier {
            notifier.ready(n);
        }
        Ok(())
    }

    /// Hands one event to the decision core; its actions wait in `pending`.
    fn feed(&mut self, event: Event) {
        let actions = self.policy.on_event(Instant::now(), event);
        self.pending.extend(actions);
    }

    fn wait_ready(&mut self, i: usize) -> Result<()> {
        let timeout = Duration::from_secs_f64(self.deployment.run.ready_timeout_s);
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if self.shutdown.load(Ordering::SeqCst) {
                bail!("interrupted while starting {}", self.services[i].spec.name);
            }
            self.poll_heartbeats();
            self.refresh_operator();
            if self.services[i].last_heartbeat.is_some() {
                return Ok(());
            }
            if let Some(status) = self.try_reap(i) {
                // Its own reason, when it printed one before exiting (give the reader a moment).
                std::thread::sleep(Duration::from_millis(50));
                let m = &self.services[i];
                let why = m
                    .last_error
                    .lock()
                    .ok()
                    .and_then(|e| e.clone())
                    .map_or_else(String::new, |e| format!(": {e}"));
                bail!(
                    "{} exited during start-up ({}){why}",
                    m.spec.name,
                    describe(status)
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        bail!(
            "{} sent no heartbeat within {:.1} s",
            self.services[i].spec.name,
            timeout.as_secs_f64()
        )
    }

    fn try_reap(&mut self, i: usize) -> Option<ExitStatus> {
        let m = &mut self.services[i];
        let status = m.child.as_mut().and_then(|c| c.try_wait().ok().flatten())?;
        m.child = None;
        m.last_exit = Some(describe(status));
        Some(status)
    }

    fn poll_heartbeats(&mut self) {
        for i in 0..self.services.len() {
            let m = &mut self.services[i];
            if let sd_runtime::Received::New(hb) = m.heartbeat.receive() {
                // A heartbeat from a previous incarnation (other pid) does not count.
                if hb.pid == m.pid {
                    m.last_heartbeat = Some((hb, Instant::now()));
                    let seq = hb.header.seq;
                    self.feed(Event::Service(i, ServiceEvent::Heartbeat { seq }));
                }
            }
        }
    }

    /// Tells the decision core where each chain service's input and output stand.
    fn poll_chain(&mut self) {
        let Some(chain) = &mut self.chain else {
            return;
        };
        let ticks = chain.poll();
        for i in 0..self.services.len() {
            let Some(at) = chain_position(self.services[i].id) else {
                continue;
            };
            if let (Some(input_tick), Some(output_tick)) = (ticks[at - 1], ticks[at]) {
                self.feed(Event::Service(
                    i,
                    ServiceEvent::ChainTicks {
                        input_tick,
                        output_tick,
                    },
                ));
            }
        }
    }

    fn poll_heartbeats_any_pid(&mut self) {
        for m in &mut self.services {
            if let sd_runtime::Received::New(hb) = m.heartbeat.receive() {
                m.last_heartbeat = Some((hb, Instant::now()));
            }
        }
    }

    /// Supervises until interrupted or until `finish_on` exits (status 0: finished; otherwise
    /// failed). Restarts, kills and safe stops are the decision core's (`policy.rs`).
    pub fn supervise(&mut self, finish_on: Option<ServiceId>) -> SuperviseEnd {
        loop {
            if self.shutdown.load(Ordering::SeqCst) {
                return SuperviseEnd::Interrupted;
            }
            self.poll_heartbeats();
            self.poll_chain();
            self.poll_faults();
            self.poll_operator_requests();
            for i in 0..self.services.len() {
                if let Some(status) = self.try_reap(i) {
                    let name = self.services[i].spec.name.clone();
                    let how = describe(status);
                    if Some(self.services[i].id) == finish_on {
                        return if status.success() {
                            SuperviseEnd::Finished(name)
                        } else {
                            SuperviseEnd::Failed(format!("{name} {how}"))
                        };
                    }
                    let success = status.success();
                    self.feed(Event::Service(i, ServiceEvent::Exited { success, how }));
                }
            }
            self.feed(Event::Tick);
            self.carry_out();
            self.refresh_operator();
            if let Some(notifier) = &mut self.notifier {
                let (policy, services) = (&self.policy, &self.services);
                notifier.cycle(policy.healthy(), || {
                    let names: Vec<&str> = policy
                        .given_up()
                        .into_iter()
                        .map(|i| services[i].spec.name.as_str())
                        .collect();
                    format!("given up: {}", names.join(", "))
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// Carries out the decided actions (a restart's outcome is fed back at once).
    fn carry_out(&mut self) {
        while !self.pending.is_empty() {
            for action in std::mem::take(&mut self.pending) {
                self.carry_out_one(action);
            }
        }
    }

    fn carry_out_one(&mut self, action: Action) {
        match action {
            Action::Restart(i) => {
                self.services[i].total_restarts += 1;
                let _ = cleanup_domain(&self.prefix);
                let event = match self.spawn(i) {
                    Ok(()) => ServiceEvent::Started,
                    Err(e) => ServiceEvent::StartFailed {
                        why: format!("{e:#}"),
                    },
                };
                self.feed(Event::Service(i, event));
            }
            Action::Kill(i) => {
                if let Some(c) = &mut self.services[i].child {
                    let _ = c.kill();
                }
            }
            Action::SafeStop { cause } => {
                eprintln!(
                    "[stairdog] safe stop: {} is lost: the driver is ordered to damp",
                    self.services[cause].spec.name
                );
                self.publish_safety(SafetyAction::Damp);
            }
            Action::ReleaseSafeStop => {
                eprintln!("[stairdog] safe stop released: every service is back");
                self.publish_safety(SafetyAction::None);
            }
            Action::Report(i, report) => {
                if let Some(f) = &mut self.faults {
                    f.on_report(self.services[i].id, &report);
                }
                // `stairdog status` shows a robot held down, from the run file.
                let held = match report {
                    Report::HeldDown => Some(Some(self.services[i].spec.name.clone())),
                    Report::Released => Some(None),
                    _ => None,
                };
                if let (Some(held), Some(run)) = (held, &mut self.runfile)
                    && let Err(e) = run.set_held_down(held.as_deref())
                {
                    eprintln!("[stairdog] {e:#}");
                }
                // Always printed, quiet or not: the operator must see every loss.
                let m = &self.services[i];
                eprintln!("[stairdog] {} (pid {}) {report}", m.spec.name, m.pid);
            }
        }
    }

    /// Stops every process: damping request to the driver, SIGTERM (controllers first, then the
    /// driver, then the simulator), SIGKILL after the grace period; then removes the run's
    /// shared-memory resources and its run file.
    pub fn stop_all(&mut self) {
        self.publish_safety(SafetyAction::Damp);
        if let Some(notifier) = &mut self.notifier {
            notifier.stopping();
        }
        // A process a fault left stopped could not stop on SIGTERM.
        if let Some(f) = &mut self.faults {
            for pid in f.stopped() {
                let _ = kill(Pid::from_raw(pid as i32), Signal::SIGCONT);
            }
        }
        let order = |id: ServiceId| match id {
            ServiceId::CanDriver => 1,
            ServiceId::Sim => 2,
            _ => 0,
        };
        let grace = Duration::from_secs_f64(self.deployment.run.grace_period_s);
        for stage in 0..3 {
            let idx: Vec<usize> = (0..self.services.len())
                .filter(|&i| order(self.services[i].id) == stage)
                .collect();
            for &i in &idx {
                if let Some(c) = &self.services[i].child {
                    let _ = kill(Pid::from_raw(c.id() as i32), Signal::SIGTERM);
                }
            }
            let t0 = Instant::now();
            loop {
                let mut alive = false;
                for &i in &idx {
                    if self.services[i].child.is_some() {
                        if let Some(st) = self.try_reap(i) {
                            self.log(&format!("{} {}", self.services[i].spec.name, describe(st)));
                        } else {
                            alive = true;
                        }
                    }
                }
                if !alive {
                    break;
                }
                if t0.elapsed() > grace / 3 + grace / 3 * stage {
                    for &i in &idx {
                        if let Some(mut c) = self.services[i].child.take() {
                            self.log(&format!(
                                "{} did not stop on SIGTERM: SIGKILL",
                                self.services[i].spec.name
                            ));
                            let _ = c.kill();
                            let _ = c.wait();
                        }
                    }
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        // The final heartbeats (published on the way out) carry the run's final counters.
        std::thread::sleep(Duration::from_millis(20));
        self.poll_heartbeats_any_pid();
        let _ = cleanup_domain(&self.prefix);
        if let Some(rf) = self.runfile.take() {
            rf.remove();
        }
    }

    /// Removes the run's remaining shm files; call after every port of this process is dropped.
    pub fn finish(self) -> usize {
        let prefix = self.prefix.clone();
        drop(self);
        let _ = cleanup_domain(&prefix);
        remove_domain_files(&prefix).unwrap_or(0)
    }

    /// A service's counters over every instance of the run (summed, max'ed or newest, per
    /// `shm_types::counters`); `None` when no instance ever sent a heartbeat. Counts of a killed
    /// instance after its last heartbeat (at most 1 / HEARTBEAT_HZ) are lost.
    pub fn counters_of(&self, id: ServiceId) -> Option<[u64; HEARTBEAT_COUNTERS]> {
        let m = self.services.iter().find(|m| m.id == id)?;
        let mut all = m.retired_counters.clone();
        all.extend(m.last_heartbeat.as_ref().map(|(h, _)| h.counters));
        (!all.is_empty()).then(|| counters::combine(id, &all))
    }

    /// The services of the deployment that never sent a heartbeat (from any instance).
    pub fn services_without_heartbeat(&self) -> Vec<String> {
        self.services
            .iter()
            .filter(|m| self.counters_of(m.id).is_none())
            .map(|m| m.spec.name.clone())
            .collect()
    }

    /// Restarts of each service so far.
    pub fn restarts(&self) -> Vec<(String, u32)> {
        self.services
            .iter()
            .map(|m| (m.spec.name.clone(), m.total_restarts))
            .collect()
    }
}

/// The operator command of a deployment (published at 10 Hz while it runs).
/// "exited with code N" / "killed by signal SIGX".
pub fn describe(status: ExitStatus) -> String {
    if let Some(code) = status.code() {
        format!("exited with code {code}")
    } else if let Some(sig) = status.signal() {
        let name = Signal::try_from(sig)
            .map(|s| s.as_str().to_string())
            .unwrap_or_else(|_| sig.to_string());
        format!("killed by signal {name}")
    } else {
        "ended".to_string()
    }
}
