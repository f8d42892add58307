//! `stairdog profile --single-process`: the same pipeline as the process run — the simulator,
//! can_driver, contact_terrain, the estimator, the gait planner and the MPC, each the same core
//! from the same configuration file and the same wiring (each crate's `serve`) — as threads of
//! this process over iceoryx2's in-process flavour ([`Local`]), watched by the same observer.
//! The process run's figures divided by these are what process isolation costs.

use super::observer::{self, Observed, ObserverConfig};
use crate::deploy::Deployment;
use crate::simcmd::SimArgs;
use anyhow::{Context, Result, anyhow, bail};
use robot::RobotParams;
use sd_runtime::{ClockMode, LatestPublisher, LatestSubscriber, Local, Shell, open_node_as};
use shm_types::{HeartbeatV2, OperatorCommandV1, ServiceId, topics};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a service thread may take to send its first heartbeat.
const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// The operator command is re-published this often (as the supervisor does).
const OPERATOR_PERIOD: Duration = Duration::from_millis(100);

/// One service thread: its id and what its loop ended with.
type ServiceThread = (ServiceId, JoinHandle<Result<()>>);

/// Runs the single-process pipeline for the run of `a` (realtime) and returns what the observer
/// saw (`pid` figures are this process's) and the CPU wake-up latency limit it held, as the
/// deployment's realtime processes would have (None: none).
pub fn run(
    a: &SimArgs,
    d: &Deployment,
    warmup_ticks: u64,
    timeline_ticks: usize,
) -> Result<(Observed, Option<u32>)> {
    if a.clock != ClockMode::Realtime {
        bail!("the single-process pipeline runs in realtime only");
    }
    let scenario = scenario_of(a)?;
    let robot_path = d.resolve(&d.run.robot_config);
    let robot = RobotParams::load(&robot_path)
        .with_context(|| format!("loading {}", robot_path.display()))?;
    let config = |name: &str| -> Result<PathBuf> {
        let s = d
            .services
            .iter()
            .find(|s| s.name == name)
            .with_context(|| format!("{}: no service {name}", d.base_dir.display()))?;
        let c = s
            .config
            .as_ref()
            .with_context(|| format!("service {name} has no config file"))?;
        Ok(d.resolve(c))
    };
    // Each service's `cpus`, as its process would have them (lockstep pinning does not apply:
    // this pipeline runs in realtime only).
    let allowed = crate::placement::allowed_cpus()?;
    let cpus = |id: ServiceId| -> Result<Option<Vec<usize>>> {
        let spec = d.services.iter().find(|s| s.name == id.binary_name());
        Ok(spec
            .map(|s| crate::placement::service_cpus(s, &allowed))
            .transpose()?
            .flatten())
    };
    let cpu_latency =
        crate::cpu_latency::CpuLatency::for_run(d.run.cpu_latency_limit_us, true, false);
    let prefix = crate::supervisor::new_prefix();
    let stop = Arc::new(AtomicBool::new(false));
    let node = open_node_as::<Local>(&prefix, "single")
        .map_err(|e| anyhow!("the single-process pipeline's node: {e}"))?;
    let mut threads: Vec<ServiceThread> = Vec::new();
    let result = (|| -> Result<Observed> {
        // The order of `stairdog sim`: each waits for the previous one's first heartbeat.
        let mpc_params = mpc_solver::MpcParams::load(&config("mpc_solver")?)?;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::MpcSolver,
            cpus(ServiceId::MpcSolver)?,
            move |shell| {
                let mut solver = mpc_solver::MpcSolver::new(mpc_params)?;
                Ok(mpc_solver::serve::serve(shell, &mut solver)?)
            },
        )?;
        let planner_params = gait_planner::PlannerParams::load(&config("gait_planner")?)?;
        let r = robot;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::GaitPlanner,
            cpus(ServiceId::GaitPlanner)?,
            move |shell| {
                let limits = planner_params.command_limits.clone();
                let mut planner = gait_planner::GaitPlanner::new(planner_params, r)?;
                Ok(gait_planner::serve::serve(
                    shell,
                    &mut planner,
                    &limits,
                    ClockMode::Realtime,
                )?)
            },
        )?;
        let est_params = estimator::EstimatorParams::load(&config("estimator")?)?;
        let r = robot;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::Estimator,
            cpus(ServiceId::Estimator)?,
            move |shell| {
                let mut core = estimator::Estimator::new(est_params, r)?;
                Ok(estimator::serve::serve(shell, &mut core)?)
            },
        )?;
        let ct_params = contact_terrain::ContactTerrainParams::load(&config("contact_terrain")?)?;
        let r = robot;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::ContactTerrain,
            cpus(ServiceId::ContactTerrain)?,
            move |shell| {
                let mut core = contact_terrain::ContactTerrain::new(ct_params, r)?;
                Ok(contact_terrain::serve::serve(shell, &mut core)?)
            },
        )?;
        let driver_cfg = can_driver::DriverConfig::load(&config("can_driver")?)?;
        driver_cfg.validate_against_robot(&robot)?;
        let wire = sim::motor_wire(&driver_cfg).context("the driver's motor layout")?;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::CanDriver,
            cpus(ServiceId::CanDriver)?,
            move |shell| {
                let (kind, interfaces) = (driver_cfg.bus.kind, driver_cfg.bus.interfaces.clone());
                let mut core = can_driver::DriverCore::new(driver_cfg)?;
                Ok(can_driver::serve::serve(
                    shell,
                    &mut core,
                    kind,
                    &interfaces,
                    ClockMode::Realtime,
                )?)
            },
        )?;
        let obs = observer::spawn::<Local>(
            ObserverConfig {
                prefix: prefix.clone(),
                warmup_ticks,
                timeline_ticks,
                pids: vec![("single_process".to_owned(), std::process::id())],
                live: None,
            },
            stop.clone(),
        );
        let model = sim::SimModelParams::load(&config("sim")?)?;
        let max_ticks = (a.duration / shm_types::TICK_S).round() as u64;
        let r = robot;
        start(
            &mut threads,
            &node,
            &prefix,
            &stop,
            ServiceId::Sim,
            cpus(ServiceId::Sim)?,
            move |shell| {
                let mut core = sim::SimCore::new(sim::SimConfig {
                    robot: r,
                    scenario,
                    model,
                    wire,
                })?;
                let opts = sim::serve::LoopOptions {
                    clock: ClockMode::Realtime,
                    lockstep_timeout: Duration::from_millis(500),
                    max_ticks,
                };
                sim::serve::serve(shell, &mut core, opts, &mut sim::serve::NoRecords)?;
                Ok(())
            },
        )?;
        // The operator command until the simulator's last tick.
        let mut operator: LatestPublisher<OperatorCommandV1, Local> =
            LatestPublisher::new(&node, &topics::OPERATOR_COMMAND)?;
        let command = crate::operator::from_deployment(d);
        let sim_thread = threads.len() - 1;
        while !threads[sim_thread].1.is_finished() {
            operator.publish(command)?;
            std::thread::sleep(OPERATOR_PERIOD);
        }
        stop.store(true, Ordering::SeqCst);
        let observed = obs
            .join()
            .map_err(|_| anyhow!("the observer thread panicked"))??;
        Ok(observed)
    })();
    stop.store(true, Ordering::SeqCst);
    let mut failures = Vec::new();
    for (id, h) in threads {
        match h.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => failures.push(format!("{}: {e:#}", id.binary_name())),
            Err(_) => failures.push(format!("{}: panicked", id.binary_name())),
        }
    }
    let observed = result?;
    if !failures.is_empty() {
        bail!("single-process pipeline: {}", failures.join("; "));
    }
    Ok((observed, cpu_latency.held_us()))
}

