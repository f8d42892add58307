//! Process-level tests of the simulated robot and the driver: the stand-up through real motor
//! frames, lockstep determinism, the motors' own timeout when the driver dies, and bad input to
//! the orchestrator.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::faults::one_stack;
use stairdog::{
    pids_with_arg, repo_root, sim_json, target_bin, unique_prefix, wait_all_running, wait_sim_time,
};
use std::process::{Command, Stdio};
use std::time::Duration;

// One stack at a time (`one_stack`): each test here runs the whole stack, and the realtime one
// must not share the two cores with a lockstep run going as fast as it can (the test harness
// runs tests in parallel threads).

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing in {v}"))
}

#[test]
fn lockstep_stand_up_through_motor_frames_is_deterministic() {
    let _one = one_stack();
    let dir = std::env::temp_dir().join(unique_prefix("det"));
    let (a_dir, b_dir) = (dir.join("a"), dir.join("b"));
    let common = [
        "--world",
        "flat",
        "--duration",
        "5",
        "--seed",
        "3",
        "--mode",
        "stand",
    ];
    let (a, _) = sim_json(&[&common[..], &["--out", a_dir.to_str().unwrap_or_default()]].concat());
    let (b, _) = sim_json(&[&common[..], &["--out", b_dir.to_str().unwrap_or_default()]].concat());

    // The stand: 0.25 +- 0.02 m within 3 s, holds, and the feet carry the robot's weight.
    let stand = a["stand_time_s"].as_f64().unwrap_or(f64::INFINITY);
    assert!(stand <= 3.0, "stood up at {stand} s: {a}");
    assert!((f(&a, "final_height_m") - 0.25).abs() <= 0.02, "{a}");
    let (force, weight) = (f(&a, "foot_force_sum_n"), f(&a, "weight_n"));
    assert!(
        (force / weight - 1.0).abs() <= 0.05,
        "foot forces {force} N vs m g {weight} N"
    );
    assert!((weight - 8.5 * 9.81).abs() < 3.0, "model weight {weight} N");
    assert_eq!(a["fell"], Value::Bool(false));
    // Lockstep: no stage stalled; the chain-compute deadline figure is present (a number, its
    // value is the host's timing and is not asserted here).
    assert_eq!(a["lockstep_stalls"].as_u64(), Some(0), "{a}");
    assert!(a["deadline_misses"].as_u64().is_some(), "{a}");
    assert_eq!(a["safety_stops"].as_u64(), Some(0), "{a}");
    assert_eq!(a["ticks"].as_u64(), Some(2500));

    // Determinism: the JSON differs only in wall-clock figures, the truth logs are byte-identical.
    let strip = |mut v: Value| {
        if let Some(o) = v.as_object_mut() {
            for k in [
                "wall_time_s",
                "out_dir",
                // The run folder's pictures: paths inside out_dir.
                "pictures",
                "deadline_misses",
                "chain_over_budget_ticks",
                "chain_compute_max_us",
            ] {
                o.remove(k);
            }
            // The same wall-clock figures among the counters by name.
            if let Some(d) = o
                .get_mut("counters")
                .and_then(|c| c.get_mut("can_driver"))
                .and_then(Value::as_object_mut)
            {
                d.remove("chain_compute_max_us");
                d.remove("chain_over_budget_ticks");
            }
        }
        v
    };
    assert_eq!(strip(a.clone()), strip(b.clone()));
    let la = std::fs::read(a_dir.join("truth.csv")).expect("truth a");
    let lb = std::fs::read(b_dir.join("truth.csv")).expect("truth b");
    assert!(
        la.len() > 100_000,
        "truth log too short: {} bytes",
        la.len()
    );
    assert!(la == lb, "truth logs differ");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn killing_the_driver_while_standing_lets_the_motors_damp_the_robot_down_softly() {
    let _one = one_stack();
    let prefix = unique_prefix("kill");
    let dir = std::env::temp_dir().join(&prefix);
    let config = repo_root().join("tests/scenarios/driver_no_restart.toml");
    let child = Command::new(target_bin("stairdog").expect("stairdog binary"))
        .args([
            "sim",
            "--clock",
            "realtime",
            "--duration",
            "11",
            "--mode",
            "stand",
            "--json",
            "--prefix",
            &prefix,
        ])
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // Wait until every service ticks (a cold start can take seconds) and the robot has had 5 s
    // of simulated time to stand up (it stands in about 1.1 s, and a realtime input glitch
    // longer than the planner's resume window restarts the stand-up), then kill the driver hard.
    wait_all_running(&prefix, Duration::from_secs(60));
    let before_kill = wait_sim_time(&prefix, 5000, Duration::from_secs(60));
    let driver = pids_with_arg(&prefix)
        .into_iter()
        .find(|p| {
            std::fs::read(format!("/proc/{p}/cmdline")).is_ok_and(|c| {
                c.starts_with(b"/") && String::from_utf8_lossy(&c).contains("can_driver")
            })
        })
        .expect("driver running");
    let _ = Command::new("kill")
        .args(["-KILL", &driver.to_string()])
        .status();
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("can_driver (pid") && stderr.contains("killed by signal SIGKILL"),
        "the death must be reported: {stderr}"
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    // It had stood, then sank to the ground (lying height ~0.055 m, belly down) without a hard impact.
    assert!(
        v["stand_time_s"].as_f64().is_some(),
        "never stood before the kill: {v}\nstatus before the kill:\n{before_kill}\nstderr:\n{stderr}"
    );
    assert!(
        f(&v, "final_height_m") < 0.16,
        "robot did not settle down: {v}"
    );
    // Lying after having stood is a fall by the one rule (low over the ground, trunk on it).
    assert_eq!(v["fell"], Value::Bool(true), "{v}");
    let impact = f(&v, "max_trunk_down_speed_low_m_s");
    assert!(impact < 1.0, "trunk came down at {impact} m/s");
    assert!(pids_with_arg(&prefix).is_empty(), "processes left behind");
    let _ = std::fs::remove_dir_all(&dir);
}

fn up_with(config_text: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(unique_prefix("cfg"));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("bad.toml");
    std::fs::write(&path, config_text).expect("write");
    let out = Command::new(target_bin("stairdog").expect("stairdog binary"))
        .args(["up", "--config"])
        .arg(&path)
        .output()
        .expect("run");
    let _ = std::fs::remove_dir_all(&dir);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_deployment_files_are_one_line_errors_naming_the_problem() {
    let _one = one_stack();
    let good = stairdog::shipped_sim_deployment().expect("sim.toml");
    let (ok, err) = up_with(&good.replace(
        "grace_period_s = 1.5",
        "grace_period_s = 1.5\ncolour = \"red\"",
    ));
    assert!(
        !ok && err.contains("bad.toml") && err.contains("colour"),
        "{err}"
    );
    let (ok, err) = up_with(&good.replace("name = \"estimator\"", "name = \"estimater\""));
    assert!(!ok && err.contains("estimater"), "{err}");
    let (ok, err) = up_with(&good.replace("grace_period_s = 1.5", "grace_period_s = -1.0"));
    assert!(!ok && err.contains("run.grace_period_s"), "{err}");
    let (ok, err) = up_with(&good.replace(
        "name = \"mpc_solver\"",
        "name = \"mpc_solver\"\nrt_priority = 120",
    ));
    assert!(!ok && err.contains("rt_priority = 120"), "{err}");
    let (ok, err) = up_with(&good.replace("mpc.toml", "missing.toml"));
    assert!(
        !ok && err.contains("missing.toml") && err.contains("not found"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    let out = Command::new(target_bin("stairdog").expect("bin"))
        .args(["up", "--config", "/nonexistent.toml"])
        .output()
        .expect("run");
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("/nonexistent.toml")
    );
}

#[test]
fn a_restarted_service_keeps_its_earlier_counts_in_the_summary() {
    let _one = one_stack();
    // Kill the MPC solver 4 s into a lockstep trot: it is restarted, and the run's solve count
    // must still cover the whole run (the newest instance alone has only the last part).
    let prefix = unique_prefix("rst");
    let child = Command::new(target_bin("stairdog").unwrap())
        .args([
            "sim",
            "--mode",
            "walk",
            "--vx",
            "0.3",
            "--duration",
            "8",
            "--json",
        ])
        .args(["--prefix", &prefix])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_sim_time(&prefix, 4000, Duration::from_secs(60));
    let pids: Vec<u32> = pids_with_arg(&prefix)
        .into_iter()
        .filter(|p| {
            std::fs::read_to_string(format!("/proc/{p}/comm"))
                .is_ok_and(|c| c.trim() == "mpc_solver")
        })
        .collect();
    assert_eq!(pids.len(), 1, "one mpc_solver of this run: {pids:?}");
    let _ = Command::new("kill")
        .args(["-KILL", &pids[0].to_string()])
        .status();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["restarts_by_service"]["mpc_solver"].as_u64(),
        Some(1),
        "{v}"
    );
    // The planner (never restarted) asked every 15 ticks from the trot start (~2.3 s): ~190-200
    // requests. The newest instance alone cannot have answered those before the kill (at 4 s of
    // sim time or later): at least 1.7 s / 30 ms = 56 of them. The run's count must cover nearly
    // all: only the solves between the killed instance's last heartbeat (10 Hz, wall clock) and
    // its death are lost, up to 100 ms of wall time, which the lockstep's pace turns into a
    // varying number of requests (clean-clone CI runs lost 18 and 26 of 200, with the
    // restart's). 40 lies between the two: the whole run passes, the newest instance fails.
    let solves = v["mpc_solves"].as_u64().unwrap();
    let requests = v["mpc_requests"].as_u64().unwrap();
    assert!(requests >= 170, "{v}");
    assert!(
        solves + 40 >= requests,
        "solves {solves} of {requests} requests: {v}"
    );
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
}

#[test]
fn a_value_a_service_rejects_is_named_in_the_error() {
    let _one = one_stack();
    let prefix = unique_prefix("badv");
    for (args, names) in [
        (vec!["--world", "stairs", "--rise", "0.5"], "terrain.rise_m"),
        (vec!["--friction", "0"], "friction"),
    ] {
        let out = Command::new(target_bin("stairdog").unwrap())
            .arg("sim")
            .args(&args)
            .args(["--prefix", &prefix])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail: {stderr}");
        let last = stderr.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("stairdog: error: sim exited during start-up") && last.contains(names),
            "{args:?}: the one-line error must carry the sim's own reason: {stderr}"
        );
        assert!(pids_with_arg(&prefix).is_empty(), "processes left behind");
    }
}

#[test]
fn an_operator_command_out_of_the_robots_range_is_refused_with_the_limits() {
    let prefix = unique_prefix("vx9");
    let out = Command::new(target_bin("stairdog").unwrap())
        .args(["sim", "--mode", "walk", "--vx", "9", "--prefix", &prefix])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("vx_m_s = 9 is outside the robot's range [-0.8, 0.8]"),
        "{stderr}"
    );
    assert!(
        pids_with_arg(&prefix).is_empty(),
        "nothing may have started"
    );
}

#[test]
fn validate_estimation_runs_the_deployment_it_is_given() {
    // A copy whose estimator file does not exist: the first scenario must fail naming it, so
    // the scenarios run this copy and not the shipped deployment.
    let dir = std::env::temp_dir().join(unique_prefix("val"));
    std::fs::create_dir_all(&dir).expect("dir");
    let copy = stairdog::shipped_sim_deployment()
        .expect("sim.toml")
        .replace("estimator.toml", "no-such-estimator.toml");
    let path = dir.join("copy.toml");
    std::fs::write(&path, copy).expect("write");
    let out = Command::new(target_bin("stairdog").expect("stairdog binary"))
        .args(["validate-estimation", "--duration", "1", "--config"])
        .arg(&path)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("no-such-estimator.toml"), "{err}");
}
