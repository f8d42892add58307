// Joint-indexed tests read several arrays at the same index.
#![allow(clippy::needless_range_loop)]

use super::*;
use proptest::prelude::*;

pub(crate) fn test_config() -> SafetyConfig {
    let front = [[-0.68, 0.68], [-2.79, 1.33], [0.52, 2.53]];
    let rear = [[-0.68, 0.68], [-3.1, 0.98], [0.52, 2.53]];
    SafetyConfig {
        hold_ticks: 3,
        damp_ticks: 10,
        damping_kd_nm_s_rad: 1.5,
        kp_max_nm_rad: 100.0,
        kd_max_nm_s_rad: 5.0,
        tau_max_nm: 12.0,
        dq_max_rad_s: 30.0,
        joint_limits_rad: [front, front, rear, rear],
    }
}

fn stand() -> JointTargets {
    let leg = [
        JointTarget {
            q_rad: 0.1,
            dq_rad_s: 0.0,
            kp_nm_rad: 30.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 0.5,
        },
        JointTarget {
            q_rad: -0.8,
            dq_rad_s: 0.2,
            kp_nm_rad: 30.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: -1.0,
        },
        JointTarget {
            q_rad: 1.6,
            dq_rad_s: -0.2,
            kp_nm_rad: 30.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 2.0,
        },
    ];
    std::array::from_fn(|j| leg[j % 3])
}

fn input(targets: Option<&JointTargets>, age: u32) -> SafetyInput<'_> {
    SafetyInput {
        targets,
        cmd_age_ticks: age,
        request: SafetyRequest::None,
        leg_healthy: [true; NUM_LEGS],
    }
}

fn is_damping(cfg: &SafetyConfig, c: &MotorCommand) -> bool {
    c.kp_nm_rad == 0.0
        && c.dq_rad_s == 0.0
        && c.tau_ff_nm == 0.0
        && c.kd_nm_s_rad == cfg.damping_kd_nm_s_rad
}

#[test]
fn valid_fresh_command_passes_unchanged() {
    let cfg = test_config();
    let t = stand();
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&t), 0));
    for j in 0..NUM_JOINTS {
        assert_eq!(out.modes[j], JointMode::Command);
        assert!(same(&out.commands[j], &t[j]), "joint {j}");
    }
    assert_eq!((out.rejected_joints, out.clamped_joints), (0, 0));
}

#[test]
fn out_of_range_values_are_clamped_per_joint_limits() {
    let cfg = test_config();
    let mut t = stand();
    t[1].q_rad = 5.0; // FR hip above 1.33
    t[7].q_rad = -5.0; // RR hip below -3.1
    t[2].q_rad = 0.0; // FR knee below 0.52
    t[3].kp_nm_rad = 1e6;
    t[4].kd_nm_s_rad = -3.0;
    t[5].tau_ff_nm = -40.0;
    t[6].dq_rad_s = 99.0;
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&t), 0));
    assert_eq!(out.commands[1].q_rad, 1.33);
    assert_eq!(out.commands[7].q_rad, -3.1);
    assert_eq!(out.commands[2].q_rad, 0.52);
    assert_eq!(out.commands[3].kp_nm_rad, 100.0);
    assert_eq!(out.commands[4].kd_nm_s_rad, 0.0);
    assert_eq!(out.commands[5].tau_ff_nm, -12.0);
    assert_eq!(out.commands[6].dq_rad_s, 30.0);
    assert_eq!(out.clamped_joints, 7);
    assert!(out.modes.iter().all(|m| *m == JointMode::Command));
}

#[test]
fn non_finite_joint_is_missing_and_holds_last_good() {
    let cfg = test_config();
    let good = stand();
    let (_, mem) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&good), 0));
    let mut bad = stand();
    bad[4].tau_ff_nm = f64::NAN;
    bad[4].q_rad = 0.3; // would be a change if it were taken
    bad[9].kp_nm_rad = f64::INFINITY;
    let (out, mem) = apply_safety(&cfg, &mem, &input(Some(&bad), 0));
    assert_eq!(out.rejected_joints, 2);
    assert_eq!(out.modes[4], JointMode::Hold);
    assert_eq!(out.modes[9], JointMode::Hold);
    assert!(same(&out.commands[4], &good[4]));
    assert_eq!(out.modes[0], JointMode::Command);
    // The bad joint keeps ageing: after damp_ticks of bad values it damps.
    let mut last = out;
    let mut mem = mem;
    for _ in 0..cfg.damp_ticks {
        (last, mem) = apply_safety(&cfg, &mem, &input(Some(&bad), 0));
    }
    assert_eq!(last.modes[4], JointMode::Damp);
    assert!(is_damping(&cfg, &last.commands[4]));
    assert_eq!(last.modes[0], JointMode::Command);
}

#[test]
fn never_received_command_damps() {
    let cfg = test_config();
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &input(None, 0));
    for j in 0..NUM_JOINTS {
        assert_eq!(out.modes[j], JointMode::Damp);
        assert!(is_damping(&cfg, &out.commands[j]));
        let [lo, hi] = cfg.limits(j);
        assert!((lo..=hi).contains(&out.commands[j].q_rad));
    }
}

