//! Every shipped deployment file loads; bad supervision settings are refused naming the key.

use super::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every deployment file the repository ships: orchestrator/config/*.toml, tests/scenarios/*.toml.
fn shipped() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for dir in ["orchestrator/config", "tests/scenarios"] {
        for e in std::fs::read_dir(root().join(dir)).expect(dir).flatten() {
            if e.path().extension().is_some_and(|x| x == "toml") {
                v.push(e.path());
            }
        }
    }
    v.sort();
    v
}

#[test]
fn every_shipped_deployment_loads_with_a_policy_for_each_service() {
    let files = shipped();
    assert!(
        files.len() >= 3,
        "sim, robot and a test scenario: {files:?}"
    );
    for f in files {
        let d = Deployment::load(&f).unwrap_or_else(|e| panic!("{e:#}"));
        for s in &d.services {
            let p = s.policy(&d.run);
            assert!(p.heartbeat_timeout.as_secs_f64() >= MIN_HEARTBEAT_TIMEOUT_S);
            // The MPC's loss is covered by the planner; the chain's is not.
            let expect = match s.id() {
                ServiceId::Estimator | ServiceId::ContactTerrain | ServiceId::GaitPlanner => {
                    Some(OnLoss::SafeStop)
                }
                ServiceId::MpcSolver => Some(OnLoss::Degrade),
                _ => None,
            };
            if let Some(e) = expect {
                assert_eq!(p.on_loss, e, "{}: {}", f.display(), s.name);
            }
            // On the robot a damped robot waits for the operator; the simulated one stands up
            // again on its own (the fault tables measure that).
            if p.on_loss == OnLoss::SafeStop && f.ends_with("orchestrator/config/robot.toml") {
                assert_eq!(p.recover, Recover::StayDown, "{}", s.name);
            }
            if p.on_loss == OnLoss::SafeStop && f.ends_with("orchestrator/config/sim.toml") {
                assert_eq!(p.recover, Recover::Stand, "{}", s.name);
            }
        }
        d.check_operator_limits()
            .unwrap_or_else(|e| panic!("{}: {e:#}", f.display()));
    }
}

/// The shipped sim deployment with `from` replaced by `to`, loaded from a temporary copy.
fn load_edited(from: &str, to: &str) -> Result<Deployment> {
    let path = root().join("orchestrator/config/sim.toml");
    let text = std::fs::read_to_string(&path).expect("sim.toml");
    assert!(text.contains(from), "{from:?} not in sim.toml");
    let text = text.replacen(from, to, 1).replace(
        "../../",
        &format!("{}/", root().canonicalize().expect("root").display()),
    );
    // A directory of its own per call, removed when `dir` drops (no leftovers in /tmp).
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("edited.toml");
    std::fs::write(&file, text).expect("write");
    Deployment::load(&file)
}

#[test]
fn bad_supervision_settings_are_refused_naming_the_key() {
    for (from, to, expect) in [
        (
            "heartbeat_timeout_s = 2.0     # silent",
            "heartbeat_timeout_s = 0.1     # silent",
            "\"mpc_solver\": heartbeat_timeout_s = 0.1: must be in [0.3, 600] s",
        ),
        (
            "on_loss = \"degrade\"           # its loss",
            "on_loss = \"panic\"           # its loss",
            "unknown variant `panic`, expected `degrade` or `safe_stop`",
        ),
        (
            "max_restarts = 5",
            "max_restarts = 0",
            "max_restarts = 0 with restart = on_failure: it would never restart",
        ),
        (
            "restart_window_s = 30.0",
            "restart_window_s = -1.0",
            "restart_window_s = -1: must be in (0, 3600] s",
        ),
        (
            "heartbeat_timeout_s = 2.0     # silent",
            "heartbeat_timeout_secs = 2.0     # silent",
            "unknown field `heartbeat_timeout_secs`",
        ),
        (
            // The first service is the MPC solver: not a chain stage.
            "heartbeat_timeout_s = 2.0     # silent",
            "chain_stall_timeout_s = 0.1\nheartbeat_timeout_s = 2.0     # silent",
            "\"mpc_solver\": chain_stall_timeout_s is for the chain's services",
        ),
        (
            "chain_stall_timeout_s = 0.1",
            "chain_stall_timeout_s = 0.01",
            "\"gait_planner\": chain_stall_timeout_s = 0.01: must be in [0.05, 60] s",
        ),
        (
            // The MPC solver's loss does not damp the robot.
            "on_loss = \"degrade\"           # its loss",
            "recover = \"stay_down\"\non_loss = \"degrade\"           # its loss",
            "\"mpc_solver\": recover = \"stay_down\" needs on_loss = \"safe_stop\"",
        ),
        (
            "recover = \"stand\"",
            "recover = \"sit\"",
            "unknown variant `sit`, expected `stand` or `stay_down`",
        ),
        (
            "cpus = [0]",
            "cpus = []",
            "\"mpc_solver\": cpus = []: list each CPU once, at least one",
        ),
        (
            "cpus = [0]",
            "cpus = [0, 0]",
            "\"mpc_solver\": cpus = [0, 0]: list each CPU once",
        ),
        (
            "lockstep_one_cpu = true",
            "lockstep_one_cpu = 1",
            "lockstep_one_cpu",
        ),
        (
            "cpu_latency_limit_us = 0",
            "cpu_latency_limit_us = -1",
            "cpu_latency_limit_us",
        ),
        (
            "cpu_latency_limit_us = 0",
            "cpu_latency_limit_us = 1000001",
            "run.cpu_latency_limit_us = 1000001: must be at most 1000000 us",
        ),
    ] {
        let e = format!("{:#}", load_edited(from, to).expect_err(to));
        assert!(e.contains(expect), "{to}: {e}");
    }
    assert!(load_edited("max_restarts = 5", "max_restarts = 5").is_ok());
}

#[test]
fn the_chain_stall_timeout_applies_to_realtime_runs_only() {
    let mut d = Deployment::load(&root().join("orchestrator/config/sim.toml")).expect("sim");
    let planner = d
        .services
        .iter()
        .find(|s| s.name == "gait_planner")
        .cloned();
    let planner = planner.expect("planner");
    d.run.clock = ClockMode::Realtime;
    assert_eq!(
        planner.policy(&d.run).chain_stall_timeout,
        Some(Duration::from_millis(100))
    );
    d.run.clock = ClockMode::Lockstep;
    assert_eq!(planner.policy(&d.run).chain_stall_timeout, None);
    let mpc = d
        .services
        .iter()
        .find(|s| s.name == "mpc_solver")
        .expect("mpc");
    d.run.clock = ClockMode::Realtime;
    assert_eq!(mpc.policy(&d.run).chain_stall_timeout, None);
}

#[test]
fn the_robots_priorities_go_onto_the_simulated_robot_and_the_simulator_gets_the_top_one() {
    let mut sim = Deployment::load(&root().join("orchestrator/config/sim.toml")).expect("sim");
    let robot = Deployment::load(&root().join("orchestrator/config/robot.toml")).expect("robot");
    assert!(sim.services.iter().all(|s| s.rt_priority.is_none()));
    let names: Vec<String> = sim.services.iter().map(|s| s.name.clone()).collect();
    sim.take_rt_priorities(&robot);
    let of = |name: &str| {
        sim.services
            .iter()
            .find(|s| s.name == name)
            .expect(name)
            .rt_priority
    };
    for r in &robot.services {
        assert_eq!(of(&r.name), r.rt_priority, "{}", r.name);
    }
    let top = robot.services.iter().filter_map(|s| s.rt_priority).max();
    assert!(top.is_some(), "the robot deployment sets priorities");
    assert_eq!(of("sim"), top);
    let after: Vec<&str> = sim.services.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(after, names, "no service added, dropped or reordered");
}

#[test]
fn the_cpu_latency_limit_is_what_the_file_says_and_absent_means_none() {
    assert_eq!(
        load_edited("lockstep_one_cpu = true", "")
            .expect("shipped")
            .run
            .cpu_latency_limit_us,
        Some(0)
    );
    let none = load_edited("cpu_latency_limit_us = 0", "").expect("absent");
    assert_eq!(none.run.cpu_latency_limit_us, None);
    let some = load_edited("cpu_latency_limit_us = 0", "cpu_latency_limit_us = 50").expect("50");
    assert_eq!(some.run.cpu_latency_limit_us, Some(50));
    let robot = Deployment::load(&root().join("orchestrator/config/robot.toml")).expect("robot");
    assert_eq!(robot.run.cpu_latency_limit_us, Some(0));
}

#[test]
fn lockstep_pinning_is_on_unless_a_file_turns_it_off() {
    let on = load_edited("lockstep_one_cpu = true", "").expect("absent");
    assert!(on.run.lockstep_one_cpu);
    let off = load_edited("lockstep_one_cpu = true", "lockstep_one_cpu = false").expect("off");
    assert!(!off.run.lockstep_one_cpu);
    // The shipped simulated robot puts the MPC beside the chain.
    let sim = Deployment::load(&root().join("orchestrator/config/sim.toml")).expect("sim");
    let cpus = |n: &str| {
        sim.services
            .iter()
            .find(|s| s.name == n)
            .and_then(|s| s.cpus.clone())
    };
    assert_eq!(cpus("mpc_solver"), Some(vec![0]));
    for n in [
        "can_driver",
        "contact_terrain",
        "estimator",
        "gait_planner",
        "sim",
    ] {
        assert_eq!(cpus(n), Some(vec![1]), "{n}");
    }
}
