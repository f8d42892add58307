//! Per-tick cost of `Estimator::step` on a four-leg stand (run: cargo bench -p estimator).

#![allow(clippy::unwrap_used)]

use std::time::Instant;

use estimator::{Estimator, EstimatorInput, EstimatorParams, LegContactInput};
use nalgebra::Vector3;
use robot::{Leg, RobotParams, joint_index};

fn main() {
    let robot = RobotParams::cyberdog2().unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/estimator.toml");
    let params = EstimatorParams::load(std::path::Path::new(path)).unwrap();
    let mut est = Estimator::new(params, robot).unwrap();
    let mut q = [0.0; 12];
    for leg in Leg::ALL {
        let p_hip = Vector3::new(0.0, leg.side_sign() * robot.geometry.abad_link_m, -0.25);
        let ql = robot::inverse_kinematics(&robot.geometry, leg, &p_hip).unwrap();
        for j in 0..3 {
            q[joint_index(leg, j)] = ql[j];
        }
    }
    let mut input = EstimatorInput {
        imu_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        imu_gyro_body_rad_s: [0.0; 3],
        imu_accel_body_m_s2: [0.0, 0.0, 9.81],
        imu_valid: true,
        imu_sample_seq: 0,
        q_rad: q,
        dq_rad_s: [0.0; 12],
        joint_valid: [true; 12],
        legs: [LegContactInput {
            in_contact: true,
            stance_phase: 0.5,
        }; 4],
        plane_abc: [0.0; 3],
        plane_valid: true,
    };
    let n = 20_000;
    let mut ns = Vec::with_capacity(n);
    let mut checksum = 0.0;
    for k in 0..n {
        input.imu_accel_body_m_s2[0] = 1e-3 * (k % 5) as f64;
        input.imu_sample_seq = k as u32 + 1;
        let t0 = Instant::now();
        let out = est.step(&input);
        ns.push(t0.elapsed().as_nanos() as u64);
        checksum += out.position_world_m[2];
    }
    ns.sort_unstable();
    let pct = |p: f64| ns[((n as f64 * p) as usize).min(n - 1)];
    println!(
        "estimator step: min {} ns, median {} ns, p99 {} ns, max {} ns (checksum {checksum:.3})",
        ns[0],
        pct(0.5),
        pct(0.99),
        ns[n - 1]
    );
}
