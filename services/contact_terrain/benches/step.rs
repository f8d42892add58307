//! Per-tick cost of `ContactTerrain::step` on a four-leg stand (run: cargo bench -p contact_terrain).

#![allow(clippy::unwrap_used)]

use std::time::Instant;

use contact_terrain::{
    ContactInput, ContactTerrain, ContactTerrainParams, GaitFamily, LegSchedule,
};
use nalgebra::Vector3;
use robot::{Leg, RobotParams, joint_index};

fn main() {
    let robot = RobotParams::cyberdog2().unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/contact_terrain.toml");
    let params = ContactTerrainParams::load(std::path::Path::new(path)).unwrap();
    let mut ct = ContactTerrain::new(params, robot).unwrap();
    let mut q = [0.0; 12];
    let mut tau = [0.0; 12];
    for leg in Leg::ALL {
        let p_hip = Vector3::new(0.0, leg.side_sign() * robot.geometry.abad_link_m, -0.25);
        let ql = robot::inverse_kinematics(&robot.geometry, leg, &p_hip).unwrap();
        let jac = robot::leg_jacobian(&robot.geometry, leg, &ql);
        let t = robot::joint_torque_from_foot_force(&jac, &Vector3::new(0.0, 0.0, 20.0));
        for j in 0..3 {
            q[joint_index(leg, j)] = ql[j];
            tau[joint_index(leg, j)] = t[j];
        }
    }
    let mut input = ContactInput {
        q_rad: q,
        dq_rad_s: [0.0; 12],
        tau_nm: tau,
        joint_valid: [true; 12],
        schedule: [LegSchedule::Stance { phase: 0.5 }; 4],
        gait_family: GaitFamily::Ordinary,
        body_position_world_m: [0.0, 0.0, 0.25],
        body_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        body_valid: true,
        desired_yaw_rad: 0.0,
    };
    let n = 20_000;
    let mut ns = Vec::with_capacity(n);
    let mut checksum = 0.0;
    for k in 0..n {
        input.tau_nm[0] = tau[0] + 1e-3 * (k % 7) as f64;
        let t0 = Instant::now();
        let out = ct.step(&input);
        ns.push(t0.elapsed().as_nanos() as u64);
        checksum += out.plane.a_m + out.legs[0].force_body_n[2];
    }
    ns.sort_unstable();
    let pct = |p: f64| ns[((n as f64 * p) as usize).min(n - 1)];
    println!(
        "contact_terrain step: min {} ns, median {} ns, p99 {} ns, max {} ns (checksum {checksum:.3})",
        ns[0],
        pct(0.5),
        pct(0.99),
        ns[n - 1]
    );
}
