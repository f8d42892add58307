//! Planner scenarios driven through the public API with a kinematic stand-in for the robot.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use gait_planner::leg_model::LegMassModel;
use gait_planner::*;
use nalgebra::{Matrix3, Vector3};
use robot::{Leg, RobotParams, foot_position_body_m, leg_jacobian};

fn params() -> PlannerParams {
    match PlannerParams::load(&PlannerParams::default_config_path()) {
        Ok(p) => p,
        Err(e) => panic!("shipped config: {e}"),
    }
}

fn robot() -> RobotParams {
    match RobotParams::cyberdog2() {
        Ok(r) => r,
        Err(e) => panic!("robot params: {e}"),
    }
}

fn planner_with(p: PlannerParams) -> GaitPlanner {
    match GaitPlanner::new(p, robot()) {
        Ok(g) => g,
        Err(e) => panic!("planner: {e}"),
    }
}

fn lying_q() -> [f64; 12] {
    let lying = robot().stance.lying_pose_rad;
    std::array::from_fn(|j| lying[j % 3])
}

/// Level body at `height_m` over flat ground at z = 0, at rest.
fn body(height_m: f64) -> BodyStateInput {
    BodyStateInput {
        valid: true,
        position_world_m: [0.0, 0.0, height_m],
        relative_height_m: height_m,
        ..Default::default()
    }
}

fn input(tick: u64, q: [f64; 12], mode: OperatorMode) -> PlannerInput {
    PlannerInput {
        tick,
        joints: JointStateInput {
            valid: true,
            q_rad: q,
            dq_rad_s: [0.0; 12],
            driver_damping: false,
        },
        body: body(0.25),
        contact: ContactInput {
            valid: true,
            legs: Default::default(),
        },
        terrain: TerrainInput {
            valid: true,
            ..Default::default()
        },
        command: OperatorCommand {
            mode,
            ..Default::default()
        },
        mpc: MpcSolutionInput::default(),
    }
}

fn leg_q(q: &[f64; 12], leg: Leg) -> Vector3<f64> {
    let i = 3 * leg.index();
    Vector3::new(q[i], q[i + 1], q[i + 2])
}

fn leg_tau(out: &PlannerOutput, leg: Leg) -> Vector3<f64> {
    let i = 3 * leg.index();
    let j = &out.command.joints;
    Vector3::new(j[i].tau_ff_nm, j[i + 1].tau_ff_nm, j[i + 2].tau_ff_nm)
}

/// Stance torque minus the part that holds the leg's own links (level body): what is left is
/// the `-J^T f` that pushes the ground with f.
fn tau_minus_leg_weight(out: &PlannerOutput, leg: Leg, q: &[f64; 12]) -> Vector3<f64> {
    let hold = LegMassModel::new(&robot(), leg)
        .gravity_hold_torque_nm(&leg_q(q, leg), &Vector3::new(0.0, 0.0, -9.81));
    leg_tau(out, leg) - hold
}

/// Ground reaction force on the foot that a torque produces in a static pose (virtual work).
fn grf_from_tau(j: &Matrix3<f64>, tau: &Vector3<f64>) -> Vector3<f64> {
    match j.transpose().try_inverse() {
        Some(inv) => -(inv * tau),
        None => panic!("singular leg"),
    }
}

/// Runs stand-up with perfect joint tracking (measured q = last q_des) until `until_tick`.
fn stand_up(g: &mut GaitPlanner, mode: OperatorMode, until_tick: u64) -> [f64; 12] {
    let mut q = lying_q();
    for tick in 0..until_tick {
        let out = g.step(&input(tick, q, mode));
        q = out.command.joints.map(|t| t.q_des_rad);
    }
    q
}

