//! `stairdog profile`: a short realtime trot profiled; the report's schema (every figure the
//! report promises is there and consistent), the pictures, nothing left behind. Timing values
//! are the host's and are not asserted.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{command_json, unique_prefix};

/// A realtime 0.3 m/s trot profiled for `duration` s (3 s warm-up) into a fresh folder, with
/// `extra` flags: the report and stderr.
fn profile_trot(prefix: &str, duration: &str, extra: &[&str]) -> (Value, String) {
    let dir = std::env::temp_dir().join(prefix);
    let mut args = vec![
        "--mode",
        "walk",
        "--vx",
        "0.3",
        "--clock",
        "realtime",
        "--duration",
        duration,
        "--warmup-s",
        "3",
        "--prefix",
        prefix,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    command_json("profile", &args)
}

#[test]
fn a_realtime_trot_profile_reports_every_figure() {
    let prefix = unique_prefix("prof");
    let dir = std::env::temp_dir().join(&prefix);
    let (r, stderr) = profile_trot(&prefix, "7", &[]);
    let num = |k: &str| {
        r[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing or null: {r}\n{stderr}"))
    };
    // About 4 s of ticks after the warm-up (the observer may miss a few; the end is cut).
    let ticks = num("ticks");
    assert!((1000.0..=2100.0).contains(&ticks), "ticks {ticks}: {r}");
    assert!(num("deadline_misses") <= ticks);
    assert!(num("floor_wakeups_past_deadline") <= num("floor_wakeups"));
    for k in [
        "e2e_p50_us",
        "e2e_p99_us",
        "e2e_max_us",
        "floor_p50_us",
        "floor_p99_us",
        "cpu_per_tick_us",
        "step_compute_per_tick_us",
        "rss_mb",
        "floor_cpu_per_wakeup_us",
    ] {
        assert!(num(k) > 0.0, "{k} = {}: {r}", r[k]);
    }
    // sim.toml asks for a 0 us CPU wake-up latency limit: held (as root), or refused with why.
    let run = &r["run"];
    match (
        run["cpu_latency_limit_us"].as_u64(),
        run["cpu_latency_refused"].as_str(),
    ) {
        (Some(0), None) => {}
        (None, Some(why)) => assert!(why.contains("/dev/cpu_dma_latency"), "{why}"),
        other => panic!("cpu latency limit {other:?}: {r}"),
    }
    assert!(num("e2e_p50_us") <= num("e2e_p99_us"));
    assert!(num("e2e_p99_us") <= num("e2e_max_us"));
    for s in [
        "driver",
        "contact_terrain",
        "estimator",
        "gait_planner",
        "driver_command",
        "e2e",
        "mpc_request_to_solution",
    ] {
        let st = &r["stages"][s];
        for q in ["p50", "p99", "max"] {
            assert!(st[q].as_f64().is_some_and(|v| v >= 0.0), "{s}.{q}: {r}");
        }
        assert!(st["count"].as_u64().is_some_and(|n| n > 0), "{s}: {r}");
    }
    // The stages' medians add up to no more than the end-to-end maximum.
    let sum_p50: f64 = ["driver", "contact_terrain", "estimator", "gait_planner"]
        .iter()
        .map(|s| r["stages"][s]["p50"].as_f64().unwrap())
        .sum();
    assert!(sum_p50 <= num("e2e_max_us"), "{r}");
    // Every miss is attributed to a stage.
    let by = r["deadline"]["misses_by_stage"].as_object().unwrap();
    let attributed: u64 = by
        .values()
        .map(|v| {
            ["late", "missing", "not_observed"]
                .iter()
                .map(|k| v[k].as_u64().unwrap())
                .sum::<u64>()
        })
        .sum();
    assert_eq!(attributed, r["deadline_misses"].as_u64().unwrap(), "{r}");
    for svc in [
        "can_driver",
        "contact_terrain",
        "estimator",
        "gait_planner",
        "mpc_solver",
    ] {
        assert!(r["cpu_us_per_tick"][svc].as_f64().is_some(), "{svc}: {r}");
        assert!(
            r["step_compute_us_per_tick"][svc].as_f64().is_some(),
            "{svc}: {r}"
        );
    }
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(file, r, "report.json is what --json printed");
    for pic in ["histograms.svg", "timeline.svg"] {
        let svg = std::fs::read_to_string(dir.join(pic)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("e2e"), "{pic}");
    }
    let left = sd_runtime::shm_files_of_prefix(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// `--single-process`: the same pipeline again as threads of one process over iceoryx2's local
/// flavour; its figures and the isolation ratio are reported beside the process run's. On a
/// stairs world: the single process builds the world of the flags as the sim process does
/// (until 2026-12-24 it ran flat worlds only, and said so after the process run).
#[test]
fn the_single_process_pipeline_is_profiled_beside_the_processes() {
    let prefix = unique_prefix("prof1");
    let world = ["--world", "stairs", "--rise", "0.04", "--steps", "2"];
    let (r, stderr) = profile_trot(&prefix, "6", &[&["--single-process"][..], &world].concat());
    let s = &r["single_process"];
    let num = |v: &Value, k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing or null: {r}\n{stderr}"))
    };
    // About 3 s of ticks after the warm-up: the single process ran the whole chain.
    let ticks = num(s, "ticks");
    assert!((700.0..=1600.0).contains(&ticks), "ticks {ticks}: {r}");
    assert!(num(s, "deadline_misses") <= ticks);
    assert!(num(s, "e2e_p50_us") > 0.0 && num(s, "e2e_p50_us") <= num(s, "e2e_p99_us"));
    for st in [
        "driver",
        "contact_terrain",
        "estimator",
        "gait_planner",
        "e2e",
    ] {
        assert!(
            s["stages"][st]["count"].as_u64().is_some_and(|n| n > 0),
            "{st}: {r}"
        );
    }
    let ratio = num(&r, "multi_over_single_e2e_p50");
    let expected = num(&r, "e2e_p50_us") / num(s, "e2e_p50_us");
    assert!((ratio - expected).abs() < 1e-9, "{ratio} vs {expected}");
    let left = sd_runtime::shm_files_of_prefix(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
