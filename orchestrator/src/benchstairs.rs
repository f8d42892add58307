//! `stairdog bench-stairs`: one stair flight over many seeds. Each seed is a full lockstep
//! `stairdog sim` run (its own --out folder and iceoryx2 prefix) of a world randomised by that
//! seed (start offset, yaw, rises, friction, sensor noise: `services/sim/src/stairs.rs`); the
//! verdict per run is the summary's `success` (`sim::stairs_score`, plus no safety stop).
//! Runs go in parallel threads, each supervising its own stack.

use crate::simcmd::{self, SimArgs};
use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// The sim's stairs world (services/sim/src/main.rs): first riser and default top landing.
const STAIRS_START_X_M: f64 = 0.8;
const STAIRS_LANDING_M: f64 = 1.0;
/// The exit counts once the trunk is this far past the last edge (`sim::stairs_score`).
const EXIT_CLEAR_M: f64 = 0.3;
/// Lying to standing before the walk starts.
const STAND_UP_S: f64 = 2.3;
/// Margin on the walking time: the flight slows a trot down (today's flat trot averages about
/// half the commanded speed over a 0.08 m flight and can stall at a riser for seconds).
const WALK_TIME_FACTOR: f64 = 2.0;
const EXTRA_S: f64 = 2.0;

#[derive(Debug, Clone, clap::Args)]
pub struct BenchStairsArgs {
    /// Stair rise (m); each seed jitters every step by +-0.01 m.
    #[arg(long)]
    pub rise: f64,
    /// Stair run / tread depth (m).
    #[arg(long, default_value_t = 0.30)]
    pub run: f64,
    /// Number of steps of the flight.
    #[arg(long, default_value_t = 5)]
    pub steps: u32,
    /// Up the flight, across a 1 m landing and down the same number of steps to a flat exit.
    #[arg(long)]
    pub down: bool,
    /// Number of seeds (runs).
    #[arg(long, default_value_t = 4)]
    pub seeds: u64,
    /// First seed; runs seeds S..S+K-1.
    #[arg(long, default_value_t = 0)]
    pub first_seed: u64,
    /// With --down: length of the top landing between the flights (m).
    #[arg(long, default_value_t = STAIRS_LANDING_M)]
    pub landing: f64,
    /// Runs in parallel (each a whole stack of six processes).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Forward speed (m/s, body frame).
    #[arg(long, default_value_t = 0.3)]
    pub vx: f64,
    /// Operator mode: `stairs` (the blind stair gait, deciding up / down / flat itself),
    /// `stairs_up` / `stairs_down` (one parameter set forced) or `walk` (the flat trot, as a
    /// baseline).
    #[arg(long, default_value = "stairs", value_parser = ["passive", "stand", "walk", "stairs", "stairs_up", "stairs_down"])]
    pub mode: String,
    /// Walking gait.
    #[arg(long, default_value = "trot", value_parser = ["trot", "slow_trot"])]
    pub gait: String,
    /// Ground friction for every seed (default: drawn per seed in [0.6, 1.0]).
    #[arg(long)]
    pub friction: Option<f64>,
    /// Sim time per run (s). Default: the 2.3 s stand-up, 2 x the time to walk from the start to
    /// the exit at --vx, + 2 s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Folder for the runs (seed_<S>/ inside it; default: a fresh folder under /tmp).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Deployment file to start each run from.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/config/sim.toml"))]
    pub config: PathBuf,
    /// Show every service's log lines.
    #[arg(long)]
    pub verbose: bool,
}

