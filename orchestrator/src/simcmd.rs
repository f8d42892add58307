//! `stairdog sim`: one simulated run of the whole stack in its own domain, then a summary.

use crate::deploy::Deployment;
use crate::supervisor::{SuperviseEnd, Supervisor, new_prefix};
use anyhow::{Context, Result, bail};
use sd_runtime::ClockMode;
use serde_json::{Map, Value, json};
use shm_types::ServiceId;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// World and run flags of `stairdog sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimArgs {
    /// World: flat, stairs or slope.
    #[arg(long, default_value = "flat", value_parser = ["flat", "stairs", "slope"])]
    pub world: String,
    /// Stair rise (m).
    #[arg(long)]
    pub rise: Option<f64>,
    /// Stair run (m).
    #[arg(long)]
    pub run: Option<f64>,
    /// Number of stairs.
    #[arg(long)]
    pub steps: Option<u32>,
    /// Stairs with --down: length of the top landing between the flights (m, default 1.0).
    #[arg(long)]
    pub landing: Option<f64>,
    /// Stairs: add a flight back down after the landing. Slope: start on the plateau, facing down.
    #[arg(long)]
    pub down: bool,
    /// Slope angle (deg).
    #[arg(long)]
    pub slope_deg: Option<f64>,
    /// Ground friction coefficient.
    #[arg(long)]
    pub friction: Option<f64>,
    /// Scenario file (TOML), instead of the world flags.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Sim time to run (s).
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// lockstep (deterministic, as fast as the machine allows) or realtime.
    #[arg(long, value_enum, default_value_t = ClockMode::Lockstep)]
    pub clock: ClockMode,
    /// Seed of the simulator's noise and geometry.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Operator mode (the walking modes start once standing): walk is the flat trot; stairs
    /// is the blind stair gait that decides up, down or flat itself; stairs_up / stairs_down
    /// force one parameter set. Default: stairs on a stairs world, else stand.
    #[arg(long, value_parser = ["passive", "stand", "walk", "stairs", "stairs_up", "stairs_down"])]
    pub mode: Option<String>,
    /// Walking gait.
    #[arg(long, default_value = "trot", value_parser = ["trot", "slow_trot"])]
    pub gait: String,
    /// Forward speed (m/s, body frame). Default: 0.3 on a stairs world, else 0.
    #[arg(long)]
    pub vx: Option<f64>,
    /// Lateral speed (m/s, body frame).
    #[arg(long, default_value_t = 0.0)]
    pub vy: f64,
    /// Yaw rate (rad/s).
    #[arg(long, default_value_t = 0.0)]
    pub wz: f64,
    /// Directory for truth.csv and summary.json (default: a fresh folder under /tmp).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object on stdout instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// Deployment file to start from.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml"))]
    pub config: PathBuf,
    /// Run every service under SCHED_FIFO with the `rt_priority` this deployment file gives it
    /// (e.g. orchestrator/config/robot.toml; the simulator gets its highest one); needs the
    /// right to (root or RLIMIT_RTPRIO). For measuring the robot's scheduling in realtime.
    #[arg(long, value_name = "DEPLOYMENT.toml")]
    pub rt_priorities: Option<PathBuf>,
    /// iceoryx2 prefix of the run (default: a fresh unique one).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Show every service's log lines (default: warnings and errors only).
    #[arg(long)]
    pub verbose: bool,
    /// Have the simulator also write estimates.csv (the estimators' output per tick) into --out.
    #[arg(long)]
    pub record_estimates: bool,
    /// Inject a fault (repeatable): kill:SERVICE@T (SIGKILL at sim time T s),
    /// stop:SERVICE@T+D (SIGSTOP at T, SIGCONT D s of wall time later unless the supervisor
    /// killed it first), nan:TOPIC@T (one poisoned message on operator_command, joint_command
    /// or body_state), and in the simulator, from sim time T for D s of sim time:
    /// imu_freeze@T+D, can_drop:BUS@T+D:P, can_corrupt:BUS@T+D:P (BUS 0..3 or FR/FL/RR/RL,
    /// probability P per frame), motor_fault:JOINT@T (e.g. FL_knee). With --json the
    /// summary's `faults` says what became of each.
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<crate::faults::FaultSpec>,
    /// Record every topic of the run to this MCAP file (`stairdog replay` reads it back).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Write every CAN frame of the run, both directions, to this file in candump's log format.
    #[arg(long, value_name = "FILE")]
    pub candump: Option<PathBuf>,
    /// Realtime: add `deadline` to the summary, which stage made each late tick (late, missing)
    /// and the worst ticks, from the message headers. Off by default: the observer wakes twice a
    /// tick on the orchestrator's side and, on a 2-core host, costs the stack deadline misses.
    #[arg(long)]
    pub stage_deadlines: bool,
}

