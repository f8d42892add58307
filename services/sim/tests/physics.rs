//! Physics tests of the simulator core, driven through real encoded CAN frames.
#![allow(clippy::expect_used, clippy::unwrap_used)] // tests may panic on setup failure

mod common;

use can_driver::protocol::{MODE_RESET, MODE_RUN, MotorProtocol, MotorRequest, ProtocolKind};
use common::{Host, config, core, stand_up};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot::{Leg, RobotParams};
use sim::{MotorActivity, SimCore, SimTickOutput, TICK_S};

#[test]
fn mujoco_foot_position_matches_robot_fk() {
    let p = RobotParams::cyberdog2().expect("params");
    let mut c = core("flat");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        let mut q = [0.0; 12];
        for leg in Leg::ALL {
            let lim = p.joint_limits_rad(leg);
            for j in 0..3 {
                q[3 * leg.index() + j] = rng.random_range(lim[j][0]..lim[j][1]);
            }
        }
        c.set_pose([0.3, -0.2, 1.0], &q);
        for leg in Leg::ALL {
            let i = leg.index();
            let ql = Vector3::new(q[3 * i], q[3 * i + 1], q[3 * i + 2]);
            let want = robot::foot_position_body_m(&p, leg, &ql);
            let got = c.foot_position_body_m(i);
            for k in 0..3 {
                worst = worst.max((got[k] - want[k]).abs());
            }
        }
    }
    eprintln!("FK: worst MuJoCo vs robot mismatch {worst:.2e} m over 300 poses x 4 legs");
    assert!(worst < 1e-9, "worst FK mismatch {worst} m");
}

#[test]
fn model_weight_matches_robot_mass() {
    let p = RobotParams::cyberdog2().expect("params");
    let c = core("flat");
    let mut out = SimTickOutput::default();
    let mut c = c;
    c.step([&[], &[], &[], &[]], &mut out);
    let want = p.total_mass_kg() * 9.81;
    assert!(
        (out.truth.weight_n - want).abs() < 1e-6 * want,
        "{} vs {want}",
        out.truth.weight_n
    );
}

#[test]
fn lying_start_is_at_rest() {
    let mut c = core("flat");
    let mut out = SimTickOutput::default();
    c.step([&[], &[], &[], &[]], &mut out);
    let start = out.truth.base_pos_world_m;
    assert!(start[2] < 0.15, "trunk should start low, z = {}", start[2]);
    let mut max_speed: f64 = 0.0;
    for _ in 0..500 {
        c.step([&[], &[], &[], &[]], &mut out);
        let v = out.truth.base_v_world_m_s;
        max_speed = max_speed.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
    }
    let end = out.truth.base_pos_world_m;
    let drift =
        ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2) + (end[2] - start[2]).powi(2))
            .sqrt();
    eprintln!(
        "lying: trunk z {:.4} m, drift {drift:.2e} m in 1 s, max speed {max_speed:.2e} m/s, q {:.3?}",
        start[2], out.truth.q_rad
    );
    assert!(drift < 1e-3, "lying robot moved {drift} m in 1 s");
    assert!(max_speed < 5e-3, "lying robot speed {max_speed} m/s");
    assert!(
        out.truth
            .motor_activity
            .iter()
            .all(|a| *a == MotorActivity::Disabled)
    );
    assert!(out.truth.tau_applied_nm.iter().all(|t| *t == 0.0));
}

