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
    run_with("realtime", &["--mode", "stand"], fault, duration, tag)
}

/// A lockstep standing run with `fault` (the simulated hardware's faults and slow stages: the
/// same run every time); as [`standing_with`].
fn lockstep_standing_with(fault: &str, duration: &str, tag: &str) -> (Value, Value, String) {
    run_with("lockstep", &["--mode", "stand"], fault, duration, tag)
}

/// A run in `clock` with `flags` (the operator mode) and `fault`, which comes at 4 s of sim
/// time; returns the summary, its one fault and stderr.
fn run_with(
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
    // Only the estimator: a restart must not make the supervisor kill anything else.
    assert_eq!(v["restarts"].as_u64(), Some(1), "{v}\n{stderr}");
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
    // The supervisor's Damp (on_loss = safe_stop) reaches the driver within a few ticks.
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= detected + 10, "damped after {damped} ticks: {f}");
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
fn a_stopped_planner_is_killed_when_the_chain_stalls_and_restarted() {
    let _one = one_stack();
    let (v, f, stderr) = run_with(
        "realtime",
        &["--mode", "stand", "--stage-deadlines"],
        "stop:gait_planner@4+4",
        "10",
        "fsp",
    );
    assert_eq!(
        (f["kind"].as_str(), f["target"].as_str()),
        (Some("stop"), Some("gait_planner"))
    );
    // Seen in the data, not by the heartbeat timeout: its input moved on, its output did not.
    assert!(
        stderr.contains("gait_planner (pid")
            && stderr.contains("stalled: its input is at tick")
            && !stderr.contains("no heartbeat for"),
        "{stderr}"
    );
    assert!(
        stderr.contains("killed by signal SIGKILL: restart 1 of at most 5"),
        "{stderr}"
    );
    assert_eq!(v["restarts"].as_u64(), Some(1), "{v}\n{stderr}");
    assert_eq!(
        v["restarts_by_service"]["gait_planner"].as_u64(),
        Some(1),
        "{v}"
    );
    // chain_stall_timeout_s = 0.1 (50 ticks) plus a 5 ms poll: 53-55 ticks measured
    // (2026-12-22); issue 14's target is 250 ms (125 ticks). Never before the timeout.
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (45..=125).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    // The driver holds at once, then damps for the stale command after damp_ticks (25): 26
    // measured. Until 2026-12-22 it damped at 18-22 for "unhealthy" legs: its command wait
    // overshot to ~12 ms a tick (Listener::timed_wait), the motors got frames only every 5-6
    // ticks and their replies went stale (docs/FAULTS.md).
    let safe = u(&f, "safe_after_ticks");
    assert!(safe <= 3, "driver safe after {safe} ticks: {f}");
    let damped = u(&f, "damped_after_ticks");
    assert!(
        damped > safe && (24..=32).contains(&damped),
        "damped after {damped} ticks: {f}"
    );
    let causes = &v["safety_stops_by_cause"];
    assert_eq!(causes["damp_unhealthy_leg"].as_u64(), Some(0), "{v}");
    assert!(causes["damp_stale_command"].as_u64() >= Some(1), "{v}");
    // Detection plus the new instance's start: 0.18-0.32 s measured; iceoryx2 may wait up to
    // its 1 s creation_timeout for connections (docs/ARCHITECTURE.md, known compromises).
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(
        (100.0..2500.0).contains(&back),
        "planner back after {back} ms: {f}"
    );
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
    // Stood up again: damped, then the new planner's stand-up (recover = "stand").
    let h = v["final_height_m"].as_f64().expect("final height");
    assert!(h > 0.2, "not standing at the end: {h} m: {v}");
    // The headers blame the planner for the stall's ticks (its commands never came): at least
    // the ~50 ticks until the kill. A host hiccup may add a few late ticks elsewhere.
    let planner = &v["deadline"]["misses_by_stage"]["gait_planner"];
    assert!(planner["missing"].as_u64() >= Some(45), "{}", v["deadline"]);
}