/// Parses `stairdog sim` flags, so that fields added to SimArgs later keep their defaults.
#[derive(clap::Parser)]
struct SimFlags {
    #[command(flatten)]
    a: SimArgs,
}

impl SimArgs {
    /// The operator mode of the run: `--mode`, else `stairs` on a stairs world, else `stand`.
    pub fn mode(&self) -> &str {
        self.mode.as_deref().unwrap_or(if self.world == "stairs" {
            "stairs"
        } else {
            "stand"
        })
    }

    /// The forward speed of the run: `--vx`, else 0.3 m/s on a stairs world, else 0.
    pub fn vx_m_s(&self) -> f64 {
        self.vx
            .unwrap_or(if self.world == "stairs" { 0.3 } else { 0.0 })
    }

    /// The arguments of `stairdog sim FLAGS...` (for commands that run simulations themselves).
    pub fn from_flags(flags: &[String]) -> Result<SimArgs> {
        use clap::Parser;
        let argv = std::iter::once("stairdog-sim".to_owned()).chain(flags.iter().cloned());
        Ok(SimFlags::try_parse_from(argv)
            .context("building the sim flags")?
            .a)
    }
}

/// Something that watches a run from inside this process (`stairdog profile`).
pub trait RunHook {
    /// The stack is up: the run's prefix and each service's (name, pid).
    fn started(&mut self, prefix: &str, pids: &[(String, u32)]) -> Result<()>;
    /// Supervision ended; nothing is stopped or removed yet (drop every port of the run here).
    fn ended(&mut self);
}

/// The deployment file of the flags with their clock and operator command.
pub fn deployment(a: &SimArgs) -> Result<Deployment> {
    let mut d = Deployment::load(&a.config)?;
    d.run.clock = a.clock;
    d.operator.mode = a.mode().to_owned();
    d.operator.gait = a.gait.clone();
    d.operator.vx_m_s = a.vx_m_s();
    d.operator.vy_m_s = a.vy;
    d.operator.wz_rad_s = a.wz;
    d.check_operator_limits()?;
    if let Some(f) = &a.rt_priorities {
        let other = Deployment::load(f).context("--rt-priorities")?;
        d.take_rt_priorities(&other);
    }
    Ok(d)
}

/// Runs one simulation; returns the summary JSON object.
pub fn run(a: &SimArgs, shutdown: Arc<AtomicBool>) -> Result<Value> {
    run_with(a, shutdown, None)
}

