//! Process-level stairs measurement tests (lockstep, short): the per-seed world draws and the
//! `bench-stairs` report. They check the measuring, not the gait (the stair gait does not exist
//! yet; `walk` is the flat trot).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{command_json, sim_json, unique_prefix};

/// The keys every stairs run summary carries (issue 13, "Commands").
const RUN_KEYS: [&str; 16] = [
    "success",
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
        assert!(
            r["blocked_swings"].is_null(),
            "no stair gait: unknown, not 0"
        );
        let up = r["steps_up"].as_u64().unwrap();
        assert!(up <= 2 && r["steps_down"].as_u64() == Some(0));
        if r["success"].as_bool() == Some(true) {
            assert_eq!(up, 2);
            assert_eq!(r["reached_exit"].as_bool(), Some(true));
            assert!(r["mean_speed_flight_m_s"].as_f64().is_some());
        }
        assert_eq!(r["world"]["rise_up_m"].as_array().unwrap().len(), 2);
    }
    assert_ne!(results[0]["world"], results[1]["world"]);
    assert_eq!(
        stderr.matches("[bench-stairs] seed ").count(),
        2,
        "progress per finished seed: {stderr}"
    );
}