#[test]
fn an_estimator_stopped_while_trotting_is_killed_and_the_robot_walks_on() {
    let _one = one_stack();
    let (v, f, stderr) = run_with(
        "realtime",
        &["--mode", "walk", "--vx", "0.3"],
        "stop:estimator@4+2",
        "10",
        "fse",
    );
    assert!(
        stderr.contains("estimator (pid") && stderr.contains("stalled: its input is at tick"),
        "{stderr}"
    );
    assert_eq!(
        v["restarts_by_service"]["estimator"].as_u64(),
        Some(1),
        "{v}"
    );
    assert_eq!(v["restarts"].as_u64(), Some(1), "{v}\n{stderr}");
    // 53-54 ticks measured (2026-12-22); the target is 250 ms.
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (45..=125).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    let safe = u(&f, "safe_after_ticks");
    assert!(safe <= 3, "driver safe after {safe} ticks: {f}");
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(back < 2500.0, "estimator back after {back} ms: {f}");
    // Damped for ~0.2 s mid-trot, then up and walking again: no fall, and it got somewhere
    // (2.26 m in 10 s measured; the trot alone walks ~2.3 m).
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    let x = v["final_x_m"].as_f64().expect("final x");
    assert!(x > 1.2, "walked only {x} m: {v}");
}

/// A deployment that gives the estimator up after one restart, written into a temp dir.
/// `orchestrator/config/sim.toml` (paths made absolute) with `from` replaced by `to` once in
/// the estimator's `[[service]]` table, written to `dir/name`.
fn estimator_edited_deployment(
    dir: &std::path::Path,
    name: &str,
    from: &str,
    to: &str,
) -> std::path::PathBuf {
    let text = std::fs::read_to_string(stairdog::repo_root().join("orchestrator/config/sim.toml"))
        .unwrap()
        .replace("../../", &format!("{}/", stairdog::repo_root().display()));
    let at = text.find("name = \"estimator\"").unwrap();
    let (head, tail) = text.split_at(at);
    assert!(tail.contains(from), "sim.toml's estimator has {from:?}");
    let tail = tail.replacen(from, to, 1);
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, format!("{head}{tail}")).unwrap();
    path
}

fn one_restart_deployment(dir: &std::path::Path) -> std::path::PathBuf {
    estimator_edited_deployment(
        dir,
        "one_restart.toml",
        "max_restarts = 5",
        "max_restarts = 1",
    )
}