/// [`run`], with `hook` told when the stack is up and when its supervision ended.
pub fn run_with(
    a: &SimArgs,
    shutdown: Arc<AtomicBool>,
    mut hook: Option<&mut dyn RunHook>,
) -> Result<Value> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0) {
        bail!("--duration {}: must be in (0, 3600] s", a.duration);
    }
    let mut d = deployment(a)?;
    crate::faults::check(&a.faults, &d, a.duration)?;
    // The simulator's own world flags come from this command, not from the deployment file.
    for s in &mut d.services {
        if s.name == "sim" {
            s.args.clear();
        }
    }
    let prefix = a.prefix.clone().unwrap_or_else(new_prefix);
    sd_runtime::validate_prefix(&prefix)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("stairdog-sim-{prefix}")));
    let mut sim_args: Vec<String> = vec!["--world".into(), a.world.clone()];
    let mut push = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            sim_args.push(k.into());
            sim_args.push(v);
        }
    };
    push("--rise", a.rise.map(|v| v.to_string()));
    push("--run", a.run.map(|v| v.to_string()));
    push("--steps", a.steps.map(|v| v.to_string()));
    push("--landing", a.landing.map(|v| v.to_string()));
    push("--slope-deg", a.slope_deg.map(|v| v.to_string()));
    push("--friction", a.friction.map(|v| v.to_string()));
    push(
        "--scenario",
        a.scenario.as_ref().map(|p| p.display().to_string()),
    );
    push("--duration", Some(a.duration.to_string()));
    push("--seed", Some(a.seed.to_string()));
    push("--out", Some(out.display().to_string()));
    if a.down {
        sim_args.push("--down".into());
    }
    if a.record_estimates {
        sim_args.push("--record-estimates".into());
    }
    // Faults of the simulated hardware: the simulator injects them itself, to the tick.
    for f in &a.faults {
        if let crate::faults::FaultSpec::Sim(s) = f {
            sim_args.push("--fault".into());
            sim_args.push(s.to_string());
        }
    }
    let t0 = Instant::now();
    let mut sup = Supervisor::new(d, prefix.clone(), shutdown, !a.verbose)?;
    sup.add_args(ServiceId::Sim, &sim_args);
    for f in &a.faults {
        if let Some(slow) = f.slow_arg() {
            sup.add_args(f.target(), &["--fault-slow".into(), slow.to_string()]);
        }
    }
    let recording = crate::record::RecordOptions {
        mcap: a.record.clone(),
        candump: a.candump.clone(),
    };
    let recorder = match recording.any() {
        true => match crate::record::Recorder::start(&prefix, &recording) {
            Ok(r) => Some(r),
            Err(e) => {
                let _ = sup.finish();
                return Err(e);
            }
        },
        false => None,
    };
    if let Err(e) = sup.inject(&a.faults).and_then(|()| sup.start_all()) {
        let _ = recorder.map(crate::record::Recorder::finish);
        let _ = sup.finish();
        return Err(e);
    }
    if let Some(h) = hook.as_deref_mut() {
        let pids: Vec<(String, u32)> = sup
            .services
            .iter()
            .map(|m| (m.spec.name.clone(), m.pid))
            .collect();
        if let Err(e) = h.started(&sup.prefix, &pids) {
            h.ended();
            sup.stop_all();
            let _ = sup.finish();
            return Err(e);
        }
    }
    // Realtime: which stage made each late tick, for the summary (the profile's header
    // observer; a profile run has its own, and lockstep has no wall-clock deadline).
    let deadline_watch = (a.stage_deadlines && a.clock == ClockMode::Realtime && hook.is_none())
        .then(|| {
            let stop = Arc::new(AtomicBool::new(false));
            let cfg = crate::profile::observer::ObserverConfig {
                prefix: sup.prefix.clone(),
                warmup_ticks: 0,
                timeline_ticks: 0,
                pids: Vec::new(),
                live: None,
            };
            let thread = crate::profile::observer::spawn::<sd_runtime::Ipc>(cfg, stop.clone());
            (thread, stop)
        });
    let end = sup.supervise(Some(ServiceId::Sim));
    if let Some(h) = hook {
        h.ended();
    }
    let deadline = deadline_watch.map(|(thread, stop)| {
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        match thread.join() {
            Ok(Ok(o)) => crate::profile::report::deadline_json(&o.deadline),
            Ok(Err(e)) => {
                eprintln!("stairdog sim: the deadline observer failed: {e:#}");
                Value::Null
            }
            Err(_) => Value::Null,
        }
    });
    sup.stop_all();
    let recorded = recorder.map(crate::record::Recorder::finish).transpose();
    let wall = t0.elapsed().as_secs_f64();
    let driver = sup.counters_of(ServiceId::CanDriver);
    let planner = sup.counters_of(ServiceId::GaitPlanner);
    let mpc = sup.counters_of(ServiceId::MpcSolver);
    let sim = sup.counters_of(ServiceId::Sim);
    let contact = sup.counters_of(ServiceId::ContactTerrain);
    let restarts = sup.restarts();
    let named_counters = named_counters(&sup);
    let missing = sup.services_without_heartbeat();
    let faults = sup.fault_report();
    let lockstep_cpu = sup.lockstep_cpu();
    let cpu_latency_held = sup.cpu_latency().held_us();
    let cpu_latency_in_force = sup.cpu_latency().in_force_us();
    let cpu_latency_refused = sup.cpu_latency().refused().map(str::to_owned);
    let _ = sup.finish();
    let recorded = recorded.context("recording the run")?;
    match end {
        SuperviseEnd::Finished(_) => {}
        SuperviseEnd::Interrupted => bail!("interrupted"),
        SuperviseEnd::Failed(why) => bail!("the stack could not run: {why}"),
    }
    let path = out.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let summary: Map<String, Value> =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let mut j = summary;
    j.insert("mode".into(), json!(a.mode()));
    j.insert("out_dir".into(), json!(out.display().to_string()));
    j.insert("wall_time_s".into(), json!(wall));
    // The CPU a pinned lockstep stack ran on (null: not pinned), beside its wall time.
    j.insert("lockstep_cpu".into(), json!(lockstep_cpu));
    // The CPU wake-up latency limit a realtime run held (null: none), and why a configured one
    // was not (null: held or not configured).
    j.insert("cpu_latency_limit_us".into(), json!(cpu_latency_held));
    j.insert(
        "cpu_latency_in_force_us".into(),
        json!(cpu_latency_in_force),
    );
    j.insert("cpu_latency_refused".into(), json!(cpu_latency_refused));
    let lockstep = a.clock == ClockMode::Lockstep;
    for (k, v) in counter_figures(lockstep, driver, planner, mpc, sim) {
        j.insert(k.into(), v);
    }
    use shm_types::counters::contact as c;
    j.insert(
        "early_touchdowns".into(),
        json!(contact.map(|x| x[c::EARLY_TOUCHDOWNS])),
    );
    j.insert(
        "late_touchdowns".into(),
        json!(contact.map(|x| x[c::LATE_TOUCHDOWNS])),
    );
    // The blocked-swing reflex and the reach run in the stair modes only: elsewhere these are
    // unknown (null), not 0.
    let stair_gait = a.mode().starts_with("stairs");
    use shm_types::counters::planner as pc;
    for (key, index) in [
        ("blocked_swings", pc::BLOCKED_SWINGS),
        ("late_reaches", pc::LATE_REACHES),
        ("stair_set_changes", pc::STAIR_SET_CHANGES),
        ("lost_ground", pc::LOST_GROUND),
    ] {
        let v = planner.filter(|_| stair_gait).map(|x| x[index]);
        j.insert(key.into(), json!(v));
    }
    let success = stairs_success(
        j.get("success_from_truth").and_then(Value::as_bool),
        j.get("safety_stops").and_then(Value::as_u64),
    );
    j.insert("success".into(), json!(success));
    let failure = stairs_failure(j.get("stairs_failure").and_then(Value::as_str), success);
    j.insert("failure".into(), json!(failure));
    j.insert("services_without_heartbeat".into(), json!(missing));
    j.insert(
        "restarts".into(),
        json!(restarts.iter().map(|(_, n)| u64::from(*n)).sum::<u64>()),
    );
    j.insert(
        "restarts_by_service".into(),
        Value::Object(restarts.into_iter().map(|(k, n)| (k, json!(n))).collect()),
    );
    if let Some(f) = faults {
        j.insert("faults".into(), f);
    }
    if let Some(d) = deadline {
        j.insert("deadline".into(), d);
    }
    j.insert("counters".into(), named_counters);
    if let Some(r) = recorded {
        j.insert("recording".into(), serde_json::to_value(r)?);
    }
    let pictures = crate::report::write_run_pictures(&out)?;
    j.insert(
        "pictures".into(),
        json!(
            pictures
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
        ),
    );
    Ok(Value::Object(j))
}