#[test]
fn pd_stand_reaches_height_carries_weight_and_feet_do_not_creep() {
    let mut c = core("flat");
    let out = stand_up(&mut c, 0.25, 1.5, 1.5);
    let z = out.truth.base_pos_world_m[2];
    assert!((z - 0.25).abs() < 0.02, "trunk height {z}");
    let fz: f64 = out.truth.foot_force_world_n.iter().map(|f| f[2]).sum();
    let w = out.truth.weight_n;
    assert!(
        (fz - w).abs() < 0.05 * w,
        "foot force sum {fz} N vs weight {w} N"
    );
    assert!(out.truth.foot_contact.iter().all(|c| *c));
    assert!(
        out.truth
            .motor_activity
            .iter()
            .all(|a| *a == MotorActivity::Tracking)
    );

    // Hold 5 s more: feet must stay put.
    let p = RobotParams::cyberdog2().expect("params");
    let q_stand = common::stand_pose(&p, 0.25);
    let mut host = Host::new(ProtocolKind::CyberGear);
    host.pd_all(&q_stand, 50.0, 1.5);
    let feet0 = out.truth.foot_pos_world_m;
    let mut out = out;
    for _ in 0..(5.0 / TICK_S) as usize {
        host.step(&mut c, &mut out);
    }
    let mut worst: f64 = 0.0;
    for (leg, f0) in feet0.iter().enumerate() {
        let d = [
            out.truth.foot_pos_world_m[leg][0] - f0[0],
            out.truth.foot_pos_world_m[leg][1] - f0[1],
        ];
        worst = worst.max((d[0] * d[0] + d[1] * d[1]).sqrt());
    }
    eprintln!("stand: z {z:.4} m, fz {fz:.2} N vs {w:.2} N, foot creep in 5 s {worst:.2e} m");
    assert!(worst < 3e-3, "feet crept {worst} m in 5 s");
}

#[test]
fn motor_without_frames_damps_after_timeout() {
    let mut c = core("flat");
    let mut out = stand_up(&mut c, 0.25, 1.0, 0.5);
    let p = RobotParams::cyberdog2().expect("params");
    let q_stand = common::stand_pose(&p, 0.25);
    let mut host = Host::new(ProtocolKind::CyberGear);
    host.pd_all(&q_stand, 50.0, 1.5);
    let timeout = config("flat").model.motor.command_timeout_s;
    // Bus 0 (FR) goes silent; the others keep their commands.
    let silent_ticks = (timeout / TICK_S).round() as usize;
    let mut activity = Vec::new();
    for _ in 0..silent_ticks + 3 {
        c.step(
            [&[], &host.frames[1], &host.frames[2], &host.frames[3]],
            &mut out,
        );
        activity.push(out.truth.motor_activity[0]);
        assert_eq!(out.truth.motor_activity[3], MotorActivity::Tracking);
    }
    assert_eq!(activity[0], MotorActivity::Tracking);
    assert_eq!(activity[silent_ticks - 2], MotorActivity::Tracking);
    assert_eq!(
        *activity.last().expect("ticks"),
        MotorActivity::TimedOutDamping
    );
    // Damping only: the applied torque opposes the joint velocity with the timeout gain.
    let kd = config("flat").model.motor.timeout_kd_nm_s_rad;
    for j in 0..3 {
        let tau = out.truth.tau_applied_nm[j];
        assert!(
            tau.abs() <= kd * out.truth.dq_rad_s[j].abs() * 1.5 + 1e-2,
            "joint {j} tau {tau}"
        );
    }
    // No replies on the silent bus.
    assert_eq!(out.replies[0].len, 0);
    assert_eq!(out.replies[1].len, 3);
}

#[test]
fn replies_carry_state_and_mode_and_bus_time_is_modelled() {
    let mut c = core("flat");
    let mut host = Host::new(ProtocolKind::CyberGear);
    let mut out = SimTickOutput::default();
    host.request_all(MotorRequest::Stop {
        clear_faults: false,
    });
    host.step(&mut c, &mut out);
    for bus in 0..4 {
        assert_eq!(out.replies[bus].len, 3);
        for f in out.replies[bus].as_slice() {
            let (id, fb) = host.proto.decode_feedback(f).expect("decodes");
            let j = 3 * bus + usize::from(id) - 1;
            assert_eq!(fb.mode, MODE_RESET);
            assert!((fb.q_rad - out.truth.q_rad[j]).abs() < 1e-3, "q {j}");
        }
        let st = out.bus_stats[bus];
        assert_eq!((st.rx_frames, st.tx_frames, st.rejected_frames), (3, 3, 0));
        // 6 extended frames of ~130-155 bits at 1 Mbit/s.
        assert!(
            st.wire_time_s > 6.0 * 130e-6 && st.wire_time_s < 6.0 * 156e-6,
            "{}",
            st.wire_time_s
        );
        assert!(!st.over_budget);
    }
    host.request_all(MotorRequest::Enable);
    host.step(&mut c, &mut out);
    let (_, fb) = host
        .proto
        .decode_feedback(&out.replies[2].frames[0])
        .expect("decodes");
    assert_eq!(fb.mode, MODE_RUN);
    // 16 frames on one bus do not fit a 2 ms tick.
    let many = [host.frames[0][0]; 16];
    c.step([&many, &[], &[], &[]], &mut out);
    assert!(out.bus_stats[0].over_budget);
    assert_eq!(out.replies[0].len, 16);
    // A frame for motor 9 is answered by nobody.
    let stray = host
        .proto
        .encode_request(common::HOST_ID, 9, &MotorRequest::Enable);
    c.step([&[stray], &[], &[], &[]], &mut out);
    assert_eq!(
        (out.bus_stats[0].rejected_frames, out.replies[0].len),
        (1, 0)
    );
}