/// Sim time long enough to walk from the start to the exit at `vx_m_s` (see the constants).
pub fn default_duration_s(run_m: f64, steps: u32, down: bool, vx_m_s: f64, landing_m: f64) -> f64 {
    let n = f64::from(steps);
    let last_edge = if down {
        STAIRS_START_X_M + n * run_m + landing_m + (n - 1.0) * run_m
    } else {
        STAIRS_START_X_M + (n - 1.0) * run_m
    };
    // The start is drawn within +-0.1 m of x = 0.
    let distance_m = last_edge + EXIT_CLEAR_M + 0.1;
    let walk_s = distance_m / vx_m_s.abs().max(0.05);
    // Up to a whole 0.1 s: the table's "38.1 s per run" is then the exact duration, and a seed
    // re-run by hand with `stairdog sim --duration 38.1` is the same run.
    let s = (STAND_UP_S + WALK_TIME_FACTOR * walk_s + EXTRA_S).min(3600.0);
    (s * 10.0).ceil() / 10.0
}

fn sim_args(
    a: &BenchStairsArgs,
    seed: u64,
    duration_s: f64,
    dir: &std::path::Path,
) -> Result<SimArgs> {
    let mut f: Vec<String> = vec!["--world".into(), "stairs".into()];
    let mut kv = |k: &str, v: String| {
        f.push(k.into());
        f.push(v);
    };
    kv("--rise", a.rise.to_string());
    kv("--run", a.run.to_string());
    kv("--steps", a.steps.to_string());
    kv("--landing", a.landing.to_string());
    kv("--seed", seed.to_string());
    kv("--duration", duration_s.to_string());
    kv("--mode", a.mode.clone());
    kv("--gait", a.gait.clone());
    kv("--vx", a.vx.to_string());
    kv("--out", dir.display().to_string());
    kv("--config", a.config.display().to_string());
    // Unique per run even when two threads start in the same nanosecond.
    let p = crate::supervisor::new_prefix();
    kv("--prefix", format!("{}{seed}_", p.trim_end_matches('_')));
    if let Some(mu) = a.friction {
        kv("--friction", mu.to_string());
    }
    if a.down {
        f.push("--down".into());
    }
    if a.verbose {
        f.push("--verbose".into());
    }
    SimArgs::from_flags(&f)
}

/// Runs every seed; prints progress on stderr and the table or JSON on stdout.
pub fn run(a: &BenchStairsArgs, shutdown: Arc<AtomicBool>) -> Result<()> {
    if a.seeds == 0 || a.jobs == 0 {
        bail!("--seeds and --jobs must be at least 1");
    }
    let duration_s = a
        .duration
        .unwrap_or_else(|| default_duration_s(a.run, a.steps, a.down, a.vx, a.landing));
    let base = a.out.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!(
            "stairdog-bench-stairs-{}",
            crate::supervisor::new_prefix().trim_end_matches('_')
        ))
    });
    let seeds: Vec<u64> = (a.first_seed..a.first_seed + a.seeds).collect();
    eprintln!(
        "[bench-stairs] rise {} m, run {} m, {} steps{}, mode {} at {} m/s, {:.1} s per run, {} seeds in {} jobs -> {}",
        a.rise,
        a.run,
        a.steps,
        if a.down { " up and down" } else { " up" },
        a.mode,
        a.vx,
        duration_s,
        seeds.len(),
        a.jobs,
        base.display()
    );
    let next = AtomicUsize::new(0);
    // The bench fails on any run's error (a bad configuration fails every seed the same way):
    // no new seed starts after the first failure.
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<(u64, Result<Value>)>> = Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..a.jobs.min(seeds.len()) {
            sc.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&seed) = seeds.get(i) else { break };
                    if shutdown.load(Ordering::SeqCst) || failed.load(Ordering::SeqCst) {
                        break;
                    }
                    let dir = base.join(format!("seed_{seed}"));
                    let r = sim_args(a, seed, duration_s, &dir)
                        .and_then(|s| simcmd::run(&s, shutdown.clone()));
                    match &r {
                        Ok(j) => eprintln!("[bench-stairs] seed {seed}: {}", brief(j)),
                        Err(e) => {
                            failed.store(true, Ordering::SeqCst);
                            eprintln!("[bench-stairs] seed {seed}: run failed: {e:#}");
                        }
                    }
                    if let Ok(mut v) = results.lock() {
                        v.push((seed, r));
                    }
                }
            });
        }
    });
    if shutdown.load(Ordering::SeqCst) {
        bail!("interrupted");
    }
    let mut results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a run thread panicked"))?;
    results.sort_by_key(|(s, _)| *s);
    let mut ok = Vec::with_capacity(results.len());
    for (seed, r) in results {
        ok.push(r.with_context(|| format!("seed {seed}"))?);
    }
    let report = aggregate(a, duration_s, &ok);
    if a.json {
        println!("{report}");
    } else {
        print_table(&report);
    }
    Ok(())
}

