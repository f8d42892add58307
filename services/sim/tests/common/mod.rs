//! Shared test helpers: configs from the shipped files and a minimal host that encodes frames.
#![allow(dead_code)]

use std::path::PathBuf;

use can_driver::protocol::{CanFrame, MotorCommand, MotorProtocol, MotorRequest, ProtocolKind};
use nalgebra::Vector3;
use robot::{Leg, RobotParams};
use sim::{Scenario, SimConfig, SimCore, SimModelParams, SimTickOutput};

pub const HOST_ID: u8 = 0xFD;

pub fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn config(scenario: &str) -> SimConfig {
    let robot = RobotParams::cyberdog2().expect("robot params");
    let scenario =
        Scenario::load(&crate_dir().join(format!("scenarios/{scenario}.toml"))).expect("scenario");
    let model = SimModelParams::load(&crate_dir().join("config/sim.toml")).expect("sim params");
    SimConfig {
        robot,
        scenario,
        model,
        wire: sim::MotorWire::defaults(ProtocolKind::CyberGear),
    }
}

pub fn core(scenario: &str) -> SimCore {
    SimCore::new(config(scenario)).expect("sim core")
}

/// Joint angles that put every foot under its hip with the trunk origin at `height_m`.
pub fn stand_pose(p: &RobotParams, height_m: f64) -> [f64; 12] {
    let mut q = [0.0; 12];
    for leg in Leg::ALL {
        let target = Vector3::new(
            0.0,
            leg.side_sign() * p.geometry.abad_link_m,
            -(height_m - p.geometry.foot_radius_m),
        );
        let ql = robot::inverse_kinematics(&p.geometry, leg, &target).expect("ik");
        for j in 0..3 {
            q[3 * leg.index() + j] = ql[j];
        }
    }
    q
}

/// A host that speaks the real codec: one frame per motor per tick.
pub struct Host {
    pub proto: can_driver::protocol::MotorCodec,
    pub frames: [[CanFrame; 3]; 4],
}

impl Host {
    pub fn new(kind: ProtocolKind) -> Self {
        Self {
            proto: kind.default_codec(),
            frames: [[CanFrame::default(); 3]; 4],
        }
    }

    pub fn request_all(&mut self, req: MotorRequest) {
        for bus in 0..4 {
            for m in 0..3 {
                self.frames[bus][m] = self.proto.encode_request(HOST_ID, (m + 1) as u8, &req);
            }
        }
    }

    pub fn pd_all(&mut self, q_des: &[f64; 12], kp: f64, kd: f64) {
        for bus in 0..4 {
            for m in 0..3 {
                let cmd = MotorCommand {
                    q_rad: q_des[3 * bus + m],
                    dq_rad_s: 0.0,
                    kp_nm_rad: kp,
                    kd_nm_s_rad: kd,
                    tau_ff_nm: 0.0,
                };
                self.frames[bus][m] =
                    self.proto
                        .encode_request(HOST_ID, (m + 1) as u8, &MotorRequest::Motion(cmd));
            }
        }
    }

    pub fn step(&self, core: &mut SimCore, out: &mut SimTickOutput) {
        core.step(
            [
                &self.frames[0],
                &self.frames[1],
                &self.frames[2],
                &self.frames[3],
            ],
            out,
        );
    }
}

/// Enables all motors and ramps from the lying pose to the stand pose over `ramp_s`, then
/// holds for `hold_s`. Returns the last output.
pub fn stand_up(core: &mut SimCore, height_m: f64, ramp_s: f64, hold_s: f64) -> SimTickOutput {
    let p = RobotParams::cyberdog2().expect("robot params");
    let q_stand = stand_pose(&p, height_m);
    let mut host = Host::new(ProtocolKind::CyberGear);
    let mut out = SimTickOutput::default();
    host.request_all(MotorRequest::Enable);
    host.step(core, &mut out);
    let q0 = out.truth.q_rad;
    let ramp_ticks = (ramp_s / sim::TICK_S) as usize;
    let hold_ticks = (hold_s / sim::TICK_S) as usize;
    for k in 0..ramp_ticks + hold_ticks {
        let s = ((k as f64) / ramp_ticks as f64).min(1.0);
        let s = s * s * (3.0 - 2.0 * s);
        let mut q = [0.0; 12];
        for j in 0..12 {
            q[j] = q0[j] + (q_stand[j] - q0[j]) * s;
        }
        host.pd_all(&q, 50.0, 1.5);
        host.step(core, &mut out);
    }
    out
}
