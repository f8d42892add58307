//! Estimator on synthetic motion: a 0.5 m/s trot with rolling stance feet and noisy IMU and
//! encoders; a stand on a tilted plane with contact_terrain in the loop; NaN IMU samples.

#![allow(clippy::unwrap_used)]

use contact_terrain::{
    ContactInput, ContactTerrain, ContactTerrainParams, GaitFamily, LegSchedule,
};
use estimator::{Estimator, EstimatorInput, EstimatorOutput, EstimatorParams, LegContactInput};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use robot::{Leg, RobotParams, joint_index};

const DT: f64 = 0.002;
const PERIOD_S: f64 = 0.6;
const STANCE_S: f64 = 0.3;
const SPEED_M_S: f64 = 0.5;
const HEIGHT_M: f64 = 0.25;

fn est_params() -> EstimatorParams {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/estimator.toml");
    EstimatorParams::load(std::path::Path::new(path)).unwrap()
}

/// xorshift64* with Box-Muller: deterministic test noise without extra dependencies.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self, std: f64) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        std * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
    fn vec(&mut self, std: f64) -> Vector3<f64> {
        Vector3::new(self.gauss(std), self.gauss(std), self.gauss(std))
    }
}

/// Trot pairs: FR + RL start stance at t = 0, FL + RR half a period later.
fn offset_s(leg: Leg) -> f64 {
    match leg {
        Leg::FR | Leg::RL => 0.0,
        Leg::FL | Leg::RR => STANCE_S,
    }
}

fn body_x(t: f64) -> f64 {
    SPEED_M_S * t
}

/// Foothold of a stance starting at t_td: under the hip at mid-stance (body frame = world here).
fn foothold(robot: &RobotParams, leg: Leg, t_td: f64) -> Vector3<f64> {
    let hip = robot.hip_position_body_m(leg);
    Vector3::new(
        hip.x + body_x(t_td + 0.5 * STANCE_S),
        hip.y + leg.side_sign() * robot.geometry.abad_link_m,
        0.0,
    )
}

/// Shank pitch about +y in the world (body level, abad about 0): `-(hip + knee)`.
fn shank_pitch_rad(robot: &RobotParams, leg: Leg, centre: &Vector3<f64>, t: f64) -> f64 {
    let p_body = Vector3::new(body_x(t), 0.0, HEIGHT_M);
    let p_hip = centre - p_body - robot.hip_position_body_m(leg);
    let q = robot::inverse_kinematics(&robot.geometry, leg, &p_hip).unwrap();
    -(q[1] + q[2])
}

/// Centre of a stance foot that touched down at `t_td` on its foothold and ROLLS without
/// slip (MuJoCo's spheres do): it moves forward by r times the shank's pitch since touchdown.
/// Solved by fixed-point iteration (the pitch depends on the centre, 5 mm of rolling).
fn stance_centre(robot: &RobotParams, leg: Leg, t_td: f64, t: f64) -> Vector3<f64> {
    let start = foothold(robot, leg, t_td);
    let pitch_td = shank_pitch_rad(robot, leg, &start, t_td);
    let mut c = start;
    for _ in 0..6 {
        c.x = start.x
            + robot.geometry.foot_radius_m * (shank_pitch_rad(robot, leg, &c, t) - pitch_td);
    }
    c
}

/// True foot position and (in_contact, stance phase).
fn foot_world(robot: &RobotParams, leg: Leg, t: f64) -> (Vector3<f64>, bool, f64) {
    let tl = t - offset_s(leg);
    let k = (tl / PERIOD_S).floor();
    let start = offset_s(leg) + k * PERIOD_S;
    let s = tl - k * PERIOD_S;
    if s < STANCE_S {
        return (stance_centre(robot, leg, start, t), true, s / STANCE_S);
    }
    let from = stance_centre(robot, leg, start, start + STANCE_S);
    let u = (s - STANCE_S) / (PERIOD_S - STANCE_S);
    let to = foothold(robot, leg, start + PERIOD_S);
    let blend = 0.5 * (1.0 - (std::f64::consts::PI * u).cos());
    let mut p = from + (to - from) * blend;
    p.z = 0.05 * (std::f64::consts::PI * u).sin();
    (p, false, 0.0)
}

struct Sim {
    robot: RobotParams,
    rng: Rng,
    yaw0: f64,
}