#[test]
fn systemd_gets_ready_then_watchdog_pings_only_while_supervision_is_healthy() {
    use std::os::unix::net::UnixDatagram;
    use std::time::{Duration, Instant};
    let _one = one_stack();
    let prefix = unique_prefix("wd");
    let dir = std::env::temp_dir().join(&prefix);
    let config = one_restart_deployment(&dir);
    let socket_path = dir.join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut run = stairdog::Run::up_with_env(
        config.to_str().unwrap(),
        &prefix,
        &[
            ("NOTIFY_SOCKET", socket_path.to_str().unwrap()),
            ("WATCHDOG_USEC", "400000"),
        ],
    )
    .unwrap();
    let mut messages: Vec<(Instant, String)> = Vec::new();
    let receive_for = |d: Duration, messages: &mut Vec<(Instant, String)>| {
        let t0 = Instant::now();
        let mut buf = [0u8; 512];
        while t0.elapsed() < d {
            if let Ok(n) = socket.recv(&mut buf) {
                messages.push((
                    Instant::now(),
                    String::from_utf8_lossy(&buf[..n]).trim().to_owned(),
                ));
            }
        }
    };
    // READY=1 once every service is up, then WATCHDOG=1 about every 0.2 s.
    let t0 = Instant::now();
    while !messages.iter().any(|(_, m)| m.contains("READY=1"))
        && t0.elapsed() < Duration::from_secs(60)
    {
        receive_for(Duration::from_millis(200), &mut messages);
    }
    assert!(
        messages.iter().any(|(_, m)| m.contains("READY=1")),
        "no READY=1:\n{}",
        run.log()
    );
    messages.clear();
    receive_for(Duration::from_secs(1), &mut messages);
    let pings = messages.iter().filter(|(_, m)| m == "WATCHDOG=1").count();
    assert!(
        (3..=7).contains(&pings),
        "{pings} pings in 1 s: {messages:?}"
    );
    // Kill the estimator twice: one restart is allowed, the second exit gives it up.
    let estimator = || {
        stairdog::pids_with_arg(&prefix).into_iter().find(|p| {
            std::fs::read_to_string(format!("/proc/{p}/comm"))
                .is_ok_and(|c| c.trim() == "estimator")
        })
    };
    for round in 0..2 {
        let pid =
            estimator().unwrap_or_else(|| panic!("no estimator in round {round}:\n{}", run.log()));
        if round == 1 {
            // Forget the pings queued so far: from here on only those after the give-up count.
            socket.set_nonblocking(true).unwrap();
            let mut buf = [0u8; 512];
            while socket.recv(&mut buf).is_ok() {}
            socket.set_nonblocking(false).unwrap();
            messages.clear();
        }
        let _ = std::process::Command::new("kill")
            .args(["-KILL", &pid.to_string()])
            .status();
        let t0 = Instant::now();
        while estimator() == Some(pid) && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        // Wait for the new instance (round 0) to be up before the next kill.
        let t0 = Instant::now();
        while round == 0
            && estimator().is_none_or(|p| p == pid)
            && t0.elapsed() < Duration::from_secs(10)
        {
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    receive_for(Duration::from_secs(1), &mut messages);
    let log = run.log();
    assert!(
        log.contains("restart budget exhausted (1 restarts in 30 s): given up, safe stop"),
        "{log}"
    );
    // ~1.5 s since the last kill: a healthy supervisor would have pinged ~7 times; at most the
    // one that may have gone out in the 5 ms before it noticed the exit.
    let late = messages.iter().filter(|(_, m)| m == "WATCHDOG=1").count();
    assert!(
        late <= 1,
        "watchdog still fed after the give-up: {messages:?}"
    );
    assert!(
        estimator().is_none(),
        "a given-up service is not started again"
    );
    run.signal(15);
    assert!(
        run.wait_exit(Duration::from_secs(10)).is_some(),
        "{}",
        run.log()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_mpc_solver_degrades_without_a_safe_stop() {
    let _one = one_stack();
    let (v, f, stderr) = standing_with("kill:mpc_solver@4", "8", "fkm");
    // on_loss = "degrade": the planner's static force distribution carries the robot.
    assert!(!stderr.contains("safe stop"), "{stderr}");
    assert!(u(&f, "detected_after_ticks") <= 15, "{f}");
    assert!(
        f["recovered_after_ms"]
            .as_f64()
            .is_some_and(|ms| ms < 3000.0),
        "{f}"
    );
    // No damping while it was gone (a realtime hold of a tick or two may happen anyway).
    assert_eq!(f["damped_after_ticks"], Value::Null, "{f}");
    assert_eq!(v["restarts"].as_u64(), Some(1), "{v}\n{stderr}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
}

#[test]
fn a_poisoned_operator_command_is_rejected_and_counted_and_the_robot_stands_on() {
    let _one = one_stack();
    let (v, f, stderr) = standing_with("nan:operator_command@4", "7", "fnan");
    assert_eq!(
        (f["kind"].as_str(), f["target"].as_str()),
        (Some("nan"), Some("operator_command"))
    );
    assert!(
        stderr.contains("fault: a poisoned operator_command published"),
        "{stderr}"
    );
    // Exactly the one poisoned message is refused (the good ones re-published every 100 ms
    // are taken); the planner's heartbeat (10 Hz) tells within ~50 ticks.
    assert_eq!(f["rejections"].as_u64(), Some(1), "{f}");
    let detected = u(&f, "detected_after_ticks");
    assert!(detected <= 75, "detected after {detected} ticks: {f}");
    assert_eq!(v["rejected_operator_commands"].as_u64(), Some(1), "{v}");
    // Nothing else happened: no restart, no damping until the refusal was seen, no fall.
    // (Not `safety_stops == 0`: on a loaded host realtime jitter alone makes the driver hold
    // and damp now and then, measured 1 + 1 entries with 118 missed commands in 3500 ticks.)
    assert_eq!(v["restarts"].as_u64(), Some(0), "{v}");
    assert_eq!(f["damped_after_ticks"], Value::Null, "{f}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    // The refused message changed nothing: the robot is still standing at its height.
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "final height {h} m: {v}");
}

// Faults of the simulated hardware, injected by the simulator itself to the tick: lockstep,
// so each run is the same run (detection figures are exact, not load-dependent).

/// The figures every hardware fault must show: the sim injected it at its tick, the counter
/// that must notice it did, and nothing bad reached a motor.
fn counted(f: &Value) -> u64 {
    u(f, "counted")
}

#[test]
fn a_frozen_imu_is_detected_by_the_estimator_and_the_robot_stays_safe() {
    let _one = one_stack();
    let (v, f, stderr) = run_with(
        "lockstep",
        &["--mode", "walk", "--vx", "0.2"],
        "imu_freeze@4+1",
        "8",
        "fif",
    );
    assert_eq!(
        (
            f["kind"].as_str(),
            f["target"].as_str(),
            f["counter"].as_str()
        ),
        (Some("imu_freeze"), Some("imu"), Some("imu_frozen_entries")),
        "{f}"
    );
    // One frozen episode. The sample of the injection tick (2000) is the first repeat; the
    // estimator judges it frozen at the 5th (imu_frozen_after_ticks): tick 2004. Measured 4
    // in every lockstep run (the entry is dated by the estimator's own gauge).
    assert_eq!(counted(&f), 1, "{f}\n{stderr}");
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (4..=5).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    // The estimator takes the IMU back at the first new sample: the window's end, 1 s (500
    // ticks) after the injection; measured 1000.0 ms (one tick of slack).
    let back = f["recovered_after_ms"].as_f64().expect("thawed");
    assert!(
        (1000.0..=1002.0).contains(&back),
        "IMU usable again after {back} ms: {f}"
    );
    // Every frozen tick is an invalid-IMU tick and an invalid BodyState: ticks 2004..2499,
    // 496 (measured 496; before the fix the heartbeat counter was the consecutive count and
    // read 0 after the thaw). The planner refuses the same ticks' input (measured 497: the
    // frozen ticks plus one more; a margin of 4 either way).
    let c = &v["counters"];
    let frozen_ticks = c["estimator"]["invalid_imu_ticks"].as_u64().unwrap();
    assert_eq!(frozen_ticks, 496, "{c}");
    assert_eq!(
        c["estimator"]["invalid_output_ticks"].as_u64(),
        Some(frozen_ticks),
        "{c}"
    );
    let refused = c["gait_planner"]["invalid_input_ticks"].as_u64().unwrap();
    assert!((492..=500).contains(&refused), "{c}");
    // Without attitude the walking planner degrades to damping: the robot sits down (the sim
    // calls it a fall, measured at 4.56 s), softly (measured 0.49 m/s), and walks on after
    // the thaw at its height (measured 0.259 m at the end).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 0.8, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "not up again: {h} m: {v}");
    // It never needed the driver's safety layer: the planner's damping did it.
    assert_eq!(v["safety_stops"].as_u64(), Some(0), "{v}");
}

#[test]
fn corrupted_replies_are_rejected_and_counted_and_the_robot_stands_on() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("can_corrupt:FL@4+1:0.3", "7", "fcc");
    assert_eq!(
        (f["target"].as_str(), f["counter"].as_str()),
        (Some("bus FL"), Some("rejected_frames")),
        "{f}"
    );
    // 3 replies x 500 ticks x 0.3 = ~450 corrupted (measured 456), of which the wrong ids
    // and lengths (two kinds of three) are rejectable: ~300 expected, measured 210 (a flipped
    // id bit can land on another valid motor id of the bus and then decodes, wrongly; the
    // same run gives the same figures every time). Bounds: 150-300.
    let rejected = counted(&f);
    assert!(
        (150..=300).contains(&rejected),
        "{rejected} rejected: {f}\n{stderr}"
    );
    let corrupted = v["frames_corrupted"].as_u64().expect("sim count");
    assert!(
        corrupted >= rejected && (350..=550).contains(&corrupted),
        "{corrupted} corrupted, {rejected} rejected"
    );
    // The first corrupted reply comes in the injection tick and is rejected in it: dated by
    // the driver's episode gauge, measured 0 (was 70-213, the next 10 Hz heartbeat's sim tick,
    // different every run). A tick of slack.
    assert!(u(&f, "detected_after_ticks") <= 1, "{f}");
    // A flipped data bit can set a reply's fault bits: the driver damps every joint for the
    // tick(s) the bit is set (measured 23 motor-fault entries, the first 18 ticks in), and the
    // robot stands on (measured trunk down speed 0.0005 m/s, final 0.238 m).
    let c = &v["counters"]["can_driver"];
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= 100, "{f}");
    assert!(c["motor_fault_entries"].as_u64().unwrap() > 0, "{c}");
    assert_eq!(
        v["restarts"].as_u64(),
        Some(0),
        "the driver did not crash: {stderr}"
    );
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "final height {h} m: {v}");
}

#[test]
fn dropped_frames_make_a_leg_unhealthy_and_the_robot_survives() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("can_drop:RR@4+1:0.6", "7", "fcd");
    assert_eq!(f["counter"].as_str(), Some("unhealthy_leg_ticks"), "{f}");
    // Five lost replies in a row (0.6^5 = 8 % per joint and tick) make a joint stale: the
    // first stale joint is at the injection tick + 4 (the 5th lost reply), measured 4 (dated
    // by the driver's episode gauge; was 49-249, the next heartbeat's sim tick). The leg is
    // then unhealthy on most ticks of the window (measured 385 of 500; bounds 300-500).
    let detected = u(&f, "detected_after_ticks");
    assert!((4..=10).contains(&detected), "{f}\n{stderr}");
    let unhealthy = counted(&f);
    assert!((300..=500).contains(&unhealthy), "{f}");
    // Frames lost both ways: 3 requests + 3 replies x 500 ticks x 0.6 = 1800 at most (a
    // request lost means no reply to lose): measured 1259.
    let dropped = v["frames_dropped"].as_u64().unwrap();
    assert!((1000..=1500).contains(&dropped), "{v}");
    // The driver damps the unhealthy leg (measured 33 entries, the first with the detection).
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= detected + 1, "{f}");
    assert_eq!(v["restarts"].as_u64(), Some(0), "{stderr}");
    // The robot sags on the damped leg (the sim calls it a fall, measured at 4.65 s), softly
    // (measured 0.42 m/s), and stands up again after the window (measured 0.238 m).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 0.8, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "not up again: {h} m: {v}");
}

