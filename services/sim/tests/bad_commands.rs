//! `bad_commands`: the simulated motors count motion frames outside the robot's envelope.
#![allow(clippy::expect_used, clippy::unwrap_used)] // tests may panic on setup failure

mod common;

use can_driver::protocol::{MotorCommand, MotorProtocol, MotorRequest, ProtocolKind};
use common::{HOST_ID, Host, core};
use sim::SimTickOutput;

fn bad_commands(out: &SimTickOutput) -> u32 {
    out.bus_stats.iter().map(|b| b.bad_commands).sum()
}

#[test]
fn frames_within_the_envelope_count_nothing_and_each_bad_one_counts_once() {
    let mut c = core("flat");
    let mut host = Host::new(ProtocolKind::CyberGear);
    let mut out = SimTickOutput::default();
    host.request_all(MotorRequest::Enable);
    host.step(&mut c, &mut out);
    assert_eq!(bad_commands(&out), 0, "enable frames carry no values");
    // The lying pose with moderate gains: inside every joint's limits.
    let lying = [0.0, -1.38, 2.5];
    let q: [f64; 12] = std::array::from_fn(|j| lying[j % 3]);
    host.pd_all(&q, 50.0, 1.5);
    for _ in 0..20 {
        host.step(&mut c, &mut out);
        assert_eq!(bad_commands(&out), 0);
    }
    // Leg 1 (bus 1) knee: kp 400 (above the motor's 150); leg 3 abad: q 1.0 (limit 0.68).
    let bad = |q_rad: f64, kp_nm_rad: f64| {
        MotorRequest::Motion(MotorCommand {
            q_rad,
            dq_rad_s: 0.0,
            kp_nm_rad,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 0.0,
        })
    };
    host.frames[1][2] = host.proto.encode_request(HOST_ID, 3, &bad(2.5, 400.0));
    host.frames[3][0] = host.proto.encode_request(HOST_ID, 1, &bad(1.0, 50.0));
    host.step(&mut c, &mut out);
    assert_eq!(out.bus_stats[1].bad_commands, 1);
    assert_eq!(out.bus_stats[3].bad_commands, 1);
    assert_eq!(bad_commands(&out), 2);
}
