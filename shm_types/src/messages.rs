//! The message types. Field order: 8-byte fields first, then smaller ones, then explicit padding,
//! so `#[repr(C)]` inserts no hidden bytes (checked at compile time at the bottom of this file).

use crate::validate::{MessageRejectError, Validate, finite, flat, in_range};
use crate::{
    DriverStatus, GaitFamily, GaitId, HEARTBEAT_COUNTERS, Header, MAX_FRAMES_PER_BUS, MAX_HORIZON,
    MPC_FORCE_STEPS, MPC_STATES, MpcStatusCode, NUM_BUSES, NUM_JOINTS, NUM_LEGS, OperatorMode,
    SafetyAction, ServiceId, ServiceState, Validity,
};
use iceoryx2::prelude::ZeroCopySend;

/// Joints and IMU of one tick, as the driver decoded them. Producer: can_driver.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.SensorFrame.v1")]
pub struct SensorFrameV1 {
    pub header: Header,
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    pub tau_nm: [f64; NUM_JOINTS],
    pub temperature_c: [f64; NUM_JOINTS],
    /// IMU orientation, world <- body, (w, x, y, z).
    pub imu_quat_wxyz: [f64; 4],
    pub imu_gyro_body_rad_s: [f64; 3],
    /// Specific force (accelerometer), body frame.
    pub imu_accel_body_m_s2: [f64; 3],
    /// Frames rejected since start (corrupt, wrong id, wrong length), all buses.
    pub rejected_frames: u64,
    /// Driver ticks whose command arrived late or not at all.
    pub missed_commands: u64,
    /// Ticks since the last good reply of each motor (0 = fresh this tick).
    pub joint_age_ticks: [u16; NUM_JOINTS],
    /// The IMU's own sample counter (`ImuSampleV1::sample_seq`, low 32 bits): a stuck IMU
    /// repeats it while the ticks go on.
    pub imu_sample_seq: u32,
    pub motor_fault_bits: [u8; NUM_JOINTS],
    pub motor_mode: [u8; NUM_JOINTS],
    /// 1 when the joint's values are fresh and usable.
    pub joint_valid: [u8; NUM_JOINTS],
    /// 1 when a leg's three motors answer and report no fault.
    pub leg_healthy: [u8; NUM_LEGS],
    /// [`DriverStatus`].
    pub driver_status: u8,
    /// 1 when the IMU sample is fresh and usable.
    pub imu_valid: u8,
    pub _pad: [u8; 2],
}

impl Validate for SensorFrameV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        DriverStatus::try_from(self.driver_status)?;
        // Joint values of invalid joints may be anything; only valid joints must be finite.
        for j in 0..NUM_JOINTS {
            if self.joint_valid[j] == 1 {
                finite("q_rad", &[self.q_rad[j], self.dq_rad_s[j], self.tau_nm[j]])?;
            } else if self.joint_valid[j] != 0 {
                return Err(MessageRejectError::OutOfRange {
                    field: "joint_valid",
                });
            }
        }
        if self.imu_valid == 1 {
            finite("imu_quat_wxyz", &self.imu_quat_wxyz)?;
            finite("imu_gyro_body_rad_s", &self.imu_gyro_body_rad_s)?;
            finite("imu_accel_body_m_s2", &self.imu_accel_body_m_s2)?;
            let n2: f64 = self.imu_quat_wxyz.iter().map(|v| v * v).sum();
            if (n2 - 1.0).abs() > 1e-3 {
                return Err(MessageRejectError::OutOfRange {
                    field: "imu_quat_wxyz",
                });
            }
        }
        Ok(())
    }
}

