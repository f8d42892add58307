// Joint-indexed tests read several arrays at the same index.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::config::BusKind;
use crate::protocol::{FAULT_OVER_CURRENT, MotorCodec, ProtocolKind, quantum};
use crate::safety::JointTarget;

fn config_file(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join(name)
}

fn sim_config() -> DriverConfig {
    DriverConfig::load(&config_file("sim.toml")).unwrap()
}

fn stand() -> JointTargets {
    let leg = [(0.05, 0.3), (-0.8, -0.1), (1.6, 0.2)];
    std::array::from_fn(|j| JointTarget {
        q_rad: leg[j % 3].0 + 0.01 * j as f64,
        dq_rad_s: leg[j % 3].1,
        kp_nm_rad: 40.0,
        kd_nm_s_rad: 1.0,
        tau_ff_nm: if j % 2 == 0 { 1.5 } else { -2.5 },
    })
}

/// An ideal motor per id on each bus, built only from the protocol's motor side: it
/// reaches the commanded angle and velocity at once and reports the PD torque it used.
struct MotorModel {
    codecs: [[MotorCodec; 3]; 4],
    host_id: u8,
    ids: [[u8; 3]; 4],
    last_cmd: [[Option<MotorCommand>; 3]; 4],
    silent: [[bool; 3]; 4],
    fault: [[u8; 3]; 4],
    replies: [Vec<CanFrame>; 4],
}

impl MotorModel {
    fn new(cfg: &DriverConfig) -> Self {
        Self {
            codecs: cfg.codecs(),
            host_id: cfg.host_id,
            ids: cfg.joints.motor_ids,
            last_cmd: [[None; 3]; 4],
            silent: [[false; 3]; 4],
            fault: [[0; 3]; 4],
            replies: std::array::from_fn(|_| Vec::new()),
        }
    }

    fn handle(&mut self, frames: &BusFrames) {
        for (bus, leg) in frames.iter().enumerate() {
            self.replies[bus].clear();
            for f in leg {
                let id = self.codecs[bus][0].request_motor_id(f).unwrap();
                let slot = self.ids[bus].iter().position(|&i| i == id).unwrap();
                let (_, req) = self.codecs[bus][slot].decode_request(f).unwrap();
                let MotorRequest::Motion(c) = req else {
                    panic!("step sent {req:?}");
                };
                self.last_cmd[bus][slot] = Some(c);
                if self.silent[bus][slot] {
                    continue;
                }
                let fb = MotorFeedback {
                    q_rad: c.q_rad,
                    dq_rad_s: c.dq_rad_s,
                    tau_nm: c.tau_ff_nm,
                    temperature_c: 30.0,
                    fault_bits: self.fault[bus][slot],
                    mode: 2,
                };
                let codec = &self.codecs[bus][slot];
                self.replies[bus].push(codec.encode_feedback(self.host_id, id, &fb));
            }
        }
    }

    fn replies(&self) -> [&[CanFrame]; 4] {
        std::array::from_fn(|b| self.replies[b].as_slice())
    }
}

fn run(core: &mut DriverCore, model: &mut MotorModel, t: &JointTargets, ticks: usize) {
    for _ in 0..ticks {
        let (_, frames) = core.step(model.replies(), Some(t), 0, SafetyRequest::None);
        let frames = *frames;
        model.handle(&frames);
    }
}

