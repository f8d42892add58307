//! The profile's report: `report.json` (and `--json`'s stdout) and the terminal table.

use super::deadline::DeadlineStats;
use super::observer::Observed;
use super::probe::Floor;
use super::ticks::{CHAIN_STAGES, Cause, STAGES};
use sd_runtime::percentile::Percentiles;
use serde_json::{Map, Value, json};

/// ns recorded, us reported.
const NS_PER_US: f64 = 1e3;

/// The control stack's services, in chain order, then the MPC (their CPU and compute are the
/// stack's; the simulator's are reported beside, not in the sums).
const STACK: [&str; 5] = [
    "can_driver",
    "contact_terrain",
    "estimator",
    "gait_planner",
    "mpc_solver",
];

fn us(p: &Percentiles, q: f64) -> Value {
    json!(p.quantile(q).map(|v| v as f64 / NS_PER_US))
}

/// p50, p90, p99, p99.9, max (us) and the count of one distribution.
fn dist(p: &Percentiles) -> Value {
    json!({
        "p50": us(p, 0.5),
        "p90": us(p, 0.9),
        "p99": us(p, 0.99),
        "p999": us(p, 0.999),
        "max": json!(p.max().map(|v| v as f64 / NS_PER_US)),
        "count": p.count(),
    })
}

fn cause_name(c: Option<Cause>) -> Value {
    match c {
        Some(Cause::Late(s)) => json!(format!("{} late", s.name())),
        Some(Cause::Missing(s)) => json!(format!("{} missing", s.name())),
        Some(Cause::Unobserved(s)) => json!(format!("{} not observed", s.name())),
        None => Value::Null,
    }
}

pub(crate) fn deadline_json(d: &DeadlineStats) -> Value {
    let by_stage: Map<String, Value> = d
        .misses_by_stage()
        .map(|(name, late, missing, unobserved)| {
            (
                name.to_owned(),
                json!({"late": late, "missing": missing, "not_observed": unobserved}),
            )
        })
        .collect();
    let worst: Vec<Value> = d
        .worst
        .iter()
        .map(|w| {
            let stages: Map<String, Value> = STAGES
                .iter()
                .zip(w.figures.stage_ns)
                .map(|(s, ns)| (s.name().to_owned(), json!(ns.map(|v| v as f64 / NS_PER_US))))
                .collect();
            json!({
                "tick": w.figures.tick,
                "cause": cause_name(w.cause),
                "e2e_us": w.figures.e2e_ns.map(|v| v as f64 / NS_PER_US),
                "stages_us": stages,
            })
        })
        .collect();
    json!({
        "misses_by_stage": by_stage,
        "rolling_window_ticks": super::deadline::WINDOW_TICKS,
        "rolling_miss_rate_last": d.rolling_miss_rate(),
        "rolling_miss_rate_max": f64::from(d.max_window_misses) / super::deadline::WINDOW_TICKS as f64,
        "worst_ticks": worst,
    })
}

/// Each stage's distribution, end to end, MPC request -> solution.
fn stages_json(o: &Observed) -> Map<String, Value> {
    let d = &o.deadline;
    let mut stages: Map<String, Value> = STAGES
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name().to_owned(), dist(&d.stages[i])))
        .collect();
    stages.insert("e2e".into(), dist(&d.e2e));
    stages.insert("mpc_request_to_solution".into(), dist(&o.mpc_latency));
    stages
}

/// Adds the single-process pipeline's figures (`single_process`) and the process run's e2e p50
/// over the single process's (`multi_over_single_e2e_p50`: what isolation costs) to a report.
pub fn add_single_process(r: &mut Value, single: &Observed, cpu_latency_limit_us: Option<u32>) {
    let d = &single.deadline;
    let p50 = d.e2e.quantile(0.5).map(|v| v as f64 / NS_PER_US);
    let cpu = single.procs.first().and_then(|p| p.cpu_per_tick_us());
    let rss = single
        .procs
        .iter()
        .map(|p| p.max_rss_mb)
        .fold(0.0, f64::max);
    let ratio = match (r["e2e_p50_us"].as_f64(), p50) {
        (Some(m), Some(s)) if s > 0.0 => json!(m / s),
        _ => Value::Null,
    };
    r["single_process"] = json!({
        "ticks": d.ticks,
        "deadline_misses": d.misses,
        "e2e_p50_us": p50,
        "e2e_p99_us": us(&d.e2e, 0.99),
        "e2e_max_us": json!(d.e2e.max().map(|v| v as f64 / NS_PER_US)),
        "stages": stages_json(single),
        "cpu_per_tick_us": cpu,
        "rss_mb": rss,
        "lost_samples": serde_json::to_value(single.lost).unwrap_or(Value::Null),
        "cpu_latency_limit_us": cpu_latency_limit_us,
    });
    r["multi_over_single_e2e_p50"] = ratio;
}