/// Every service's counters by name (every instance combined): `{service: {counter: value}}`.
fn named_counters(sup: &Supervisor) -> Value {
    let by_service: Map<String, Value> = sup
        .services
        .iter()
        .filter_map(|m| {
            let c = sup.counters_of(m.id)?;
            let named: Map<String, Value> = shm_types::counters::named(m.id, &c)
                .map(|(k, v)| (k.to_owned(), json!(v)))
                .collect();
            Some((m.spec.name.clone(), Value::Object(named)))
        })
        .collect();
    Value::Object(by_service)
}

/// Why a stairs run failed: the rule of ground truth it broke (`sim::stairs_score`'s
/// `StairsFailure`, snake_case), else `safety_stop` (the driver's); None for a success and when
/// the verdict is unknown.
pub fn stairs_failure(truth_failure: Option<&str>, success: Option<bool>) -> Option<&str> {
    match success {
        Some(false) => Some(truth_failure.unwrap_or(SAFETY_STOP)),
        _ => None,
    }
}

/// The failure of a stairs run that ground truth passed but the driver stopped.
pub const SAFETY_STOP: &str = "safety_stop";

/// Every failure reason a stairs run can have, with its words for the readable summaries.
pub const STAIRS_FAILURES: [(&str, &str); 7] = [
    ("never_stood", "never stood up"),
    ("fell_on_climb", "fell on the climb"),
    (
        "fell_after_climb",
        "fell after the climb (top landing, descent, exit)",
    ),
    ("trunk_contact", "trunk touched the world"),
    ("tilt_over_limit", "crossed but tilted past 0.6 rad"),
    ("not_across", "stood but did not get across in time"),
    (SAFETY_STOP, "safety stop of the driver"),
];