#[test]
fn commands_round_trip_through_both_protocols_with_mapping() {
    for kind in [ProtocolKind::CyberGear, ProtocolKind::Mit] {
        let mut cfg = sim_config();
        cfg.protocol = kind;
        if kind == ProtocolKind::Mit {
            cfg.cybergear = None;
        }
        cfg.host_id = 0;
        // Mirror the left legs and offset the knees, as a real robot may need.
        cfg.joints.direction[1] = [-1, -1, -1];
        cfg.joints.direction[3] = [-1, 1, -1];
        for leg in 0..4 {
            cfg.joints.zero_offset_rad[leg][2] = 0.4;
        }
        let mut core = DriverCore::new(cfg.clone()).unwrap();
        let mut model = MotorModel::new(&cfg);
        let t = stand();
        run(&mut core, &mut model, &t, 3);
        let r = *core.codecs()[0][0].ranges();
        let bits = if kind == ProtocolKind::Mit { 12 } else { 16 };
        let (qq, vq, tq, reply_tq) = (
            quantum(r.q_rad, 16),
            quantum(r.dq_rad_s, bits),
            quantum(r.tau_nm, bits),
            quantum(r.reply_tau_nm, bits),
        );
        let (s, _) = core.step(model.replies(), Some(&t), 0, SafetyRequest::None);
        for j in 0..NUM_JOINTS {
            let (leg, m) = (j / 3, j % 3);
            let d = f64::from(cfg.joints.direction[leg][m]);
            let off = cfg.joints.zero_offset_rad[leg][m];
            // What the motor received is in its own convention.
            let got = model.last_cmd[leg][m].unwrap();
            assert!(
                (got.q_rad - d * (t[j].q_rad - off)).abs() <= qq,
                "{kind:?} j{j}"
            );
            assert!((got.tau_ff_nm - d * t[j].tau_ff_nm).abs() <= tq);
            // Two quantisations (command, reply) separate the report from the target.
            assert!((s.q_rad[j] - t[j].q_rad).abs() <= 2.0 * qq, "{kind:?} j{j}");
            assert!((s.dq_rad_s[j] - t[j].dq_rad_s).abs() <= 2.0 * vq);
            assert!((s.tau_nm[j] - t[j].tau_ff_nm).abs() <= tq + reply_tq);
            assert_eq!(s.ticks_since_reply[j], 0);
            assert!(!s.joint_stale[j]);
            assert_eq!(s.joint_mode[j], JointMode::Command);
        }
        assert_eq!(s.leg_healthy, [true; 4]);
        // Replies arrive from the second step on: 3 steps x 3 motors per bus.
        assert_eq!(s.counters.frames_ok, [9; 4]);
        assert_eq!(s.counters.frames_rejected, [0; 4]);
    }
}

#[test]
fn silent_motor_goes_stale_after_timeout_and_only_its_leg_damps() {
    let cfg = sim_config();
    let timeout = cfg.motor_timeout_ticks;
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(&cfg);
    let t = stand();
    // Before any reply every leg is unhealthy, so everything damps.
    let (s, frames) = core.step(model.replies(), Some(&t), 0, SafetyRequest::None);
    assert_eq!(s.leg_healthy, [false; 4]);
    assert!(s.joint_mode.iter().all(|m| *m == JointMode::Damp));
    let frames = *frames;
    model.handle(&frames);
    run(&mut core, &mut model, &t, 2);
    assert_eq!(core.sensor().leg_healthy, [true; 4]);

    model.silent[2][1] = true; // RR hip stops answering
    let mut first_stale = None;
    for tick in 1..=timeout + 2 {
        run(&mut core, &mut model, &t, 1);
        let s = core.sensor();
        if s.joint_stale[7] && first_stale.is_none() {
            first_stale = Some(tick);
        }
    }
    // The last reply arrived in the step before silence took effect on the motor side
    // (one tick of reply latency), so the joint is stale `timeout` ticks after it.
    assert_eq!(first_stale, Some(timeout + 1));
    let s = *core.sensor();
    assert!(!s.leg_healthy[2]);
    assert!(s.leg_healthy[0] && s.leg_healthy[1] && s.leg_healthy[3]);
    for j in 0..NUM_JOINTS {
        let expect = if j / 3 == 2 {
            JointMode::Damp
        } else {
            JointMode::Command
        };
        assert_eq!(s.joint_mode[j], expect, "joint {j}");
    }
    // The frames sent to leg 2 are damping frames on the wire.
    for m in 0..3 {
        let c = model.last_cmd[2][m].unwrap();
        assert_eq!(c.kp_nm_rad, 0.0);
        assert!((c.kd_nm_s_rad - cfg.safety.damping_kd_nm_s_rad).abs() < 1e-3);
        assert!(c.tau_ff_nm.abs() < 1e-3);
    }
    // Recovery: it answers again, the leg follows commands again.
    model.silent[2][1] = false;
    run(&mut core, &mut model, &t, 2);
    assert!(core.sensor().leg_healthy[2]);
    assert_eq!(core.sensor().joint_mode[7], JointMode::Command);
}

