use super::*;

fn err(spec: &str) -> FaultSpecParseError {
    spec.parse::<FaultSpec>().expect_err(spec)
}

#[test]
fn specs_parse_into_the_typed_fault() {
    assert_eq!(
        "kill:estimator@3".parse(),
        Ok(FaultSpec::Kill {
            target: ServiceId::Estimator,
            at_s: 3.0
        })
    );
    assert_eq!(
        "stop:gait_planner@4.5+2".parse(),
        Ok(FaultSpec::Stop {
            target: ServiceId::GaitPlanner,
            at_s: 4.5,
            for_s: 2.0
        })
    );
    let f: FaultSpec = "stop:mpc_solver@0+0.25".parse().expect("spec");
    assert_eq!(f.to_string(), "stop:mpc_solver@0+0.25");
}

#[test]
fn a_spec_without_kind_service_or_time_is_a_shape_error() {
    for s in [
        "estimator@3",
        "kill:estimator",
        "kill:@3",
        "kill:estimator@",
        "",
    ] {
        assert!(matches!(err(s), FaultSpecParseError::Shape { .. }), "{s}");
    }
    assert!(err("kill").to_string().contains("expected kill:SERVICE@T"));
}

#[test]
fn an_unknown_kind_is_named() {
    let e = err("pause:estimator@3");
    assert!(matches!(&e, FaultSpecParseError::UnknownKind { kind, .. } if kind == "pause"));
    assert!(
        e.to_string()
            .contains("expected kill, stop, nan, imu_freeze"),
        "{e}"
    );
}

#[test]
fn an_unknown_service_is_named() {
    let e = err("kill:estimater@3");
    assert!(matches!(&e, FaultSpecParseError::UnknownService { name, .. } if name == "estimater"));
    assert!(matches!(
        err("kill:orchestrator@3"),
        FaultSpecParseError::UnknownService { .. }
    ));
}

#[test]
fn the_simulator_is_not_a_target() {
    assert!(matches!(
        err("kill:sim@3"),
        FaultSpecParseError::NotATarget { .. }
    ));
}

#[test]
fn a_bad_or_negative_time_is_refused() {
    for s in [
        "kill:estimator@soon",
        "kill:estimator@-1",
        "kill:estimator@inf",
        "stop:estimator@x+2",
    ] {
        assert!(matches!(err(s), FaultSpecParseError::BadTime { .. }), "{s}");
    }
}

#[test]
fn a_stop_needs_a_positive_duration() {
    assert!(matches!(
        err("stop:gait_planner@4"),
        FaultSpecParseError::MissingDuration { .. }
    ));
    for s in [
        "stop:gait_planner@4+0",
        "stop:gait_planner@4+-1",
        "stop:gait_planner@4+",
        "stop:gait_planner@4+2s",
    ] {
        assert!(
            matches!(err(s), FaultSpecParseError::BadDuration { .. }),
            "{s}"
        );
    }
}

#[test]
fn faults_the_run_cannot_have_are_refused() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
    let mut d = Deployment::load(&path).expect("sim.toml");
    let kill: FaultSpec = "kill:estimator@12".parse().expect("spec");
    assert!(check(&[kill], &d, 20.0).is_ok());
    let e = check(&[kill], &d, 10.0)
        .expect_err("after the end")
        .to_string();
    assert!(
        e.contains("not before the end of the run (--duration 10)"),
        "{e}"
    );
    d.services.retain(|s| s.name != "estimator");
    let e = check(&[kill], &d, 20.0)
        .expect_err("not started")
        .to_string();
    assert!(e.contains("the deployment starts no estimator"), "{e}");
}

#[test]
fn a_nan_fault_names_a_known_topic_and_takes_no_duration() {
    assert_eq!(
        "nan:operator_command@4.5".parse(),
        Ok(FaultSpec::Nan {
            topic: PoisonTopic::OperatorCommand,
            at_s: 4.5
        })
    );
    let f: FaultSpec = "nan:operator_command@4".parse().expect("spec");
    assert_eq!(f.to_string(), "nan:operator_command@4");
    assert_eq!(f.target(), ServiceId::GaitPlanner);
    let e = err("nan:joint_commandz@4");
    assert!(
        matches!(&e, FaultSpecParseError::UnknownTopic { name, .. } if name == "joint_commandz"),
        "{e}"
    );
    assert!(matches!(
        err("nan:operator_command@4+1"),
        FaultSpecParseError::UnexpectedDuration { .. }
    ));
    assert!(matches!(
        err("nan:operator_command@-2"),
        FaultSpecParseError::BadTime { .. }
    ));
}

#[test]
fn a_kill_takes_no_duration() {
    assert!(matches!(
        err("kill:estimator@3+1"),
        FaultSpecParseError::UnexpectedDuration { .. }
    ));
}

#[test]
fn hardware_faults_parse_into_sim_faults_and_keep_their_text() {
    for spec in [
        "imu_freeze@4+1",
        "can_drop:FL@4+1:0.3",
        "can_corrupt:0@4+2:0.25",
        "motor_fault:FL_knee@4",
    ] {
        let f: FaultSpec = spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"));
        assert!(matches!(f, FaultSpec::Sim(_)), "{spec}");
        assert_eq!(f.target(), ServiceId::Sim);
        assert_eq!(f.at_s(), 4.0);
        let again: FaultSpec = f.to_string().parse().expect("round trip");
        assert_eq!(again, f);
        assert_eq!(f.tick_window().map(|w| w.0), Some(2000));
    }
    assert!(matches!(
        err("can_drop:FL@4+1:2"),
        FaultSpecParseError::Sim(SimFaultParseError::BadProbability { .. })
    ));
    let e = err("imu_freeze@4");
    assert!(e.to_string().contains("imu_freeze@T+D"), "{e}");
}

#[test]
fn a_slow_fault_names_its_service_duration_and_delay_and_becomes_a_tick_window() {
    let f: FaultSpec = "slow:estimator@4+0.5:3".parse().expect("spec");
    assert_eq!(
        f,
        FaultSpec::Slow {
            target: ServiceId::Estimator,
            at_s: 4.0,
            for_s: 0.5,
            ms: 3.0
        }
    );
    assert_eq!(f.to_string(), "slow:estimator@4+0.5:3");
    assert_eq!(
        f.slow_arg().map(|s| s.to_string()),
        Some("2000..2250:3000".to_owned())
    );
    assert!(matches!(
        err("slow:estimator@4+1"),
        FaultSpecParseError::MissingDelay { .. }
    ));
    assert!(matches!(
        err("slow:estimator@4"),
        FaultSpecParseError::MissingDelay { .. }
    ));
    assert!(matches!(
        err("slow:estimator@4+1:0"),
        FaultSpecParseError::BadDelay { .. }
    ));
    assert!(matches!(
        err("slow:sim@4+1:3"),
        FaultSpecParseError::NotATarget { .. }
    ));
}

#[test]
fn poisons_exist_for_the_control_chain_topics() {
    for (spec, consumer) in [
        ("nan:joint_command@4", ServiceId::CanDriver),
        ("nan:body_state@4", ServiceId::GaitPlanner),
    ] {
        let f: FaultSpec = spec.parse().expect(spec);
        assert_eq!(f.target(), consumer, "{spec}");
        assert_eq!(f.to_string(), spec);
    }
    let e = err("nan:contact_state@4");
    assert!(
        e.to_string()
            .contains("operator_command, joint_command, body_state"),
        "{e}"
    );
}