/// The words for a failure reason (the reason itself if it is not known here).
pub fn failure_words(reason: &str) -> &str {
    STAIRS_FAILURES
        .iter()
        .find(|(k, _)| *k == reason)
        .map_or(reason, |(_, w)| w)
}

/// A stairs run's verdict: the sim's ground-truth part (`success_from_truth`: every step, the
/// exit, no fall, no trunk contact, tilt <= 0.6 rad; null on other worlds) and no safety stop.
/// Null-safe: a truth failure fails whatever the driver said; a truth success with unknown
/// safety stops (no driver heartbeat) is unknown (null), not a success.
pub fn stairs_success(truth_ok: Option<bool>, safety_stops: Option<u64>) -> Option<bool> {
    match (truth_ok?, safety_stops) {
        (false, _) => Some(false),
        (true, Some(n)) => Some(n == 0),
        (true, None) => None,
    }
}

/// The run's figures from the services' counters (every instance of each, summed); a figure
/// whose service never sent a heartbeat is null, not 0.
fn counter_figures(
    lockstep: bool,
    driver: Option<Counters>,
    planner: Option<Counters>,
    mpc: Option<Counters>,
    sim: Option<Counters>,
) -> Vec<(&'static str, Value)> {
    use shm_types::counters::{driver as d, mpc as m, planner as p, sim as s};
    let get = |c: Option<Counters>, i: usize| c.map(|c| c[i]);
    let sum = |xs: &[Option<u64>]| -> Option<u64> { xs.iter().copied().sum() };
    let over_budget = get(driver, d::CHAIN_OVER_BUDGET_TICKS);
    let missed = get(driver, d::MISSED_COMMANDS);
    // Lockstep waits for every stage, so nothing is late by the wall clock: its deadline figure
    // is the chain's compute against the budget; its liveness waits that expired are stalls.
    let (deadline_misses, stalls) = if lockstep {
        (over_budget, sum(&[missed, get(sim, s::LOCKSTEP_TIMEOUTS)]))
    } else {
        (missed, None)
    };
    let stops = [
        ("damp_stale_command", d::SAFETY_DAMP_STALE_ENTRIES),
        ("damp_unhealthy_leg", d::SAFETY_DAMP_UNHEALTHY_ENTRIES),
        ("damp_request", d::SAFETY_DAMP_REQUEST_ENTRIES),
        ("passive_request", d::SAFETY_PASSIVE_REQUEST_ENTRIES),
    ];
    let by_cause: Map<String, Value> = stops
        .iter()
        .map(|(k, i)| ((*k).to_owned(), json!(get(driver, *i))))
        .collect();
    let stop_total = sum(&stops.map(|(_, i)| get(driver, i)));
    vec![
        ("deadline_misses", json!(deadline_misses)),
        ("lockstep_stalls", json!(stalls)),
        ("missed_commands", json!(missed)),
        ("chain_over_budget_ticks", json!(over_budget)),
        (
            "chain_compute_max_us",
            json!(get(driver, d::CHAIN_COMPUTE_MAX_US)),
        ),
        ("safety_stops", json!(stop_total)),
        ("safety_stops_by_cause", Value::Object(by_cause)),
        ("safety_holds", json!(get(driver, d::SAFETY_HOLD_ENTRIES))),
        (
            "mpc_fallback_ticks",
            json!(get(planner, p::MPC_FALLBACK_TICKS)),
        ),
        (
            "mpc_lockstep_misses",
            json!(get(planner, p::MPC_LOCKSTEP_MISSES)),
        ),
        ("mpc_requests", json!(get(planner, p::MPC_REQUESTS))),
        ("mpc_solves", json!(get(mpc, m::SOLVES))),
        ("mpc_unusable", json!(get(mpc, m::UNUSABLE))),
        (
            "planner_invalid_input_ticks",
            json!(get(planner, p::INVALID_INPUT_TICKS)),
        ),
        (
            "rejected_operator_commands",
            json!(get(planner, p::REJECTED_OPERATOR_COMMANDS)),
        ),
        (
            "driver_rejected_frames",
            json!(get(driver, d::REJECTED_FRAMES)),
        ),
    ]
}