#[test]
fn a_motor_fault_bit_damps_the_whole_robot_once_per_episode_until_it_clears() {
    let cfg = sim_config();
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(&cfg);
    let t = stand();
    run(&mut core, &mut model, &t, 3);
    assert_eq!(core.sensor().counters.motor_fault_entries, 0);
    model.fault[0][2] = FAULT_OVER_CURRENT;
    // The reply with the fault bit comes back one tick after the command that caused it.
    run(&mut core, &mut model, &t, 2);
    let s = core.sensor();
    assert_eq!(s.fault_bits[2], FAULT_OVER_CURRENT);
    assert_eq!(s.leg_healthy, [false, true, true, true]);
    // Not only the faulted leg: a robot with a limp leg cannot stand, every joint damps.
    assert!(
        s.joint_mode.iter().all(|m| *m == JointMode::Damp),
        "{:?}",
        s.joint_mode
    );
    run(&mut core, &mut model, &t, 5);
    assert_eq!(core.sensor().counters.motor_fault_entries, 1, "one episode");
    assert_eq!(core.sensor().counters.safety_damp_request_entries, 1);
    model.fault[0][2] = 0;
    run(&mut core, &mut model, &t, 2);
    assert_eq!(core.sensor().joint_mode[3], JointMode::Command);
    assert_eq!(core.sensor().joint_mode[0], JointMode::Command);
}

#[test]
fn bad_frames_are_rejected_and_counted_per_bus() {
    let cfg = sim_config();
    let p = cfg.codecs()[0][0];
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let good = p.encode_feedback(cfg.host_id, 1, &MotorFeedback::default());
    let mut short = good;
    short.len = 4;
    let mut std_id = good;
    std_id.extended = false;
    let unknown = p.encode_feedback(cfg.host_id, 9, &MotorFeedback::default());
    let echo = p.encode_request(cfg.host_id, 1, &MotorRequest::Enable);
    let bus1 = [short, std_id, unknown, echo, good];
    let (s, _) = core.step([&[], &bus1, &[], &[]], None, 0, SafetyRequest::None);
    assert_eq!(s.counters.frames_rejected, [0, 4, 0, 0]);
    assert_eq!(s.counters.frames_unknown_motor, [0, 1, 0, 0]);
    assert_eq!(s.counters.frames_ok, [0, 1, 0, 0]);
    assert_eq!(s.ticks_since_reply[3], 0, "FL abad answered");
    assert_eq!(s.ticks_since_reply[4], u32::MAX, "FL hip never answered");
    assert!(s.counters.last_decode_error[1].is_some());
}

#[test]
fn non_finite_commands_never_reach_the_wire() {
    let cfg = sim_config();
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(&cfg);
    let t = stand();
    run(&mut core, &mut model, &t, 3);
    let mut bad = t;
    bad[5].q_rad = f64::NAN;
    bad[6].tau_ff_nm = f64::INFINITY;
    bad[8].kp_nm_rad = 1e9;
    run(&mut core, &mut model, &bad, 2);
    let s = core.sensor();
    assert_eq!(s.counters.cmd_joints_rejected, 2 * 2);
    assert_eq!(s.counters.cmd_joints_clamped, 2);
    assert_eq!(s.joint_mode[5], JointMode::Hold);
    let sent = model.last_cmd[1][2].unwrap(); // joint 5 = FL knee
    assert!(
        (sent.q_rad - t[5].q_rad).abs() < 1e-3,
        "held the last good q"
    );
    let sent = model.last_cmd[2][2].unwrap(); // joint 8 = RR knee, kp clamped
    assert!((sent.kp_nm_rad - cfg.safety.kp_max_nm_rad).abs() < 0.01);
}