#[test]
fn shipped_config_loads_and_bad_values_name_the_field() {
    let p = params();
    assert_eq!(p.timing.mpc_period_ticks, 15);
    let text = std::fs::read_to_string(PlannerParams::default_config_path()).unwrap_or_default();
    let bad = text.replace("kp_cartesian_n_m = [300.0", "kp_cartesian_n_m = [-300.0");
    match PlannerParams::from_toml_str(&bad) {
        Err(PlannerParamsLoadError::Validate(e)) => assert_eq!(e.field, "swing.kp_cartesian_n_m"),
        other => panic!("expected a validation error, got {other:?}"),
    }
    let unknown = text.replace("[timing]", "[timing]\nsurprise = 1");
    assert!(matches!(
        PlannerParams::from_toml_str(&unknown),
        Err(PlannerParamsLoadError::Parse(_))
    ));
    let missing = text.replace("tau_limit_nm = 12.0", "");
    assert!(matches!(
        PlannerParams::from_toml_str(&missing),
        Err(PlannerParamsLoadError::Parse(_))
    ));
}

#[test]
fn passive_commands_zero_torque() {
    let mut g = planner_with(params());
    let out = g.step(&input(0, lying_q(), OperatorMode::Passive));
    assert_eq!(out.command.status, CommandStatus::Valid);
    assert_eq!(out.command.mode, ControlMode::Passive);
    for t in out.command.joints {
        assert_eq!((t.kp_nm_rad, t.kd_nm_s_rad, t.tau_ff_nm), (0.0, 0.0, 0.0));
    }
    assert!(!out.mpc_request_due);
}

#[test]
fn stand_up_reaches_the_stand_pose_at_1_5_s_smoothly_then_holds() {
    let mut g = planner_with(params());
    let target = *g.stand_pose_rad();
    let q0 = lying_q();
    let mut q = q0;
    let mut max_dq = 0.0f64;
    let mut prev_q_des = q0;
    for tick in 0..=750u64 {
        let out = g.step(&input(tick, q, OperatorMode::Stand));
        assert_eq!(out.command.status, CommandStatus::Valid);
        for j in 0..12 {
            let t = out.command.joints[j];
            max_dq = max_dq.max(t.dq_des_rad_s.abs());
            // Successive targets move by at most peak velocity x tick.
            let peak = 1.875 * (target[j] - q0[j]).abs() / 1.5;
            assert!(
                (t.q_des_rad - prev_q_des[j]).abs() <= peak * 0.002 + 1e-12,
                "joint {j} tick {tick}"
            );
            assert!(t.kp_nm_rad > 0.0 && t.kd_nm_s_rad > 0.0);
        }
        prev_q_des = out.command.joints.map(|t| t.q_des_rad);
        if tick == 0 {
            assert_eq!(out.command.mode, ControlMode::StandingUp);
            for (t, q) in out.command.joints.iter().zip(q0.iter()) {
                assert!((t.q_des_rad - q).abs() < 1e-12);
            }
        }
        if tick == 750 {
            for (t, q) in out.command.joints.iter().zip(target.iter()) {
                assert!((t.q_des_rad - q).abs() < 1e-9);
            }
        }
        q = prev_q_des;
    }
    let largest_move = (0..12)
        .map(|j| (target[j] - q0[j]).abs())
        .fold(0.0, f64::max);
    assert!(max_dq <= 1.875 * largest_move / 1.5 + 1e-9);
    assert!(
        max_dq > 0.5 * largest_move / 1.5,
        "the profile moved at all"
    );
    let out = g.step(&input(751, q, OperatorMode::Stand));
    assert_eq!(out.command.mode, ControlMode::JointHold);
    assert_eq!(out.command.joints.map(|t| t.q_des_rad), target);
}