/// Per-joint motor targets for one tick. Producer: gait_planner. The driver's safety layer clamps.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.JointCommand.v1")]
pub struct JointCommandV1 {
    pub header: Header,
    pub q_des_rad: [f64; NUM_JOINTS],
    pub dq_des_rad_s: [f64; NUM_JOINTS],
    pub kp_nm_rad: [f64; NUM_JOINTS],
    pub kd_nm_s_rad: [f64; NUM_JOINTS],
    pub tau_ff_nm: [f64; NUM_JOINTS],
    /// [`Validity`]: Degraded = built from a fallback (still safe to send).
    pub validity: u8,
    /// [`GaitId`] the command was made for (diagnostics).
    pub gait: u8,
    pub _pad: [u8; 6],
}

impl Validate for JointCommandV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        let v = Validity::try_from(self.validity)?;
        if v == Validity::Invalid {
            return Err(MessageRejectError::OutOfRange { field: "validity" });
        }
        GaitId::try_from(self.gait)?;
        finite("q_des_rad", &self.q_des_rad)?;
        finite("dq_des_rad_s", &self.dq_des_rad_s)?;
        in_range("kp_nm_rad", &self.kp_nm_rad, 0.0, f64::MAX)?;
        in_range("kd_nm_s_rad", &self.kd_nm_s_rad, 0.0, f64::MAX)?;
        finite("tau_ff_nm", &self.tau_ff_nm)
    }
}

/// Foot forces and touchdown state. Producer: contact_terrain.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.ContactState.v1")]
pub struct ContactStateV1 {
    pub header: Header,
    /// Ground reaction force on each foot, body frame (f_z > 0 when loaded).
    pub force_body_n: [[f64; 3]; NUM_LEGS],
    /// Touchdown probability in [0, 1].
    pub contact_probability: [f64; NUM_LEGS],
    pub contact: [u8; NUM_LEGS],
    /// Contact detected before the scheduled end of swing.
    pub early_touchdown: [u8; NUM_LEGS],
    /// Scheduled stance, no contact yet.
    pub late: [u8; NUM_LEGS],
    pub force_valid: [u8; NUM_LEGS],
    /// [`Validity`].
    pub validity: u8,
    pub _pad: [u8; 7],
}

impl Validate for ContactStateV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        Validity::try_from(self.validity)?;
        finite("force_body_n", flat(&self.force_body_n))?;
        in_range("contact_probability", &self.contact_probability, 0.0, 1.0)?;
        flags("contact", &self.contact)?;
        flags("early_touchdown", &self.early_touchdown)?;
        flags("late", &self.late)?;
        flags("force_valid", &self.force_valid)
    }
}

/// Support-plane estimate (SPEC 2.2). Producer: contact_terrain.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.TerrainEstimate.v1")]
pub struct TerrainEstimateV1 {
    pub header: Header,
    /// Plane z = a + b x + c y in the world (odometry) frame: [a, b, c].
    pub plane_abc: [f64; 3],
    pub normal_world: [f64; 3],
    pub desired_roll_rad: f64,
    pub desired_pitch_rad: f64,
    pub slope_rad: f64,
    /// Fresh stance feet that went into the fit (0..=4).
    pub confidence_feet: u8,
    /// [`Validity`].
    pub validity: u8,
    pub _pad: [u8; 6],
}

impl Validate for TerrainEstimateV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        Validity::try_from(self.validity)?;
        finite("plane_abc", &self.plane_abc)?;
        finite("normal_world", &self.normal_world)?;
        in_range(
            "desired_roll_rad",
            &[
                self.desired_roll_rad,
                self.desired_pitch_rad,
                self.slope_rad,
            ],
            -core::f64::consts::FRAC_PI_2,
            core::f64::consts::FRAC_PI_2,
        )?;
        if self.confidence_feet as usize > NUM_LEGS {
            return Err(MessageRejectError::OutOfRange {
                field: "confidence_feet",
            });
        }
        Ok(())
    }
}

