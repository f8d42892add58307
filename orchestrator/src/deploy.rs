//! The deployment file: which processes a run starts, with which configs, restart policies and
//! operator command. Strict: unknown keys, unknown services, missing files are errors naming the
//! file and the key.

use crate::policy::{OnLoss, Policy, Recover};
use anyhow::{Context, Result, bail};
use sd_runtime::ClockMode;
use serde::Deserialize;
use shm_types::ServiceId;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A whole deployment (one `stairdog up`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deployment {
    pub run: RunSection,
    pub operator: OperatorSection,
    #[serde(rename = "service")]
    pub services: Vec<ServiceSpec>,
    /// Directory the file was loaded from (relative paths resolve against it).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// Run-wide settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    pub clock: ClockMode,
    /// SIGTERM -> SIGKILL grace period when stopping.
    pub grace_period_s: f64,
    /// How long a started service may take to publish its first heartbeat (a restarted one
    /// without a first heartbeat by then is killed).
    pub ready_timeout_s: f64,
    /// Robot parameter file passed to every service.
    pub robot_config: PathBuf,
    /// Lockstep: the whole stack on one CPU, claimed for the run (`placement.rs`: the chain's
    /// hand-offs are wake-ups, and across CPUs each costs an inter-processor interrupt). No
    /// effect on a realtime run. With every CPU held by other runs a run is not pinned, and the
    /// services' `cpus` do not apply either. Absent: on.
    #[serde(default = "yes")]
    pub lockstep_one_cpu: bool,
    /// Realtime: the CPU wake-up latency limit (us) the run holds (`cpu_latency.rs`; 0 keeps
    /// idle CPUs out of sleep states, as cyclictest does). Absent: the kernel's default. No
    /// effect on a lockstep run.
    #[serde(default)]
    pub cpu_latency_limit_us: Option<u32>,
}

fn yes() -> bool {
    true
}

/// The operator command published at start.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSection {
    pub mode: String,
    pub vx_m_s: f64,
    pub vy_m_s: f64,
    pub wz_rad_s: f64,
    pub body_height_m: f64,
    pub step_height_m: f64,
    /// Walking gait: `trot` (0.3 s, duty 0.5) or `slow_trot` (0.6 s, duty 0.6).
    pub gait: String,
}

impl Deployment {
    /// The planner config this deployment starts (`None`: no planner in it).
    pub fn planner_config(&self) -> Option<PathBuf> {
        let planner = self.services.iter().find(|s| s.name == "gait_planner")?;
        Some(
            planner
                .config
                .as_ref()
                .map_or_else(gait_planner::PlannerParams::default_config_path, |c| {
                    self.resolve(c)
                }),
        )
    }

    /// Refuses an operator command outside the robot's range, with the limits: the planner's own
    /// `[command_limits]`, from the planner config this deployment starts (the same check the
    /// planner applies to every command it receives).
    pub fn check_operator_limits(&self) -> Result<()> {
        let Some(path) = self.planner_config() else {
            return Ok(());
        };
        let limits = crate::operator::Limits::load(path)?;
        match limits.refusal(&crate::operator::from_deployment(self)) {
            Some(why) => bail!("operator command refused: {why}"),
            None => Ok(()),
        }
    }

    /// Takes each service's `rt_priority` from the same-named service of `other`; a service
    /// `other` does not name gets the highest of `other`'s priorities: on the simulated robot
    /// that is the simulator, which stands in for the motors and the IMU, hardware no host
    /// load delays. `stairdog sim --rt-priorities robot.toml` measures the robot's scheduling
    /// against the simulated robot.
    pub fn take_rt_priorities(&mut self, other: &Deployment) {
        let top = other.services.iter().filter_map(|s| s.rt_priority).max();
        for s in &mut self.services {
            s.rt_priority = match other.services.iter().find(|o| o.name == s.name) {
                Some(o) => o.rt_priority,
                None => top,
            };
        }
    }
}

/// Restart policy of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestartPolicy {
    Never,
    OnFailure,
    Always,
}

impl RestartPolicy {
    /// The deployment-file name.
    pub fn as_str(self) -> &'static str {
        match self {
            RestartPolicy::Never => "never",
            RestartPolicy::OnFailure => "on_failure",
            RestartPolicy::Always => "always",
        }
    }
}

/// Shortest accepted `heartbeat_timeout_s`: three heartbeat periods, so that one late
/// heartbeat never kills a healthy service.
pub const MIN_HEARTBEAT_TIMEOUT_S: f64 = 3.0 / shm_types::topics::HEARTBEAT_HZ;

/// Shortest accepted `chain_stall_timeout_s`: ten supervision polls of 5 ms, 25 ticks.
pub const MIN_CHAIN_STALL_TIMEOUT_S: f64 = 0.05;