#[test]
fn drops_and_corruption_follow_their_rates() {
    let mut cfg = config("flat");
    cfg.model.bus.drop_rate = 0.2;
    cfg.model.bus.corrupt_rate = 0.3;
    let mut c = SimCore::new(cfg).expect("core");
    let mut host = Host::new(ProtocolKind::CyberGear);
    host.request_all(MotorRequest::Stop {
        clear_faults: false,
    });
    let mut out = SimTickOutput::default();
    let (mut rx, mut dropped, mut tx, mut corrupt) = (0u32, 0u32, 0u32, 0u32);
    for _ in 0..1000 {
        host.step(&mut c, &mut out);
        for st in out.bus_stats {
            rx += st.rx_frames;
            dropped += st.dropped_frames;
            tx += st.tx_frames;
            corrupt += st.corrupted_frames;
        }
    }
    // Requests and replies are each dropped with p = 0.2: replies = 0.8 * 0.8 of requests.
    let kept = f64::from(tx) / f64::from(rx);
    assert!((kept - 0.64).abs() < 0.02, "kept {kept}");
    assert!(dropped > 0);
    let fc = f64::from(corrupt) / f64::from(tx);
    assert!((fc - 0.3).abs() < 0.02, "corrupted fraction {fc}");
}

#[test]
fn same_config_and_frames_give_bit_identical_outputs() {
    let mut cfg = config("stairs");
    cfg.model.bus.drop_rate = 0.01;
    cfg.model.bus.corrupt_rate = 0.01;
    let mut a = SimCore::new(cfg.clone()).expect("core a");
    let mut b = SimCore::new(cfg).expect("core b");
    assert_eq!(a.mjcf(), b.mjcf());
    let p = RobotParams::cyberdog2().expect("params");
    let q = common::stand_pose(&p, 0.22);
    let mut host = Host::new(ProtocolKind::CyberGear);
    let (mut oa, mut ob) = (SimTickOutput::default(), SimTickOutput::default());
    host.request_all(MotorRequest::Enable);
    host.step(&mut a, &mut oa);
    host.step(&mut b, &mut ob);
    host.pd_all(&q, 40.0, 1.0);
    for k in 0..500 {
        host.step(&mut a, &mut oa);
        host.step(&mut b, &mut ob);
        assert_eq!(format!("{oa:?}"), format!("{ob:?}"), "tick {k}");
    }
    // And the run did something: the robot moved and noise was drawn.
    assert!(oa.truth.base_pos_world_m[2] > 0.15);
    assert_ne!(oa.imu.gyro_body_rad_s, [0.0; 3]);
}

#[test]
fn imu_reads_gravity_at_rest() {
    let mut c = core("flat");
    let mut out = SimTickOutput::default();
    let mut acc = [0.0; 3];
    let n = 200;
    for _ in 0..n {
        c.step([&[], &[], &[], &[]], &mut out);
        for (a, v) in acc.iter_mut().zip(out.imu.accel_body_m_s2) {
            *a += v / f64::from(n);
        }
    }
    // At rest the specific force is R^T (0, 0, g) in the body frame.
    let [w, x, y, z] = out.truth.base_quat_wxyz;
    let g = 9.81;
    // Third row of R^T = third column of R... i.e. R^T e_z = (2(xz - wy), 2(yz + wx), 1 - 2(x^2 + y^2)).
    let want = [
        g * 2.0 * (x * z - w * y),
        g * 2.0 * (y * z + w * x),
        g * (1.0 - 2.0 * (x * x + y * y)),
    ];
    for k in 0..3 {
        assert!((acc[k] - want[k]).abs() < 0.1, "accel {acc:?} vs {want:?}");
    }
    let q = out.imu.quat_wxyz;
    let tq = out.truth.base_quat_wxyz;
    let dot: f64 = (0..4).map(|k| q[k] * tq[k]).sum();
    assert!(dot.abs() > 0.9999, "imu quat {q:?} vs truth {tq:?}");
}

