//! `SimCore`: MuJoCo world + motor models + simulated CAN buses, one 2 ms tick per `step`.

use can_driver::protocol::{
    CanFrame, MODE_RESET, MODE_RUN, MotorFeedback, MotorProtocol, MotorRequest,
};
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use robot::RobotParams;

use crate::config::{Scenario, SimConfigLoadError, SimModelParams};
use crate::envelope::CommandEnvelope;
use crate::faults::{MOTOR_FAULT_BITS, SimFaults};
use crate::mjcf::{self, MjcfOptions};
use crate::motor::{
    MotorActivity, MotorState, MotorWatchdog, PdCommand, TorqueSpeedLimits, motor_torque_nm,
    quantise_angle_rad,
};
use crate::motor_wire::MotorWire;
use crate::wire::frame_bits;

/// One control tick of the robot (500 Hz).
pub const TICK_S: f64 = 0.002;
/// One bus per leg.
pub const NUM_BUSES: usize = 4;
/// Motors per bus: ids 1 abad, 2 hip, 3 knee.
pub const MOTORS_PER_BUS: usize = 3;
/// Reply slots per bus and tick (more requests than this are counted as overflow).
pub const MAX_FRAMES_PER_BUS: usize = 16;
/// A foot counts as in contact when the ground pushes it with more than this.
pub const CONTACT_FORCE_THRESHOLD_N: f64 = 1.0;

const NQ_FREE: usize = 7;
const NV_FREE: usize = 6;
const NUM_JOINTS: usize = 12;

/// Everything `SimCore::new` needs.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub robot: RobotParams,
    pub scenario: Scenario,
    pub model: SimModelParams,
    /// Each motor's codec (the driver's configured wire).
    pub wire: MotorWire,
}

#[derive(Debug, thiserror::Error)]
pub enum SimSetupError {
    #[error(transparent)]
    Config(#[from] SimConfigLoadError),
    #[error("MuJoCo rejected the generated model: {0}")]
    ModelCompile(String),
    #[error("generated model has no {kind} named `{name}`")]
    MissingObject { kind: &'static str, name: String },
    #[error("generated model layout is not the expected one: {0}")]
    Layout(String),
}

/// Per-bus counters of one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BusTickStats {
    pub rx_frames: u32,
    pub tx_frames: u32,
    /// Undecodable or addressed to no motor on this bus: no reply.
    pub rejected_frames: u32,
    pub dropped_frames: u32,
    pub corrupted_frames: u32,
    /// Requests beyond `MAX_FRAMES_PER_BUS` replies.
    pub overflow_frames: u32,
    /// Motion frames that reached a motor with a value outside the robot's envelope
    /// (`crate::envelope`): the driver let a bad command through.
    pub bad_commands: u32,
    pub wire_bits: u32,
    pub wire_time_s: f64,
    /// The traffic of this tick does not fit in one tick on the wire.
    pub over_budget: bool,
}

/// Reply frames of one bus (fixed capacity, no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusReplies {
    pub frames: [CanFrame; MAX_FRAMES_PER_BUS],
    pub len: usize,
}

impl BusReplies {
    pub fn as_slice(&self) -> &[CanFrame] {
        &self.frames[..self.len.min(MAX_FRAMES_PER_BUS)]
    }
}

impl Default for BusReplies {
    fn default() -> Self {
        Self {
            frames: [CanFrame::default(); MAX_FRAMES_PER_BUS],
            len: 0,
        }
    }
}

/// The IMU's reading (body = IMU axes = trunk axes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImuSample {
    pub quat_wxyz: [f64; 4],
    pub gyro_body_rad_s: [f64; 3],
    /// Specific force (reads +g upwards at rest).
    pub accel_body_m_s2: [f64; 3],
    /// The IMU's own sample counter: +1 per new measurement (frozen with the IMU).
    pub sample_seq: u64,
}

/// Per-leg flags as a bit mask (bit `leg`), the form truth.csv and `GroundTruthV1` carry.
pub fn leg_mask(flags: &[bool; 4]) -> u8 {
    flags
        .iter()
        .enumerate()
        .map(|(leg, &f)| u8::from(f) << leg)
        .sum()
}