impl Sim {
    /// Sensor input at time t for a body at [v t, 0, HEIGHT_M], level, heading yaw0 in the IMU's world.
    fn input(&mut self, t: f64) -> EstimatorInput {
        let p_body = Vector3::new(body_x(t), 0.0, HEIGHT_M);
        let v_body = Vector3::new(SPEED_M_S, 0.0, 0.0);
        let mut q = [0.0; 12];
        let mut dq = [0.0; 12];
        let mut legs = [LegContactInput::default(); 4];
        for leg in Leg::ALL {
            let (f, contact, phase) = foot_world(&self.robot, leg, t);
            let h = 1e-6;
            let v_foot = (foot_world(&self.robot, leg, t + h).0
                - foot_world(&self.robot, leg, t - h).0)
                / (2.0 * h);
            let p_hip = f - p_body - self.robot.hip_position_body_m(leg);
            let ql = robot::inverse_kinematics(&self.robot.geometry, leg, &p_hip).unwrap();
            let jac = robot::leg_jacobian(&self.robot.geometry, leg, &ql);
            let dql = jac.try_inverse().unwrap() * (v_foot - v_body);
            for j in 0..3 {
                q[joint_index(leg, j)] = ql[j] + self.rng.gauss(5e-4);
                dq[joint_index(leg, j)] = dql[j] + self.rng.gauss(0.05);
            }
            legs[leg.index()] = LegContactInput {
                in_contact: contact,
                stance_phase: phase,
            };
        }
        let noise = UnitQuaternion::from_scaled_axis(self.rng.vec(0.002));
        let quat = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw0) * noise;
        let gyro = Vector3::new(0.01, -0.01, 0.005) + self.rng.vec(0.01);
        let accel = Vector3::new(0.05, -0.03, 9.81 + 0.02) + self.rng.vec(0.2);
        EstimatorInput {
            imu_quat_wxyz: [quat.w, quat.i, quat.j, quat.k],
            imu_gyro_body_rad_s: gyro.into(),
            imu_accel_body_m_s2: accel.into(),
            imu_valid: true,
            imu_sample_seq: 0,
            q_rad: q,
            dq_rad_s: dq,
            joint_valid: [true; 12],
            legs,
            plane_abc: [0.0; 3],
            plane_valid: true,
        }
    }
}

fn sim() -> Sim {
    Sim {
        robot: RobotParams::cyberdog2().unwrap(),
        rng: Rng(0x9e37_79b9_7f4a_7c15),
        yaw0: 0.7,
    }
}

#[test]
fn trot_at_half_a_metre_per_second_is_tracked() {
    let mut s = sim();
    let mut est = Estimator::new(est_params(), s.robot).unwrap();
    let ticks = 2500; // 5 s
    let (mut sum_err, mut max_err, mut n) = (0.0, 0.0f64, 0);
    let mut last = EstimatorOutput::default();
    for k in 0..ticks {
        let t = k as f64 * DT;
        let out = *est.step(&s.input(t));
        if t >= 1.0 {
            let e =
                (Vector3::from(out.velocity_world_m_s) - Vector3::new(SPEED_M_S, 0.0, 0.0)).norm();
            sum_err += e;
            max_err = max_err.max(e);
            n += 1;
        }
        last = out;
    }
    let t_end = (ticks - 1) as f64 * DT;
    let mean_err = sum_err / n as f64;
    // The stance feet roll: their centres move forward during each stance, on average at
    // r * (shank pitch rate); taking them for fixed would read the speed short by that much.
    let rolled = stance_centre(&s.robot, Leg::FR, 0.0, STANCE_S) - foothold(&s.robot, Leg::FR, 0.0);
    let rolling_speed = rolled.x / STANCE_S;
    assert!(rolling_speed > 0.02, "rolling {rolling_speed} m/s");
    assert!(
        mean_err < 0.3 * rolling_speed,
        "mean velocity error {mean_err} (rolling {rolling_speed} m/s)"
    );
    assert!(max_err < 0.12, "max velocity error {max_err}");
    let p = Vector3::from(last.position_world_m);
    let p_true = Vector3::new(body_x(t_end), 0.0, HEIGHT_M);
    assert!((p - p_true).norm() < 0.03, "position {p} vs {p_true}");
    assert!(
        (last.relative_height_m - HEIGHT_M).abs() < 0.02,
        "height {}",
        last.relative_height_m
    );
    assert!(
        last.rpy_rad[2].abs() < 0.01,
        "yaw relative to start: {}",
        last.rpy_rad[2]
    );
    let vb = Vector3::from(last.velocity_body_m_s);
    assert!((vb - Vector3::new(SPEED_M_S, 0.0, 0.0)).norm() < 0.12);
    assert!(
        last.status.orientation_valid
            && last.status.position_valid
            && last.status.relative_height_valid
    );
    assert_eq!(last.status.valid_legs, 4);
    println!(
        "trot: mean |v err| {mean_err:.4} m/s, max {max_err:.4} m/s, final |p err| {:.4} m, \
         feet rolling at {rolling_speed:.4} m/s",
        (p - p_true).norm()
    );
}