#[test]
fn a_motor_fault_bit_damps_the_robot_down_softly_within_a_tick_or_two() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("motor_fault:FL_knee@4", "7", "fmf");
    assert_eq!(
        (f["target"].as_str(), f["counter"].as_str()),
        (Some("FL_knee"), Some("motor_fault_entries")),
        "{f}"
    );
    assert_eq!(counted(&f), 1, "one fault episode: {f}\n{stderr}");
    // The reply of the tick after the fault carries the bit; the driver damps in that tick.
    let detected = u(&f, "detected_after_ticks");
    assert!(detected <= 2, "detected after {detected} ticks: {f}");
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= detected + 1, "damped after {damped} ticks: {f}");
    let c = &v["counters"]["can_driver"];
    assert_eq!(c["motor_fault_entries"].as_u64(), Some(1), "{c}");
    // It lies down damped: softly, and stays down (the fault lasts).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!(h < 0.2, "still standing at {h} m on a limp knee: {v}");
}

#[test]
fn poisoned_chain_messages_are_refused_by_their_consumers() {
    let _one = one_stack();
    for (fault, tag) in [("nan:joint_command@4", "fnj"), ("nan:body_state@4", "fnb")] {
        let (v, f, stderr) = standing_with(fault, "7", tag);
        assert!(stderr.contains("fault: a poisoned"), "{fault}: {stderr}");
        assert_eq!(f["counter"].as_str(), Some("rejected_inputs"), "{f}");
        // At least the poison (a realtime run may refuse nothing else; a stale or restarted
        // port nothing either: no restart happened).
        let n = u(&f, "rejections");
        assert!((1..=3).contains(&n), "{fault}: {n} rejections: {f}");
        assert!(u(&f, "detected_after_ticks") <= 75, "{fault}: {f}");
        assert_eq!(v["restarts"].as_u64(), Some(0), "{fault}: {v}");
        assert_eq!(f["damped_after_ticks"], Value::Null, "{fault}: {f}");
        assert_eq!(v["fell"], Value::Bool(false), "{fault}: {v}");
    }
}