#[test]
fn invalid_input_gives_damping_from_the_last_safe_target() {
    let mut g = planner_with(params());
    let q = stand_up(&mut g, OperatorMode::Stand, 900);
    let mut bad = input(900, q, OperatorMode::Stand);
    bad.joints.q_rad[4] = f64::NAN;
    let out = *g.step(&bad);
    assert_eq!(out.command.status, CommandStatus::Degraded);
    assert_eq!(out.command.mode, ControlMode::Degraded);
    assert_eq!(out.counters.invalid_input_ticks, 1);
    for (j, t) in out.command.joints.iter().enumerate() {
        assert_eq!((t.kp_nm_rad, t.tau_ff_nm, t.dq_des_rad_s), (0.0, 0.0, 0.0));
        assert!((t.kd_nm_s_rad - 1.0).abs() < 1e-12);
        assert!(t.q_des_rad.is_finite() && (t.q_des_rad - g.stand_pose_rad()[j]).abs() < 1e-9);
    }
    // A flagged-invalid joint message and a NaN command are refused too.
    let mut stale = input(901, q, OperatorMode::Stand);
    stale.joints.valid = false;
    assert_eq!(g.step(&stale).command.status, CommandStatus::Degraded);
    let mut nan_cmd = input(902, q, OperatorMode::Stand);
    nan_cmd.command.vx_body_m_s = f64::INFINITY;
    assert_eq!(g.step(&nan_cmd).counters.invalid_input_ticks, 3);
    // A short glitch resumes the hold.
    let out = g.step(&input(903, q, OperatorMode::Stand));
    assert_eq!(out.command.status, CommandStatus::Valid);
    assert_eq!(out.command.mode, ControlMode::JointHold);
    // A long outage restarts with a stand-up from the measured pose.
    for tick in 904..1000 {
        let mut b = input(tick, q, OperatorMode::Stand);
        b.joints.valid = false;
        g.step(&b);
    }
    assert_eq!(
        g.step(&input(1000, q, OperatorMode::Stand)).command.mode,
        ControlMode::StandingUp
    );
}

/// Stand up, then walk command -> force control after settle + blend; returns (planner, q, tick).
fn into_force_control(mode: OperatorMode, mut p: PlannerParams) -> (GaitPlanner, [f64; 12], u64) {
    p.stand_up.force_stand_enabled = true;
    let mut g = planner_with(p);
    let q = stand_up(&mut g, mode, 751);
    let settle_ticks = (g.params().stand_up.settle_s / 0.002).round() as u64;
    let blend_ticks = (g.params().stand_up.force_blend_s / 0.002).round() as u64;
    let mut tick = 751;
    while tick < 752 + settle_ticks + blend_ticks + 1 {
        g.step(&input(tick, q, OperatorMode::Stand));
        tick += 1;
    }
    assert_eq!(g.mode(), ControlMode::ForceControl);
    (g, q, tick)
}

#[test]
fn force_stand_without_mpc_carries_the_weight_through_the_legs() {
    let (mut g, q, tick) = into_force_control(OperatorMode::Stand, params());
    let r = robot();
    let before = g
        .step(&input(tick, q, OperatorMode::Stand))
        .counters
        .mpc_fallback_ticks;
    let out = *g.step(&input(tick + 1, q, OperatorMode::Stand));
    assert_eq!(out.counters.mpc_fallback_ticks, before + 1);
    assert!(out.gait.active && out.gait.gait == GaitId::Stand);
    let mut total = Vector3::zeros();
    for leg in Leg::ALL {
        let j = leg_jacobian(&r.geometry, leg, &leg_q(&q, leg));
        let f = grf_from_tau(&j, &tau_minus_leg_weight(&out, leg, &q));
        assert!(f.z > 0.0, "{leg:?} pushes the body up");
        // Virtual work: extending the leg (foot down relative to the hip) gains positive work.
        let Some(j_inv) = j.try_inverse() else {
            panic!("singular")
        };
        let dq_extend = j_inv * Vector3::new(0.0, 0.0, -1.0);
        assert!(leg_tau(&out, leg).dot(&dq_extend) > 0.0);
        total += f;
        for k in 0..3 {
            assert_eq!(
                out.command.joints[3 * leg.index() + k].kp_nm_rad,
                0.0,
                "stance is force control"
            );
        }
    }
    // Body exactly at the commanded height, level and at rest: the PD terms vanish except the
    // small attitude correction for the CoM offset, so the legs carry m g.
    let mg = r.mpc.mass_kg * g.params().mpc.gravity_m_s2;
    assert!(
        (total.z - mg).abs() < 0.02 * mg,
        "sum f_z {} vs m g {mg}",
        total.z
    );
}

