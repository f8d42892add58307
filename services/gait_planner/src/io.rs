//! Plain input and output structs of the planner core. Fixed-size arrays only, so the process
//! shell maps them to and from the shared-memory messages field by field. Leg order FR, FL, RR,
//! RL; joint index = 3 * leg + {abad, hip, knee}.

use robot::{NUM_JOINTS, NUM_LEGS};

use crate::gait::{GaitFamily, GaitId};

/// Largest MPC horizon a request can carry.
pub const MAX_HORIZON: usize = 16;
/// MPC state: [roll, pitch, yaw, p_world(3), omega_world(3), v_world(3)].
pub const MPC_STATE_DIM: usize = 12;
/// Number of leading MPC steps whose forces a solution carries.
pub const MPC_SOLUTION_STEPS: usize = 2;

/// Measured joint state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointStateInput {
    /// False when the driver marked any joint stale/faulty or the message was missing.
    pub valid: bool,
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    /// The driver damped (or released) some joint on its own this tick instead of following
    /// or holding the planner's command (its hold ran out, a safe stop, a faulted motor).
    pub driver_damping: bool,
}

/// Estimated body state (estimator output).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyStateInput {
    pub valid: bool,
    /// Trunk origin in the world frame.
    pub position_world_m: [f64; 3],
    /// Trunk origin velocity in the world frame.
    pub velocity_world_m_s: [f64; 3],
    /// Roll, pitch, yaw (ZYX).
    pub rpy_rad: [f64; 3],
    /// Body-to-world rotation, row-major (`p_world = R p_body`).
    pub rotation_body_to_world: [[f64; 3]; 3],
    /// Angular velocity in the body frame.
    pub omega_body_rad_s: [f64; 3],
    /// Trunk origin height above the local support plane.
    pub relative_height_m: f64,
}

impl Default for BodyStateInput {
    fn default() -> Self {
        Self {
            valid: false,
            position_world_m: [0.0; 3],
            velocity_world_m_s: [0.0; 3],
            rpy_rad: [0.0; 3],
            rotation_body_to_world: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            omega_body_rad_s: [0.0; 3],
            relative_height_m: 0.0,
        }
    }
}

/// Contact estimate of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegContactInput {
    /// Foot believed on the ground.
    pub contact: bool,
    /// Touchdown detected during swing past the gate (latched by contact_terrain).
    pub early_touchdown: bool,
    /// Contact probability in [0, 1].
    pub probability: f64,
    /// Estimated ground reaction force on the foot, body frame (the blocked-swing reflex
    /// reads its frontal part); meaningful only when `force_valid`.
    pub force_body_n: [f64; 3],
    pub force_valid: bool,
}

/// Contact estimate of all legs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactInput {
    pub valid: bool,
    pub legs: [LegContactInput; NUM_LEGS],
}

/// Support plane z = a + b x + c y (world) and the attitude it asks for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TerrainInput {
    pub valid: bool,
    /// [a, b, c].
    pub plane_abc: [f64; 3],
    pub desired_roll_rad: f64,
    pub desired_pitch_rad: f64,
}

/// Operator mode request.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OperatorMode {
    /// Zero torque.
    #[default]
    Passive = 0,
    /// Stand up (from any pose) and hold.
    Stand = 1,
    /// Stand up if needed, then walk with `walk_gait`.
    Walk = 2,
    /// Stairs, the up parameter set forced (as CyberDog's stairs-up mode).
    StairsUp = 3,
    /// Stairs, the down parameter set forced.
    StairsDown = 4,
    /// Stairs: the planner decides up, down or flat from its footfalls (blind).
    Stairs = 5,
}

impl OperatorMode {
    /// Whether the mode walks (hands over to force control once standing).
    pub fn walks(self) -> bool {
        matches!(
            self,
            OperatorMode::Walk
                | OperatorMode::Stairs
                | OperatorMode::StairsUp
                | OperatorMode::StairsDown
        )
    }

    /// Whether the mode walks with the stair gait.
    pub fn is_stairs(self) -> bool {
        matches!(
            self,
            OperatorMode::Stairs | OperatorMode::StairsUp | OperatorMode::StairsDown
        )
    }
}