#[test]
fn stale_command_holds_then_damps_at_the_thresholds() {
    let cfg = test_config();
    let t = stand();
    let mut mem = SafetyMemory::default();
    let mut modes = Vec::new();
    // The shell passes the same message with its growing age.
    for age in 0..=cfg.damp_ticks + 2 {
        let (out, m) = apply_safety(&cfg, &mem, &input(Some(&t), age));
        mem = m;
        modes.push(out.modes[0]);
        if out.modes[0] != JointMode::Damp {
            assert!(same(&out.commands[0], &t[0]));
        } else {
            assert!(is_damping(&cfg, &out.commands[0]));
        }
    }
    let expect: Vec<JointMode> = (0..=cfg.damp_ticks + 2)
        .map(|age| {
            if age <= cfg.hold_ticks {
                JointMode::Command
            } else if age <= cfg.damp_ticks {
                JointMode::Hold
            } else {
                JointMode::Damp
            }
        })
        .collect();
    assert_eq!(modes, expect);
    // A fresh command recovers at once.
    let (out, _) = apply_safety(&cfg, &mem, &input(Some(&t), 0));
    assert_eq!(out.modes[0], JointMode::Command);
}

#[test]
fn requests_override_immediately() {
    let cfg = test_config();
    let t = stand();
    let mut inp = input(Some(&t), 0);
    inp.request = SafetyRequest::Damp;
    let (out, mem) = apply_safety(&cfg, &SafetyMemory::default(), &inp);
    assert!(out.modes.iter().all(|m| *m == JointMode::Damp));
    assert!(out.commands.iter().all(|c| is_damping(&cfg, c)));
    // The command was still remembered: lifting the request resumes it.
    assert!(mem.last_good.iter().all(Option::is_some));
    inp.request = SafetyRequest::Passive;
    let (out, _) = apply_safety(&cfg, &mem, &inp);
    for c in &out.commands {
        assert_eq!(
            (c.kp_nm_rad, c.kd_nm_s_rad, c.tau_ff_nm, c.dq_rad_s),
            (0.0, 0.0, 0.0, 0.0)
        );
    }
    assert!(out.modes.iter().all(|m| *m == JointMode::Passive));
}

#[test]
fn unhealthy_leg_damps_alone() {
    let cfg = test_config();
    let t = stand();
    let mut inp = input(Some(&t), 0);
    inp.leg_healthy = [true, true, false, true];
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &inp);
    for j in 0..NUM_JOINTS {
        let expect = if j / 3 == 2 {
            JointMode::Damp
        } else {
            JointMode::Command
        };
        assert_eq!(out.modes[j], expect, "joint {j}");
    }
}

#[test]
fn validate_names_the_field() {
    let mut c = test_config();
    c.hold_ticks = 20;
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("safety.hold_ticks")
    );
    let mut c = test_config();
    c.damping_kd_nm_s_rad = 6.0;
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("damping_kd_nm_s_rad")
    );
    let mut c = test_config();
    c.tau_max_nm = f64::NAN;
    assert!(c.validate().unwrap_err().to_string().contains("tau_max_nm"));
    let mut c = test_config();
    c.joint_limits_rad[3][2] = [1.0, 0.5];
    assert!(
        c.validate()
            .unwrap_err()
            .to_string()
            .contains("joint_limits_rad[3][2]")
    );
    assert!(test_config().validate().is_ok());
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -1e3..1e3f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
    ]
}

fn any_target() -> impl Strategy<Value = JointTarget> {
    (any_f64(), any_f64(), any_f64(), any_f64(), any_f64()).prop_map(|(a, b, c, d, e)| {
        JointTarget {
            q_rad: a,
            dq_rad_s: b,
            kp_nm_rad: c,
            kd_nm_s_rad: d,
            tau_ff_nm: e,
        }
    })
}

proptest! {
    #[test]
    fn output_is_always_finite_and_in_range(
        seq in prop::collection::vec(
            (prop::array::uniform12(any_target()), 0u32..20, 0u8..3, prop::array::uniform4(any::<bool>()), any::<bool>()),
            1..12),
    ) {
        let cfg = test_config();
        let mut mem = SafetyMemory::default();
        for (targets, age, req, healthy, present) in &seq {
            let request = match req { 0 => SafetyRequest::None, 1 => SafetyRequest::Damp, _ => SafetyRequest::Passive };
            let inp = SafetyInput {
                targets: present.then_some(targets),
                cmd_age_ticks: *age,
                request,
                leg_healthy: *healthy,
            };
            let (out, m) = apply_safety(&cfg, &mem, &inp);
            mem = m;
            for (j, c) in out.commands.iter().enumerate() {
                let [lo, hi] = cfg.limits(j);
                prop_assert!(c.q_rad.is_finite() && (lo..=hi).contains(&c.q_rad));
                prop_assert!(c.dq_rad_s.abs() <= cfg.dq_max_rad_s);
                prop_assert!((0.0..=cfg.kp_max_nm_rad).contains(&c.kp_nm_rad));
                prop_assert!((0.0..=cfg.kd_max_nm_s_rad).contains(&c.kd_nm_s_rad));
                prop_assert!(c.tau_ff_nm.abs() <= cfg.tau_max_nm);
                if !healthy[j / 3] || request != SafetyRequest::None {
                    prop_assert_eq!(c.kp_nm_rad, 0.0);
                    prop_assert_eq!(c.tau_ff_nm, 0.0);
                }
            }
        }
    }
}