#[test]
fn mpc_request_every_segment_with_reference_and_schedule() {
    let (mut g, q, mut tick) = into_force_control(OperatorMode::Walk, params());
    let mut requests = Vec::new();
    let mut cmd = input(tick, q, OperatorMode::Walk).command;
    cmd.vx_body_m_s = 0.4;
    cmd.body_height_m = 0.24;
    for _ in 0..120 {
        let mut i = input(tick, q, OperatorMode::Walk);
        i.command = cmd;
        i.body.relative_height_m = 0.26; // body 2 cm above the command
        let out = g.step(&i);
        if let Some(r) = out.mpc_request() {
            requests.push(*r);
        }
        tick += 1;
    }
    assert!(
        requests.len() >= 7 && requests.len() <= 9,
        "{} requests",
        requests.len()
    );
    for w in requests.windows(2) {
        assert_eq!(w[1].tick - w[0].tick, 15);
    }
    let r = requests[requests.len() - 1];
    assert_eq!(r.horizon, 10);
    assert!((r.dt_s - 0.03).abs() < 1e-12);
    let com_z = r.x0[5];
    for k in 0..10 {
        assert!(
            (r.x_ref[k][5] - (com_z - 0.02)).abs() < 1e-9,
            "z_ref = z + h_cmd - rel_h"
        );
        let expected_x = r.x0[3] + 0.4 * 0.03 * (k + 1) as f64;
        assert!((r.x_ref[k][3] - expected_x).abs() < 1e-9);
        assert!((r.x_ref[k][9] - 0.4).abs() < 1e-12);
        let s = r.contact_schedule[k];
        assert_eq!(s[0], s[3]);
        assert_eq!(s[1], s[2]);
        assert_ne!(s[0], s[1], "trot: diagonal pairs alternate");
    }
    assert!(r.x_ref[10..].iter().all(|x| x.iter().all(|v| *v == 0.0)));
    // Feet relative to the CoM: front feet ahead, right feet on the right, all below.
    let f = r.foot_rel_com_world_m;
    assert!(f[0][0] > 0.0 && f[2][0] < 0.0 && f[0][1] < 0.0 && f[1][1] > 0.0 && f[3][2] < -0.2);
}

#[test]
fn fresh_mpc_forces_are_applied_and_stale_ones_fall_back() {
    let (mut g, q, mut tick) = into_force_control(OperatorMode::Stand, params());
    let r = robot();
    // Run to the next request.
    let req_tick = loop {
        let out = g.step(&input(tick, q, OperatorMode::Stand));
        tick += 1;
        if out.mpc_request_due {
            break out.tick;
        }
    };
    let mut sol = MpcSolutionInput {
        valid: true,
        status: MpcSolveStatus::Ok,
        request_tick: req_tick,
        num_steps: 1,
        ..Default::default()
    };
    let forces = [
        [1.0, 0.5, 18.0],
        [-1.0, 0.5, 22.0],
        [0.0, -0.5, 20.0],
        [2.0, 0.0, 21.0],
    ];
    sol.forces_world_n[0] = forces;
    let fallback_before = g
        .step(&input(tick, q, OperatorMode::Stand))
        .counters
        .mpc_fallback_ticks;
    tick += 1;
    let mut i = input(tick, q, OperatorMode::Stand);
    i.mpc = sol;
    let out = *g.step(&i);
    assert_eq!(out.counters.mpc_fallback_ticks, fallback_before);
    assert_eq!(out.counters.mpc_solutions_accepted, 1);
    for leg in Leg::ALL {
        let j = leg_jacobian(&r.geometry, leg, &leg_q(&q, leg));
        let f = grf_from_tau(&j, &tau_minus_leg_weight(&out, leg, &q));
        let expected = Vector3::from(forces[leg.index()]);
        assert!((f - expected).norm() < 1e-9, "{leg:?}: {f} vs {expected}");
    }
    // Same solution with the body yawed by 90 degrees: the leg sees R^T f.
    tick += 1;
    let mut i = input(tick, q, OperatorMode::Stand);
    i.mpc = sol;
    i.body.rpy_rad = [0.0, 0.0, std::f64::consts::FRAC_PI_2];
    i.body.rotation_body_to_world = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    let yawed = *g.step(&i);
    for leg in Leg::ALL {
        let j = leg_jacobian(&r.geometry, leg, &leg_q(&q, leg));
        // Yaw leaves gravity along body z: the same hold torque.
        let f = grf_from_tau(&j, &tau_minus_leg_weight(&yawed, leg, &q));
        let fw = forces[leg.index()];
        let expected_body = Vector3::new(fw[1], -fw[0], fw[2]);
        assert!(
            (f - expected_body).norm() < 1e-9,
            "{leg:?}: {f} vs {expected_body}"
        );
    }
    // Past the stale limit the static distribution takes over again.
    let stale = u64::from(g.params().timing.mpc_stale_after_ticks);
    let mut last = out;
    while tick <= req_tick + stale + 1 {
        tick += 1;
        let mut i = input(tick, q, OperatorMode::Stand);
        i.mpc = sol;
        last = *g.step(&i);
    }
    assert!(last.counters.mpc_fallback_ticks > fallback_before);
    // A failed or NaN solution is refused.
    tick += 1;
    let mut i = input(tick, q, OperatorMode::Stand);
    i.mpc = MpcSolutionInput {
        request_tick: req_tick + 15,
        ..sol
    };
    i.mpc.forces_world_n[0][1][2] = f64::NAN;
    assert_eq!(g.step(&i).counters.mpc_solutions_rejected, 1);
}