#[test]
fn startup_and_shutdown_sequences_decode_on_the_motor_side() {
    for set_zero in [false, true] {
        let mut cfg = sim_config();
        cfg.set_zero_on_startup = set_zero;
        let core = DriverCore::new(cfg.clone()).unwrap();
        let p = core.codecs()[0][0];
        let expect: Vec<MotorRequest> = if set_zero {
            vec![
                MotorRequest::Stop { clear_faults: true },
                MotorRequest::SetZero,
                MotorRequest::Enable,
            ]
        } else {
            vec![
                MotorRequest::Stop { clear_faults: true },
                MotorRequest::Enable,
            ]
        };
        let batches = core.startup_frames().batches();
        assert_eq!(batches.len(), expect.len());
        for (batch, want) in batches.iter().zip(&expect) {
            for (bus, leg) in batch.iter().enumerate() {
                for (m, f) in leg.iter().enumerate() {
                    assert_eq!(
                        p.decode_request(f),
                        Ok((cfg.joints.motor_ids[bus][m], *want))
                    );
                }
            }
        }
        let sd = core.shutdown_frames().batches();
        assert_eq!(sd.len(), 2);
        let (_, MotorRequest::Motion(c)) = p.decode_request(&sd[0][3][1]).unwrap() else {
            panic!("first shutdown batch must be motion");
        };
        assert_eq!(c.kp_nm_rad, 0.0);
        // 0 rad/s sits between two codes of a symmetric 16-bit range: half a quantum off.
        assert!(c.dq_rad_s.abs() <= quantum(p.ranges().dq_rad_s, 16));
        assert!((c.kd_nm_s_rad - cfg.safety.damping_kd_nm_s_rad).abs() < 1e-3);
        assert_eq!(
            p.decode_request(&sd[1][0][0]),
            Ok((
                1,
                MotorRequest::Stop {
                    clear_faults: false
                }
            ))
        );
    }
}

#[test]
fn shipped_config_files_load_and_fit_the_robot_model() {
    let robot = robot::RobotParams::cyberdog2().unwrap();
    let sim = sim_config();
    assert_eq!(sim.bus.kind, BusKind::Sim);
    let real = DriverConfig::load(&config_file("robot.toml")).unwrap();
    assert_eq!(real.bus.kind, BusKind::SocketCan);
    assert_eq!(real.bus.interfaces, ["can0", "can1", "can2", "can3"]);
    for cfg in [&sim, &real] {
        cfg.validate_against_robot(&robot).unwrap();
        for leg in robot::Leg::ALL {
            assert_eq!(
                cfg.safety.joint_limits_rad[leg.index()],
                robot.joint_limits_rad(leg),
                "config limits should be the model's"
            );
        }
        assert!(DriverCore::new(cfg.clone()).is_ok());
    }
    let mut wide = sim.clone();
    wide.safety.joint_limits_rad[0][0] = [-1.0, 1.0];
    let e = wide.validate_against_robot(&robot).unwrap_err().to_string();
    assert!(e.contains("safety.joint_limits_rad[0][0]"), "{e}");
}

