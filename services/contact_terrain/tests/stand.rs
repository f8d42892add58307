//! ContactTerrain driven through its public API with torques built from known foot forces.

#![allow(clippy::unwrap_used)]

use contact_terrain::{
    ContactInput, ContactTerrain, ContactTerrainParams, ForceMethod, GaitFamily, LegSchedule,
};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use robot::{Leg, RobotParams, joint_index};

const G: f64 = 9.81;

/// The shipped config with the plain torque map: these tests build torques from known foot
/// forces on massless, motionless legs (`-J^T f`), which is that map's exact inverse. The
/// momentum observer, which adds the legs' own dynamics, is tested in `src/momentum.rs`.
fn params() -> ContactTerrainParams {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/contact_terrain.toml");
    let mut p = ContactTerrainParams::load(std::path::Path::new(path)).unwrap();
    p.force_estimate.method = ForceMethod::JointTorque;
    p
}

/// Joint angles putting each foot at `feet_world` for a body at (p, rot).
fn pose_q(
    robot: &RobotParams,
    p: Vector3<f64>,
    rot: &Rotation3<f64>,
    feet_world: &[Vector3<f64>; 4],
) -> [f64; 12] {
    let mut q = [0.0; 12];
    for leg in Leg::ALL {
        let foot_body = rot.inverse() * (feet_world[leg.index()] - p);
        let p_hip = foot_body - robot.hip_position_body_m(leg);
        let ql = robot::inverse_kinematics(&robot.geometry, leg, &p_hip).unwrap();
        for j in 0..3 {
            q[joint_index(leg, j)] = ql[j];
        }
    }
    q
}

/// tau = J^T (-f_body): the leg pushes with -f so the ground reacts with f (written out here,
/// independent of robot::joint_torque_from_foot_force).
fn torques(robot: &RobotParams, q: &[f64; 12], f_body: &[Vector3<f64>; 4]) -> [f64; 12] {
    let mut tau = [0.0; 12];
    for leg in Leg::ALL {
        let ql = Vector3::new(
            q[joint_index(leg, 0)],
            q[joint_index(leg, 1)],
            q[joint_index(leg, 2)],
        );
        let jac = robot::leg_jacobian(&robot.geometry, leg, &ql);
        let t = jac.transpose() * (-f_body[leg.index()]);
        for j in 0..3 {
            tau[joint_index(leg, j)] = t[j];
        }
    }
    tau
}

fn input(
    q: [f64; 12],
    tau: [f64; 12],
    p: Vector3<f64>,
    rot: &Rotation3<f64>,
    family: GaitFamily,
) -> ContactInput {
    let uq = UnitQuaternion::from_rotation_matrix(rot);
    ContactInput {
        q_rad: q,
        dq_rad_s: [0.0; 12],
        tau_nm: tau,
        joint_valid: [true; 12],
        schedule: [LegSchedule::Stance { phase: 0.5 }; 4],
        gait_family: family,
        body_position_world_m: p.into(),
        body_quat_wxyz: [uq.w, uq.i, uq.j, uq.k],
        body_valid: true,
        desired_yaw_rad: 0.0,
    }
}

fn feet_under_hips(
    robot: &RobotParams,
    p: Vector3<f64>,
    rot: &Rotation3<f64>,
    plane: [f64; 3],
) -> [Vector3<f64>; 4] {
    let mut feet = [Vector3::zeros(); 4];
    for leg in Leg::ALL {
        let side = Vector3::new(0.0, leg.side_sign() * robot.geometry.abad_link_m, 0.0);
        let xy = p + rot * (robot.hip_position_body_m(leg) + side);
        feet[leg.index()] = Vector3::new(xy.x, xy.y, plane[0] + plane[1] * xy.x + plane[2] * xy.y);
    }
    feet
}

/// CyberDog 2 standing level at 0.25 m, feet under the hips: robot, a fresh core, trunk
/// position and attitude, joint angles.
fn level_stand() -> (
    RobotParams,
    ContactTerrain,
    Vector3<f64>,
    Rotation3<f64>,
    [f64; 12],
) {
    let robot = RobotParams::cyberdog2().unwrap();
    let ct = ContactTerrain::new(params(), robot).unwrap();
    let p = Vector3::new(0.0, 0.0, 0.25);
    let rot = Rotation3::identity();
    let feet = feet_under_hips(&robot, p, &rot, [0.0; 3]);
    let q = pose_q(&robot, p, &rot, &feet);
    (robot, ct, p, rot, q)
}