#[test]
fn trot_lifts_diagonal_pairs_and_swing_targets_rise() {
    let (mut g, q, mut tick) = into_force_control(OperatorMode::Walk, params());
    let r = robot();
    let mut saw_swing = [false; 4];
    let mut max_rise = [0.0f64; 4];
    for _ in 0..300 {
        let out = *g.step(&input(tick, q, OperatorMode::Walk));
        tick += 1;
        if out.gait.gait != GaitId::Trot {
            continue;
        }
        let legs = out.gait.legs;
        assert_eq!(legs[0].scheduled_stance, legs[3].scheduled_stance);
        assert_eq!(legs[1].scheduled_stance, legs[2].scheduled_stance);
        assert_ne!(legs[0].scheduled_stance, legs[1].scheduled_stance);
        for leg in Leg::ALL {
            let i = leg.index();
            if !legs[i].scheduled_stance {
                saw_swing[i] = true;
                let q_des = Vector3::from_fn(|k, _| out.command.joints[3 * i + k].q_des_rad);
                let p = foot_position_body_m(&r, leg, &q_des);
                // Stance foot centre sits one foot radius above the ground, 0.25 m below the trunk.
                let stance_z = -(0.25 - r.geometry.foot_radius_m);
                max_rise[i] = max_rise[i].max(p.z - stance_z);
                assert!(
                    out.command.joints[3 * i].kp_nm_rad > 0.0,
                    "swing uses IK joint PD"
                );
            }
        }
    }
    assert!(saw_swing.iter().all(|s| *s));
    for rise in max_rise {
        // Default step height 0.05 m above flat ground (small foothold offsets aside).
        assert!((rise - 0.05).abs() < 0.01, "apex {rise}");
    }
}