/// The report object.
pub fn build(o: &Observed, floor: &Floor, sim: &Value, warmup_s: f64) -> Value {
    let d = &o.deadline;
    let stages = stages_json(o);

    // Step compute per tick: the chain's services from the headers (mean per tick), the MPC's
    // solves spread over the ticks.
    let ticks = d.ticks.max(1) as f64;
    let mut compute: Map<String, Value> = Map::new();
    let mut compute_sum = 0.0;
    for (i, name) in STACK.iter().take(CHAIN_STAGES).enumerate() {
        let m = d.compute[i].mean().map(|ns| ns / NS_PER_US);
        compute_sum += m.unwrap_or(0.0);
        compute.insert((*name).into(), json!(m));
    }
    let mpc_share = o
        .mpc_solve
        .mean()
        .map(|ns| ns * o.mpc_solve.count() as f64 / ticks / NS_PER_US);
    compute_sum += mpc_share.unwrap_or(0.0);
    compute.insert("mpc_solver".into(), json!(mpc_share));

    let mut cpu: Map<String, Value> = Map::new();
    let mut rss: Map<String, Value> = Map::new();
    let mut cpu_sum = 0.0;
    let mut cpu_known = 0;
    for p in &o.procs {
        let c = p.cpu_per_tick_us();
        if STACK.contains(&p.name.as_str())
            && let Some(c) = c
        {
            cpu_sum += c;
            cpu_known += 1;
        }
        cpu.insert(p.name.clone(), json!(c));
        rss.insert(p.name.clone(), json!(p.max_rss_mb));
    }
    let rss_max = o.procs.iter().map(|p| p.max_rss_mb).fold(0.0, f64::max);
    let cpu_stack = (cpu_known == STACK.len()).then_some(cpu_sum);
    let e2e_p99 = d.e2e.quantile(0.99).map(|v| v as f64 / NS_PER_US);
    let floor_p99 = floor.late.quantile(0.99).map(|v| v as f64 / NS_PER_US);
    let load = std::fs::read_to_string("/proc/loadavg").ok();
    let mut r = json!({
        "ticks": d.ticks,
        "warmup_s": warmup_s,
        "warmup_ticks_seen": o.warmup_ticks_seen,
        "deadline_misses": d.misses,
        "deadline_miss_rate": d.misses as f64 / ticks,
        "driver_missed_commands_whole_run": sim.get("missed_commands"),
        "deadline": deadline_json(d),
        "e2e_p50_us": us(&d.e2e, 0.5),
        "e2e_p90_us": us(&d.e2e, 0.9),
        "e2e_p99_us": e2e_p99,
        "e2e_p999_us": us(&d.e2e, 0.999),
        "e2e_max_us": json!(d.e2e.max().map(|v| v as f64 / NS_PER_US)),
        "floor_p50_us": us(&floor.late, 0.5),
        "floor_p99_us": floor_p99,
        "floor_max_us": json!(floor.late.max().map(|v| v as f64 / NS_PER_US)),
        "floor_wakeups": floor.late.count(),
        "floor_missed_periods": floor.missed_ticks,
        "floor_cpu_per_wakeup_us": floor.cpu_per_wakeup_ns.map(|ns| ns / NS_PER_US),
        "e2e_p99_over_floor_p99": match (e2e_p99, floor_p99) {
            (Some(e), Some(f)) if f > 0.0 => json!(e / f),
            _ => Value::Null,
        },
        "stages": stages,
        "step_compute_us_per_tick": compute,
        "step_compute_per_tick_us": compute_sum,
        "cpu_us_per_tick": cpu,
        "cpu_per_tick_us": cpu_stack,
        "cpu_over_step_compute": cpu_stack.map(|c| c / compute_sum.max(1e-9)),
        "rss_mb": rss_max,
        "rss_mb_by_service": rss,
        "lost_samples": serde_json::to_value(o.lost).unwrap_or(Value::Null),
        "mpc_solve": dist(&o.mpc_solve),
        "load_avg": load.map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" ")),
        "run": {
            "clock": sim.get("clock"),
            "scenario": sim.get("scenario"),
            "mode": sim.get("mode"),
            "sim_time_s": sim.get("sim_time_s"),
            "wall_time_s": sim.get("wall_time_s"),
            "fell": sim.get("fell"),
            "mean_vx_m_s": sim.get("mean_vx_m_s"),
            "out_dir": sim.get("out_dir"),
            "cpu_latency_limit_us": sim.get("cpu_latency_limit_us"),
            "cpu_latency_refused": sim.get("cpu_latency_refused"),
        },
    });
    // Beside the other floor figures (one json! literal this size reaches the macro's recursion
    // limit).
    r["floor_wakeups_past_deadline"] = json!(floor.late_past_deadline);
    r
}