#[test]
fn static_stand_forces_sum_to_weight_and_contacts_are_on() {
    let (robot, mut ct, p, rot, q) = level_stand();
    let m = robot.total_mass_kg();
    let f = [Vector3::new(0.0, 0.0, m * G / 4.0); 4];
    let tau = torques(&robot, &q, &f);
    let inp = input(q, tau, p, &rot, GaitFamily::Ordinary);
    for _ in 0..5 {
        ct.step(&inp);
    }
    let out = ct.output();
    let mut sum = Vector3::zeros();
    for leg in &out.legs {
        assert!(leg.force_valid);
        assert!(
            leg.in_contact && !leg.late && !leg.early_touchdown,
            "{leg:?}"
        );
        sum += Vector3::from(leg.force_world_n);
        assert!((leg.force_body_n[2] - m * G / 4.0).abs() < 1e-9);
        assert!(leg.force_body_n[0].abs() < 1e-9 && leg.force_body_n[1].abs() < 1e-9);
    }
    assert!((sum - Vector3::new(0.0, 0.0, m * G)).norm() < 1e-9, "{sum}");
    // Flat ground under the feet: the foot centres are at z = 0, so the ground (the plane of
    // the contact points) is one foot radius below.
    assert!(out.plane.valid && out.plane.fresh_feet == 4);
    let r = robot.geometry.foot_radius_m;
    assert!(
        (out.plane.a_m + r).abs() < 1e-12 && out.plane.b.abs() < 1e-12 && out.plane.c.abs() < 1e-12
    );

    // Same stand on a stair gait: contact from the force (the stair sets are force based, so
    // that a late foot is seen), ~20 N per foot is contact, and nobody is late.
    let mut ct = ContactTerrain::new(params(), robot).unwrap();
    let inp = input(q, tau, p, &rot, GaitFamily::StairsUp);
    for _ in 0..5 {
        ct.step(&inp);
    }
    assert!(ct.output().legs.iter().all(|l| l.in_contact && !l.late));
}

#[test]
fn tilted_ground_plane_and_desired_attitude_converge() {
    let robot = RobotParams::cyberdog2().unwrap();
    let truth = [0.05, 0.2, -0.1];
    let yaw = 0.3;
    let mut ct = ContactTerrain::new(params(), robot).unwrap();
    let p = Vector3::new(0.4, -0.2, 0.05 + 0.2 * 0.4 + 0.1 * 0.2 + 0.24);
    let rot = Rotation3::from_euler_angles(0.05, -0.1, yaw);
    let feet = feet_under_hips(&robot, p, &rot, truth);
    let q = pose_q(&robot, p, &rot, &feet);
    let f_world = Vector3::new(0.0, 0.0, 25.0);
    let f_body = [rot.inverse() * f_world; 4];
    let tau = torques(&robot, &q, &f_body);
    let mut inp = input(q, tau, p, &rot, GaitFamily::Ordinary);
    inp.desired_yaw_rad = yaw;
    for _ in 0..300 {
        ct.step(&inp);
    }
    let pl = ct.output().plane;
    // Foot centres on `truth`; contact points one foot radius (vertically) below.
    let r = robot.geometry.foot_radius_m;
    assert!(
        (pl.a_m - (truth[0] - r)).abs() < 1e-9
            && (pl.b - truth[1]).abs() < 1e-9
            && (pl.c - truth[2]).abs() < 1e-9,
        "{pl:?}"
    );
    let r_des = Rotation3::from_euler_angles(pl.desired_roll_rad, pl.desired_pitch_rad, yaw);
    let n = Vector3::from(pl.normal_world);
    assert!((r_des * Vector3::z() - n).norm() < 1e-12);
    assert!(n.z > 0.0 && (pl.slope_rad - (0.05f64).sqrt().atan()).abs() < 1e-9);
    // World force reconstructed from body force and rotation.
    for leg in &ct.output().legs {
        assert!((Vector3::from(leg.force_world_n) - f_world).norm() < 1e-9);
    }
}