/// Exact state for tests and evaluation only; no control service may read it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    pub base_pos_world_m: [f64; 3],
    pub base_quat_wxyz: [f64; 4],
    pub base_v_world_m_s: [f64; 3],
    pub base_omega_body_rad_s: [f64; 3],
    pub foot_contact: [bool; 4],
    /// Sum over contacts of the force the ground exerts on each foot sphere (world frame).
    pub foot_force_world_n: [[f64; 3]; 4],
    pub foot_pos_world_m: [[f64; 3]; 4],
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    /// Motor torque applied in the last substep (before joint friction).
    pub tau_applied_nm: [f64; NUM_JOINTS],
    pub motor_activity: [MotorActivity; NUM_JOINTS],
    /// m g of the whole model.
    pub weight_n: f64,
    /// Terrain height straight below the trunk origin (ray cast into the terrain geoms only).
    pub ground_under_trunk_z_m: f64,
    /// The trunk touches the world: the trunk body's geoms (body box, head boxes) or the hip
    /// cylinders on the abad links (the abad and hip motor housings, part of the body's outline).
    pub trunk_contact: bool,
    /// A thigh / shin (not its foot) touches the world, per leg.
    pub thigh_contact: [bool; 4],
    pub shin_contact: [bool; 4],
}

impl Default for GroundTruth {
    fn default() -> Self {
        Self {
            base_pos_world_m: [0.0; 3],
            base_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            base_v_world_m_s: [0.0; 3],
            base_omega_body_rad_s: [0.0; 3],
            foot_contact: [false; 4],
            foot_force_world_n: [[0.0; 3]; 4],
            foot_pos_world_m: [[0.0; 3]; 4],
            q_rad: [0.0; NUM_JOINTS],
            dq_rad_s: [0.0; NUM_JOINTS],
            tau_applied_nm: [0.0; NUM_JOINTS],
            motor_activity: [MotorActivity::Disabled; NUM_JOINTS],
            weight_n: 0.0,
            ground_under_trunk_z_m: 0.0,
            trunk_contact: false,
            thigh_contact: [false; 4],
            shin_contact: [false; 4],
        }
    }
}

/// What one tick produces.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimTickOutput {
    /// Ticks completed (1 after the first `step`).
    pub tick: u64,
    /// Sim time at the end of the tick.
    pub sim_time_s: f64,
    pub replies: [BusReplies; NUM_BUSES],
    pub bus_stats: [BusTickStats; NUM_BUSES],
    pub imu: ImuSample,
    pub truth: GroundTruth,
}

/// The simulator core. Deterministic: same config and same input frames, same output bits.
pub struct SimCore {
    data: MjData<Box<MjModel>>,
    wire: MotorWire,
    params: SimModelParams,
    limits: TorqueSpeedLimits,
    envelope: CommandEnvelope,
    watchdog: MotorWatchdog,
    motors: [MotorState; NUM_JOINTS],
    tau_applied_nm: [f64; NUM_JOINTS],
    activity: [MotorActivity; NUM_JOINTS],
    foot_geom: [usize; 4],
    foot_site: [usize; 4],
    /// What each geom is, for classifying the contacts with the world.
    geom_part: Vec<RobotPart>,
    rng: ChaCha8Rng,
    gyro_bias_rad_s: [f64; 3],
    accel_bias_m_s2: [f64; 3],
    weight_n: f64,
    tick: u64,
    mjcf: String,
    /// Motor index of each pending reply, per bus (scratch, fixed size).
    pending: [[u8; MAX_FRAMES_PER_BUS]; NUM_BUSES],
    /// Injected faults (`sim --fault`), none by default.
    faults: SimFaults,
    /// MuJoCo's position and velocity stages are those of the current state (a `forward` ran
    /// and nothing moved since): the next physics step may skip them (`mj_step2`).
    forwarded: bool,
}