#[test]
fn mpc_lever_arms_are_the_stance_feet_over_the_first_step_and_the_swing_footholds() {
    let (mut g, q, mut tick) = into_force_control(OperatorMode::Walk, params());
    let r = robot();
    let v = Vector3::new(0.3, 0.0, 0.0);
    let mut checked_swing = 0;
    for _ in 0..200 {
        let mut i = input(tick, q, OperatorMode::Walk);
        i.command.vx_body_m_s = 0.3;
        i.body.velocity_world_m_s = v.into();
        let out = *g.step(&i);
        tick += 1;
        let (Some(req), GaitId::Trot) = (out.mpc_request(), out.gait.gait) else {
            continue;
        };
        let com = Vector3::new(req.x0[3], req.x0[4], req.x0[5]);
        // The MPC's body is the whole robot: its CoM from the links at the stand pose, 9 mm
        // ahead of the trunk origin (not the trunk's own 27 mm).
        let c = gait_planner::leg_model::whole_body_com_body_m(
            &r,
            &LegMassModel::all(&r),
            g.stand_pose_rad(),
        );
        assert!(
            (com - (Vector3::new(0.0, 0.0, 0.25) + c)).norm() < 1e-12,
            "{com} vs {c}"
        );
        assert!(c.x > 0.005 && c.x < 0.013, "{c}");
        let (dt, horizon_s) = (req.dt_s, req.dt_s * req.horizon as f64);
        for leg in Leg::ALL {
            let k = leg.index();
            let l = out.gait.legs[k];
            let got = Vector3::from(req.foot_rel_com_world_m[k]);
            let expected = if l.scheduled_stance {
                // Level body at (0, 0, 0.25): foot = body + p_body; CoM advanced half a step.
                let foot =
                    Vector3::new(0.0, 0.0, 0.25) + foot_position_body_m(&r, leg, &leg_q(&q, leg));
                foot - (com + 0.5 * dt * v)
            } else {
                // Trot: 0.15 s swing then 0.15 s stance; the CoM at the middle of the stance
                // part inside the 0.3 s horizon.
                let remaining = (1.0 - l.phase) * 0.15;
                let t_mid = 0.5 * (remaining + (remaining + 0.15).min(horizon_s));
                checked_swing += 1;
                Vector3::from(l.foothold_world_m) - (com + t_mid * v)
            };
            assert!(
                (got - expected).norm() < 1e-9,
                "{leg:?}: {got} vs {expected}"
            );
        }
    }
    assert!(checked_swing >= 10, "{checked_swing} swing legs checked");
}

#[test]
fn stance_friction_feed_forward_follows_the_joint_velocity() {
    let mut with = params();
    with.stance.friction_compensation_fraction = 1.0;
    let mut without = with.clone();
    without.stance.friction_compensation_fraction = 0.0;
    let (mut a, q, tick) = into_force_control(OperatorMode::Stand, with);
    let (mut b, _, _) = into_force_control(OperatorMode::Stand, without);
    let mut i = input(tick, q, OperatorMode::Stand);
    // One fast joint per leg direction, one slow (inside the ramp), one at rest.
    for leg in 0..4 {
        i.joints.dq_rad_s[3 * leg] = 0.05;
        i.joints.dq_rad_s[3 * leg + 1] = -1.0;
    }
    let (oa, ob) = (*a.step(&i), *b.step(&i));
    let f = robot().actuator.dry_friction_nm;
    for leg in 0..4 {
        let d: Vec<f64> = (0..3)
            .map(|k| {
                oa.command.joints[3 * leg + k].tau_ff_nm - ob.command.joints[3 * leg + k].tau_ff_nm
            })
            .collect();
        assert!((d[0] - 0.5 * f).abs() < 1e-12, "ramp: {d:?}");
        assert!(
            (d[1] + f).abs() < 1e-12,
            "full friction against -1 rad/s: {d:?}"
        );
        assert!(d[2].abs() < 1e-12, "joint at rest: {d:?}");
    }
}

#[test]
fn swing_inertia_feed_forward_lifts_the_foot_at_the_start_of_the_swing() {
    // The shipped config has it off (its swing torques read as touchdowns in contact_terrain).
    let mut on = params();
    on.swing.inertia_feed_forward = true;
    let mut off = params();
    off.swing.inertia_feed_forward = false;
    let (mut a, q, mut tick) = into_force_control(OperatorMode::Walk, on);
    let (mut b, _, _) = into_force_control(OperatorMode::Walk, off);
    let r = robot();
    let mut checked = 0;
    for _ in 0..300 {
        let i = input(tick, q, OperatorMode::Walk);
        let (oa, ob) = (*a.step(&i), *b.step(&i));
        tick += 1;
        for leg in Leg::ALL {
            let k = leg.index();
            let l = oa.gait.legs[k];
            let d = leg_tau(&oa, leg) - leg_tau(&ob, leg);
            if l.scheduled_stance || oa.gait.gait != GaitId::Trot {
                assert!(d.norm() < 1e-12, "no feed-forward in stance");
                continue;
            }
            // Accelerating upwards early in the swing: tau = M J^-1 a pushes the foot up
            // (a^T J^-T M J^-1 a > 0 with M positive definite); the foot force of a torque is
            // J^-T tau.
            if l.phase > 0.02 && l.phase < 0.2 {
                let j = leg_jacobian(&r.geometry, leg, &leg_q(&q, leg));
                let f_foot = j.transpose().try_inverse().unwrap() * d;
                assert!(f_foot.z > 0.1, "{leg:?} phase {}: {f_foot}", l.phase);
                checked += 1;
            }
        }
    }
    assert!(checked >= 20);
}

