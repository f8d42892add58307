//! gait_planner core: operator command -> gait (stand, trot, slow trot), phase clock,
//! early-touchdown hold, swing trajectories, footholds, body reference and MPC request, and leg
//! control (stance: J^T of the MPC force plus damping, the legs' own weight and the joints' dry
//! friction; swing: Cartesian PD plus IK joint PD plus the leg's inertia times the trajectory's
//! acceleration, see [`leg_model`]).
//!
//! Pure: [`GaitPlanner::new`] then [`GaitPlanner::step`] once per 2 ms tick; no clocks (time =
//! tick x `timing.tick_s`), no I/O, no allocation after `new`. The process shell maps the
//! shared-memory messages to [`PlannerInput`] and [`PlannerOutput`].
//!
//! Sign convention: forces are ground reaction forces ON the foot, world frame (f_z > 0 when
//! loaded), as the MPC produces them; joint torques come from
//! `robot::joint_torque_from_foot_force(J, R^T f) = -J^T R^T f`.

pub mod foothold;
mod force_control;
pub mod forces;
pub mod gait;
pub mod io;
mod kinematics;
pub mod leg_model;
pub mod params;
mod planner;
pub mod serve;
pub mod stairs;
pub mod stand_up;
pub mod swing;

pub use gait::{GaitFamily, GaitId, GaitTable, LegPhase};
pub use io::*;
pub use params::{
    LimitViolation, PlannerParams, PlannerParamsLoadError, PlannerParamsValidateError,
};
pub use planner::{GaitPlanner, PlannerSetupError};
