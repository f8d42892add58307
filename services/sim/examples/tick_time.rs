//! Measures wall time per `SimCore::step` while PD-standing (run with --release).
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::time::Instant;

use can_driver::protocol::{CanFrame, MotorCommand, MotorProtocol, MotorRequest, ProtocolKind};
use nalgebra::Vector3;
use robot::{Leg, RobotParams};
use sim::{Scenario, SimConfig, SimCore, SimModelParams, SimTickOutput};

fn main() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let robot = RobotParams::cyberdog2().unwrap();
    let cfg = SimConfig {
        robot,
        scenario: Scenario::load(&dir.join("scenarios/flat.toml")).unwrap(),
        model: SimModelParams::load(&dir.join("config/sim.toml")).unwrap(),
        wire: sim::MotorWire::defaults(ProtocolKind::CyberGear),
    };
    let t0 = Instant::now();
    let mut core = SimCore::new(cfg).unwrap();
    println!(
        "SimCore::new (incl. settling): {:.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    let proto = ProtocolKind::CyberGear.default_codec();
    let mut q = [0.0; 12];
    for leg in Leg::ALL {
        let g = &robot.geometry;
        let t = Vector3::new(
            0.0,
            leg.side_sign() * g.abad_link_m,
            -(0.25 - g.foot_radius_m),
        );
        let ql = robot::inverse_kinematics(g, leg, &t).unwrap();
        for j in 0..3 {
            q[3 * leg.index() + j] = ql[j];
        }
    }
    let mut frames = [[CanFrame::default(); 3]; 4];
    let mut out = SimTickOutput::default();
    let set = |req: &dyn Fn(usize) -> MotorRequest, frames: &mut [[CanFrame; 3]; 4]| {
        for (b, row) in frames.iter_mut().enumerate() {
            for (m, f) in row.iter_mut().enumerate() {
                *f = proto.encode_request(0xFD, (m + 1) as u8, &req(3 * b + m));
            }
        }
    };
    set(&|_| MotorRequest::Enable, &mut frames);
    core.step([&frames[0], &frames[1], &frames[2], &frames[3]], &mut out);
    // Stand up slowly (not timed), then time the standing robot.
    let q0 = out.truth.q_rad;
    for k in 0..=750 {
        let s = f64::from(k) / 750.0;
        let s = s * s * (3.0 - 2.0 * s);
        set(
            &|j| {
                MotorRequest::Motion(MotorCommand {
                    q_rad: q0[j] + (q[j] - q0[j]) * s,
                    dq_rad_s: 0.0,
                    kp_nm_rad: 50.0,
                    kd_nm_s_rad: 1.5,
                    tau_ff_nm: 0.0,
                })
            },
            &mut frames,
        );
        core.step([&frames[0], &frames[1], &frames[2], &frames[3]], &mut out);
    }
    let n = 5000;
    let mut samples = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        core.step([&frames[0], &frames[1], &frames[2], &frames[3]], &mut out);
        samples.push(t.elapsed().as_secs_f64() * 1e6);
    }
    samples.sort_by(f64::total_cmp);
    let pct = |p: f64| samples[((n as f64 - 1.0) * p) as usize];
    println!(
        "step(): min {:.1} us, median {:.1} us, p99 {:.1} us, max {:.1} us over {n} ticks; trunk z {:.3} m",
        samples[0],
        pct(0.5),
        pct(0.99),
        samples[n - 1],
        out.truth.base_pos_world_m[2]
    );
}
