//! The readable form of `stairdog validate-estimation`'s result (the JSON of `metrics` plus the
//! run's seed, duration and data folders).

use super::{REPORTED, TARGETS};
use serde_json::Value;
use std::fmt::Write;

/// A metric value: integers as they are, other numbers to 4 decimals, null as n/a.
fn num(v: &Value) -> String {
    match v.as_f64() {
        None => "n/a".to_owned(),
        Some(_) if v.is_i64() || v.is_u64() => v.to_string(),
        Some(f) => format!("{f:.4}"),
    }
}

/// The key of a headline metric in a scenario's own `metrics` (relative height has one
/// headline name per terrain but one per-scenario name).
fn scenario_key(name: &str) -> &str {
    if name.starts_with("rel_height_rms") {
        "rel_height_rms_m"
    } else {
        name
    }
}

fn pass_word(v: &Value) -> &'static str {
    match v.as_bool() {
        Some(true) => "PASS",
        Some(false) => "FAIL",
        None => "-",
    }
}

/// The table: scenarios with their run checks, every judged metric (value, target, result, value
/// per scenario), the reported figures, the fail reasons and the verdict.
pub fn table(m: &Value) -> String {
    let mut o = String::new();
    let scenarios: Vec<&Value> = m["scenarios"].as_array().into_iter().flatten().collect();
    let _ = writeln!(
        o,
        "stairdog validate-estimation: seed {}, {} s per scenario",
        m["seed"], m["duration_s"]
    );
    for s in &scenarios {
        let missing = s["missing_estimate_fraction"]
            .as_f64()
            .map_or("n/a".to_owned(), |f| format!("{:.2} %", 100.0 * f));
        let _ = writeln!(
            o,
            "  {:<10} {}  trot {} ticks, complete {}, end {}; missing estimates {} ({missing}); fell {} (sim summary {}); mean vx {} m/s, final x {} m, deadline misses {}",
            s["name"].as_str().unwrap_or("?"),
            pass_word(&s["all_pass"]),
            s["trot_ticks"],
            s["trot_complete"],
            s["trot_end"],
            s["missing_estimate_ticks"],
            s["fell"],
            s["fell_in_sim_summary"],
            num(&s["mean_vx_m_s"]),
            num(&s["final_x_m"]),
            s["deadline_misses"],
        );
        if let Some(dir) = s["dir"].as_str() {
            let _ = writeln!(o, "             data in {dir}");
        }
    }
    let names: Vec<String> = scenarios
        .iter()
        .map(|s| format!("{:>10}", s["name"].as_str().unwrap_or("?")))
        .collect();
    let _ = writeln!(
        o,
        "  {:<32} {:>10} {:>9}  result  | {}",
        "metric",
        "value",
        "target",
        names.join(" ")
    );
    let row = |o: &mut String, name: &str, target: String, result: &str| {
        let per: Vec<String> = scenarios
            .iter()
            .map(|s| format!("{:>10}", num(&s["metrics"][scenario_key(name)])))
            .collect();
        let _ = writeln!(
            o,
            "  {name:<32} {:>10} {target:>9}  {result:<6}  | {}",
            num(&m[name]),
            per.join(" ")
        );
    };
    for (name, limit, at_most) in TARGETS {
        let target = format!("{} {limit}", if at_most { "<=" } else { ">=" });
        row(&mut o, name, target, pass_word(&m["pass"][name]));
    }
    let _ = writeln!(o, "  reported, not judged:");
    for name in REPORTED {
        row(&mut o, name, "-".to_owned(), "-");
    }
    let p = &m["pooled"];
    let _ = writeln!(
        o,
        "  touchdowns true {}, estimated {}; signed latency min/max {}/{} ticks; contact tp/fp/fn {}; slope scored on {} ticks",
        p["touchdowns_true"],
        p["touchdowns_estimated"],
        p["touchdown_latency_min_ticks"],
        p["touchdown_latency_max_ticks"],
        p["contact_confusion_tp_fp_fn"],
        p["slope_scored_ticks"],
    );
    for s in &scenarios {
        let sm = &s["metrics"];
        let _ = writeln!(
            o,
            "  {:<10} rel-height bias {} m; truth feet plane slope mean {} deg, max {} deg",
            s["name"].as_str().unwrap_or("?"),
            num(&sm["rel_height_bias_m"]),
            num(&sm["truth_feet_plane_slope_deg"]),
            num(&sm["truth_feet_plane_slope_max_deg"]),
        );
    }
    let reasons: Vec<&str> = m["fail_reasons"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .collect();
    if !reasons.is_empty() {
        let _ = writeln!(o, "  fail reasons:");
        for r in reasons {
            let _ = writeln!(o, "    - {r}");
        }
    }
    let _ = writeln!(
        o,
        "  all targets met and every scenario complete (all_pass): {}",
        m["all_pass"]
    );
    o
}