type Counters = [u64; shm_types::HEARTBEAT_COUNTERS];

/// The human-readable form of a summary.
pub fn print_readable(j: &Value) {
    let f = |k: &str| j.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let u = |k: &str| j.get(k).and_then(Value::as_u64).unwrap_or(0);
    // A figure with no data says so instead of printing a zero.
    let num = |k: &str, fmt: &dyn Fn(f64) -> String| {
        j.get(k)
            .and_then(Value::as_f64)
            .map_or_else(|| "no data".to_owned(), fmt)
    };
    let count = |k: &str| {
        j.get(k)
            .and_then(Value::as_u64)
            .map_or_else(|| "no data".to_owned(), |v| v.to_string())
    };
    let stand = j.get("stand_time_s").and_then(Value::as_f64);
    println!(
        "stairdog sim: {} world, seed {}, {} clock, mode {}",
        j["scenario"].as_str().unwrap_or("?"),
        u("seed"),
        j["clock"].as_str().unwrap_or("?"),
        j["mode"].as_str().unwrap_or("?")
    );
    println!(
        "  ran {:.2} s of sim time ({} ticks) in {:.2} s wall ({:.1}x real time{})",
        f("sim_time_s"),
        u("ticks"),
        f("wall_time_s"),
        f("sim_time_s") / f("wall_time_s"),
        match (
            j.get("lockstep_cpu").and_then(Value::as_u64),
            j["clock"].as_str()
        ) {
            (Some(c), _) => format!(", the stack on CPU {c}"),
            // Every CPU held by other lockstep runs, or `lockstep_one_cpu = false`.
            (None, Some("lockstep")) => ", the stack not pinned to one CPU".to_owned(),
            (None, _) => String::new(),
        }
    );
    let refused = j.get("cpu_latency_refused").and_then(Value::as_str);
    if let Some(words) = crate::cpu_latency::describe(
        j.get("cpu_latency_limit_us").and_then(Value::as_u64),
        refused.is_some(),
    ) {
        match refused {
            Some(why) => println!("  {words}: {why}"),
            None => println!("  {words} for the run"),
        }
    }
    match stand {
        Some(t) => {
            println!("  stood up at t = {t:.2} s (trunk 0.25 +- 0.02 m above the ground for 0.5 s)")
        }
        None => println!("  never reached a stable 0.25 +- 0.02 m stand"),
    }
    println!(
        "  final trunk height {:.3} m above the ground ({:.3} m world z), roll {:+.3} rad, pitch {:+.3} rad, yaw {:+.3} rad",
        f("final_height_above_ground_m"),
        f("final_height_m"),
        f("final_roll_rad"),
        f("final_pitch_rad"),
        f("final_yaw_rad")
    );
    println!(
        "  foot force sum {:.1} N vs weight m g {:.1} N ({:+.1} %)",
        f("foot_force_sum_n"),
        f("weight_n"),
        100.0 * (f("foot_force_sum_n") / f("weight_n") - 1.0)
    );
    if j.get("mean_vx_m_s").and_then(Value::as_f64).is_some() {
        println!(
            "  after t = {:.1} s: mean vx {} m/s, vy {} m/s, wz {} rad/s; distance {} m; heading drift {} deg",
            f("metrics_after_s"),
            num("mean_vx_m_s", &|v| format!("{v:+.3}")),
            num("mean_vy_m_s", &|v| format!("{v:+.3}")),
            num("mean_wz_rad_s", &|v| format!("{v:+.3}")),
            num("distance_m", &|v| format!("{v:.2}")),
            num("heading_drift_deg", &|v| format!("{v:+.1}")),
        );
    } else {
        println!(
            "  walking figures (speed, distance, drift after t = {:.1} s): no data, the run ended first",
            f("metrics_after_s")
        );
    }
    if stand.is_some() {
        // The summary stops these at the first fall (sim record.rs).
        let window = if j["fell"].as_bool() == Some(true) {
            "from the stand-up to the fall"
        } else {
            "since the stand-up"
        };
        println!(
            "  {window}: max |roll| {} rad, |pitch| {} rad{}; trunk contacts {}, shin contacts {}, thigh contacts {}",
            num("max_abs_roll_rad", &|v| format!("{v:.3}")),
            num("max_abs_pitch_rad", &|v| format!("{v:.3}")),
            pitch_where(j),
            count("trunk_contacts"),
            count("shin_contacts"),
            count("thigh_contacts"),
        );
    } else {
        println!("  tilt, falls and body contacts since the stand-up: no data, it never stood");
    }
    let fell = match (j["fell"].as_bool(), j["fell_at_s"].as_f64()) {
        (Some(true), Some(t)) => format!(
            "yes, at t = {t:.2} s ({})",
            j["fall_cause"]
                .as_str()
                .unwrap_or("cause unknown")
                .replace('_', " ")
        ),
        (Some(true), None) => "yes".to_owned(),
        _ => "no".to_owned(),
    };
    let deadline = if j["clock"].as_str() == Some("lockstep") {
        format!(
            "chain compute over budget {} ticks (max {} us), lockstep stalls {}",
            count("deadline_misses"),
            count("chain_compute_max_us"),
            count("lockstep_stalls")
        )
    } else {
        format!(
            "deadline misses {} (chain compute over budget {} ticks)",
            count("deadline_misses"),
            count("chain_over_budget_ticks")
        )
    };
    println!(
        "  fell: {fell}; {deadline}; safety stops {}, holds {}",
        count("safety_stops"),
        count("safety_holds")
    );
    if let Some(stages) = j["deadline"]["misses_by_stage"].as_object() {
        let parts: Vec<String> = stages
            .iter()
            .map(|(name, m)| {
                format!(
                    "{name} {} late / {} missing",
                    m["late"].as_u64().unwrap_or(0),
                    m["missing"].as_u64().unwrap_or(0)
                )
            })
            .collect();
        println!("  late ticks by stage (headers): {}", parts.join(", "));
    }
    println!(
        "  MPC solves {} (fallback ticks {}); frames rejected {}; bad commands to motors {}; restarts {}",
        count("mpc_solves"),
        count("mpc_fallback_ticks"),
        count("driver_rejected_frames"),
        count("bad_commands_to_motors"),
        u("restarts")
    );
    if j["scenario"].as_str() == Some("stairs") {
        print_stairs(j, &count, &num);
    }
    if let Some(m) = j["services_without_heartbeat"].as_array()
        && !m.is_empty()
    {
        println!("  no heartbeat ever from: {m:?}");
    }
    if let Some(dir) = j["out_dir"].as_str() {
        println!("  run folder: {dir}");
    }
    if let Some(r) = j.get("recording") {
        let ch = r["channels"].as_array().map_or(&[][..], Vec::as_slice);
        let sum = |k: &str| ch.iter().filter_map(|c| c[k].as_u64()).sum::<u64>();
        println!(
            "  recorded {} messages on {} topics (lost {}), {} CAN frames; recorder CPU {:.2} s",
            sum("messages"),
            ch.len(),
            sum("lost"),
            r["can_frames"].as_u64().unwrap_or(0),
            r["cpu_s"].as_f64().unwrap_or(f64::NAN)
        );
    }
    if let Some(p) = j["pictures"].as_array() {
        let names: Vec<&str> = p
            .iter()
            .filter_map(Value::as_str)
            .map(|s| s.rsplit('/').next().unwrap_or(s))
            .collect();
        println!("  pictures there: {}", names.join(", "));
    }
}