#[test]
fn bad_configs_are_rejected_naming_the_field() {
    let text = std::fs::read_to_string(config_file("sim.toml")).unwrap();
    let err = |t: &str| {
        // The message with its causes, as a binary prints it.
        format!(
            "{:#}",
            anyhow::Error::new(DriverConfig::from_toml_str(t, "test.toml").unwrap_err())
        )
    };

    let e = err(&text.replace("hold_ticks = 5", "hold_ticks = 5\nhold_tick = 3"));
    assert!(e.contains("hold_tick"), "{e}");
    let e = err(&text.replace("damping_kd_nm_s_rad = 5.0", ""));
    assert!(e.contains("damping_kd_nm_s_rad"), "{e}");
    let e = err(&text.replace("kd_max_nm_s_rad = 5.0", "kd_max_nm_s_rad = 6.0"));
    assert!(e.contains("safety.kd_max_nm_s_rad"), "{e}");
    let e = err(&text.replace("tau_max_nm = 12.0", "tau_max_nm = 15.0"));
    assert!(e.contains("safety.tau_max_nm"), "{e}");
    // 15 N m fits the MIT wire (+-18) but not CyberGear's (+-12).
    // (The [cybergear] table is the file's last: a [cybergear] table with protocol = "mit" is
    // refused.)
    let without_cybergear = &text[..text.find("\n[cybergear]").unwrap()];
    let mit = without_cybergear
        .replace("tau_max_nm = 12.0", "tau_max_nm = 15.0")
        .replace("protocol = \"cybergear\"", "protocol = \"mit\"");
    assert!(DriverConfig::from_toml_str(&mit, "mit.toml").is_ok());
    let e = err(&text.replace(
        "[1, 2, 3], [1, 2, 3], [1, 2, 3], [1, 2, 3]]",
        "[1, 2, 2], [1, 2, 3], [1, 2, 3], [1, 2, 3]]",
    ));
    assert!(e.contains("joints.motor_ids[0][2]"), "{e}");
    let e = err(&text.replace("direction = [[1, 1, 1]", "direction = [[1, 0, 1]"));
    assert!(e.contains("joints.direction[0][1]"), "{e}");
    let e = err(&text.replace("motor_timeout_ticks = 5", "motor_timeout_ticks = 0"));
    assert!(e.contains("motor_timeout_ticks"), "{e}");
    let e = err(&text.replace("\"sim_can3\"", "\"sim_can0\""));
    assert!(e.contains("bus.interfaces[3]"), "{e}");
    let e = err(&text.replace("host_id = 253", "host_id = 2"));
    assert!(e.contains("joints.motor_ids[0][1]"), "{e}");
    // A zero offset that pushes a limit off the wire range.
    let e = err(&text.replace(
        "zero_offset_rad = [[0.0, 0.0, 0.0]",
        "zero_offset_rad = [[0.0, 0.0, -12.0]",
    ));
    assert!(e.contains("safety.joint_limits_rad[0][2]"), "{e}");
    let e = DriverConfig::load(&config_file("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml"), "{e}");
}

/// One tick with an explicit command age and request; the model answers the frames.
fn tick(
    core: &mut DriverCore,
    model: &mut MotorModel,
    cmd: Option<&JointTargets>,
    age: u32,
    req: SafetyRequest,
) -> DriverCounters {
    let (s, frames) = core.step(model.replies(), cmd, age, req);
    let counters = s.counters;
    let frames = *frames;
    model.handle(&frames);
    counters
}

/// As the shell's start-up sequence does: one tick without a command, so the motors have
/// answered (every leg healthy) before the first command. A command that meets a leg with no
/// reply yet is overridden because that leg is unhealthy, which counts as an unhealthy entry.
fn warm_up(core: &mut DriverCore, model: &mut MotorModel) {
    tick(core, model, None, u32::MAX, SafetyRequest::None);
    assert_eq!(core.sensor().leg_healthy, [false; 4]);
    tick(core, model, None, u32::MAX, SafetyRequest::None);
    assert_eq!(core.sensor().leg_healthy, [true; 4]);
}

/// A warmed-up driver that has followed the stand command for 3 ticks, its motors and that
/// command.
fn commanded_stand(cfg: &DriverConfig) -> (DriverCore, MotorModel, JointTargets) {
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(cfg);
    let t = stand();
    warm_up(&mut core, &mut model);
    run(&mut core, &mut model, &t, 3);
    (core, model, t)
}

/// (hold, damp stale, damp unhealthy, damp request, passive request) entries.
fn entries(c: &DriverCounters) -> [u64; 5] {
    [
        c.safety_hold_entries,
        c.safety_damp_stale_entries,
        c.safety_damp_unhealthy_entries,
        c.safety_damp_request_entries,
        c.safety_passive_request_entries,
    ]
}

#[test]
fn start_up_without_any_command_counts_no_safety_entry() {
    let cfg = sim_config();
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(&cfg);
    // No command ever, first with every leg unhealthy (no reply yet), then healthy.
    let mut c = DriverCounters::default();
    for _ in 0..cfg.safety.damp_ticks + 5 {
        c = tick(&mut core, &mut model, None, u32::MAX, SafetyRequest::None);
    }
    assert!(
        core.sensor()
            .joint_mode
            .iter()
            .all(|m| *m == JointMode::Damp)
    );
    assert_eq!(core.sensor().leg_healthy, [true; 4]);
    assert!(
        c.unhealthy_leg_ticks > 0,
        "the first tick had unhealthy legs"
    );
    assert_eq!(entries(&c), [0; 5]);
    // The first command starts normal operation: still nothing.
    let t = stand();
    run(&mut core, &mut model, &t, 3);
    assert_eq!(entries(&core.sensor().counters), [0; 5]);
    // Contrast: a command before any motor answered is overridden by leg health, counted once.
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let mut model = MotorModel::new(&cfg);
    run(&mut core, &mut model, &t, 3);
    assert_eq!(core.sensor().leg_healthy, [true; 4]);
    assert_eq!(entries(&core.sensor().counters), [0, 0, 1, 0, 0]);
}