/// SPEC 2.4 / 2.5 on the stair gait: a swing foot that meets something early (a block, a
/// higher tread) past the gate is latched where it landed: its target stays there (within
/// 1 cm) until its scheduled stance begins, its gains are lowered, it counts as a support for
/// the MPC from the latch on; then the schedule goes on (the phases re-align at the stance).
#[test]
fn an_early_touchdown_holds_the_foot_where_it_landed_until_its_stance() {
    let (mut g, mut q, mut tick) = into_force_control(OperatorMode::StairsUp, params());
    let r = robot();
    let foot = |q: &[f64; 12]| foot_position_body_m(&r, Leg::FR, &leg_q(q, Leg::FR));
    let mut latch: Option<Vector3<f64>> = None;
    let mut held_ticks = 0;
    let mut support_in_requests = 0;
    let mut stance_after_hold = false;
    let mut touched = false;
    for _ in 0..2000 {
        let mut inp = input(tick, q, OperatorMode::StairsUp);
        inp.command.vx_body_m_s = 0.2;
        inp.command.step_height_m = 0.05;
        inp.contact.legs[0].early_touchdown = touched;
        inp.contact.legs[0].contact = touched;
        let out = *g.step(&inp);
        tick += 1;
        let fr = out.gait.legs[0];
        if fr.touchdown_latched {
            let target = foot(&out.command.joints.map(|t| t.q_des_rad));
            let at = *latch.get_or_insert(foot(&q));
            let moved = (target - at).norm();
            assert!(moved <= 0.01, "held target moved {moved:.4} m");
            assert!(
                out.command.joints[0].kp_nm_rad < params().swing.joint_kp_nm_rad[0],
                "lowered gains"
            );
            if let Some(req) = out.mpc_request() {
                assert_eq!(req.contact_schedule[0][0], 1, "a latched foot is a support");
                support_in_requests += 1;
            }
            held_ticks += 1;
        } else if latch.is_some() {
            assert!(
                fr.scheduled_stance,
                "the hold ends only when the stance begins"
            );
            stance_after_hold = true;
            break;
        }
        // The block: FR is stopped where it is once its stair swing is 70 % through.
        touched |=
            out.gait.gait == GaitId::StairsUp && !fr.scheduled_stance && fr.swing_phase >= 0.7;
        // Perfect tracking, except the blocked foot which stays where it was stopped.
        let mut q_next = out.command.joints.map(|t| t.q_des_rad);
        if touched {
            q_next[0..3].copy_from_slice(&q[0..3]);
        }
        q = q_next;
    }
    assert!(
        held_ticks >= 10 && stance_after_hold,
        "held {held_ticks} ticks"
    );
    assert!(support_in_requests >= 1);
}