/// Starts one service thread (its own node and shell over [`Local`]) and waits for its first
/// heartbeat, as the supervisor does for a process.
fn start<F>(
    threads: &mut Vec<ServiceThread>,
    node: &iceoryx2::node::Node<Local>,
    prefix: &str,
    stop: &Arc<AtomicBool>,
    id: ServiceId,
    cpus: Option<Vec<usize>>,
    body: F,
) -> Result<()>
where
    F: FnOnce(&mut Shell<Local>) -> Result<()> + Send + 'static,
{
    let mut heartbeat: LatestSubscriber<HeartbeatV2, Local> =
        LatestSubscriber::new(node, &topics::heartbeat(id))?;
    let (prefix, flag) = (prefix.to_owned(), stop.clone());
    let handle = std::thread::Builder::new()
        .name(id.binary_name().to_owned())
        .spawn(move || -> Result<()> {
            // The service's process would run on these CPUs: its thread does (a fair
            // multi / single comparison).
            if let Some(c) = &cpus {
                crate::placement::pin_current_thread(c)?;
            }
            let node = open_node_as::<Local>(&prefix, id.binary_name())?;
            let budget = Duration::from_millis(2);
            let mut shell = Shell::in_thread(id, node, flag, budget)?;
            body(&mut shell)
        })
        .with_context(|| format!("starting the {} thread", id.binary_name()))?;
    threads.push((id, handle));
    let t0 = Instant::now();
    while heartbeat.update().is_none() {
        if threads.last().is_some_and(|(_, h)| h.is_finished()) {
            bail!("{} ended during start-up", id.binary_name());
        }
        if t0.elapsed() > READY_TIMEOUT {
            bail!(
                "{} sent no heartbeat within {READY_TIMEOUT:?}",
                id.binary_name()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// The simulated world of the flags, as the sim process builds it (`sim::world_flags`), or
/// `--scenario FILE`. Called before the multi-process run too, so a bad world fails at once.
pub fn scenario_of(a: &SimArgs) -> Result<sim::Scenario> {
    use sim::world_flags as w;
    if let Some(p) = &a.scenario {
        return sim::Scenario::load(p).with_context(|| format!("loading {}", p.display()));
    }
    let world = <w::WorldKind as clap::ValueEnum>::from_str(&a.world, false)
        .map_err(|e| anyhow!("--world {}: {e}", a.world))?;
    let s = w::WorldFlags {
        world,
        rise_m: a.rise.unwrap_or(w::DEFAULT_RISE_M),
        run_m: a.run.unwrap_or(w::DEFAULT_RUN_M),
        steps: a.steps.unwrap_or(w::DEFAULT_STEPS),
        landing_m: a.landing.unwrap_or(w::DEFAULT_LANDING_M),
        down: a.down,
        slope_deg: a.slope_deg.unwrap_or(w::DEFAULT_SLOPE_DEG),
        friction: a.friction,
        seed: a.seed,
    }
    .scenario();
    s.validate().context("world flags")?;
    Ok(s)
}