#[test]
fn stopped_commands_count_one_hold_then_one_stale_damp_entry_per_episode() {
    let cfg = sim_config();
    let (hold, damp) = (cfg.safety.hold_ticks, cfg.safety.damp_ticks);
    let (mut core, mut model, t) = commanded_stand(&cfg);
    assert_eq!(entries(&core.sensor().counters), [0; 5]);
    for episode in 1..=2u64 {
        // Commands stop: the shell passes the last one with its growing age.
        for age in 1..=damp + 10 {
            let c = tick(&mut core, &mut model, Some(&t), age, SafetyRequest::None);
            let mode = core.sensor().joint_mode[0];
            let stale = u64::from(age > damp);
            assert_eq!(
                entries(&c),
                [episode, episode - 1 + stale, 0, 0, 0],
                "episode {episode} age {age}"
            );
            let want = if age <= damp {
                JointMode::Hold
            } else {
                JointMode::Damp
            };
            assert_eq!(mode, want, "age {age} (hold_ticks {hold})");
        }
        // Commands come back: no new entry.
        run(&mut core, &mut model, &t, 5);
        assert!(
            core.sensor()
                .joint_mode
                .iter()
                .all(|m| *m == JointMode::Command)
        );
        assert_eq!(
            entries(&core.sensor().counters),
            [episode, episode, 0, 0, 0]
        );
    }
    // A single late tick is a short hold episode of its own, not a stale damp.
    let c = tick(&mut core, &mut model, Some(&t), 1, SafetyRequest::None);
    assert_eq!(entries(&c), [3, 2, 0, 0, 0]);
    run(&mut core, &mut model, &t, 1);
    assert_eq!(entries(&core.sensor().counters), [3, 2, 0, 0, 0]);
}

#[test]
fn a_latched_request_counts_once_per_activation() {
    let cfg = sim_config();
    let (mut core, mut model, t) = commanded_stand(&cfg);
    let mut c = DriverCounters::default();
    // Damp while commands keep coming and while they stop: the request is the only cause.
    for age in 0..cfg.safety.damp_ticks + 10 {
        let a = if age < 5 { 0 } else { age };
        c = tick(&mut core, &mut model, Some(&t), a, SafetyRequest::Damp);
        assert_eq!(entries(&c), [0, 0, 0, 1, 0], "tick {age}");
    }
    assert!(
        core.sensor()
            .joint_mode
            .iter()
            .all(|m| *m == JointMode::Damp)
    );
    // Damp -> Passive -> lifted -> Damp again.
    for _ in 0..5 {
        c = tick(&mut core, &mut model, Some(&t), 0, SafetyRequest::Passive);
    }
    assert_eq!(entries(&c), [0, 0, 0, 1, 1]);
    run(&mut core, &mut model, &t, 3);
    for _ in 0..5 {
        c = tick(&mut core, &mut model, Some(&t), 0, SafetyRequest::Damp);
    }
    assert_eq!(entries(&c), [0, 0, 0, 2, 1]);
}