#[test]
fn a_slow_estimator_shows_as_the_chain_over_budget_on_the_window_ticks_only() {
    let _one = one_stack();
    // 2 ms of sleep inside every estimator step from 4 s for 1 s: the chain's compute (the
    // stages' step times) is over the 1.6 ms budget on exactly those 500 ticks. Lockstep: the
    // driver waits for the late command, so nothing else changes.
    let (v, f, stderr) = lockstep_standing_with("slow:estimator@4+1:2", "6", "fsl");
    assert_eq!(
        (
            f["kind"].as_str(),
            f["target"].as_str(),
            f["counter"].as_str()
        ),
        (
            Some("slow"),
            Some("estimator"),
            Some("chain_over_budget_ticks")
        ),
        "{f}"
    );
    // The window's ticks, each once: measured 500 in three runs. The step times are wall
    // times even in lockstep, so a step preempted on a loaded host (load ~12 here) can go
    // over the budget outside the window too: a margin of 3 ticks after it (the count runs
    // from the injection to the run's end).
    let counted = counted(&f);
    assert!((500..=503).contains(&counted), "{f}\n{stderr}");
    // Nothing outside it beyond such a preempted tick: before the injection the chain was
    // over budget on at most 3 ticks (measured 0 and 1; the chain's compute is ~0.2-0.6 ms).
    let c = &v["counters"]["can_driver"];
    let total = c["chain_over_budget_ticks"].as_u64().unwrap();
    assert!(total - counted <= 3, "{total} over budget in all: {c}");
    assert!(
        c["chain_compute_max_us"].as_u64().unwrap() >= 2000,
        "the sleep is in the chain's compute: {c}"
    );
    // The counter has no episode gauge (the driver's 24 heartbeat slots are taken): the
    // detection is dated to the sim tick of the next 10 Hz heartbeat, measured 20 and 27
    // ticks; bounded by a heartbeat at the fastest lockstep pace seen (~2500 ticks/s).
    assert!(u(&f, "detected_after_ticks") <= 300, "{f}");
    // Late is not lost in lockstep: no missed command, no hold, no damping, no fall.
    assert_eq!(c["missed_commands"].as_u64(), Some(0), "{c}");
    assert_eq!(v["safety_stops"].as_u64(), Some(0), "{v}");
    assert_eq!(v["safety_holds"].as_u64(), Some(0), "{v}");
    assert_eq!(v["restarts"].as_u64(), Some(0), "{v}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "final height {h} m: {v}");
}

/// `orchestrator/config/sim.toml` with `recover = "stay_down"` for the estimator.
fn stay_down_deployment(dir: &std::path::Path) -> std::path::PathBuf {
    estimator_edited_deployment(
        dir,
        "stay_down.toml",
        "recover = \"stand\"",
        "recover = \"stay_down\"",
    )
}

/// (t_s, height above the ground) of every tick of a run's truth.csv.
fn heights(truth_csv: &std::path::Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(truth_csv).unwrap();
    let mut lines = text.lines();
    let cols: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let (t, h) = (col("t_s"), col("height_above_ground_m"));
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[t].parse().unwrap(), v[h].parse().unwrap())
        })
        .collect()
}