/// MuJoCo's `mjMAXVAL`: `mj_checkPos` / `mj_checkVel` reset a state with a value beyond it.
const MJ_MAX_VAL: f64 = 1e10;

/// The robot part a geom belongs to (terrain geoms are `World`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RobotPart {
    World,
    Trunk,
    /// The hip cylinders on an abad link; their contacts count as the trunk's.
    Hip,
    Thigh(usize),
    Shin(usize),
    Foot(usize),
    /// A robot geom of no part above (none today: rotor bodies carry no geoms).
    Other,
}

fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        let z: f64 = rng.sample(StandardNormal);
        sigma * z
    } else {
        0.0
    }
}

fn lookup(
    model: &MjModel,
    kind: MjtObjBase,
    kind_name: &'static str,
    name: &str,
) -> Result<usize, SimSetupError> {
    model
        .name_to_id(kind, name)
        .ok_or_else(|| SimSetupError::MissingObject {
            kind: kind_name,
            name: name.to_owned(),
        })
}

impl SimCore {
    pub fn new(cfg: SimConfig) -> Result<SimCore, SimSetupError> {
        cfg.scenario.validate()?;
        cfg.model.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.scenario.seed);
        let substeps = cfg.model.physics.substeps;
        let opts = MjcfOptions {
            timestep_s: TICK_S / f64::from(substeps),
            noslip_iterations: cfg.model.physics.noslip_iterations,
            imu_position_body_m: cfg.model.imu.position_body_m,
        };
        let mjcf = mjcf::build_mjcf(&cfg.robot, &cfg.scenario, &opts);
        let model = MjModel::from_xml_string(&mjcf)
            .map_err(|e| SimSetupError::ModelCompile(e.to_string()))?;
        check_layout(&model)?;
        let mut foot_geom = [0; 4];
        let mut foot_site = [0; 4];
        for leg in 0..4 {
            foot_geom[leg] = lookup(
                &model,
                MjtObjBase::mjOBJ_GEOM,
                "geom",
                &mjcf::foot_geom_name(leg),
            )?;
            foot_site[leg] = lookup(
                &model,
                MjtObjBase::mjOBJ_SITE,
                "site",
                &mjcf::foot_site_name(leg),
            )?;
        }
        let geom_part = classify_geoms(&model, &foot_geom)?;
        let gravity = model.opt().gravity;
        let g = (gravity[0].powi(2) + gravity[1].powi(2) + gravity[2].powi(2)).sqrt();
        let weight_n = model.body_mass().iter().sum::<f64>() * g;
        let data = MjData::try_new(Box::new(model))
            .map_err(|e| SimSetupError::ModelCompile(e.to_string()))?;
        let imu = &cfg.model.imu;
        let mut gyro_bias_rad_s = [0.0; 3];
        let mut accel_bias_m_s2 = [0.0; 3];
        for k in 0..3 {
            gyro_bias_rad_s[k] = gauss(&mut rng, imu.gyro_bias_sigma_rad_s);
            accel_bias_m_s2[k] = gauss(&mut rng, imu.accel_bias_sigma_m_s2);
        }
        let a = &cfg.robot.actuator;
        let wire = cfg.wire;
        let mut core = SimCore {
            data,
            wire,
            envelope: CommandEnvelope::new(&cfg.robot, &cfg.model.motor, &wire),
            limits: TorqueSpeedLimits {
                torque_max_nm: a.torque_max_nm,
                full_torque_speed_rad_s: a.full_torque_speed_rad_s,
                zero_torque_speed_rad_s: a.zero_torque_speed_rad_s,
            },
            watchdog: MotorWatchdog {
                command_timeout_s: cfg.model.motor.command_timeout_s,
                timeout_kd_nm_s_rad: cfg.model.motor.timeout_kd_nm_s_rad,
            },
            params: cfg.model,
            motors: [MotorState::new(); NUM_JOINTS],
            tau_applied_nm: [0.0; NUM_JOINTS],
            activity: [MotorActivity::Disabled; NUM_JOINTS],
            foot_geom,
            foot_site,
            geom_part,
            rng,
            gyro_bias_rad_s,
            accel_bias_m_s2,
            weight_n,
            tick: 0,
            mjcf,
            pending: [[0; MAX_FRAMES_PER_BUS]; NUM_BUSES],
            faults: SimFaults::none(),
            forwarded: false,
        };
        core.place_lying(&cfg.robot, &cfg.scenario);
        Ok(core)
    }

    /// Puts the robot on the ground with folded legs and lets it settle passively (motors off),
    /// so tick 0 starts at rest; sim time then restarts at 0.
    fn place_lying(&mut self, robot: &RobotParams, scenario: &Scenario) {
        let pose = robot.stance.lying_pose_rad;
        let yaw = scenario.start.yaw_rad;
        {
            let qpos = self.data.qpos_mut();
            qpos[..NQ_FREE].copy_from_slice(&[
                scenario.start.x_m,
                scenario.start.y_m,
                0.0,
                (0.5 * yaw).cos(),
                0.0,
                0.0,
                (0.5 * yaw).sin(),
            ]);
            for j in 0..NUM_JOINTS {
                qpos[NQ_FREE + j] = pose[j % 3];
            }
        }
        self.data.forward();
        let lowest = self
            .foot_site
            .iter()
            .map(|&s| self.data.site_xpos()[s][2])
            .fold(f64::INFINITY, f64::min);
        // Drop the robot onto the ground where it starts (a plateau or a stair, not only z = 0).
        let t = &scenario.terrain;
        let ground = t.ground_height_m(scenario.start.x_m, scenario.start.y_m) + t.jitter_bound_m();
        self.data.qpos_mut()[2] = ground - lowest + robot.geometry.foot_radius_m + 1e-3;
        let settle_steps = (self.params.physics.settle_s / TICK_S).round() as u64
            * u64::from(self.params.physics.substeps);
        for _ in 0..settle_steps {
            self.data.step();
        }
        self.data.set_time(0.0);
        self.data.forward();
        self.forwarded = true;
    }

    /// Injects `faults` from now on (`sim --fault`).
    pub fn set_faults(&mut self, faults: SimFaults) {
        self.faults = faults;
    }

    /// What the injected faults did so far.
    pub fn fault_counts(&self) -> crate::faults::FaultCounts {
        self.faults.counts
    }

    /// The generated MJCF text (for inspection and debugging).
    pub fn mjcf(&self) -> &str {
        &self.mjcf
    }

    /// Read access to MuJoCo's data (tests, tools).
    pub fn mj_data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// Sets joint angles and puts the trunk at `base_pos_world_m` with identity orientation and
    /// zero velocity, then recomputes kinematics. For tests that need a known pose.
    pub fn set_pose(&mut self, base_pos_world_m: [f64; 3], q_rad: &[f64; NUM_JOINTS]) {
        {
            let qpos = self.data.qpos_mut();
            qpos[..3].copy_from_slice(&base_pos_world_m);
            qpos[3..NQ_FREE].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
            qpos[NQ_FREE..NQ_FREE + NUM_JOINTS].copy_from_slice(q_rad);
        }
        self.data.qvel_mut().fill(0.0);
        self.data.forward();
        self.forwarded = true;
    }

    /// Foot centre in the trunk (body) frame from MuJoCo's kinematics of the current state.
    pub fn foot_position_body_m(&self, leg: usize) -> [f64; 3] {
        let p = self.data.site_xpos()[self.foot_site[leg]];
        let b = &self.data.qpos()[..NQ_FREE];
        let d = [p[0] - b[0], p[1] - b[1], p[2] - b[2]];
        rotate_inverse([b[3], b[4], b[5], b[6]], d)
    }

    /// Height of the terrain straight below `p_world_m` (the highest terrain surface under it);
    /// the infinite floor (z = 0) if the ray finds nothing, e.g. from below the floor.
    pub fn ground_below_m(&mut self, p_world_m: [f64; 3]) -> f64 {
        let mut groups = [0u8; 6];
        groups[mjcf::TERRAIN_GEOM_GROUP] = 1;
        let (hit, dist) = self.data.ray(
            &p_world_m,
            &[0.0, 0.0, -1.0],
            Some(&groups),
            true,
            None,
            None,
        );
        match hit {
            Some(_) if dist >= 0.0 => p_world_m[2] - dist,
            _ => 0.0,
        }
    }

    fn apply_request(&mut self, motor: usize, req: &MotorRequest, now_s: f64) {
        let q_true = self.data.qpos()[NQ_FREE + motor];
        let m = &mut self.motors[motor];
        match req {
            MotorRequest::Motion(c) => {
                // A motor in reset mode ignores motion frames (it still replies).
                if m.enabled {
                    m.command = Some(PdCommand {
                        q_rad: c.q_rad,
                        dq_rad_s: c.dq_rad_s,
                        kp_nm_rad: c.kp_nm_rad,
                        kd_nm_s_rad: c.kd_nm_s_rad,
                        tau_ff_nm: c.tau_ff_nm,
                    });
                    m.last_command_time_s = now_s;
                }
            }
            MotorRequest::Enable => {
                if !m.enabled {
                    m.enabled = true;
                    m.command = None;
                    m.last_command_time_s = now_s;
                }
            }
            MotorRequest::Stop { .. } => {
                m.enabled = false;
                m.command = None;
            }
            MotorRequest::SetZero => m.zero_offset_rad = q_true,
        }
    }

    fn measured_q_rad(&self, motor: usize) -> f64 {
        let q = self.data.qpos()[NQ_FREE + motor] - self.motors[motor].zero_offset_rad;
        quantise_angle_rad(q, self.params.motor.encoder_counts_per_rev)
    }

    fn physics_substep(&mut self) {
        let now = self.data.time();
        for j in 0..NUM_JOINTS {
            let q_meas = self.measured_q_rad(j);
            let dq = self.data.qvel()[NV_FREE + j];
            let (tau, act) = if self.faults.motor_faulted(j, self.tick) {
                // A faulted motor produces no torque, whatever it was commanded.
                (0.0, MotorActivity::Disabled)
            } else {
                motor_torque_nm(
                    &self.motors[j],
                    &self.watchdog,
                    &self.limits,
                    now,
                    q_meas,
                    dq,
                )
            };
            self.tau_applied_nm[j] = tau;
            self.activity[j] = act;
        }
        let applied = self.data.qfrc_applied_mut();
        applied[NV_FREE..NV_FREE + NUM_JOINTS].copy_from_slice(&self.tau_applied_nm);
        // mj_step = mj_step1 (checks, position and velocity stages: kinematics, collisions,
        // constraints, passive forces, their sensors) + mj_step2 (actuation, acceleration,
        // constraint solve, integration). The applied torques enter only mj_step2, so right
        // after a `forward` of the same state mj_step1 would recompute the same bits: skip it
        // (one of the tick's five position/velocity passes). A state mj_step1's checks would
        // reset (a value beyond mjMAXVAL or NaN) takes the full step, as before.
        let state_ok = || {
            let d = &self.data;
            d.qpos()
                .iter()
                .chain(d.qvel())
                .all(|x| x.abs() <= MJ_MAX_VAL)
        };
        if self.forwarded && state_ok() {
            self.data.step2();
        } else {
            self.data.step();
        }
        self.forwarded = false;
    }

    /// One 2 ms tick: apply the requests received on each bus, advance physics, and fill the
    /// replies (one per accepted request, after the step), IMU sample, bus stats, ground truth.
    pub fn step(&mut self, rx_frames: [&[CanFrame]; NUM_BUSES], out: &mut SimTickOutput) {
        let now = self.data.time();
        let bitrate = self.params.bus.bitrate_bit_s;
        let drop_rate = self.params.bus.drop_rate;
        let mut n_pending = [0usize; NUM_BUSES];
        for (bus, frames) in rx_frames.iter().enumerate() {
            let mut st = BusTickStats::default();
            for f in frames.iter() {
                st.rx_frames += 1;
                st.wire_bits += frame_bits(f.id, f.extended, f.len, &f.data);
                if (drop_rate > 0.0 && self.rng.random_bool(drop_rate))
                    || self.faults.drops(bus, self.tick)
                {
                    st.dropped_frames += 1;
                    continue;
                }
                // The addressed motor first, then its own codec (its configured ranges).
                let local = match self.wire.codecs[bus * MOTORS_PER_BUS].request_motor_id(f) {
                    Ok(id) => usize::from(id),
                    Err(_) => {
                        st.rejected_frames += 1;
                        continue;
                    }
                };
                if !(1..=MOTORS_PER_BUS).contains(&local) {
                    st.rejected_frames += 1;
                    continue;
                }
                let motor = bus * MOTORS_PER_BUS + local - 1;
                let req = match self.wire.codecs[motor].decode_request(f) {
                    Ok((_, req)) => req,
                    Err(_) => {
                        st.rejected_frames += 1;
                        continue;
                    }
                };
                if let MotorRequest::Motion(c) = &req
                    && self.envelope.is_bad(motor, c)
                {
                    st.bad_commands += 1;
                }
                self.apply_request(motor, &req, now);
                if n_pending[bus] < MAX_FRAMES_PER_BUS {
                    self.pending[bus][n_pending[bus]] = motor as u8;
                    n_pending[bus] += 1;
                } else {
                    st.overflow_frames += 1;
                }
            }
            out.bus_stats[bus] = st;
        }

        for _ in 0..self.params.physics.substeps {
            self.physics_substep();
        }
        // Sensors and contacts at the end-of-tick state.
        self.data.forward();
        self.forwarded = true;
        self.tick += 1;

        for (bus, &n) in n_pending.iter().enumerate() {
            self.fill_replies(bus, n, out, bitrate);
        }
        // A frozen IMU repeats its last sample and counter (the noise stream runs on).
        let mut imu = out.imu;
        self.fill_imu(&mut imu);
        if !self.faults.imu_frozen(self.tick) {
            out.imu = ImuSample {
                sample_seq: out.imu.sample_seq + 1,
                ..imu
            };
        }
        self.fill_truth(&mut out.truth);
        out.tick = self.tick;
        out.sim_time_s = self.data.time();
    }

    fn fill_replies(&mut self, bus: usize, n: usize, out: &mut SimTickOutput, bitrate: f64) {
        let st = &mut out.bus_stats[bus];
        let rep = &mut out.replies[bus];
        rep.len = 0;
        let host = self.params.bus.host_id;
        for k in 0..n {
            let motor = usize::from(self.pending[bus][k]);
            let m = &self.motors[motor];
            let fb = MotorFeedback {
                q_rad: quantise_angle_rad(
                    self.data.qpos()[NQ_FREE + motor] - m.zero_offset_rad,
                    self.params.motor.encoder_counts_per_rev,
                ),
                dq_rad_s: self.data.qvel()[NV_FREE + motor],
                tau_nm: self.tau_applied_nm[motor]
                    + gauss(&mut self.rng, self.params.motor.torque_noise_sigma_nm),
                temperature_c: self.params.motor.temperature_c,
                fault_bits: if self.faults.motor_faulted(motor, self.tick) {
                    MOTOR_FAULT_BITS
                } else {
                    0
                },
                mode: if m.enabled { MODE_RUN } else { MODE_RESET },
            };
            let local = (motor % MOTORS_PER_BUS + 1) as u8;
            let mut frame = self.wire.codecs[motor].encode_feedback(host, local, &fb);
            st.wire_bits += frame_bits(frame.id, frame.extended, frame.len, &frame.data);
            if (self.params.bus.drop_rate > 0.0 && self.rng.random_bool(self.params.bus.drop_rate))
                || self.faults.drops(bus, self.tick)
            {
                st.dropped_frames += 1;
                continue;
            }
            if self.faults.corrupt(bus, self.tick, &mut frame) {
                st.corrupted_frames += 1;
            }
            if self.params.bus.corrupt_rate > 0.0
                && self.rng.random_bool(self.params.bus.corrupt_rate)
            {
                let nbits = u32::from(frame.len.min(8)) * 8;
                if nbits > 0 {
                    let bit = self.rng.random_range(0..nbits);
                    frame.data[(bit / 8) as usize] ^= 1 << (bit % 8);
                    st.corrupted_frames += 1;
                }
            }
            rep.frames[rep.len] = frame;
            rep.len += 1;
            st.tx_frames += 1;
        }
        st.wire_time_s = f64::from(st.wire_bits) / bitrate;
        st.over_budget = st.wire_time_s > TICK_S;
    }

    fn fill_imu(&mut self, imu: &mut ImuSample) {
        let s = self.data.sensordata();
        let mut q = [0.0; 4];
        q.copy_from_slice(&s[mjcf::SENSOR_QUAT_ADR..mjcf::SENSOR_QUAT_ADR + 4]);
        let mut gyro = [0.0; 3];
        gyro.copy_from_slice(&s[mjcf::SENSOR_GYRO_ADR..mjcf::SENSOR_GYRO_ADR + 3]);
        let mut acc = [0.0; 3];
        acc.copy_from_slice(&s[mjcf::SENSOR_ACCEL_ADR..mjcf::SENSOR_ACCEL_ADR + 3]);
        let p = &self.params.imu;
        for k in 0..3 {
            gyro[k] += self.gyro_bias_rad_s[k] + gauss(&mut self.rng, p.gyro_noise_sigma_rad_s);
            acc[k] += self.accel_bias_m_s2[k] + gauss(&mut self.rng, p.accel_noise_sigma_m_s2);
        }
        let sig = p.orientation_noise_sigma_rad;
        if sig > 0.0 {
            let d = [
                0.5 * gauss(&mut self.rng, sig),
                0.5 * gauss(&mut self.rng, sig),
                0.5 * gauss(&mut self.rng, sig),
            ];
            q = quat_normalise(quat_mul(q, [1.0, d[0], d[1], d[2]]));
        }
        imu.quat_wxyz = q;
        imu.gyro_body_rad_s = gyro;
        imu.accel_body_m_s2 = acc;
    }

    fn fill_truth(&mut self, t: &mut GroundTruth) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        t.base_pos_world_m.copy_from_slice(&qpos[..3]);
        t.base_quat_wxyz.copy_from_slice(&qpos[3..NQ_FREE]);
        // Free joint: linear velocity in world, angular velocity in the body frame.
        t.base_v_world_m_s.copy_from_slice(&qvel[..3]);
        t.base_omega_body_rad_s.copy_from_slice(&qvel[3..NV_FREE]);
        t.q_rad
            .copy_from_slice(&qpos[NQ_FREE..NQ_FREE + NUM_JOINTS]);
        t.dq_rad_s
            .copy_from_slice(&qvel[NV_FREE..NV_FREE + NUM_JOINTS]);
        t.tau_applied_nm = self.tau_applied_nm;
        t.motor_activity = self.activity;
        t.weight_n = self.weight_n;
        t.foot_force_world_n = [[0.0; 3]; 4];
        for (ci, c) in self.data.contact().iter().enumerate() {
            for leg in 0..4 {
                let g = self.foot_geom[leg] as i32;
                // The contact normal points from geom1 to geom2; the force acts on geom2 along it.
                let sign = if c.geom2 == g {
                    1.0
                } else if c.geom1 == g {
                    -1.0
                } else {
                    continue;
                };
                let Ok(f) = self.data.try_contact_force(ci) else {
                    continue;
                };
                for k in 0..3 {
                    t.foot_force_world_n[leg][k] +=
                        sign * (f[0] * c.frame[k] + f[1] * c.frame[3 + k] + f[2] * c.frame[6 + k]);
                }
            }
        }
        t.trunk_contact = false;
        t.thigh_contact = [false; 4];
        t.shin_contact = [false; 4];
        for c in self.data.contact() {
            // Robot geoms never collide with each other, so every contact is with the world.
            for g in [c.geom1, c.geom2] {
                match self.geom_part.get(g as usize) {
                    Some(RobotPart::Trunk | RobotPart::Hip) => t.trunk_contact = true,
                    Some(RobotPart::Thigh(l)) => t.thigh_contact[*l] = true,
                    Some(RobotPart::Shin(l)) => t.shin_contact[*l] = true,
                    _ => {}
                }
            }
        }
        t.ground_under_trunk_z_m = self.ground_below_m(t.base_pos_world_m);
        for leg in 0..4 {
            let f = t.foot_force_world_n[leg];
            t.foot_contact[leg] =
                (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() > CONTACT_FORCE_THRESHOLD_N;
            t.foot_pos_world_m[leg] = self.data.site_xpos()[self.foot_site[leg]];
        }
    }
}