impl TryFrom<u8> for OperatorMode {
    type Error = u8;
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(OperatorMode::Passive),
            1 => Ok(OperatorMode::Stand),
            2 => Ok(OperatorMode::Walk),
            3 => Ok(OperatorMode::StairsUp),
            4 => Ok(OperatorMode::StairsDown),
            5 => Ok(OperatorMode::Stairs),
            other => Err(other),
        }
    }
}

/// Operator command (velocities in the yaw-aligned body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorCommand {
    pub mode: OperatorMode,
    /// Gait used in `Walk` (Stand is ignored there: use mode Stand).
    pub walk_gait: GaitId,
    pub vx_body_m_s: f64,
    pub vy_body_m_s: f64,
    pub yaw_rate_rad_s: f64,
    /// Body height above the support plane.
    pub body_height_m: f64,
    /// Swing apex above the higher of lift-off and landing.
    pub step_height_m: f64,
}

impl Default for OperatorCommand {
    fn default() -> Self {
        Self {
            mode: OperatorMode::Passive,
            walk_gait: GaitId::Trot,
            vx_body_m_s: 0.0,
            vy_body_m_s: 0.0,
            yaw_rate_rad_s: 0.0,
            body_height_m: 0.25,
            step_height_m: 0.05,
        }
    }
}

/// Outcome reported by the solver.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MpcSolveStatus {
    Ok = 0,
    #[default]
    Failed = 1,
}

/// Newest MPC solution seen by the shell.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcSolutionInput {
    pub valid: bool,
    pub status: MpcSolveStatus,
    /// `tick` of the MpcRequest this answers.
    pub request_tick: u64,
    /// How many leading steps of `forces_world_n` are filled (1..=MPC_SOLUTION_STEPS).
    pub num_steps: usize,
    /// Ground reaction force on each foot, world frame, per step.
    pub forces_world_n: [[[f64; 3]; NUM_LEGS]; MPC_SOLUTION_STEPS],
}

/// Everything one tick reads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannerInput {
    /// Tick of the SensorFrame this answers (time = tick x tick_s).
    pub tick: u64,
    pub joints: JointStateInput,
    pub body: BodyStateInput,
    pub contact: ContactInput,
    pub terrain: TerrainInput,
    pub command: OperatorCommand,
    pub mpc: MpcSolutionInput,
}

/// One joint's target for the motor-side PD: tau = kp (q_des - q) + kd (dq_des - dq) + tau_ff.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTarget {
    pub q_des_rad: f64,
    pub dq_des_rad_s: f64,
    pub kp_nm_rad: f64,
    pub kd_nm_s_rad: f64,
    pub tau_ff_nm: f64,
}

/// What the planner is doing.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ControlMode {
    /// Zero torque.
    #[default]
    Passive = 0,
    /// Joint-space interpolation to the stand pose.
    StandingUp = 1,
    /// Joint PD hold of the stand pose.
    JointHold = 2,
    /// Gait + MPC / fallback forces + leg control.
    ForceControl = 3,
    /// Inputs invalid: damping.
    Degraded = 4,
}

/// Validity of the joint command.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CommandStatus {
    /// Built from valid inputs.
    #[default]
    Valid = 0,
    /// Damping built from the last safe command: inputs were invalid.
    Degraded = 1,
}

/// The 12 joint targets.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommandOutput {
    pub status: CommandStatus,
    pub mode: ControlMode,
    pub joints: [JointTarget; NUM_JOINTS],
}

/// Per-leg gait state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegGaitState {
    /// Scheduled stance (the table), independent of contact.
    pub scheduled_stance: bool,
    /// Progress through the scheduled stance or swing, [0, 1].
    pub phase: f64,
    /// Swing progress for contact gating (0 in stance).
    pub swing_phase: f64,
    /// Early touchdown latched: foot held where it landed until stance begins.
    pub touchdown_latched: bool,
    /// Planned landing point (meaningful in swing; current foot in stance).
    pub foothold_world_m: [f64; 3],
}

/// Gait state for contact_terrain and the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitStateOutput {
    /// False outside force control (no schedule: passive, stand-up, joint hold).
    pub active: bool,
    pub gait: GaitId,
    pub family: GaitFamily,
    /// Early touchdowns count only past this swing phase (family parameter).
    pub contact_gate_phase: f64,
    pub desired_yaw_rad: f64,
    pub legs: [LegGaitState; NUM_LEGS],
}