/// Where a service sits in the per-tick chain: `Some(i)` if it turns chain topic `i - 1` into
/// topic `i` (the order of `chain_watch::ChainWatch::poll`: sensor frame, contact state, body
/// state, gait state).
pub fn chain_position(id: ServiceId) -> Option<usize> {
    match id {
        ServiceId::ContactTerrain => Some(1),
        ServiceId::Estimator => Some(2),
        ServiceId::GaitPlanner => Some(3),
        _ => None,
    }
}

/// One process of the deployment.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceSpec {
    /// Service name = binary name (`can_driver`, `sim`, ...).
    pub name: String,
    /// Its config file (relative to the deployment file).
    pub config: Option<PathBuf>,
    pub restart: RestartPolicy,
    /// At most this many restarts within `restart_window_s`; one more exit gives the service
    /// up: safe stop for the rest of the run.
    pub max_restarts: u32,
    pub restart_window_s: f64,
    /// A running service silent for longer (hung, SIGSTOPped) is killed with SIGKILL, then
    /// restarted per `restart`.
    pub heartbeat_timeout_s: f64,
    /// While the service is lost: `degrade` (nothing more) or `safe_stop` (the orchestrator
    /// orders the driver to damp until the service is back).
    pub on_loss: OnLoss,
    /// With `on_loss = "safe_stop"`: once the service is back, `stand` (the default) releases
    /// the safe stop and the robot stands up again on its own; `stay_down` keeps it damped
    /// until an operator command (`stairdog command`).
    #[serde(default)]
    pub recover: Recover,
    /// Services that must be ready before this one starts.
    #[serde(default)]
    pub depends_on: Vec<String>,
    /// Extra command-line arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// SCHED_FIFO priority (1..=99) with memory locked; absent = the normal scheduler. On the
    /// robot the driver and controllers get one; a refusal by the OS stops the service's start.
    #[serde(default)]
    pub rt_priority: Option<u8>,
    /// A chain service (contact_terrain, estimator, gait_planner) whose input has a newer tick
    /// than its output, with the output not moving, for longer than this (realtime runs only)
    /// is stalled: SIGKILL, then the restart policy. Much sooner than the heartbeat timeout,
    /// which must allow for heartbeats at 10 Hz and lockstep waits. Absent: off.
    #[serde(default)]
    pub chain_stall_timeout_s: Option<f64>,
    /// The CPUs the process runs on (its affinity, set before it starts; restarts too);
    /// absent = the orchestrator's. Checked at start against the CPUs the orchestrator may use.
    /// In lockstep with `run.lockstep_one_cpu` (the default) the run's one CPU replaces it.
    #[serde(default)]
    pub cpus: Option<Vec<usize>>,
}

impl ServiceSpec {
    /// The service's id (validated at load).
    pub fn id(&self) -> ServiceId {
        ServiceId::from_binary_name(&self.name).unwrap_or(ServiceId::Orchestrator)
    }

    /// Its supervision policy (`ready_timeout_s` is run-wide).
    pub fn policy(&self, run: &RunSection) -> Policy {
        Policy {
            restart: self.restart,
            max_restarts: self.max_restarts,
            restart_window: Duration::from_secs_f64(self.restart_window_s),
            heartbeat_timeout: Duration::from_secs_f64(self.heartbeat_timeout_s),
            ready_timeout: Duration::from_secs_f64(run.ready_timeout_s),
            // Wall time says nothing about a lockstep run's progress (the host's load sets it).
            chain_stall_timeout: self
                .chain_stall_timeout_s
                .filter(|_| run.clock == ClockMode::Realtime)
                .map(Duration::from_secs_f64),
            on_loss: self.on_loss,
            recover: self.recover,
        }
    }

    fn validate(&self) -> Result<()> {
        let name = &self.name;
        if !(self.restart_window_s.is_finite()
            && self.restart_window_s > 0.0
            && self.restart_window_s <= 3600.0)
        {
            bail!(
                "service {name:?}: restart_window_s = {}: must be in (0, 3600] s",
                self.restart_window_s
            );
        }
        if self.restart != RestartPolicy::Never && self.max_restarts == 0 {
            bail!(
                "service {name:?}: max_restarts = 0 with restart = {}: it would never restart (write restart = \"never\")",
                self.restart.as_str()
            );
        }
        if self.recover == Recover::StayDown && self.on_loss != OnLoss::SafeStop {
            bail!(
                "service {name:?}: recover = \"stay_down\" needs on_loss = \"safe_stop\" (a loss that does not damp the robot leaves nothing to stay down from)"
            );
        }
        if let Some(t) = self.chain_stall_timeout_s {
            if chain_position(self.id()).is_none() {
                bail!(
                    "service {name:?}: chain_stall_timeout_s is for the chain's services (contact_terrain, estimator, gait_planner)"
                );
            }
            if !(t.is_finite() && (MIN_CHAIN_STALL_TIMEOUT_S..=60.0).contains(&t)) {
                bail!(
                    "service {name:?}: chain_stall_timeout_s = {t}: must be in [{MIN_CHAIN_STALL_TIMEOUT_S}, 60] s"
                );
            }
        }
        if let Some(cpus) = &self.cpus {
            let mut sorted = cpus.clone();
            sorted.sort_unstable();
            sorted.dedup();
            if cpus.is_empty() || sorted.len() != cpus.len() {
                bail!("service {name:?}: cpus = {cpus:?}: list each CPU once, at least one");
            }
        }
        let hb = self.heartbeat_timeout_s;
        if !(hb.is_finite() && (MIN_HEARTBEAT_TIMEOUT_S..=600.0).contains(&hb)) {
            bail!(
                "service {name:?}: heartbeat_timeout_s = {hb}: must be in [{MIN_HEARTBEAT_TIMEOUT_S:.1}, 600] s (heartbeats come at {} Hz)",
                shm_types::topics::HEARTBEAT_HZ
            );
        }
        Ok(())
    }
}