/// One line per finished seed, for the progress on stderr.
fn brief(j: &Value) -> String {
    format!(
        "success {}{}, steps up {} down {}, fell {}, speed {}",
        show(&j["success"]),
        j["failure"].as_str().map_or(String::new(), |f| format!(
            " ({})",
            simcmd::failure_words(f)
        )),
        show(&j["steps_up"]),
        show(&j["steps_down"]),
        show(&j["fell"]),
        num(&j["mean_speed_flight_m_s"], 3)
    )
}

/// The benchmark object: counts over the runs and the per-seed summaries.
pub fn aggregate(a: &BenchStairsArgs, duration_s: f64, results: &[Value]) -> Value {
    let runs = results.len();
    let successes = results
        .iter()
        .filter(|j| j["success"].as_bool() == Some(true))
        .count();
    let unknown = results.iter().filter(|j| j["success"].is_null()).count();
    let falls = results
        .iter()
        .filter(|j| j["fell"].as_bool() == Some(true))
        .count();
    let speeds: Vec<f64> = results
        .iter()
        .filter_map(|j| j["mean_speed_flight_m_s"].as_f64())
        .collect();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    // Every known reason, 0 included (a stable schema); an unknown one is counted under its name.
    let mut failures: serde_json::Map<String, Value> = simcmd::STAIRS_FAILURES
        .iter()
        .map(|(k, _)| ((*k).to_owned(), json!(0)))
        .collect();
    for f in results.iter().filter_map(|j| j["failure"].as_str()) {
        let n = failures.get(f).and_then(Value::as_u64).unwrap_or(0);
        failures.insert(f.to_owned(), json!(n + 1));
    }
    json!({
        "rise_m": a.rise,
        "run_m": a.run,
        "steps": a.steps,
        "down": a.down,
        "mode": a.mode,
        "vx_m_s": a.vx,
        "duration_s": duration_s,
        "first_seed": a.first_seed,
        "runs": runs,
        "successes": successes,
        "success_unknown": unknown,
        "success_rate": (runs > 0).then(|| successes as f64 / runs as f64),
        "falls": falls,
        // Why the runs that failed failed (simcmd::STAIRS_FAILURES: the first rule broken).
        "failures": failures,
        // Over the runs that reached the exit (the others have no flight speed).
        "mean_speed_m_s": mean(&speeds),
        "runs_with_speed": speeds.len(),
        "results": results,
    })
}

fn show(v: &Value) -> String {
    match v {
        Value::Null => "-".into(),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        other => other.to_string(),
    }
}

