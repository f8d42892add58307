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
    // Only the command of this tick is followed as such; re-taking it later is a hold.
    let expect: Vec<JointMode> = (0..=cfg.damp_ticks + 2)
        .map(|age| {
            if age == 0 {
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
fn a_command_re_taken_after_its_tick_is_labelled_hold_with_the_same_output() {
    let cfg = test_config();
    let a = stand();
    let mut b = stand();
    b[0].q_rad = 0.2;
    b[1].kp_nm_rad = 1e6; // clamped when taken
    let (out, mem) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&a), 0));
    assert!(out.modes.iter().all(|m| *m == JointMode::Command));
    // B arrives late (age 1): still taken, sanitized and remembered, but labelled Hold.
    let (out, mem) = apply_safety(&cfg, &mem, &input(Some(&b), 1));
    assert!(
        out.modes.iter().all(|m| *m == JointMode::Hold),
        "{:?}",
        out.modes
    );
    assert_eq!(out.commands[0].q_rad, 0.2);
    assert_eq!(out.commands[1].kp_nm_rad, cfg.kp_max_nm_rad);
    assert_eq!(out.clamped_joints, 1);
    assert_eq!(mem.last_good[0].unwrap().q_rad, 0.2);
    assert_eq!(mem.last_good_age_ticks[0], 1);
    assert_eq!(out.held_joints, 12);
    // Nothing new: B is held until damp_ticks, then damps.
    let mut mem = mem;
    for age in 2..=cfg.damp_ticks + 1 {
        let (out, m) = apply_safety(&cfg, &mem, &input(Some(&b), age));
        mem = m;
        let want = if age <= cfg.damp_ticks {
            JointMode::Hold
        } else {
            JointMode::Damp
        };
        assert_eq!(out.modes[0], want, "age {age}");
        if want == JointMode::Hold {
            assert_eq!(out.commands[0].q_rad, 0.2);
        } else {
            assert!(is_damping(&cfg, &out.commands[0]));
        }
    }
    // A command for this tick is followed again.
    let (out, _) = apply_safety(&cfg, &mem, &input(Some(&a), 0));
    assert!(out.modes.iter().all(|m| *m == JointMode::Command));
}

/// Per-tick cause counts: (held, stale damped, unhealthy damped, uncommanded).
fn causes(out: &SafetyOutput) -> (u8, u8, u8, u8) {
    (
        out.held_joints,
        out.stale_damped_joints,
        out.unhealthy_damped_joints,
        out.uncommanded_joints,
    )
}

#[test]
fn output_names_the_cause_per_joint() {
    let cfg = test_config();
    let t = stand();
    // Never commanded: damping, but not a safety stop, healthy or not.
    let mut inp = input(None, u32::MAX);
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &inp);
    assert_eq!(causes(&out), (0, 0, 0, 12));
    assert_eq!(out.causes(), SafetyCauses::default());
    inp.leg_healthy = [false; NUM_LEGS];
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &inp);
    assert_eq!(causes(&out), (0, 0, 0, 12));
    assert_eq!(out.causes(), SafetyCauses::default());

    // Fresh: nothing. Then the same command ages: held, then stale.
    let (out, mut mem) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&t), 0));
    assert_eq!(causes(&out), (0, 0, 0, 0));
    for age in 1..=cfg.damp_ticks + 2 {
        let (out, m) = apply_safety(&cfg, &mem, &input(Some(&t), age));
        mem = m;
        let want = if age <= cfg.damp_ticks {
            (12, 0, 0, 0)
        } else {
            (0, 12, 0, 0)
        };
        assert_eq!(causes(&out), want, "age {age}");
        let c = out.causes();
        assert_eq!((c.hold, c.damp_stale), (want.0 > 0, want.1 > 0));
    }
    // The command disappears altogether (None): still stale for joints that had one.
    let (out, _) = apply_safety(&cfg, &mem, &input(None, u32::MAX));
    assert_eq!(causes(&out), (0, 12, 0, 0));

    // An unhealthy leg with a command to override: its three joints.
    let mut inp = input(Some(&t), 0);
    inp.leg_healthy = [true, false, true, true];
    let (out, _) = apply_safety(&cfg, &SafetyMemory::default(), &inp);
    assert_eq!(causes(&out), (0, 0, 3, 0));
    assert!(out.causes().damp_unhealthy && !out.causes().hold);

    // A non-finite joint of a fresh command is held.
    let (_, mem) = apply_safety(&cfg, &SafetyMemory::default(), &input(Some(&t), 0));
    let mut bad = t;
    bad[4].q_rad = f64::NAN;
    let (out, _) = apply_safety(&cfg, &mem, &input(Some(&bad), 0));
    assert_eq!(causes(&out), (1, 0, 0, 0));

    // Requests: the request is the cause, no joint count.
    for (req, damp, passive) in [
        (SafetyRequest::Damp, true, false),
        (SafetyRequest::Passive, false, true),
    ] {
        let mut inp = input(Some(&t), 0);
        inp.request = req;
        inp.leg_healthy = [false; NUM_LEGS];
        let (out, _) = apply_safety(&cfg, &mem, &inp);
        assert_eq!(out.request, req);
        assert_eq!(causes(&out), (0, 0, 0, 0));
        let want = SafetyCauses {
            damp_request: damp,
            passive_request: passive,
            ..SafetyCauses::default()
        };
        assert_eq!(out.causes(), want);
    }
}

#[test]
fn entered_since_is_the_rising_edge() {
    let on = SafetyCauses {
        hold: true,
        damp_stale: true,
        damp_unhealthy: true,
        damp_request: true,
        passive_request: true,
    };
    let off = SafetyCauses::default();
    assert_eq!(on.entered_since(&off), on);
    assert_eq!(on.entered_since(&on), off);
    assert_eq!(off.entered_since(&on), off);
    let prev = SafetyCauses { hold: true, ..off };
    let now = SafetyCauses {
        hold: true,
        damp_stale: true,
        ..off
    };
    assert_eq!(
        now.entered_since(&prev),
        SafetyCauses {
            damp_stale: true,
            ..off
        }
    );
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
            // Every joint off a fresh command has exactly one cause.
            let count = |mode: JointMode| out.modes.iter().filter(|m| **m == mode).count();
            prop_assert_eq!(usize::from(out.held_joints), count(JointMode::Hold));
            prop_assert_eq!(out.request, request);
            if request == SafetyRequest::None {
                let damped = out.stale_damped_joints + out.unhealthy_damped_joints + out.uncommanded_joints;
                prop_assert_eq!(usize::from(damped), count(JointMode::Damp));
                prop_assert_eq!(count(JointMode::Passive), 0);
            } else {
                prop_assert_eq!(causes(&out), (0, 0, 0, 0));
            }
            for (j, m) in out.modes.iter().enumerate() {
                if *m == JointMode::Command {
                    prop_assert!(*present && *age == 0 && healthy[j / 3]);
                }
            }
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