/// The terminal table of a report.
pub fn print_table(r: &Value) {
    let f = |v: &Value| {
        v.as_f64()
            .map_or_else(|| "-".to_owned(), |x| format!("{x:.1}"))
    };
    println!(
        "stairdog profile: {} ticks after {} s warm-up, load {}, {}",
        r["ticks"],
        r["warmup_s"],
        r["load_avg"].as_str().unwrap_or("?"),
        crate::cpu_latency::describe(
            r["run"]["cpu_latency_limit_us"].as_u64(),
            r["run"]["cpu_latency_refused"].is_string()
        )
        .unwrap_or_else(|| "no CPU latency limit".to_owned())
    );
    println!(
        "  deadline misses {} ({:.4} %; the driver counted {} over the whole run), rolling 1 s max {:.2} %",
        r["deadline_misses"],
        100.0 * r["deadline_miss_rate"].as_f64().unwrap_or(0.0),
        r["driver_missed_commands_whole_run"],
        100.0
            * r["deadline"]["rolling_miss_rate_max"]
                .as_f64()
                .unwrap_or(0.0),
    );
    if let Some(m) = r["deadline"]["misses_by_stage"].as_object() {
        let parts: Vec<String> = m
            .iter()
            .map(|(k, v)| format!("{k} {}+{}+{}", v["late"], v["missing"], v["not_observed"]))
            .collect();
        println!(
            "  misses caused by (late+missing+not observed): {}",
            parts.join(", ")
        );
    }
    println!(
        "  {:<26} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "stage (us)", "p50", "p90", "p99", "p99.9", "max", "count"
    );
    let row = |name: &str, s: &Value| {
        println!(
            "  {:<26} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8}",
            name,
            f(&s["p50"]),
            f(&s["p90"]),
            f(&s["p99"]),
            f(&s["p999"]),
            f(&s["max"]),
            s["count"]
        )
    };
    if let Some(st) = r["stages"].as_object() {
        for (k, v) in st {
            row(k, v);
        }
    }
    row(
        "floor (probe wake-up)",
        &json!({
            "p50": r["floor_p50_us"], "p90": Value::Null, "p99": r["floor_p99_us"],
            "p999": Value::Null, "max": r["floor_max_us"], "count": r["floor_wakeups"]
        }),
    );
    println!(
        "  e2e p99 / floor p99 = {}",
        r["e2e_p99_over_floor_p99"]
            .as_f64()
            .map_or("-".into(), |x| format!("{x:.2}"))
    );
    println!(
        "  {:<16} {:>14} {:>14} {:>8}",
        "service", "cpu us/tick", "step us/tick", "rss MB"
    );
    if let Some(cpu) = r["cpu_us_per_tick"].as_object() {
        for (k, v) in cpu {
            println!(
                "  {:<16} {:>14} {:>14} {:>8}",
                k,
                f(v),
                f(&r["step_compute_us_per_tick"][k]),
                f(&r["rss_mb_by_service"][k])
            );
        }
    }
    println!(
        "  control stack: cpu {} us/tick around {} us/tick of steps (x{})",
        f(&r["cpu_per_tick_us"]),
        f(&r["step_compute_per_tick_us"]),
        r["cpu_over_step_compute"]
            .as_f64()
            .map_or("-".into(), |x| format!("{x:.2}"))
    );
    println!(
        "  floor: one empty timer wake-up costs the probe {} us of CPU (each process wakes at least once a tick); \
         {} of its wake-ups came later than the command deadline",
        f(&r["floor_cpu_per_wakeup_us"]),
        r["floor_wakeups_past_deadline"]
    );
    let s = &r["single_process"];
    if s.is_object() {
        println!(
            "  single process ({} ticks, {} misses): e2e p50 {} p99 {} max {} us, cpu {} us/tick",
            s["ticks"],
            s["deadline_misses"],
            f(&s["e2e_p50_us"]),
            f(&s["e2e_p99_us"]),
            f(&s["e2e_max_us"]),
            f(&s["cpu_per_tick_us"]),
        );
        println!(
            "  isolation: multi/single e2e p50 = {} / {} us = x{}",
            f(&r["e2e_p50_us"]),
            f(&s["e2e_p50_us"]),
            r["multi_over_single_e2e_p50"]
                .as_f64()
                .map_or("-".into(), |x| format!("{x:.2}"))
        );
    }
}
