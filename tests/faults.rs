//! Process-level fault injection (`stairdog sim --fault`) of the stack's processes: killed,
//! SIGSTOPped and slow services, in realtime where the fault is a timing one (in lockstep a
//! dead chain makes the sim wait 500 ms per tick, so sim time crawls and nothing is learnt
//! about the robot). Asserted: the supervisor's detection (ticks), the driver's hold/damping
//! (ticks), the restart and the robot's outcome. The simulated hardware's faults and poisoned
//! messages are in tests/faults_hardware.rs.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::faults::{lockstep_standing_with, one_stack, run_with, standing_with, u};
use stairdog::{pids_with_arg, sim_json, unique_prefix};

/// The driver's first hold (or damp), in ticks from the fault's tick: issue 14 asks for 3
/// ticks from the chain breaking, but a realtime fault's tick is the first ground-truth tick at
/// or past T that the orchestrator saw, and it looks every 5 ms (2.5 ticks), so the signal lands
/// 0-3 ticks after that tick. Measured 0-1 mostly; 4 once in CI (2026-12-22, kill:estimator:
/// held and damped in the same tick, the chain having broken that late).
const SAFE_TICKS_MAX: u64 = 5;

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
    // The chain stops at once: the driver holds the last command from the next tick on
    // (counted from the fault's tick: see SAFE_TICKS_MAX).
    let safe = u(&f, "safe_after_ticks");
    assert!(
        safe <= SAFE_TICKS_MAX,
        "driver safe after {safe} ticks: {f}"
    );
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
    assert!(
        safe <= SAFE_TICKS_MAX,
        "driver safe after {safe} ticks: {f}"
    );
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
    assert!(
        safe <= SAFE_TICKS_MAX,
        "driver safe after {safe} ticks: {f}"
    );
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
    let text = stairdog::shipped_sim_deployment().unwrap();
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

/// A realtime trot at 0.3 m/s with `fault` (the MPC's faults: standing uses no MPC, so only a
/// trot shows the planner's fallback); as [`standing_with`].
fn trotting_with(fault: &str, duration: &str, tag: &str) -> (Value, Value, String) {
    run_with(
        "realtime",
        &["--mode", "walk", "--vx", "0.3"],
        fault,
        duration,
        tag,
    )
}