/// Odometry with relative height. Producer: estimator.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.BodyState.v1")]
pub struct BodyStateV1 {
    pub header: Header,
    pub p_world_m: [f64; 3],
    pub v_world_m_s: [f64; 3],
    pub v_body_m_s: [f64; 3],
    pub rpy_rad: [f64; 3],
    /// world <- body, (w, x, y, z).
    pub quat_wxyz: [f64; 4],
    pub omega_body_rad_s: [f64; 3],
    /// Body height above the local support plane.
    pub rel_height_m: f64,
    pub foot_p_world_m: [[f64; 3]; NUM_LEGS],
    /// [`Validity`].
    pub validity: u8,
    pub _pad: [u8; 7],
}

impl Validate for BodyStateV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        Validity::try_from(self.validity)?;
        finite("p_world_m", &self.p_world_m)?;
        finite("v_world_m_s", &self.v_world_m_s)?;
        finite("v_body_m_s", &self.v_body_m_s)?;
        finite("rpy_rad", &self.rpy_rad)?;
        finite("quat_wxyz", &self.quat_wxyz)?;
        finite("omega_body_rad_s", &self.omega_body_rad_s)?;
        finite("rel_height_m", &[self.rel_height_m])?;
        finite("foot_p_world_m", flat(&self.foot_p_world_m))
    }
}

/// Gait schedule as the planner runs it. Producer: gait_planner; read by contact_terrain.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.GaitState.v1")]
pub struct GaitStateV1 {
    pub header: Header,
    /// Phase in [0, 1] of the current stance (if scheduled stance) or swing.
    pub phase: [f64; NUM_LEGS],
    pub desired_yaw_rad: f64,
    pub foothold_world_m: [[f64; 3]; NUM_LEGS],
    /// Phase past which an early touchdown may end the swing (1.0 = never early).
    pub touchdown_gate: f64,
    /// 1 = scheduled stance, 0 = swing.
    pub scheduled_stance: [u8; NUM_LEGS],
    /// [`GaitId`].
    pub gait: u8,
    /// [`GaitFamily`].
    pub family: u8,
    /// [`OperatorMode`] being executed.
    pub mode: u8,
    pub _pad: [u8; 1],
}

impl Validate for GaitStateV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        GaitId::try_from(self.gait)?;
        GaitFamily::try_from(self.family)?;
        OperatorMode::try_from(self.mode)?;
        in_range("phase", &self.phase, 0.0, 1.0)?;
        in_range("touchdown_gate", &[self.touchdown_gate], 0.0, 1.0)?;
        finite("desired_yaw_rad", &[self.desired_yaw_rad])?;
        finite("foothold_world_m", flat(&self.foothold_world_m))?;
        flags("scheduled_stance", &self.scheduled_stance)
    }
}

/// One MPC problem. Producer: gait_planner, every M ticks.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.MpcRequest.v1")]
pub struct MpcRequestV1 {
    pub header: Header,
    pub dt_s: f64,
    pub mu: f64,
    /// roll, pitch, yaw, p_world, omega_world, v_world.
    pub x0: [f64; MPC_STATES],
    /// Reference for steps 1..=horizon.
    pub x_ref: [[f64; MPC_STATES]; MAX_HORIZON],
    /// Foot position minus CoM, world frame.
    pub r_foot_world_m: [[f64; 3]; NUM_LEGS],
    pub horizon: u32,
    /// 1 = stance, per step and leg.
    pub contact: [[u8; NUM_LEGS]; MAX_HORIZON],
    pub _pad: [u8; 4],
}

impl Validate for MpcRequestV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        if self.horizon == 0 || self.horizon as usize > MAX_HORIZON {
            return Err(MessageRejectError::OutOfRange { field: "horizon" });
        }
        in_range("dt_s", &[self.dt_s], 1e-4, 0.2)?;
        in_range("mu", &[self.mu], 0.01, 2.0)?;
        finite("x0", &self.x0)?;
        finite("x_ref", flat(&self.x_ref))?;
        finite("r_foot_world_m", flat(&self.r_foot_world_m))?;
        flags("contact", self.contact.as_flattened())
    }
}