/// Where the largest |pitch| happened: " (nose-up at 9.17 s, trunk x 1.53 m)", or "".
fn pitch_where(j: &Value) -> String {
    match (
        j["max_abs_pitch_nose_up"].as_bool(),
        j["max_abs_pitch_at_s"].as_f64(),
        j["max_abs_pitch_x_m"].as_f64(),
    ) {
        (Some(up), Some(t), Some(x)) => format!(
            " ({} at {t:.2} s, trunk x {x:.2} m)",
            if up { "nose-up" } else { "nose-down" }
        ),
        _ => String::new(),
    }
}

/// Formats a summary figure, or "no data".
type FigureFmt<'a> = &'a dyn Fn(&str, &dyn Fn(f64) -> String) -> String;

/// The stairs lines of the readable summary: the verdict first, then what the gait did.
fn print_stairs(j: &Value, count: &dyn Fn(&str) -> String, num: FigureFmt<'_>) {
    let verdict = match j["success"].as_bool() {
        Some(true) => "SUCCESS".to_owned(),
        Some(false) => format!(
            "FAILED ({})",
            j["failure"]
                .as_str()
                .map_or("reason unknown", failure_words)
        ),
        None => "unknown (no data)".to_owned(),
    };
    let w = &j["world"];
    let n_up = w["rise_up_m"].as_array().map_or(0, Vec::len);
    let n_down = w["drop_down_m"].as_array().map_or(0, Vec::len);
    println!(
        "  stairs: {verdict}: {} of {n_up} steps up, {} of {n_down} down, exit reached {}; mean speed over the flight {} m/s",
        count("steps_up"),
        count("steps_down"),
        match j["reached_exit"].as_bool() {
            Some(true) => "yes",
            Some(false) => "no",
            None => "no data",
        },
        num("mean_speed_flight_m_s", &|v| format!("{v:.3}")),
    );
    println!(
        "  stair gait: parameter-set changes {}, blocked swings {}, late reaches {}, lost ground {}; touchdowns early {}, late {}",
        count("stair_set_changes"),
        count("blocked_swings"),
        count("late_reaches"),
        count("lost_ground"),
        count("early_touchdowns"),
        count("late_touchdowns"),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stairs_verdict_is_null_safe() {
        assert_eq!(stairs_success(Some(true), Some(0)), Some(true));
        assert_eq!(stairs_success(Some(true), Some(2)), Some(false));
        assert_eq!(stairs_success(Some(false), None), Some(false));
        assert_eq!(stairs_success(Some(true), None), None, "driver unknown");
        assert_eq!(stairs_success(None, Some(0)), None, "not a stairs world");
        assert_eq!(
            stairs_failure(Some("fell_on_climb"), Some(false)),
            Some("fell_on_climb")
        );
        assert_eq!(
            stairs_failure(None, Some(false)),
            Some(SAFETY_STOP),
            "truth passed it"
        );
        assert_eq!(stairs_failure(None, Some(true)), None);
        assert_eq!(stairs_failure(None, None), None, "unknown, not a failure");
    }

    #[cfg(feature = "single-process")]
    #[test]
    fn every_failure_of_ground_truth_has_words() {
        for f in sim::stairs_score::StairsFailure::ALL {
            let key = serde_json::to_value(f).expect("serialises");
            let key = key.as_str().expect("a string");
            assert_ne!(failure_words(key), key, "{key} has no words");
        }
    }
}