/// Each geom's robot part, from the body it hangs on (foot spheres by their geom id): trunk,
/// abad link (hip cylinders), thigh or shank (shin capsules and knee rubber).
fn classify_geoms(
    model: &MjModel,
    foot_geom: &[usize; 4],
) -> Result<Vec<RobotPart>, SimSetupError> {
    let body = |name: &str| lookup(model, MjtObjBase::mjOBJ_BODY, "body", name);
    let trunk = body(mjcf::TRUNK_BODY)?;
    let mut abad = [0; 4];
    let mut thigh = [0; 4];
    let mut shank = [0; 4];
    for leg in 0..4 {
        abad[leg] = body(&mjcf::link_body_name(leg, "abad"))?;
        thigh[leg] = body(&mjcf::link_body_name(leg, "thigh"))?;
        shank[leg] = body(&mjcf::link_body_name(leg, "shank"))?;
    }
    Ok(model
        .geom_bodyid()
        .iter()
        .enumerate()
        .map(|(g, &b)| {
            let b = b as usize;
            if let Some(leg) = foot_geom.iter().position(|&f| f == g) {
                RobotPart::Foot(leg)
            } else if b == 0 {
                RobotPart::World
            } else if b == trunk {
                RobotPart::Trunk
            } else if abad.contains(&b) {
                RobotPart::Hip
            } else if let Some(leg) = thigh.iter().position(|&t| t == b) {
                RobotPart::Thigh(leg)
            } else if let Some(leg) = shank.iter().position(|&t| t == b) {
                RobotPart::Shin(leg)
            } else {
                RobotPart::Other
            }
        })
        .collect())
}