#[test]
fn singular_leg_is_marked_invalid_and_others_unaffected() {
    let (robot, mut ct, p, rot, mut q) = level_stand();
    let tau = torques(&robot, &q, &[Vector3::new(0.0, 0.0, 30.0); 4]);
    q[joint_index(Leg::RL, 1)] = 0.0;
    q[joint_index(Leg::RL, 2)] = 0.0; // straight knee: det J = 0
    let mut inp = input(q, tau, p, &rot, GaitFamily::Ordinary);
    inp.joint_valid[joint_index(Leg::FL, 2)] = false;
    let out = ct.step(&inp);
    for leg in [Leg::RL, Leg::FL] {
        let l = &out.legs[leg.index()];
        assert!(
            !l.force_valid && l.force_probability == 0.0 && l.in_contact && !l.late,
            "{l:?}"
        );
        assert!(!l.support_foot_valid);
    }
    for leg in [Leg::FR, Leg::RR] {
        let l = &out.legs[leg.index()];
        assert!(l.force_valid && l.in_contact && (l.force_body_n[2] - 30.0).abs() < 1e-9);
    }
    assert_eq!(out.plane.fresh_feet, 2);
}

#[test]
fn stair_touchdown_from_a_load_step_only_past_each_sets_gate() {
    let (robot, _, p, rot, q) = level_stand();
    let light = torques(&robot, &q, &[Vector3::new(0.0, 0.0, 2.0); 4]);
    let heavy = torques(&robot, &q, &[Vector3::new(0.0, 0.0, 2.0 + 30.0); 4]); // above the 24 N rise
    // (family, swing phase of the load step, touchdown expected): up accepts past its apex
    // (gate 0.55), down from 0.35 (a foot that stays on its tread meets it early). The rise
    // window opens at the gate: light samples before it do not count.
    for (family, phase, expected) in [
        (GaitFamily::StairsUp, 0.70, true),
        (GaitFamily::StairsUp, 0.45, false),
        (GaitFamily::StairsDown, 0.45, true),
        (GaitFamily::StairsDown, 0.30, false),
    ] {
        let mut ct = ContactTerrain::new(params(), robot).unwrap();
        // A light swing foot for three ticks (the rise window), then the load step.
        let mut inp = input(q, light, p, &rot, family);
        for k in 0..3 {
            inp.schedule[0] = LegSchedule::Swing {
                phase: phase - 0.03 + 0.01 * f64::from(k),
            };
            ct.step(&inp);
        }
        inp.tau_nm = heavy;
        inp.schedule[0] = LegSchedule::Swing { phase };
        let fr = ct.step(&inp).legs[0];
        assert_eq!(
            fr.early_touchdown, expected,
            "{family:?} at {phase}: {fr:?}"
        );
    }
}

#[test]
fn flat_gait_landing_in_late_swing_is_found_from_the_load_rise() {
    let (robot, mut ct, p, rot, q) = level_stand();
    let mut inp = input(q, [0.0; 12], p, &rot, GaitFamily::Ordinary);
    inp.schedule[0] = LegSchedule::Swing { phase: 0.9 };
    // FR reads the swing command (negative f_z), then a landing loads it: the rise over the
    // lowest sample up to two ticks ago reaches +18 N at the last sample (the shipped threshold
    // is 16 N; +8 N one tick earlier is not enough). The other legs stand at 30 N.
    let mut last = None;
    for fz in [-30.0, -32.0, -33.0, -31.0, -25.0, -15.0] {
        let mut f = [Vector3::new(0.0, 0.0, 30.0); 4];
        f[0] = Vector3::new(0.0, 0.0, fz);
        inp.tau_nm = torques(&robot, &q, &f);
        let out = ct.step(&inp);
        assert!(
            out.legs[1..]
                .iter()
                .all(|l| l.in_contact && !l.early_touchdown)
        );
        last = Some(out.legs[0]);
        if fz > -20.0 {
            break;
        }
        assert!(!out.legs[0].in_contact, "{fz} N: {:?}", out.legs[0]);
    }
    let fr = last.unwrap();
    assert!(fr.in_contact && fr.early_touchdown && !fr.late, "{fr:?}");
    assert!(fr.rise_probability > 0.97 && fr.touchdown_score == fr.rise_probability);
    assert!(
        fr.force_probability < 1e-4,
        "no level test in flat-gait swing"
    );
}