#[test]
fn mit_protocol_drives_the_same_motors() {
    let mut cfg = config("flat");
    cfg.wire = sim::MotorWire::defaults(ProtocolKind::Mit);
    let mut c = SimCore::new(cfg).expect("core");
    let mut host = Host::new(ProtocolKind::Mit);
    let mut out = SimTickOutput::default();
    host.request_all(MotorRequest::Enable);
    host.step(&mut c, &mut out);
    let p = RobotParams::cyberdog2().expect("params");
    host.pd_all(&common::stand_pose(&p, 0.25), 50.0, 1.5);
    for _ in 0..50 {
        host.step(&mut c, &mut out);
    }
    assert!(
        out.truth
            .motor_activity
            .iter()
            .all(|a| *a == MotorActivity::Tracking)
    );
    for bus in 0..4 {
        assert_eq!(out.replies[bus].len, 3);
        for f in out.replies[bus].as_slice() {
            let (id, fb) = host.proto.decode_feedback(f).expect("decodes");
            let j = 3 * bus + usize::from(id) - 1;
            assert!((fb.q_rad - out.truth.q_rad[j]).abs() < 1e-3, "q {j}");
        }
        // Standard 11-bit frames are shorter than CyberGear's extended ones.
        assert!(out.bus_stats[bus].wire_time_s < 6.0 * 131e-6);
    }
}

#[test]
fn body_contacts_and_the_ground_under_the_trunk_are_measured() {
    // Lying on its belly: the trunk touches the floor, which is fallen by the one rule.
    let mut c = core("flat");
    let mut out = SimTickOutput::default();
    c.step([&[], &[], &[], &[]], &mut out);
    assert!(
        out.truth.trunk_contact,
        "the lying robot rests on its belly"
    );
    assert!(out.truth.fallen());
    assert_eq!(out.truth.ground_under_trunk_z_m, 0.0);
    // Stood up: only the feet touch.
    let out = stand_up(&mut c, 0.25, 1.0, 0.5);
    assert!(!out.truth.trunk_contact);
    assert_eq!(out.truth.shin_contact, [false; 4]);
    assert_eq!(out.truth.thigh_contact, [false; 4]);
    assert!((out.truth.height_above_ground_m() - 0.25).abs() < 0.02);
    assert!(!out.truth.fallen());
    // Straight legs pushed 10 cm into the floor: every thigh or shin touches it.
    let mut c = core("flat");
    c.set_pose([0.0, 0.0, 0.2], &[0.0; 12]);
    let mut out = SimTickOutput::default();
    c.step([&[], &[], &[], &[]], &mut out);
    for leg in 0..4 {
        assert!(
            out.truth.shin_contact[leg] || out.truth.thigh_contact[leg],
            "leg {leg}: {:?} {:?}",
            out.truth.shin_contact,
            out.truth.thigh_contact
        );
    }
}

#[test]
fn ground_under_the_trunk_follows_the_treads() {
    // stairs.toml: first riser at 0.8 m, run 0.28 m, rise 0.10 m with +-5 mm jitter per step.
    let mut c = core("stairs");
    assert_eq!(c.ground_below_m([0.3, 0.0, 1.0]), 0.0);
    for (i, x) in [0.94, 1.22, 1.50, 1.78].iter().enumerate() {
        let want = 0.10 * (i + 1) as f64;
        let got = c.ground_below_m([*x, 0.0, 1.0]);
        assert!(
            (got - want).abs() <= 0.005 * (i + 1) as f64 + 1e-9,
            "tread {i}: {got} vs {want}"
        );
    }
    // The trunk's own geoms are not ground: a point just above the lying trunk still sees the floor.
    let mut out = SimTickOutput::default();
    c.step([&[], &[], &[], &[]], &mut out);
    let p = out.truth.base_pos_world_m;
    assert_eq!(c.ground_below_m([p[0], p[1], p[2] + 0.2]), 0.0);
}
