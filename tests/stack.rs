//! Process-level tests of the foundation: `stairdog up` starts all six processes, every
//! heartbeat arrives, SIGTERM stops everything cleanly, and two runs do not interfere.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use stairdog::{Run, SERVICES, pids_with_arg, unique_prefix, wait_all_running};
use std::time::{Duration, Instant};

fn shm_files(prefix: &str) -> Vec<String> {
    sd_runtime::shm_files_of_prefix(prefix)
}

#[test]
fn up_heartbeats_and_clean_sigterm() {
    let prefix = unique_prefix("a");
    let mut run = Run::up("orchestrator/config/sim.toml", &prefix).expect("start");
    let status = wait_all_running(&prefix, Duration::from_secs(60));
    // The driver runs at the simulator's 500 Hz; the heartbeat-derived rate must say so.
    let driver_rate: f64 = status
        .lines()
        .find(|l| l.starts_with("can_driver"))
        .and_then(|l| l.split_whitespace().nth(3))
        .and_then(|r| r.parse().ok())
        .unwrap_or(0.0);
    assert!(
        driver_rate > 100.0,
        "driver rate {driver_rate} Hz:\n{status}"
    );
    assert_eq!(
        pids_with_arg(&prefix).len(),
        7,
        "orchestrator + 6 services:\n{status}"
    );
    assert!(
        !shm_files(&prefix).is_empty(),
        "the run must live in its own shm prefix"
    );

    let t0 = Instant::now();
    run.signal(15);
    let st = run
        .wait_exit(Duration::from_secs(10))
        .expect("stairdog did not exit after SIGTERM");
    let took = t0.elapsed();
    assert!(st.success(), "exit status {st:?}\n{}", run.log());
    assert!(took < Duration::from_secs(4), "stop took {took:?}");
    assert!(
        pids_with_arg(&prefix).is_empty(),
        "processes left: {:?}",
        pids_with_arg(&prefix)
    );
    assert!(
        shm_files(&prefix).is_empty(),
        "shm files left: {:?}",
        shm_files(&prefix)
    );
    let log = run.log();
    for name in SERVICES {
        assert!(
            log.contains(&format!("{name} exited with code 0")),
            "{name} did not exit cleanly:\n{log}"
        );
    }
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let (pa, pb) = (unique_prefix("b"), unique_prefix("c"));
    let mut a = Run::up("orchestrator/config/sim.toml", &pa).expect("start a");
    let mut b = Run::up("orchestrator/config/sim.toml", &pb).expect("start b");
    let sa = wait_all_running(&pa, Duration::from_secs(90));
    let sb = wait_all_running(&pb, Duration::from_secs(90));
    let pids = |s: &str| -> Vec<String> {
        s.lines()
            .skip(2)
            .take_while(|l| !l.starts_with("counters"))
            .filter_map(|l| l.split_whitespace().nth(1).map(str::to_string))
            .collect()
    };
    let (ia, ib) = (pids(&sa), pids(&sb));
    assert_eq!(ia.len(), 6);
    assert!(
        ia.iter().all(|p| !ib.contains(p)),
        "runs share processes: {ia:?} vs {ib:?}"
    );
    // Stopping one leaves the other running.
    a.signal(15);
    assert!(
        a.wait_exit(Duration::from_secs(10))
            .is_some_and(|s| s.success()),
        "{}",
        a.log()
    );
    assert!(shm_files(&pa).is_empty());
    let sb2 = wait_all_running(&pb, Duration::from_secs(10));
    assert_eq!(pids(&sb2), ib, "run b was disturbed by stopping run a");
    b.signal(15);
    assert!(
        b.wait_exit(Duration::from_secs(10))
            .is_some_and(|s| s.success()),
        "{}",
        b.log()
    );
    assert!(shm_files(&pb).is_empty());
}

#[test]
fn services_stop_by_themselves_when_the_orchestrator_is_killed() {
    let prefix = unique_prefix("o");
    let mut run = Run::up("orchestrator/config/sim.toml", &prefix).expect("start");
    wait_all_running(&prefix, Duration::from_secs(60));
    run.signal(9);
    assert!(
        run.wait_exit(Duration::from_secs(5)).is_some(),
        "orchestrator did not die"
    );
    // Each service notices it was re-parented at its next heartbeat (10 Hz) and exits cleanly.
    let t0 = Instant::now();
    while !pids_with_arg(&prefix).is_empty() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        pids_with_arg(&prefix).is_empty(),
        "orphans left: {:?}",
        pids_with_arg(&prefix)
    );
    let _ = sd_runtime::cleanup_domain(&prefix);
    let _ = sd_runtime::remove_domain_files(&prefix);
}