#[test]
fn a_stay_down_service_keeps_the_robot_down_after_its_return_until_an_operator_command() {
    let _one = one_stack();
    let prefix = unique_prefix("fsd");
    let dir = std::env::temp_dir().join(&prefix);
    let deployment = stay_down_deployment(&dir);
    let out = dir.join("run");
    let args: Vec<String> = [
        "--config",
        deployment.to_str().unwrap(),
        "--clock",
        "realtime",
        "--mode",
        "stand",
        "--duration",
        "15",
        "--fault",
        "kill:estimator@4",
        "--prefix",
        &prefix,
        "--out",
        out.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let sim = std::thread::spawn(move || {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        sim_json(&a)
    });
    // The run registers itself before its services start; the stack stands by ~2 s of sim
    // time, the kill comes at 4 s and the damped robot lies on the ground ~3 s later. The
    // command goes ~10 s after the registration (sim time ~8-9 s).
    let runs = std::env::var_os("STAIRDOG_RUN_DIR")
        .map_or_else(|| "/tmp/stairdog/runs".into(), std::path::PathBuf::from);
    let registered = std::time::Instant::now();
    while !runs.join(format!("{prefix}.txt")).exists() {
        assert!(
            registered.elapsed().as_secs() < 30,
            "the run never registered"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_secs(8));
    let status = std::process::Command::new(stairdog::target_bin("stairdog").unwrap())
        .args(["status", "--once", "--prefix", &prefix])
        .output()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(10).saturating_sub(registered.elapsed()));
    let cmd = std::process::Command::new(stairdog::target_bin("stairdog").unwrap())
        .args(["command", "--prefix", &prefix, "--mode", "stand"])
        .output()
        .unwrap();
    let after = std::process::Command::new(stairdog::target_bin("stairdog").unwrap())
        .args(["status", "--once", "--prefix", &prefix])
        .output()
        .unwrap();
    let (v, stderr) = sim.join().unwrap();
    let after = String::from_utf8_lossy(&after.stdout);
    assert!(
        after.contains(&format!("run {prefix}")) && !after.contains("held down"),
        "stairdog status after the command:\n{after}"
    );
    assert!(
        cmd.status.success(),
        "stairdog command: {}",
        String::from_utf8_lossy(&cmd.stderr)
    );
    let shown = String::from_utf8_lossy(&status.stdout);
    assert!(
        shown.contains("robot held down after estimator's loss"),
        "stairdog status before the command:\n{shown}{}",
        String::from_utf8_lossy(&status.stderr)
    );
    assert!(pids_with_arg(&prefix).is_empty(), "processes left behind");
    let f = &v["faults"][0];
    assert_eq!(f["held_down"].as_bool(), Some(true), "{v}\n{stderr}");
    assert!(
        f["recovered_after_ms"].as_f64().is_some(),
        "the estimator came back: {f}"
    );
    assert!(stderr.contains("recover = \"stay_down\""), "{stderr}");
    assert!(
        stderr.contains("the safe stop held for it is released"),
        "{stderr}"
    );
    let h = heights(&out.join("truth.csv"));
    let _ = std::fs::remove_dir_all(&dir);
    let at = |t: f64| {
        h.iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .unwrap()
            .1
    };
    assert!(at(3.9) > 0.2, "stood before the kill: {}", at(3.9));
    // With recover = "stand" the robot stands again within ~2 s of the estimator's return;
    // held down it lies on the ground 2.5-3.5 s after the kill.
    let down = h
        .iter()
        .filter(|(t, _)| (6.5..=7.5).contains(t))
        .map(|(_, z)| *z)
        .fold(0.0, f64::max);
    assert!(
        down < 0.10,
        "stayed down: highest trunk {down} m at 6.5-7.5 s"
    );
    // The damping let it down softly.
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
    // The operator's command stood it up again.
    let end = h.last().unwrap().1;
    assert!(end > 0.2, "standing at the end: {end} m\n{stderr}");
    assert_eq!(v["bad_commands_to_motors"].as_u64(), Some(0), "{v}");
}