#[test]
fn a_motor_fault_damps_every_joint_and_counts_once_per_episode() {
    let cfg = sim_config();
    let (mut core, mut model, t) = commanded_stand(&cfg);
    assert_eq!(core.sensor().leg_healthy, [true; 4]);
    // Leg 0 faults: the robot cannot stand on three legs, so every joint damps (the driver's
    // own Damp request, counted as one entry and one motor-fault episode); leg 2 joins while
    // it still is.
    model.fault[0][2] = FAULT_OVER_CURRENT;
    run(&mut core, &mut model, &t, 10);
    assert!(
        core.sensor()
            .joint_mode
            .iter()
            .all(|m| *m == JointMode::Damp)
    );
    assert_eq!(entries(&core.sensor().counters), [0, 0, 0, 1, 0]);
    assert_eq!(core.sensor().counters.motor_fault_entries, 1);
    model.fault[2][0] = FAULT_OVER_CURRENT;
    run(&mut core, &mut model, &t, 10);
    assert_eq!(core.sensor().leg_healthy, [false, true, false, true]);
    assert_eq!(entries(&core.sensor().counters), [0, 0, 0, 1, 0]);
    assert_eq!(core.sensor().counters.motor_fault_entries, 1);
    // Both recover, then one faults again: a second entry.
    model.fault = [[0; 3]; 4];
    run(&mut core, &mut model, &t, 5);
    assert_eq!(core.sensor().leg_healthy, [true; 4]);
    assert_eq!(entries(&core.sensor().counters), [0, 0, 0, 1, 0]);
    model.fault[3][1] = FAULT_OVER_CURRENT;
    run(&mut core, &mut model, &t, 5);
    assert_eq!(entries(&core.sensor().counters), [0, 0, 0, 2, 0]);
    assert_eq!(core.sensor().counters.motor_fault_entries, 2);
}

/// The start-up through the real frames: a motor that enables on the Enable frame and reports
/// its mode in every reply. The first Enable to FL hip is lost on the bus; the driver sees FL hip
/// still in reset mode, sends the sequence again, and drives the motors only once all confirm.
#[test]
fn a_lost_enable_frame_is_noticed_in_the_replies_and_sent_again() {
    use crate::protocol::{MODE_RESET, MODE_RUN};
    use crate::startup::StartupStep;
    let cfg = sim_config();
    let mut core = DriverCore::new(cfg.clone()).unwrap();
    let p = core.codecs()[0][0];
    let mut enabled = [false; NUM_JOINTS];
    let mut enables_to_fl_hip = 0;
    let mut replies: [Vec<CanFrame>; 4] = std::array::from_fn(|_| Vec::new());
    let mut steps = Vec::new();
    for _ in 0..200 {
        core.decode(std::array::from_fn(|b| replies[b].as_slice()));
        let step = core.startup_step();
        steps.push(step);
        let frames = match step {
            StartupStep::SendBatch(i) => core.startup_frames().batches()[i],
            StartupStep::AwaitConfirmation => *core.damping_frames(),
            StartupStep::Running => break,
            StartupStep::Failed { .. } => panic!("start-up failed: {steps:?}"),
        };
        for (bus, leg) in frames.iter().enumerate() {
            replies[bus].clear();
            for (m, f) in leg.iter().enumerate() {
                let j = bus * 3 + m;
                let (id, req) = p.decode_request(f).unwrap();
                match req {
                    MotorRequest::Enable if j == 4 && enables_to_fl_hip == 0 => {
                        enables_to_fl_hip += 1;
                        continue; // lost: no effect, no reply
                    }
                    MotorRequest::Enable => enabled[j] = true,
                    MotorRequest::Stop { .. } => enabled[j] = false,
                    _ => {}
                }
                let fb = MotorFeedback {
                    mode: if enabled[j] { MODE_RUN } else { MODE_RESET },
                    ..MotorFeedback::default()
                };
                replies[bus].push(p.encode_feedback(cfg.host_id, id, &fb));
            }
        }
    }
    assert!(core.motors_running(), "{steps:?}");
    assert_eq!(core.startup_retries(), 1);
    let confirm = cfg.startup.enable_confirm_ticks as usize;
    // Stop, enable, the confirmation window (its last tick re-sends the stop), enable, and the
    // tick whose replies confirm.
    assert_eq!(steps.len(), 2 + (confirm - 1) + 2 + 1, "{steps:?}");
    assert_eq!(steps[2 + confirm - 1], StartupStep::SendBatch(0));
    // From now on the commands go out as motion frames.
    let frames = *core.command(Some(&stand()), 0, SafetyRequest::None);
    assert!(matches!(
        p.decode_request(&frames[1][1]),
        Ok((_, MotorRequest::Motion(c))) if c.kp_nm_rad > 0.0
    ));
}
