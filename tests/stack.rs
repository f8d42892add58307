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
    let t0 = Instant::now();
    run.signal(9);
    assert!(
        run.wait_exit(Duration::from_secs(5)).is_some(),
        "orchestrator did not die"
    );
    // Each service notices it was re-parented at its next heartbeat (10 Hz) and exits cleanly
    // (the driver after its damping frames). Issue 14's target is 1 s; measured 96-138 ms
    // (2026-12-22, five runs). A loaded host gets 3 s here: the figure is measured, not
    // asserted tightly.
    while !pids_with_arg(&prefix).is_empty() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let took = t0.elapsed();
    assert!(
        pids_with_arg(&prefix).is_empty(),
        "orphans left: {:?}",
        pids_with_arg(&prefix)
    );
    eprintln!(
        "every service gone {} ms after the orchestrator's SIGKILL",
        took.as_millis()
    );
    assert!(
        took < Duration::from_secs(3),
        "services outlived it by {took:?}"
    );
    let _ = sd_runtime::cleanup_domain(&prefix);
    let _ = sd_runtime::remove_domain_files(&prefix);
}

#[test]
fn a_crashed_runs_stale_shared_memory_is_cleaned_by_the_next_run_with_its_prefix() {
    let prefix = unique_prefix("crash");
    let mut run = Run::up("orchestrator/config/sim.toml", &prefix).expect("start");
    wait_all_running(&prefix, Duration::from_secs(60));
    // A crash of the whole stack at once (power cut, OOM killer, kill -9 of the group): no
    // process gets to remove its ports, nodes or segments.
    let pids: Vec<String> = pids_with_arg(&prefix).iter().map(u32::to_string).collect();
    assert_eq!(pids.len(), 7, "orchestrator + 6 services: {pids:?}");
    let killed = std::process::Command::new("kill")
        .arg("-9")
        .args(&pids)
        .status()
        .expect("kill");
    assert!(killed.success(), "kill -9 {pids:?}");
    assert!(run.wait_exit(Duration::from_secs(5)).is_some(), "not dead");
    let t0 = Instant::now();
    while !pids_with_arg(&prefix).is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(pids_with_arg(&prefix).is_empty(), "survivors of SIGKILL");
    let stale = shm_files(&prefix);
    assert!(!stale.is_empty(), "the crash left nothing to clean");

    // The next run with the same prefix finds the dead nodes, says so, removes what they
    // left, starts every service and leaves nothing behind after a clean stop.
    // (Before `stairdog status` is asked: creating any iceoryx2 node of the domain, as status
    // does, also removes dead nodes, silently: iceoryx2's cleanup_dead_nodes_on_creation.)
    let mut again = Run::up("orchestrator/config/sim.toml", &prefix).expect("restart");
    let said = "removed the stale iceoryx2 resources of 7 dead process(es)";
    let t0 = Instant::now();
    while !again.log().contains(said) && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        again.log().contains(said) && !again.log().contains("could not be removed"),
        "{}",
        again.log()
    );
    wait_all_running(&prefix, Duration::from_secs(60));
    again.signal(15);
    let st = again.wait_exit(Duration::from_secs(10)).expect("no exit");
    assert!(st.success(), "exit status {st:?}\n{}", again.log());
    assert!(
        shm_files(&prefix).is_empty(),
        "left after the clean stop: {:?} (stale before: {stale:?})",
        shm_files(&prefix)
    );
}
