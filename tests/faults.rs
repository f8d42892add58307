//! Process-level fault injection (`stairdog sim --fault`): a killed estimator and a SIGSTOPped
//! planner while standing, in realtime (in lockstep a dead chain makes the sim wait 500 ms per
//! tick, so sim time crawls and nothing is learnt about the robot). Asserted: the supervisor's
//! detection (ticks), the driver's hold/damping (ticks), the restart and the robot's outcome.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{pids_with_arg, sim_json, unique_prefix};

/// One stack at a time (see tests/sim.rs): a realtime run must not share the two cores with
/// another stack.
static ONE_STACK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_stack() -> std::sync::MutexGuard<'static, ()> {
    ONE_STACK.lock().unwrap_or_else(|e| e.into_inner())
}

fn u(f: &Value, k: &str) -> u64 {
    f[k].as_u64()
        .unwrap_or_else(|| panic!("{k} missing or null in {f}"))
}

/// A realtime standing run with `fault`; returns the summary, its one fault and stderr.
fn standing_with(fault: &str, duration: &str, tag: &str) -> (Value, Value, String) {
    let prefix = unique_prefix(tag);
    let dir = std::env::temp_dir().join(&prefix);
    let (v, stderr) = sim_json(&[
        "--clock",
        "realtime",
        "--duration",
        duration,
        "--mode",
        "stand",
        "--fault",
        fault,
        "--prefix",
        &prefix,
        "--out",
        dir.to_str().unwrap(),
    ]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(pids_with_arg(&prefix).is_empty(), "processes left behind");
    let faults = v["faults"].as_array().expect("faults array").clone();
    assert_eq!(faults.len(), 1, "{v}");
    let f = faults[0].clone();
    // It stood before the fault (stands in ~1.1 s; the fault comes at 4 s of sim time).
    assert!(
        v["stand_time_s"].as_f64().is_some_and(|t| t < 4.0),
        "{v}\n{stderr}"
    );
    let at = f["injected_at_s"].as_f64().expect("injected");
    assert!((4.0..4.05).contains(&at), "injected at {at} s: {f}");
    (v, f, stderr)
}

#[test]
fn a_killed_estimator_is_noticed_at_once_the_driver_holds_and_it_is_restarted() {
    let _one = one_stack();
    let (v, f, stderr) = standing_with("kill:estimator@4", "9", "fke");
    assert_eq!(
        (f["kind"].as_str(), f["target"].as_str()),
        (Some("kill"), Some("estimator"))
    );
    assert!(
        stderr.contains("estimator (pid")
            && stderr.contains("killed by signal SIGKILL: restart 1 of at most 5"),
        "{stderr}"
    );
    assert!(stderr.contains("safe stop: estimator is lost"), "{stderr}");
    assert_eq!(
        v["restarts_by_service"]["estimator"].as_u64(),
        Some(1),
        "{v}"
    );
    // The exit is noticed within a few supervision polls (5 ms) of a 2 ms tick.
    let detected = u(&f, "detected_after_ticks");
    assert!(detected <= 15, "detected after {detected} ticks: {f}");
    // The chain stops at once: the driver holds the last command from the next tick on.
    let safe = u(&f, "safe_after_ticks");
    assert!(safe <= 3, "driver safe after {safe} ticks: {f}");
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(back < 3000.0, "estimator back after {back} ms: {f}");
    // The robot was damped while the estimator was gone: it sat down softly or stayed up.
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(
        v["fell"] == Value::Bool(false) || impact < 1.0,
        "hard landing at {impact} m/s: {v}"
    );
}

#[test]
fn a_stopped_planner_is_killed_at_its_heartbeat_timeout_and_restarted() {
    let _one = one_stack();
    let (v, f, stderr) = standing_with("stop:gait_planner@4+2", "10", "fsp");
    assert_eq!(
        (f["kind"].as_str(), f["target"].as_str()),
        (Some("stop"), Some("gait_planner"))
    );
    assert!(
        stderr.contains("gait_planner (pid") && stderr.contains("stalled: no heartbeat for"),
        "{stderr}"
    );
    assert!(
        stderr.contains("killed by signal SIGKILL: restart 1 of at most 5"),
        "{stderr}"
    );
    assert_eq!(
        v["restarts_by_service"]["gait_planner"].as_u64(),
        Some(1),
        "{v}"
    );
    // Heartbeat timeout 1.5 s (750 ticks) after the last heartbeat (<= 100 ms before the stop),
    // and before the fault's own SIGCONT at 2 s (1000 ticks).
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (650..1000).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    // The driver holds at once, then damps after damp_ticks (25) of stale commands.
    let safe = u(&f, "safe_after_ticks");
    assert!(safe <= 3, "driver safe after {safe} ticks: {f}");
    let damped = u(&f, "damped_after_ticks");
    assert!(
        (20..=30).contains(&damped),
        "damped after {damped} ticks: {f}"
    );
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(
        (1300.0..4000.0).contains(&back),
        "planner back after {back} ms: {f}"
    );
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
}
