//! Process-level stairs tests (lockstep): the per-seed world draws, the `bench-stairs` report,
//! and the blind stair gait itself on a short flight up and down (its decisions, its reflex and
//! its early-touchdown hold checked against the simulator's ground truth).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{command_json, sim_json, unique_prefix};

/// The keys every stairs run summary carries (issue 13, "Commands").
const RUN_KEYS: [&str; 18] = [
    "success",
    "failure",
    "fall_cause",
    "steps_up",
    "steps_down",
    "reached_exit",
    "trunk_contacts",
    "shin_contacts",
    "early_touchdowns",
    "late_touchdowns",
    "blocked_swings",
    "mean_speed_flight_m_s",
    "fell",
    "max_abs_roll_rad",
    "max_abs_pitch_rad",
    "safety_stops",
    "world",
    "seed",
];

/// A 0.5 s stairs run of `seed` (the world is drawn before the first tick); returns `world`.
fn drawn_world(tag: &str, seed: u64) -> Value {
    let dir = std::env::temp_dir().join(unique_prefix(tag));
    let seed = seed.to_string();
    let (v, _) = sim_json(&[
        "--world",
        "stairs",
        "--rise",
        "0.08",
        "--steps",
        "3",
        "--down",
        "--duration",
        "0.5",
        "--seed",
        &seed,
        "--out",
        dir.to_str().expect("utf-8 temp dir"),
    ]);
    let _ = std::fs::remove_dir_all(&dir);
    v["world"].clone()
}

#[test]
fn the_same_seed_draws_the_same_world_and_another_seed_another() {
    let a = drawn_world("wa", 11);
    let b = drawn_world("wb", 11);
    let c = drawn_world("wc", 12);
    assert_eq!(a, b, "same seed, same world");
    assert_ne!(a, c, "another seed, another world");
    for w in [&a, &c] {
        assert!(w["start_x_m"].as_f64().unwrap().abs() <= 0.1, "{w}");
        assert!(w["start_yaw_deg"].as_f64().unwrap().abs() <= 5.0, "{w}");
        let mu = w["friction"].as_f64().unwrap();
        assert!((0.6..=1.0).contains(&mu), "{w}");
        let rises = w["rise_up_m"].as_array().unwrap();
        let drops = w["drop_down_m"].as_array().unwrap();
        assert_eq!((rises.len(), drops.len()), (3, 3), "{w}");
        for r in rises.iter().chain(drops) {
            assert!((r.as_f64().unwrap() - 0.08).abs() <= 0.0105, "{w}");
        }
    }
}