/// One MPC answer. Producer: mpc_solver.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.MpcSolution.v1")]
pub struct MpcSolutionV1 {
    /// `header.tick` = the request's tick it answers.
    pub header: Header,
    /// `header.seq` of the request answered.
    pub request_seq: u64,
    /// Ground reaction forces on the robot, world frame, for the first steps.
    pub forces_world_n: [[[f64; 3]; NUM_LEGS]; MPC_FORCE_STEPS],
    pub predicted_x: [[f64; MPC_STATES]; MAX_HORIZON],
    pub solve_time_us: f64,
    pub iterations: u32,
    pub horizon: u32,
    /// [`MpcStatusCode`].
    pub status: u8,
    pub _pad: [u8; 7],
}

impl Validate for MpcSolutionV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        MpcStatusCode::try_from(self.status)?;
        if self.horizon as usize > MAX_HORIZON {
            return Err(MessageRejectError::OutOfRange { field: "horizon" });
        }
        finite(
            "forces_world_n",
            self.forces_world_n.as_flattened().as_flattened(),
        )?;
        finite("predicted_x", flat(&self.predicted_x))?;
        finite("solve_time_us", &[self.solve_time_us])
    }
}

/// What the operator asks for. Producer: orchestrator (or a teleop tool).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.OperatorCommand.v1")]
pub struct OperatorCommandV1 {
    pub header: Header,
    pub vx_m_s: f64,
    pub vy_m_s: f64,
    pub wz_rad_s: f64,
    pub body_height_m: f64,
    pub step_height_m: f64,
    /// [`OperatorMode`].
    pub mode: u8,
    /// [`GaitId`] to walk with (`Trot` or `SlowTrot`).
    pub walk_gait: u8,
    pub _pad: [u8; 6],
}

impl Validate for OperatorCommandV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        OperatorMode::try_from(self.mode)?;
        if !matches!(
            GaitId::try_from(self.walk_gait)?,
            GaitId::Trot | GaitId::SlowTrot
        ) {
            return Err(MessageRejectError::OutOfRange { field: "walk_gait" });
        }
        in_range("vx_m_s", &[self.vx_m_s, self.vy_m_s], -2.0, 2.0)?;
        in_range("wz_rad_s", &[self.wz_rad_s], -4.0, 4.0)?;
        in_range("body_height_m", &[self.body_height_m], 0.10, 0.32)?;
        in_range("step_height_m", &[self.step_height_m], 0.0, 0.15)
    }
}

/// Liveness and loop statistics of one service, about once per second... and every tick in
/// lockstep runs is not needed: services publish at `heartbeat_hz`. Producer: every service.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.Heartbeat.v2")]
pub struct HeartbeatV2 {
    pub header: Header,
    /// Loop cycles since start.
    pub cycles: u64,
    pub last_step_ns: u64,
    pub max_step_ns: u64,
    /// Cycles whose step exceeded the service's budget.
    pub overruns: u64,
    /// Cycles that had to run with a stale or missing input.
    pub stale_inputs: u64,
    /// Received messages rejected by validation.
    pub rejected_inputs: u64,
    /// Service-specific counters (meaning documented per service in `topics`).
    pub counters: [u64; HEARTBEAT_COUNTERS],
    pub pid: u32,
    /// [`ServiceId`].
    pub service: u8,
    /// [`ServiceState`].
    pub state: u8,
    pub _pad: [u8; 2],
}

impl Validate for HeartbeatV2 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        ServiceId::try_from(self.service)?;
        ServiceState::try_from(self.state)?;
        Ok(())
    }
}

/// Orchestrator -> driver: put the motors in a safe state now.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.SafetyCommand.v1")]
pub struct SafetyCommandV1 {
    pub header: Header,
    /// [`SafetyAction`].
    pub action: u8,
    /// Free-form reason code (diagnostics).
    pub reason: u8,
    pub _pad: [u8; 6],
}

impl Validate for SafetyCommandV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        SafetyAction::try_from(self.action)?;
        Ok(())
    }
}