/// The generated model must have the layout the core indexes blindly: a free joint first, then
/// the 12 hinges in leg order, and the 10 IMU sensor values.
fn check_layout(model: &MjModel) -> Result<(), SimSetupError> {
    let f = model.ffi();
    if f.nq as usize != NQ_FREE + NUM_JOINTS || f.nv as usize != NV_FREE + NUM_JOINTS {
        return Err(SimSetupError::Layout(format!("nq {} nv {}", f.nq, f.nv)));
    }
    if f.nsensordata as usize != mjcf::SENSOR_DATA_LEN {
        return Err(SimSetupError::Layout(format!(
            "nsensordata {}",
            f.nsensordata
        )));
    }
    for leg in 0..4 {
        for j in 0..3 {
            let name = mjcf::joint_name(leg, j);
            let id = lookup(model, MjtObjBase::mjOBJ_JOINT, "joint", &name)?;
            let want = NQ_FREE + leg * 3 + j;
            let got = model.jnt_qposadr()[id] as usize;
            if got != want || model.jnt_dofadr()[id] as usize != want - 1 {
                return Err(SimSetupError::Layout(format!("joint {name} at qpos {got}")));
            }
        }
    }
    Ok(())
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn quat_normalise(q: [f64; 4]) -> [f64; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > 0.0 {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

/// R(q)^T v for a unit quaternion (w, x, y, z).
fn rotate_inverse(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let qc = [q[0], -q[1], -q[2], -q[3]];
    let r = quat_mul(quat_mul(qc, [0.0, v[0], v[1], v[2]]), q);
    [r[1], r[2], r[3]]
}