#[test]
fn bench_stairs_reports_every_seed_consistently() {
    let dir = std::env::temp_dir().join(unique_prefix("bs"));
    let (v, stderr) = command_json(
        "bench-stairs",
        &[
            "--rise",
            "0.04",
            "--steps",
            "2",
            "--seeds",
            "2",
            "--jobs",
            "2",
            "--out",
            dir.to_str().expect("utf-8 temp dir"),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
    for k in [
        "runs",
        "successes",
        "success_rate",
        "falls",
        "mean_speed_m_s",
        "results",
    ] {
        assert!(v.get(k).is_some(), "missing {k}: {v}");
    }
    let runs = v["runs"].as_u64().unwrap();
    let successes = v["successes"].as_u64().unwrap();
    let results = v["results"].as_array().unwrap();
    assert_eq!(runs, 2);
    assert_eq!(results.len(), 2);
    assert!(successes <= runs && v["falls"].as_u64().unwrap() <= runs);
    let rate = v["success_rate"].as_f64().unwrap();
    assert!((rate - successes as f64 / runs as f64).abs() < 1e-12);
    let seeds: Vec<u64> = results
        .iter()
        .map(|r| r["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [0, 1], "seeds 0..2 in order");
    for r in results {
        for k in RUN_KEYS {
            assert!(r.get(k).is_some(), "seed {}: missing {k}", r["seed"]);
        }
        // bench-stairs runs the stair gait: its reflexes are counted.
        assert!(r["blocked_swings"].as_u64().is_some(), "{r}");
        assert!(r["lost_ground"].as_u64().is_some(), "{r}");
        let up = r["steps_up"].as_u64().unwrap();
        assert!(up <= 2 && r["steps_down"].as_u64() == Some(0));
        if r["success"].as_bool() == Some(true) {
            assert_eq!(up, 2);
            assert_eq!(r["reached_exit"].as_bool(), Some(true));
            assert!(r["mean_speed_flight_m_s"].as_f64().is_some());
        }
        assert_eq!(r["world"]["rise_up_m"].as_array().unwrap().len(), 2);
        // A failed run says why, a successful one has no reason; a fall has its cause.
        assert_eq!(
            r["failure"].is_null(),
            r["success"].as_bool() != Some(false),
            "{r}"
        );
        assert_eq!(
            r["fall_cause"].is_null(),
            r["fell"] != Value::Bool(true),
            "{r}"
        );
    }
    let tallied: u64 = v["failures"]
        .as_object()
        .expect("failures by reason")
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(tallied, runs - successes, "every failed run once: {v}");
    assert_ne!(results[0]["world"], results[1]["world"]);
    assert_eq!(
        stderr.matches("[bench-stairs] seed ").count(),
        2,
        "progress per finished seed: {stderr}"
    );
}

fn csv_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (head, rows)
}

fn col(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// Three 0.08 m steps up, a 2.5 m landing, three down, in the `stairs` mode: the robot is told
/// nothing about the flight. (The landing is longer than the default 1 m so that the flat set
/// returns on it: the flight's set is kept 1.2 m past the last step.) It must cross it (the one success rule), decide up -> flat -> down on its
/// own, meet the first riser with its flat set and feel it (a blocked swing), and hold every
/// early-landed foot where it landed until that foot's stance begins.
#[test]
fn the_blind_stair_gait_climbs_and_descends_three_steps_of_0_08_m() {
    let dir = std::env::temp_dir().join(unique_prefix("st3"));
    let (v, stderr) = sim_json(&[
        "--world",
        "stairs",
        "--rise",
        "0.08",
        "--run",
        "0.30",
        "--steps",
        "3",
        "--down",
        "--landing",
        "2.5",
        "--seed",
        "3",
        "--duration",
        "27",
        "--record-estimates",
        "--out",
        dir.to_str().expect("utf-8 temp dir"),
    ]);
    assert_eq!(
        v["mode"], "stairs",
        "a stairs world defaults to the stairs mode"
    );
    assert_eq!(v["success"], Value::Bool(true), "{v}\n{stderr}");
    assert_eq!(v["failure"], Value::Null, "{v}");
    assert_eq!(
        (v["steps_up"].as_u64(), v["steps_down"].as_u64()),
        (Some(3), Some(3))
    );
    assert!(
        v["blocked_swings"].as_u64().unwrap() >= 1,
        "the first riser is felt: {v}"
    );
    assert!(v["mean_speed_flight_m_s"].as_f64().unwrap() >= 0.2, "{v}");

    // The parameter set over time, from the gait state the planner published.
    let (eh, est) = csv_rows(&dir.join("estimates.csv"));
    let fam = col(&eh, "family");
    let mut sets: Vec<&str> = Vec::new();
    for r in &est {
        let f = r[fam].as_str();
        if sets.last() != Some(&f) {
            sets.push(f);
        }
    }
    let up = sets.iter().position(|f| *f == "1").expect("an up set");
    // The 2.5 m landing: its first `landing_set_m` (1.4 m) walked with the down set
    // (stairs/decision.rs), the rest with the flat set, then the flight down.
    assert_eq!(
        sets.get(up + 1..up + 3),
        Some(&["2", "0"][..]),
        "the landing after the climb: {sets:?}"
    );
    assert!(
        sets[up + 3..].contains(&"2"),
        "down after the landing: {sets:?}"
    );

    // Early touchdowns that were real (the true foot force was up at the latch): the foot does
    // not swing on. The planner's target stays within 1 cm (gait_planner tests/planner.rs,
    // `an_early_touchdown_holds_the_foot_where_it_landed_until_its_stance`); the simulated foot
    // centre, loaded with up to 200 N on the down gait, slides and rolls 1.5-2.3 cm on some
    // holds (measured on this run), so the physical bound judged here is 3 cm, well short of
    // a swing that goes on (5-15 cm).
    let (th, truth) = csv_rows(&dir.join("truth.csv"));
    let tick_t = col(&th, "tick");
    let by_tick: std::collections::HashMap<&str, &Vec<String>> =
        truth.iter().map(|r| (r[tick_t].as_str(), r)).collect();
    let tick = col(&eh, "tick");
    let mut held = Vec::new();
    for name in ["fr", "fl", "rr", "rl"] {
        let early = col(&eh, &format!("early_{name}"));
        let sched = col(&eh, &format!("sched_stance_{name}"));
        let fz = col(&th, &format!("fz_{name}_n"));
        let foot: Vec<usize> = ["x", "y"]
            .iter()
            .map(|a| col(&th, &format!("foot_{a}_{name}_m")))
            .collect();
        let xy = |r: &Vec<String>| -> [f64; 2] {
            std::array::from_fn(|k| r[foot[k]].parse::<f64>().unwrap())
        };
        let mut i = 1;
        while i < est.len() {
            let rising = est[i][early] == "1" && est[i - 1][early] == "0" && est[i][sched] == "0";
            let at = by_tick.get(est[i][tick].as_str());
            let Some(at) = at.filter(|r| rising && r[fz].parse::<f64>().unwrap() > 1.0) else {
                i += 1;
                continue;
            };
            let start = xy(at);
            let mut worst: f64 = 0.0;
            let mut j = i + 1;
            while j < est.len() && est[j][sched] == "0" {
                if let Some(r) = by_tick.get(est[j][tick].as_str()) {
                    let p = xy(r);
                    worst = worst.max((p[0] - start[0]).hypot(p[1] - start[1]));
                }
                j += 1;
            }
            held.push((name, est[i][tick].clone(), worst));
            i = j;
        }
    }
    assert!(held.len() >= 4, "early touchdowns on a flight: {held:?}");
    for (leg, at, moved) in &held {
        assert!(
            *moved <= 0.03,
            "{leg}: held foot slid {moved:.4} m (tick {at}): {held:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A configuration every seed would fail on stops the bench at its first failed run (it used to
/// start every seed and print the same parse error for each), exit non-zero, naming the seed.
#[test]
fn bench_stairs_stops_at_the_first_failed_run() {
    let dir = std::env::temp_dir().join(unique_prefix("bsf"));
    let out = std::process::Command::new(stairdog::target_bin("stairdog").expect("stairdog built"))
        .args([
            "bench-stairs",
            "--rise",
            "0.04",
            "--seeds",
            "6",
            "--jobs",
            "1",
        ])
        .args(["--config", "/nonexistent/stairdog.toml"])
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("run stairdog");
    let _ = std::fs::remove_dir_all(&dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert_eq!(
        stderr.matches("run failed").count(),
        1,
        "one failed run, then no more: {stderr}"
    );
    assert!(stderr.contains("seed 0"), "{stderr}");
}