/// What every MPC fault must leave: no safe stop of its own (the planner's static force
/// distribution carries the robot, `on_loss = "degrade"`), the trot went on, and the MPC's
/// answers were used again afterwards.
fn trotted_on_without_the_mpc(v: &Value, stderr: &str) {
    assert!(!stderr.contains("safe stop"), "{stderr}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    // A 10 s trot at 0.3 m/s walks 2.30-2.33 m, with or without these faults (measured
    // 2026-12-22); a robot that stopped or fell short would not reach 2.0 m.
    let x = v["final_x_m"].as_f64().expect("final x");
    assert!(x > 2.0, "walked only {x} m: {v}");
    // The MPC answered again after the fault: without a fault ~248 answers are taken in this
    // run (~90 of them before 4 s); measured 201 after a 2 s hang, 249 slowed.
    let g = &v["counters"]["gait_planner"];
    assert!(u(g, "mpc_accepted") >= 150, "{g}");
}

#[test]
fn a_killed_mpc_solver_degrades_to_the_static_forces_and_the_robot_trots_on() {
    let _one = one_stack();
    let (v, f, stderr) = trotting_with("kill:mpc_solver@4", "10", "fkm");
    assert!(u(&f, "detected_after_ticks") <= 15, "{f}");
    // Back within 200 ms is issue 14's target; measured 22-44 ms on an idle host and up to
    // 434 ms beside a disk-writing loop (docs/FAULTS.md), so a loaded CI host gets 1 s.
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(back < 1000.0, "MPC back after {back} ms: {f}");
    assert_eq!(v["restarts"].as_u64(), Some(1), "{v}\n{stderr}");
    trotted_on_without_the_mpc(&v, &stderr);
}

#[test]
fn a_hung_mpc_solver_is_killed_on_its_heartbeat_timeout_and_the_robot_trots_on() {
    let _one = one_stack();
    // SIGSTOP for 3 s: the MPC is not a chain stage (its answers may come late by design), so
    // its heartbeat timeout, 2 s, finds it.
    let (v, f, stderr) = trotting_with("stop:mpc_solver@4+3", "10", "fhm");
    assert!(
        stderr.contains("mpc_solver (pid") && stderr.contains("stalled: no heartbeat for"),
        "{stderr}"
    );
    // 2 s after its last heartbeat (10 Hz): 950-1000 ticks after the stop; measured 963.
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (900..=1150).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    assert_eq!(
        v["restarts_by_service"]["mpc_solver"].as_u64(),
        Some(1),
        "{v}"
    );
    // The new instance's first heartbeat, from the stop: measured 1950 ms (the kill at ~1926).
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    let killed_ms = detected as f64 * 2.0;
    assert!(
        back > killed_ms && back - killed_ms < 1000.0,
        "MPC back {back} ms after the stop, killed at {killed_ms} ms: {f}"
    );
    // The planner used its fallback for the hang: measured 958 ticks (13 in a run without
    // faults, at the start of the trot).
    let g = &v["counters"]["gait_planner"];
    let fallback = u(g, "mpc_fallback_ticks");
    assert!(
        fallback + 100 >= detected && fallback <= detected + 600,
        "{fallback} fallback ticks for a {detected}-tick hang: {g}"
    );
    trotted_on_without_the_mpc(&v, &stderr);
}

#[test]
fn a_slow_mpc_solver_is_covered_by_the_fallback_and_not_restarted() {
    let _one = one_stack();
    // 40 ms of sleep in every solve for 2 s: each answer misses its 15-tick (30 ms) budget,
    // the planner uses the static forces meanwhile, and the MPC keeps its heartbeat.
    let (v, f, stderr) = trotting_with("slow:mpc_solver@4+2:40", "10", "fsm");
    assert_eq!(
        (f["kind"].as_str(), f["counter"].as_str()),
        (Some("slow"), Some("mpc_fallback_ticks")),
        "{f}"
    );
    // Fallback on much of the window's 1000 ticks: measured 826 on an idle host (and 13
    // outside faults), 546 in a clean-clone CI run on a loaded one (2026-12-22: how long each
    // late answer stays fresh depends on the host's pace). Without the fallback it would be 0.
    let counted = u(&f, "counted");
    assert!((300..=1100).contains(&counted), "{f}");
    // Dated by the planner's 10 Hz heartbeat: measured 52 ticks idle, 421 in that CI run;
    // inside the 2 s (1000-tick) window either way.
    assert!(u(&f, "detected_after_ticks") <= 600, "{f}");
    assert_eq!(v["restarts"].as_u64(), Some(0), "{v}\n{stderr}");
    trotted_on_without_the_mpc(&v, &stderr);
}

#[test]
fn a_killed_driver_is_restarted_and_the_robot_stands_up_afresh() {
    let _one = one_stack();
    // The shipped sim deployment restarts the driver; the motors' own 10 ms command timeout
    // damps them while it is gone (tests/sim.rs shows the damped robot lying down softly
    // when the driver is not restarted).
    let (v, f, stderr) = standing_with("kill:can_driver@4", "9", "fkd");
    assert!(
        stderr.contains("can_driver (pid") && stderr.contains("restart 1 of at most"),
        "{stderr}"
    );
    assert!(u(&f, "detected_after_ticks") <= 5, "{f}");
    assert_eq!(
        v["restarts_by_service"]["can_driver"].as_u64(),
        Some(1),
        "{v}"
    );
    // Measured 28-63 ms (2026-12-22, idle host); issue 14 sets no target for the driver.
    let back = f["recovered_after_ms"].as_f64().expect("recovered");
    assert!(back < 1000.0, "driver back after {back} ms: {f}");
    // The new driver starts damped and the planner, seeing it, goes passive and stands up
    // afresh (never straight back to stiff stance gains): measured 1 or 2 (a realtime
    // unhealthy-leg damping can add one).
    let g = &v["counters"]["gait_planner"];
    assert!(u(g, "driver_damped_restarts") >= 1, "{g}");
    // Down softly if at all (measured 0.0005-0.77 m/s), and standing at the end (0.238 m).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    let h = v["final_height_m"].as_f64().expect("final height");
    assert!(h > 0.2, "not standing at the end: {h} m: {v}");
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
    // The window's ticks, each once: measured 500 in three runs (a CI run counted 499 before
    // the count's base was read from a heartbeat older than the window). The step times are wall
    // times even in lockstep, so a step preempted on a loaded host can go over the budget
    // outside the window too (the count runs from the injection to the run's end, 500 more
    // ticks): clean-clone CI runs counted 504 and 526 (2026-12-22). A margin of 100 still
    // tells the window (500) from the window and everything after it (~1000).
    let counted = u(&f, "counted");
    assert!((500..=600).contains(&counted), "{f}\n{stderr}");
    // Nothing outside it beyond such preempted ticks: before the injection the chain was
    // over budget on 0 or 1 ticks in the runs measured (its compute is ~0.2-0.6 ms); the
    // bound is the same loaded-host margin as above.
    let c = &v["counters"]["can_driver"];
    let total = c["chain_over_budget_ticks"].as_u64().unwrap();
    assert!(total - counted <= 100, "{total} over budget in all: {c}");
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
    // `<prefix>.<orchestrator pid>.txt`
    let registered_file = || {
        std::fs::read_dir(&runs)
            .into_iter()
            .flatten()
            .flatten()
            .any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with(&format!("{prefix}.")) && name.ends_with(".txt")
            })
    };
    while !registered_file() {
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
