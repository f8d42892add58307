//! Process-level tests of `stairdog bench-mpc`. `--live` drives the MPC solver process over
//! shared memory at 100 Hz with the benchmark's closed loop. Timing is asserted only with wide
//! margins (shared, noisy machine): at most 1 % of the requests behind that had half a period to
//! be answered, and a median round trip
//! under half the period (a solve takes ~1 ms). Also asserted: every request is accounted for,
//! every answer is usable and echoes the tick of the request it answers, the loop stays upright,
//! and no shm file is left.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use std::process::Command;
use std::sync::Mutex;

/// One bench at a time: the live test's timing margins assume this binary does not load both
/// cores with a second bench beside it (the test harness runs tests in parallel threads).
static ONE_BENCH: Mutex<()> = Mutex::new(());

/// `stairdog bench-mpc <args>`, which must succeed; its standard output.
fn bench_mpc(args: &[&str]) -> String {
    let _one = ONE_BENCH.lock().unwrap_or_else(|e| e.into_inner());
    let bin = stairdog::target_bin("stairdog").unwrap();
    let out = Command::new(&bin)
        .arg("bench-mpc")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn live_solver_process_answers_the_requests_it_gets() {
    let stdout = bench_mpc(&["--live", "--solves", "300", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let n = |k: &str| v[k].as_u64().unwrap();
    let period_us = v["period_ms"].as_f64().unwrap() * 1e3;
    assert_eq!(period_us, 10_000.0, "the default period: {v}");
    // Consistency of the report (true by construction).
    assert_eq!(n("requests"), 300);
    assert_eq!(n("answered") + n("behind"), 300, "{v}");
    // What can fail: the solver keeps up: at most 1 % of the requests behind that had at least
    // half the period to be answered. A request the loop itself sent late (its wake-up was
    // late: `behind_budget_us` below half the period) measures the host, not the solver: a run
    // beside a two-job lockstep benchmark had 10 behind, 9 of them with budgets of 0-35 us
    // (wake_late p99 30 ms). A solver stalling 12 ms on every 20th request gives 15 with full
    // budgets.
    let budgets = v["behind_budget_us"].as_array().unwrap();
    assert_eq!(budgets.len() as u64, n("behind"), "{v}");
    let solver_behind = budgets
        .iter()
        .filter(|b| b.as_f64().unwrap() >= period_us / 2.0)
        .count();
    assert!(
        solver_behind <= 3,
        "more than 1 % of 300 requests behind with half a period to answer: {v}"
    );
    // ... in well under the period. Not `p50 < period`: a round trip is only recorded for an
    // answer taken before the next boundary, so that would (almost) hold by construction.
    let p50 = v["round_trip"]["p50_us"].as_f64().unwrap();
    assert!(
        p50 > 0.0 && p50 < period_us / 2.0,
        "median round trip {p50} us: {v}"
    );
    // ... and each answer carries the tick of the request it answers (matched by request_seq).
    assert_eq!(n("answers_tick_mismatch"), 0, "{v}");
    assert!(
        n("stale_answers") <= n("behind"),
        "a late answer is the only stale one: {v}"
    );
    assert_eq!(n("unusable"), 0, "{v}");
    let z = v["final_height_m"].as_f64().unwrap();
    assert!((z - 0.25).abs() < 0.05, "closed loop kept the height: {v}");
    assert!(v["wake_late"]["max_us"].as_f64().unwrap() >= 0.0, "{v}");
    let late = v["late_answers_solve_us"].as_array().unwrap();
    assert_eq!(late.len() as u64, n("stale_answers"), "{v}");
    assert!(
        budgets.iter().all(|b| b.as_f64().unwrap() <= period_us),
        "{v}"
    );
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

/// The in-process benchmark (`stairdog bench-mpc` without `--live`): the readable table and
/// the JSON object carry the fields the issue asks for; timing values are not asserted.
#[test]
fn in_process_bench_prints_a_table_and_the_json_fields() {
    let table = bench_mpc(&["--solves", "600"]);
    for row in [
        "clarabel ",
        "quiet-host blocks",
        "reference (quadprog)",
        "blocks (",
    ] {
        assert!(table.contains(row), "no {row:?} in\n{table}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&bench_mpc(&["--solves", "600", "--json"])).unwrap();
    for solver in ["clarabel", "reference", "clarabel_quiet_host"] {
        for field in ["p50_us", "p99_us", "max_us", "mean_iterations"] {
            assert!(
                v[solver][field].as_f64().unwrap() > 0.0,
                "{solver}.{field}: {v}"
            );
        }
        assert_eq!(v[solver]["failures"], 0, "{v}");
    }
    assert_eq!(v["clarabel"]["solves"], 600);
    assert!(v["ratio_p50"].as_f64().unwrap() > 0.0 && v["ratio_p99"].as_f64().unwrap() > 0.0);
    assert_eq!(v["blocks"].as_array().unwrap().len(), 2, "500 + 100: {v}");
}
