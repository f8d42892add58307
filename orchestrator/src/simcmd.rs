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
    /// Operator mode: stand or walk (walk starts once standing).
    #[arg(long, default_value = "stand", value_parser = ["passive", "stand", "walk"])]
    pub mode: String,
    /// Walking gait.
    #[arg(long, default_value = "trot", value_parser = ["trot", "slow_trot"])]
    pub gait: String,
    /// Forward speed (m/s, body frame).
    #[arg(long, default_value_t = 0.0)]
    pub vx: f64,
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
    /// iceoryx2 prefix of the run (default: a fresh unique one).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Show every service's log lines (default: warnings and errors only).
    #[arg(long)]
    pub verbose: bool,
    /// Have the simulator also write estimates.csv (the estimators' output per tick) into --out.
    #[arg(long)]
    pub record_estimates: bool,
}

/// Runs one simulation; returns the summary JSON object.
pub fn run(a: &SimArgs, shutdown: Arc<AtomicBool>) -> Result<Value> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 3600.0) {
        bail!("--duration {}: must be in (0, 3600] s", a.duration);
    }
    let mut d = Deployment::load(&a.config)?;
    d.run.clock = a.clock;
    d.operator.mode = a.mode.clone();
    d.operator.gait = a.gait.clone();
    d.operator.vx_m_s = a.vx;
    d.operator.vy_m_s = a.vy;
    d.operator.wz_rad_s = a.wz;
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
    let t0 = Instant::now();
    let mut sup = Supervisor::new(d, prefix, shutdown, !a.verbose)?;
    sup.add_args(ServiceId::Sim, &sim_args);
    if let Err(e) = sup.start_all() {
        let _ = sup.finish();
        return Err(e);
    }
    let end = sup.supervise(Some(ServiceId::Sim));
    sup.stop_all();
    let wall = t0.elapsed().as_secs_f64();
    let counters = |id: ServiceId| sup.heartbeat_of(id).map(|h| h.counters).unwrap_or_default();
    let driver = counters(ServiceId::CanDriver);
    let planner = counters(ServiceId::GaitPlanner);
    let mpc = counters(ServiceId::MpcSolver);
    let restarts: u32 = sup.services.iter().map(|m| m.total_restarts).sum();
    let _ = sup.finish();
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
    let lockstep_timeouts = j
        .get("lockstep_timeouts")
        .and_then(Value::as_u64)
        .unwrap_or(0);
    j.insert("mode".into(), json!(a.mode));
    j.insert("wall_time_s".into(), json!(wall));
    // Driver ticks whose command did not arrive in time, plus simulator ticks that timed out.
    j.insert(
        "deadline_misses".into(),
        json!(driver[0] + lockstep_timeouts),
    );
    j.insert("mpc_fallback_ticks".into(), json!(planner[0]));
    j.insert("mpc_lockstep_misses".into(), json!(planner[4]));
    j.insert("mpc_solves".into(), json!(mpc[0]));
    j.insert("mpc_unusable".into(), json!(mpc[1]));
    j.insert("planner_invalid_input_ticks".into(), json!(planner[1]));
    j.insert("driver_rejected_frames".into(), json!(driver[1]));
    j.insert("safety_stops".into(), json!(0));
    j.insert("restarts".into(), json!(restarts));
    Ok(Value::Object(j))
}

/// The human-readable form of a summary.
pub fn print_readable(j: &Value) {
    let f = |k: &str| j.get(k).and_then(Value::as_f64).unwrap_or(f64::NAN);
    let u = |k: &str| j.get(k).and_then(Value::as_u64).unwrap_or(0);
    let stand = j.get("stand_time_s").and_then(Value::as_f64);
    println!(
        "stairdog sim: {} world, seed {}, {} clock, mode {}",
        j["scenario"].as_str().unwrap_or("?"),
        u("seed"),
        j["clock"].as_str().unwrap_or("?"),
        j["mode"].as_str().unwrap_or("?")
    );
    println!(
        "  ran {:.2} s of sim time ({} ticks) in {:.2} s wall ({:.1}x real time)",
        f("sim_time_s"),
        u("ticks"),
        f("wall_time_s"),
        f("sim_time_s") / f("wall_time_s")
    );
    match stand {
        Some(t) => println!("  stood up at t = {t:.2} s (trunk within 0.25 +- 0.02 m for 0.5 s)"),
        None => println!("  never reached a stable 0.25 +- 0.02 m stand"),
    }
    println!(
        "  final trunk height {:.3} m, roll {:+.3} rad, pitch {:+.3} rad, yaw {:+.3} rad",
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
    println!(
        "  after t = {:.1} s: mean vx {:+.3} m/s, vy {:+.3} m/s, wz {:+.3} rad/s; distance {:.2} m; heading drift {:+.1} deg; max |roll| {:.3}, |pitch| {:.3} rad",
        f("metrics_after_s"),
        f("mean_vx_m_s"),
        f("mean_vy_m_s"),
        f("mean_wz_rad_s"),
        f("distance_m"),
        f("heading_drift_deg"),
        f("max_abs_roll_rad"),
        f("max_abs_pitch_rad")
    );
    println!(
        "  fell: {}; deadline misses {}; MPC solves {} (fallback ticks {}); frames rejected {}; restarts {}",
        j["fell"].as_bool().unwrap_or(false),
        u("deadline_misses"),
        u("mpc_solves"),
        u("mpc_fallback_ticks"),
        u("driver_rejected_frames"),
        u("restarts")
    );
}