/// One raw CAN 2.0 frame on a simulated bus.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.CanFrameRaw.v1")]
pub struct CanFrameRaw {
    /// 11-bit or 29-bit identifier.
    pub id: u32,
    /// Data length code, 0..=8.
    pub len: u8,
    /// 1 = extended (29-bit) identifier.
    pub extended: u8,
    pub _pad: [u8; 2],
    pub data: [u8; 8],
}

/// The frames of one tick on all four buses (driver -> sim requests, or sim -> driver replies).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.CanFrameBatch.v1")]
pub struct CanFrameBatchV1 {
    pub header: Header,
    pub frames: [[CanFrameRaw; MAX_FRAMES_PER_BUS]; NUM_BUSES],
    /// Wire time of the frames on each bus at 1 Mbit/s (sim replies only).
    pub wire_time_ns: [u32; NUM_BUSES],
    pub count: [u8; NUM_BUSES],
    pub _pad: [u8; 4],
}

impl Validate for CanFrameBatchV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        if self.count.iter().any(|&c| c as usize > MAX_FRAMES_PER_BUS) {
            return Err(MessageRejectError::OutOfRange { field: "count" });
        }
        // Individual frames are checked by the protocol decoder (length, id), which counts rejections.
        Ok(())
    }
}

/// One IMU sample. Producer: sim (on the robot: the IMU reader).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.ImuSample.v1")]
pub struct ImuSampleV1 {
    pub header: Header,
    pub quat_wxyz: [f64; 4],
    pub gyro_body_rad_s: [f64; 3],
    pub accel_body_m_s2: [f64; 3],
    /// The IMU's own sample counter (+1 per new measurement), apart from the header, which is
    /// the reader's: a stuck IMU goes on being read every tick but repeats this counter.
    pub sample_seq: u64,
}

impl Validate for ImuSampleV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        finite("quat_wxyz", &self.quat_wxyz)?;
        finite("gyro_body_rad_s", &self.gyro_body_rad_s)?;
        finite("accel_body_m_s2", &self.accel_body_m_s2)
    }
}

/// Simulator ground truth, for tests and reports only: no control service may read it.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.GroundTruth.v1")]
pub struct GroundTruthV1 {
    pub header: Header,
    pub sim_time_s: f64,
    pub base_p_world_m: [f64; 3],
    pub base_quat_wxyz: [f64; 4],
    pub base_v_world_m_s: [f64; 3],
    pub base_omega_body_rad_s: [f64; 3],
    pub foot_force_world_n: [[f64; 3]; NUM_LEGS],
    /// Total weight m g of the simulated model.
    pub weight_n: f64,
    /// Foot-sphere centres in the world frame.
    pub foot_p_world_m: [[f64; 3]; NUM_LEGS],
    /// Height of the terrain straight below the trunk origin (ray cast into the world's geoms).
    pub ground_under_trunk_z_m: f64,
    /// Lockstep ticks that timed out waiting for the driver, since the sim started.
    pub lockstep_timeouts: u64,
    /// Frames dropped / corrupted by fault injection, since the sim started.
    pub frames_dropped: u64,
    pub frames_corrupted: u64,
    pub foot_contact: [u8; NUM_LEGS],
    /// 1 when the trunk touches the world (a fall, or the belly on a stair nose).
    pub trunk_contact: u8,
    /// Bit `leg` set when that leg's thigh / shin (not the foot) touches the world.
    pub thigh_contact_mask: u8,
    pub shin_contact_mask: u8,
    /// 1 when the robot is fallen by the one rule of a fall (`sim::fall`).
    pub fallen: u8,
}

impl Validate for GroundTruthV1 {
    fn validate(&self) -> Result<(), MessageRejectError> {
        finite("base_p_world_m", &self.base_p_world_m)?;
        finite("base_quat_wxyz", &self.base_quat_wxyz)?;
        finite("foot_force_world_n", flat(&self.foot_force_world_n))
    }
}

fn flags(field: &'static str, v: &[u8]) -> Result<(), MessageRejectError> {
    if v.iter().all(|&b| b <= 1) {
        Ok(())
    } else {
        Err(MessageRejectError::OutOfRange { field })
    }
}