#[test]
fn nan_imu_marks_output_invalid_without_corrupting_the_state() {
    let mut s = sim();
    let mut est = Estimator::new(est_params(), s.robot).unwrap();
    let mut k = 0;
    while k < 500 {
        est.step(&s.input(k as f64 * DT));
        k += 1;
    }
    let before = *est.output();
    for bad in 0..3 {
        let mut inp = s.input(k as f64 * DT);
        match bad {
            0 => inp.imu_quat_wxyz[0] = f64::NAN,
            1 => inp.imu_accel_body_m_s2[2] = f64::NAN,
            _ => inp.imu_valid = false,
        }
        let out = *est.step(&inp);
        assert!(!out.status.orientation_valid && !out.status.position_valid);
        assert_eq!(out.position_world_m, before.position_world_m);
        assert_eq!(out.velocity_world_m_s, before.velocity_world_m_s);
        assert_eq!(out.invalid_imu_ticks, bad + 1);
        assert_eq!(out.invalid_imu_ticks_total, u64::from(bad) + 1);
        k += 1;
    }
    for _ in 0..250 {
        est.step(&s.input(k as f64 * DT));
        k += 1;
    }
    let out = *est.output();
    assert!(out.status.position_valid && out.invalid_imu_ticks == 0);
    // The cumulative count keeps the three (the heartbeat counter must not fall back to 0).
    assert_eq!(out.invalid_imu_ticks_total, 3);
    assert!(
        out.position_world_m
            .iter()
            .chain(out.velocity_world_m_s.iter())
            .all(|v| v.is_finite())
    );
    // 3 missed ticks = 6 ms of motion, otherwise the tracking is unchanged.
    let t = (k - 1) as f64 * DT;
    assert!((out.position_world_m[0] - body_x(t)).abs() < 0.05);
    assert!((out.velocity_world_m_s[0] - SPEED_M_S).abs() < 0.12);
}

#[test]
fn frozen_imu_samples_are_counted_as_invalid_ticks_and_the_count_survives_the_thaw() {
    // A stuck IMU (same sample counter every tick) for 100 ticks, then live again: every
    // frozen tick from the detection on is an invalid-IMU tick, and the cumulative count the
    // heartbeat reports keeps them after the thaw (it used to be the consecutive count, back
    // to 0 at the first live sample: a 496-tick freeze ended a run with 0).
    let after = est_params().orientation.imu_frozen_after_ticks;
    let mut s = sim();
    let mut est = Estimator::new(est_params(), s.robot).unwrap();
    let mut k: u32 = 0;
    while k < 500 {
        let mut inp = s.input(f64::from(k) * DT);
        inp.imu_sample_seq = k + 1;
        est.step(&inp);
        k += 1;
    }
    assert_eq!(est.output().invalid_imu_ticks_total, 0);
    let stuck = s.input(f64::from(k) * DT);
    const FROZEN_TICKS: u32 = 100;
    for _ in 0..FROZEN_TICKS {
        let mut inp = s.input(f64::from(k) * DT);
        inp.imu_quat_wxyz = stuck.imu_quat_wxyz;
        inp.imu_gyro_body_rad_s = stuck.imu_gyro_body_rad_s;
        inp.imu_accel_body_m_s2 = stuck.imu_accel_body_m_s2;
        inp.imu_sample_seq = k; // the counter stopped at the last live sample's
        est.step(&inp);
        k += 1;
    }
    let out = *est.output();
    assert!(out.imu_frozen && out.imu_frozen_entries == 1);
    assert!(!out.status.orientation_valid);
    // The repeats before the threshold were still integrated; every one after is invalid.
    let invalid = u64::from(FROZEN_TICKS - after + 1);
    assert_eq!(out.invalid_imu_ticks_total, invalid, "{out:?}");
    for _ in 0..10 {
        let mut inp = s.input(f64::from(k) * DT);
        inp.imu_sample_seq = k + 1;
        est.step(&inp);
        k += 1;
    }
    let out = *est.output();
    assert!(!out.imu_frozen && out.invalid_imu_ticks == 0);
    assert_eq!(out.invalid_imu_ticks_total, invalid);
}