impl Default for GaitStateOutput {
    fn default() -> Self {
        Self {
            active: false,
            gait: GaitId::Stand,
            family: GaitFamily::Ordinary,
            contact_gate_phase: 1.0,
            desired_yaw_rad: 0.0,
            legs: [LegGaitState::default(); NUM_LEGS],
        }
    }
}

/// Request to the MPC solver. `x_ref[i]` is the reference of the state at the END of step i
/// (time (i + 1) dt from `tick`); `contact_schedule[i][leg]` = 1 if the leg supports during
/// step i. Rows past `horizon` are zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcRequest {
    pub tick: u64,
    /// [roll, pitch, yaw, p_com_world(3), omega_world(3), v_world(3)].
    pub x0: [f64; MPC_STATE_DIM],
    pub x_ref: [[f64; MPC_STATE_DIM]; MAX_HORIZON],
    pub contact_schedule: [[u8; NUM_LEGS]; MAX_HORIZON],
    /// Foot position minus CoM, world frame.
    pub foot_rel_com_world_m: [[f64; 3]; NUM_LEGS],
    pub dt_s: f64,
    pub mu: f64,
    pub horizon: usize,
}

impl Default for MpcRequest {
    fn default() -> Self {
        Self {
            tick: 0,
            x0: [0.0; MPC_STATE_DIM],
            x_ref: [[0.0; MPC_STATE_DIM]; MAX_HORIZON],
            contact_schedule: [[0; NUM_LEGS]; MAX_HORIZON],
            foot_rel_com_world_m: [[0.0; 3]; NUM_LEGS],
            dt_s: 0.0,
            mu: 0.0,
            horizon: 0,
        }
    }
}

/// Monotonic counters (published in heartbeats by the shell).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlannerCounters {
    /// Force-control ticks that used the static force distribution.
    pub mpc_fallback_ticks: u64,
    /// Ticks whose joint/body/command inputs were invalid (damping output).
    pub invalid_input_ticks: u64,
    /// MPC requests issued.
    pub mpc_requests: u64,
    /// Solutions accepted as newest.
    pub mpc_solutions_accepted: u64,
    /// Solutions refused (failed status, non-finite, out of bounds, unknown request tick).
    pub mpc_solutions_rejected: u64,
    /// Swing IK failures (that leg fell back to pure Cartesian torque).
    pub ik_failures: u64,
    /// Early touchdowns latched.
    pub early_touchdowns: u64,
    /// Gait switches performed.
    pub gait_transitions: u64,
    /// Ticks with terrain input invalid while in force control (flat fallback used).
    pub terrain_invalid_ticks: u64,
    /// Feed-forward torques clamped to the limit.
    pub torque_clamps: u64,
    /// Stand-ups started.
    pub stand_ups: u64,
    /// Stair gait: swings blocked by a riser or a stair nose (the reflex lifted the foot).
    pub blocked_swings: u64,
    /// Stair gait: scheduled stances begun without contact (the foot kept reaching down).
    pub late_reaches: u64,
    /// Stair gait: decisions taken to the up / down / flat parameter set.
    pub stair_set_changes: u64,
    /// Stair gait: stair edges measured from the footfalls now (a gauge).
    pub edges_known: u64,
    /// Stair gait: segments the gait repeated waiting for a late foot (stairs/wait.rs).
    pub touchdown_waits: u64,
    /// Fresh stand-ups because the driver had damped the robot for longer than a glitch.
    pub driver_damped_restarts: u64,
    /// Stair gait: landed stance feet found with no ground under them, which reached down again
    /// (stairs/lost_ground.rs).
    pub lost_ground: u64,
}

/// Everything one tick produces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannerOutput {
    pub tick: u64,
    pub command: JointCommandOutput,
    pub gait: GaitStateOutput,
    /// True when `mpc_request` was built this tick and must be published.
    pub mpc_request_due: bool,
    pub mpc_request: MpcRequest,
    pub counters: PlannerCounters,
}

impl PlannerOutput {
    /// The request to publish this tick, if any.
    pub fn mpc_request(&self) -> Option<&MpcRequest> {
        self.mpc_request_due.then_some(&self.mpc_request)
    }
}