/// An all-zero value of a message: every type here is valid for every bit pattern, and zero means
/// "invalid / nothing" in every enum field that could gate its use (validity, status).
pub trait Zeroed: Sized + Copy {
    /// The all-zero value.
    fn zeroed() -> Self;
}

/// Messages that carry a [`Header`] (all of them; ports stamp `seq` and `t_publish_ns` through it).
pub trait HasHeader {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// Implements the common message traits for every message type, from one list.
macro_rules! impl_message {
    ($($t:ty),+) => {$(
        impl Zeroed for $t {
            fn zeroed() -> Self {
                // SAFETY: repr(C) plain-number type; all-zero is a valid bit pattern for every field.
                unsafe { core::mem::zeroed() }
            }
        }
        impl HasHeader for $t {
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )+};
}
impl_message!(
    SensorFrameV1,
    JointCommandV1,
    ContactStateV1,
    TerrainEstimateV1,
    BodyStateV1,
    GaitStateV1,
    MpcRequestV1,
    MpcSolutionV1,
    OperatorCommandV1,
    HeartbeatV2,
    SafetyCommandV1,
    CanFrameBatchV1,
    ImuSampleV1,
    GroundTruthV1
);

/// Compile-time layout checks: exact sizes, and the offset of the last field + its size == size
/// (no hidden tail padding), header at offset 0.
macro_rules! layout {
    ($t:ty, $size:expr, $last:ident, $last_size:expr) => {
        const _: () = {
            assert!(core::mem::size_of::<$t>() == $size);
            assert!(core::mem::offset_of!($t, header) == 0);
            assert!(core::mem::offset_of!($t, $last) + $last_size == $size);
            assert!(core::mem::align_of::<$t>() == 8);
        };
    };
}
layout!(
    SensorFrameV1,
    crate::HEADER_BYTES + 48 * 8 + 10 * 8 + 16 + 24 + 4 + 36 + 4 + 2 + 2,
    _pad,
    2
);
layout!(JointCommandV1, crate::HEADER_BYTES + 60 * 8 + 8, _pad, 6);
layout!(
    ContactStateV1,
    crate::HEADER_BYTES + 16 * 8 + 16 + 1 + 7,
    _pad,
    7
);
layout!(TerrainEstimateV1, crate::HEADER_BYTES + 9 * 8 + 8, _pad, 6);
layout!(BodyStateV1, crate::HEADER_BYTES + 32 * 8 + 8, _pad, 7);
layout!(GaitStateV1, crate::HEADER_BYTES + 18 * 8 + 8, _pad, 1);
layout!(
    MpcRequestV1,
    crate::HEADER_BYTES + (2 + 12 + 192 + 12) * 8 + 4 + 64 + 4,
    _pad,
    4
);
layout!(
    MpcSolutionV1,
    crate::HEADER_BYTES + 8 + (24 + 192 + 1) * 8 + 8 + 8,
    _pad,
    7
);
layout!(OperatorCommandV1, crate::HEADER_BYTES + 5 * 8 + 8, _pad, 6);
layout!(
    HeartbeatV2,
    crate::HEADER_BYTES + (6 + HEARTBEAT_COUNTERS) * 8 + 8,
    _pad,
    2
);
layout!(SafetyCommandV1, crate::HEADER_BYTES + 8, _pad, 6);
layout!(
    CanFrameBatchV1,
    crate::HEADER_BYTES + 16 * 32 + 16 + 4 + 4,
    _pad,
    4
);
layout!(ImuSampleV1, crate::HEADER_BYTES + 11 * 8, sample_seq, 8);
layout!(
    GroundTruthV1,
    crate::HEADER_BYTES + (1 + 3 + 4 + 3 + 3 + 12 + 1 + 12 + 1 + 3) * 8 + 8,
    fallen,
    1
);
const _: () = assert!(core::mem::size_of::<CanFrameRaw>() == 16);