impl Deployment {
    /// Loads and validates a deployment file.
    pub fn load(path: &Path) -> Result<Deployment> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let mut d: Deployment = toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: {}",
                path.display(),
                e.to_string()
                    .split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        })?;
        d.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        d.validate()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(d)
    }

    /// Resolves a path of the file against its directory.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    fn validate(&self) -> Result<()> {
        let r = &self.run;
        for (k, v) in [
            ("run.grace_period_s", r.grace_period_s),
            ("run.ready_timeout_s", r.ready_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 600.0) {
                bail!("{k} = {v}: must be in (0, 600] s");
            }
        }
        if let Some(us) = r.cpu_latency_limit_us
            && us > crate::cpu_latency::MAX_LIMIT_US
        {
            bail!(
                "run.cpu_latency_limit_us = {us}: must be at most {} us",
                crate::cpu_latency::MAX_LIMIT_US
            );
        }
        if !self.resolve(&r.robot_config).is_file() {
            bail!(
                "run.robot_config: file {} not found",
                self.resolve(&r.robot_config).display()
            );
        }
        let o = &self.operator;
        if shm_types::OperatorMode::from_config_name(&o.mode).is_none() {
            let names: Vec<&str> = shm_types::OperatorMode::ALL
                .iter()
                .map(|m| m.config_name())
                .collect();
            bail!(
                "operator.mode = {:?}: expected one of {}",
                o.mode,
                names.join(", ")
            );
        }
        if self.walk_gait().is_none() {
            bail!("operator.gait = {:?}: expected trot or slow_trot", o.gait);
        }
        if self.services.is_empty() {
            bail!("no [[service]] entries");
        }
        let mut seen: Vec<&str> = Vec::new();
        for s in &self.services {
            let id = ServiceId::from_binary_name(&s.name);
            if id.is_none() || id == Some(ServiceId::Orchestrator) {
                bail!(
                    "service.name = {:?}: unknown service (expected can_driver, estimator, contact_terrain, gait_planner, mpc_solver or sim)",
                    s.name
                );
            }
            if seen.contains(&s.name.as_str()) {
                bail!("service {:?} listed twice", s.name);
            }
            if let Some(p) = s.rt_priority
                && !(1..=99).contains(&p)
            {
                bail!("service {:?}: rt_priority = {p}: must be in 1..=99", s.name);
            }
            for dep in &s.depends_on {
                if !seen.contains(&dep.as_str()) {
                    bail!(
                        "service {:?}: depends_on {:?} must be listed (and so started) before it",
                        s.name,
                        dep
                    );
                }
            }
            if let Some(c) = &s.config
                && !self.resolve(c).is_file()
            {
                bail!(
                    "service {:?}: config file {} not found",
                    s.name,
                    self.resolve(c).display()
                );
            }
            s.validate()?;
            seen.push(&s.name);
        }
        Ok(())
    }

    /// The walking gait as the wire enum.
    pub fn walk_gait(&self) -> Option<shm_types::GaitId> {
        crate::operator::walk_gait_named(&self.operator.gait)
    }

    /// The operator mode as the wire enum.
    pub fn operator_mode(&self) -> shm_types::OperatorMode {
        shm_types::OperatorMode::from_config_name(&self.operator.mode)
            .unwrap_or(shm_types::OperatorMode::Passive)
    }
}

/// Finds a service binary: beside the running `stairdog` executable (cargo's target dir, or an
/// installed bin dir).
pub fn find_binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the stairdog executable")?;
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(d) = exe.parent() {
        dirs.push(d.to_path_buf());
        // Test binaries live in target/<profile>/deps.
        if let Some(p) = d.parent() {
            dirs.push(p.to_path_buf());
        }
    }
    for d in &dirs {
        let p = d.join(name);
        if p.is_file() {
            return Ok(p);
        }
    }
    bail!(
        "service binary {name:?} not found beside {} (build the workspace: cargo build --release --workspace --bins)",
        exe.display()
    )
}

#[cfg(test)]
#[path = "deploy_tests.rs"]
mod tests;