#[test]
fn tilted_support_plane_gives_the_vertical_relative_height() {
    let robot = RobotParams::cyberdog2().unwrap();
    let plane = [0.02, 0.15, 0.05]; // true world
    let body_xy = (0.3, 0.1);
    let clearance = 0.24;
    let z_plane_body = plane[0] + plane[1] * body_xy.0 + plane[2] * body_xy.1;
    let p_body = Vector3::new(body_xy.0, body_xy.1, z_plane_body + clearance);
    let rot = Rotation3::from_euler_angles(0.03, -0.15, 0.0);
    // Feet shifted 5 cm forward of the hips, on the plane: the body is not over their centroid.
    let mut q = [0.0; 12];
    let mut tau = [0.0; 12];
    for leg in Leg::ALL {
        let hip_w = p_body
            + rot
                * (robot.hip_position_body_m(leg)
                    + Vector3::new(0.05, leg.side_sign() * robot.geometry.abad_link_m, 0.0));
        let foot_w = Vector3::new(
            hip_w.x,
            hip_w.y,
            // Foot sphere resting on the ground: centre one radius above the plane, so
            // `clearance` is the trunk height above the GROUND.
            plane[0] + plane[1] * hip_w.x + plane[2] * hip_w.y + robot.geometry.foot_radius_m,
        );
        let p_hip = rot.inverse() * (foot_w - p_body) - robot.hip_position_body_m(leg);
        let ql = robot::inverse_kinematics(&robot.geometry, leg, &p_hip).unwrap();
        let jac = robot::leg_jacobian(&robot.geometry, leg, &ql);
        let t = jac.transpose() * -(rot.inverse() * Vector3::new(0.0, 0.0, 21.0));
        for j in 0..3 {
            q[joint_index(leg, j)] = ql[j];
            tau[joint_index(leg, j)] = t[j];
        }
    }
    let ct_params = ContactTerrainParams::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../contact_terrain/config/contact_terrain.toml"
    )))
    .unwrap();
    let mut ct = ContactTerrain::new(ct_params, robot).unwrap();
    let mut est = Estimator::new(est_params(), robot).unwrap();
    let uq = UnitQuaternion::from_rotation_matrix(&rot);
    let mut rng = Rng(42);
    let mut body = EstimatorOutput::default();
    for _ in 0..1000 {
        let c_in = ContactInput {
            q_rad: q,
            dq_rad_s: [0.0; 12],
            tau_nm: tau,
            joint_valid: [true; 12],
            schedule: [LegSchedule::Stance { phase: 0.5 }; 4],
            gait_family: GaitFamily::Ordinary,
            body_position_world_m: body.position_world_m,
            body_quat_wxyz: body.quat_wxyz,
            body_valid: body.status.position_valid && body.status.orientation_valid,
            desired_yaw_rad: 0.0,
        };
        let c_out = *ct.step(&c_in);
        let noise = UnitQuaternion::from_scaled_axis(rng.vec(0.001));
        let qi = uq * noise;
        let e_in = EstimatorInput {
            imu_quat_wxyz: [qi.w, qi.i, qi.j, qi.k],
            imu_gyro_body_rad_s: rng.vec(0.01).into(),
            imu_accel_body_m_s2: (rot.inverse() * Vector3::new(0.0, 0.0, 9.81) + rng.vec(0.1))
                .into(),
            imu_valid: true,
            imu_sample_seq: 0,
            q_rad: q,
            dq_rad_s: [0.0; 12],
            joint_valid: [true; 12],
            legs: c_out.legs.map(|l| LegContactInput {
                in_contact: l.in_contact,
                stance_phase: 0.5,
            }),
            plane_abc: [c_out.plane.a_m, c_out.plane.b, c_out.plane.c],
            plane_valid: c_out.plane.valid,
        };
        body = *est.step(&e_in);
    }
    let pl = ct.output().plane;
    assert!(
        (pl.b - plane[1]).abs() < 2e-3 && (pl.c - plane[2]).abs() < 2e-3,
        "{pl:?}"
    );
    assert!(
        (body.relative_height_m - clearance).abs() < 3e-3,
        "relative height {}",
        body.relative_height_m
    );
    // The frame's z origin is the start-up feet mean, which is NOT the plane under the body:
    // so the absolute z differs from the clearance and only the plane term makes it right.
    assert!(
        (body.position_world_m[2] - clearance).abs() > 5e-3,
        "z {}",
        body.position_world_m[2]
    );
    assert!(body.status.relative_height_valid && body.status.stance_legs == 4);
    println!(
        "tilted: relative height {:.5} m (true {clearance}), z {:.5}",
        body.relative_height_m, body.position_world_m[2]
    );
}
