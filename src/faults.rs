//! Helpers for the fault-injection tests (`tests/faults*.rs`): one `stairdog sim --fault` run
//! with the checks every fault run must pass, and the summary's figures read strictly.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a broken setup panics

use crate::{pids_with_arg, sim_json, unique_prefix};
use serde_json::Value;

/// One stack at a time inside a test binary (see tests/sim.rs): a realtime run must not share
/// the two cores with another stack. (cargo test runs the binaries one after another.)
static ONE_STACK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds the one-stack lock for a test (a panicked test's poison is ignored).
pub fn one_stack() -> std::sync::MutexGuard<'static, ()> {
    ONE_STACK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The fault object's (or summary's) `k` as a count; panics when it is missing or null, so a
/// figure that did not happen cannot pass as 0.
pub fn u(f: &Value, k: &str) -> u64 {
    f[k].as_u64()
        .unwrap_or_else(|| panic!("{k} missing or null in {f}"))
}

/// A realtime standing run with `fault`; returns the summary, its one fault and stderr.
pub fn standing_with(fault: &str, duration: &str, tag: &str) -> (Value, Value, String) {
    run_with("realtime", &["--mode", "stand"], fault, duration, tag)
}

/// A lockstep standing run with `fault` (the simulated hardware's faults and slow stages: the
/// same run every time); as [`standing_with`].
pub fn lockstep_standing_with(fault: &str, duration: &str, tag: &str) -> (Value, Value, String) {
    run_with("lockstep", &["--mode", "stand"], fault, duration, tag)
}

/// A run in `clock` with `flags` (the operator mode) and `fault`, which comes at 4 s of sim
/// time; returns the summary, its one fault and stderr. Checks what every fault run must show:
/// nothing left running, the one fault injected at 4 s after the robot stood, and no bad
/// command at a simulated motor.
pub fn run_with(
    clock: &str,
    flags: &[&str],
    fault: &str,
    duration: &str,
    tag: &str,
) -> (Value, Value, String) {
    let prefix = unique_prefix(tag);
    let dir = std::env::temp_dir().join(&prefix);
    let mut args = vec![
        "--clock",
        clock,
        "--duration",
        duration,
        "--fault",
        fault,
        "--prefix",
        &prefix,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(flags);
    let (v, stderr) = sim_json(&args);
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
    // Whatever the fault, no non-finite or out-of-envelope value reached a simulated motor
    // (a count from the sim's motors, null if the sim reported none).
    assert_eq!(v["bad_commands_to_motors"].as_u64(), Some(0), "{v}");
    (v, f, stderr)
}
