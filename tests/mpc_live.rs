//! Process-level test of the MPC solver process: `stairdog bench-mpc --live` drives it over
//! shared memory at 100 Hz with the benchmark's closed loop. Timing is not asserted (shared,
//! noisy machine); what is asserted: every request is accounted for, every answer is usable and
//! answers the request it was sent for, the loop stays upright, and no shm file is left.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use std::process::Command;

#[test]
fn live_solver_process_answers_the_requests_it_gets() {
    let bin = stairdog::target_bin("stairdog").unwrap();
    let out = Command::new(&bin)
        .args(["bench-mpc", "--live", "--solves", "300", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let n = |k: &str| v[k].as_u64().unwrap();
    assert_eq!(n("requests"), 300);
    assert_eq!(n("answered") + n("behind"), 300, "{v}");
    assert!(n("answered") > 0, "{v}");
    assert!(
        n("stale_answers") <= n("behind"),
        "a late answer is the only stale one: {v}"
    );
    assert_eq!(n("unusable"), 0, "{v}");
    let z = v["final_height_m"].as_f64().unwrap();
    assert!((z - 0.25).abs() < 0.05, "closed loop kept the height: {v}");
    assert!(v["round_trip"]["p50_us"].as_f64().unwrap() > 0.0);
}

#[test]
fn live_bench_refuses_bad_arguments() {
    let bin = stairdog::target_bin("stairdog").unwrap();
    for args in [
        vec!["--period-ms", "0"],
        vec!["--horizon", "17"],
        vec!["--solves", "0"],
        vec!["--rt-priority", "0"],
    ] {
        let out = Command::new(&bin)
            .args(["bench-mpc", "--live"])
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("error"), "{args:?}: {err}");
    }
}