fn num(v: &Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// The readable table and summary line.
pub fn print_table(r: &Value) {
    println!(
        "bench-stairs: rise {} m, run {} m, {} steps{}, mode {} at {} m/s, {:.1} s per run",
        r["rise_m"],
        r["run_m"],
        r["steps"],
        if r["down"].as_bool() == Some(true) {
            " up + down"
        } else {
            " up"
        },
        r["mode"].as_str().unwrap_or("?"),
        r["vx_m_s"],
        r["duration_s"].as_f64().unwrap_or(f64::NAN)
    );
    println!(
        "{:>5} {:>7} {:>16} {:>5} {:>5} {:>5} {:>5} {:>6} {:>5} {:>8} {:>9} {:>8} {:>6} {:>5}",
        "seed",
        "success",
        "failure",
        "up",
        "down",
        "exit",
        "fell",
        "trunk",
        "shin",
        "roll_rad",
        "pitch_rad",
        "speed",
        "final_x",
        "stops"
    );
    for j in r["results"].as_array().into_iter().flatten() {
        println!(
            "{:>5} {:>7} {:>16} {:>5} {:>5} {:>5} {:>5} {:>6} {:>5} {:>8} {:>9} {:>8} {:>6} {:>5}",
            show(&j["seed"]),
            show(&j["success"]),
            j["failure"].as_str().unwrap_or("-"),
            show(&j["steps_up"]),
            show(&j["steps_down"]),
            show(&j["reached_exit"]),
            show(&j["fell"]),
            show(&j["trunk_contacts"]),
            show(&j["shin_contacts"]),
            num(&j["max_abs_roll_rad"], 3),
            num(&j["max_abs_pitch_rad"], 3),
            num(&j["mean_speed_flight_m_s"], 3),
            num(&j["final_x_m"], 2),
            show(&j["safety_stops"]),
        );
    }
    println!(
        "summary: {}/{} succeeded (rate {}), {} fell, mean flight speed {} m/s over {} runs that reached the exit",
        show(&r["successes"]),
        show(&r["runs"]),
        num(&r["success_rate"], 2),
        show(&r["falls"]),
        num(&r["mean_speed_m_s"], 3),
        show(&r["runs_with_speed"]),
    );
    let why: Vec<String> = simcmd::STAIRS_FAILURES
        .iter()
        .filter_map(|(k, words)| {
            let n = r["failures"][*k].as_u64().filter(|&n| n > 0)?;
            Some(format!("{words} {n}"))
        })
        .collect();
    if !why.is_empty() {
        println!("failures: {}", why.join("; "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_are_tallied_by_reason_with_every_known_reason_present() {
        let a = BenchStairsArgs {
            rise: 0.12,
            run: 0.26,
            steps: 6,
            down: true,
            seeds: 4,
            first_seed: 0,
            landing: 1.0,
            jobs: 1,
            vx: 0.3,
            mode: "stairs".into(),
            gait: "trot".into(),
            friction: None,
            duration: None,
            out: None,
            json: true,
            config: PathBuf::from("unused.toml"),
            verbose: false,
        };
        let run = |success: bool, failure: Option<&str>| {
            let fell = failure == Some("fell_on_climb");
            json!({ "success": success, "failure": failure, "fell": fell })
        };
        let r = aggregate(
            &a,
            38.0,
            &[
                run(true, None),
                run(false, Some("fell_on_climb")),
                run(false, Some("fell_on_climb")),
                run(false, Some("tilt_over_limit")),
            ],
        );
        assert_eq!(r["successes"], 1);
        assert_eq!(r["falls"], 2);
        assert_eq!(r["failures"]["fell_on_climb"], 2);
        assert_eq!(r["failures"]["tilt_over_limit"], 1);
        assert_eq!(r["failures"]["safety_stop"], 0);
        let listed: u64 = r["failures"]
            .as_object()
            .expect("an object")
            .values()
            .filter_map(Value::as_u64)
            .sum();
        assert_eq!(listed, 3, "every failed run once");
        assert_eq!(
            r["failures"].as_object().map(|m| m.len()),
            Some(simcmd::STAIRS_FAILURES.len())
        );
    }

    #[test]
    fn the_default_duration_covers_the_flight() {
        // 5 steps of 0.30 m up: last riser at 2.0 m, exit at 2.3 m, + 0.1 m start offset.
        let d = default_duration_s(0.30, 5, false, 0.3, 1.0);
        assert!((d - (2.3 + 2.0 * 2.4 / 0.3 + 2.0)).abs() < 1e-9, "{d}");
        // Rounded up to a whole 0.1 s, so that the printed figure is the duration: the 0.12 m
        // flight up and down needs 38.034 s and gets 38.1 s.
        let flight = default_duration_s(0.26, 6, true, 0.3, 1.0);
        assert_eq!(format!("{flight}"), "38.1");
        assert_eq!(Ok(flight), format!("{flight:.1}").parse::<f64>());
        assert!(default_duration_s(0.30, 5, true, 0.3, 1.0) > d + 10.0);
    }
}