#[test]
fn a_robot_the_driver_damped_stands_up_afresh_instead_of_resuming_force_control() {
    let (mut g, q, tick) = into_force_control(OperatorMode::Walk, params());
    let within = u64::from(g.params().degraded.resume_within_ticks);
    let damped = |t: u64| {
        let mut i = input(t, q, OperatorMode::Walk);
        i.joints.driver_damping = true;
        i
    };
    // A damp of a tick or a few (a corrupt fault bit, a missed command): force control goes on.
    for t in tick..tick + within {
        assert_eq!(g.step(&damped(t)).command.mode, ControlMode::ForceControl);
    }
    let t = tick + within;
    assert_eq!(
        g.step(&input(t, q, OperatorMode::Walk)).command.mode,
        ControlMode::ForceControl
    );
    assert_eq!(g.step(&damped(t + 1)).counters.driver_damped_restarts, 0);
    // Damped for longer than a glitch, seen tick by tick (a safe stop): a fresh stand-up.
    let mut t = t + 2;
    while t <= tick + 2 * within {
        assert_eq!(g.step(&damped(t)).command.mode, ControlMode::ForceControl);
        t += 1;
    }
    let out = *g.step(&damped(t));
    assert_eq!(out.command.mode, ControlMode::StandingUp, "tick {t}");
    assert_eq!(out.counters.driver_damped_restarts, 1);
    // While the damp goes on the stand-up starts again from the measured pose every tick (it
    // must not run its profile against joints that do not follow), counted once.
    for t in t + 1..t + 50 {
        let out = *g.step(&damped(t));
        assert_eq!(out.command.mode, ControlMode::StandingUp);
        assert_eq!(out.counters.driver_damped_restarts, 1);
        for (j, target) in out.command.joints.iter().enumerate() {
            assert!(
                (target.q_des_rad - q[j]).abs() < 1e-9,
                "joint {j} at tick {t}"
            );
        }
    }

    // Seen only after a gap (the planner's trigger stopped with a stalled estimator): the
    // first input after it shows the driver damping, and that is enough.
    let (mut g, q, tick) = into_force_control(OperatorMode::Walk, params());
    let mut late = input(tick + 60, q, OperatorMode::Walk);
    late.joints.driver_damping = true;
    let out = *g.step(&late);
    assert_eq!(out.command.mode, ControlMode::StandingUp);
    assert_eq!(out.counters.driver_damped_restarts, 1);
    // A gap the driver held through (not damping) resumes at once.
    let (mut g, q, tick) = into_force_control(OperatorMode::Walk, params());
    let out = *g.step(&input(tick + 20, q, OperatorMode::Walk));
    assert_eq!(out.command.mode, ControlMode::ForceControl);
    assert_eq!(out.counters.driver_damped_restarts, 0);
}

/// The last MPC request's lateral (index 10) and yaw-rate (index 8) references after walking
/// `ticks` in `mode` at 0.3 m/s with the trunk pushed to `y_m` after the first 100 ticks.
fn lane_refs(mode: OperatorMode, p: PlannerParams, y_m: f64, ticks: usize) -> (f64, f64) {
    let (mut g, q, mut tick) = into_force_control(mode, p);
    let mut last = None;
    for k in 0..ticks {
        let mut inp = input(tick, q, mode);
        inp.command.vx_body_m_s = 0.3;
        if k >= 100 {
            inp.body.position_world_m[1] = y_m;
        }
        if let Some(r) = g.step(&inp).mpc_request() {
            last = Some((r.x_ref[0][10], r.x_ref[0][8]));
        }
        tick += 1;
    }
    last.expect("MPC requests")
}

#[test]
fn in_the_stairs_mode_a_trunk_pushed_off_its_lane_is_steered_back() {
    let mut p = params();
    p.stairs.lane.gain_per_s = 0.5;
    p.stairs.lane.max_speed_m_s = 0.05;
    // 4 cm left of the lane it was walking on: 0.02 m/s to the right.
    let (vy, wz) = lane_refs(OperatorMode::Stairs, p.clone(), 0.04, 200);
    assert!((vy + 0.02).abs() < 1e-9, "vy_ref {vy}");
    assert!(wz.abs() < 1e-9, "no yaw error: {wz}");
    // 0.3 m off: clamped.
    let (vy, _) = lane_refs(OperatorMode::Stairs, p.clone(), -0.3, 200);
    assert!((vy - 0.05).abs() < 1e-9, "vy_ref {vy}");
    // The walk mode has no lane.
    let (vy, _) = lane_refs(OperatorMode::Walk, p.clone(), 0.04, 200);
    assert_eq!(vy, 0.0);
    // Off (gain 0): nothing either.
    p.stairs.lane.gain_per_s = 0.0;
    let (vy, _) = lane_refs(OperatorMode::Stairs, p, 0.04, 200);
    assert_eq!(vy, 0.0);
}
