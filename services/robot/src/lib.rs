//! CyberDog 2 robot model: parameters, leg kinematics, Jacobians and the foot-force map.
//!
//! Pure maths, no processes or I/O beyond reading a parameter file.
//!
//! # Conventions (every crate in the workspace relies on these)
//!
//! - **Legs** in the order FR, FL, RR, RL ([`Leg`], indices 0..4). Side sign
//!   ([`Leg::side_sign`]): right -1, left +1. Front legs sit at +x.
//! - **Joints**: 3 per leg, joint index = `3 * leg + {0 abad, 1 hip, 2 knee}` ([`joint_index`]).
//!   `q_rad = [abad, hip, knee]`.
//! - **Frames**: body frame x forward, y left, z up, origin at the trunk origin. The *hip frame*
//!   of a leg has its origin on the abad axis at [`RobotParams::hip_position_body_m`] and axes
//!   parallel to the body frame. The foot point is the centre of the foot sphere.
//! - **Joint zeros and signs** (MIT Cheetah controller convention, SPEC.md 3): all joints zero =
//!   leg straight down, the thigh offset `side * abad_link` sideways. Abad rotates about +x
//!   (positive swings the foot towards +y / left for a leg below the hip); hip and knee rotate
//!   about the abad-rotated -y axis, so a positive hip or knee angle moves the foot forward. When
//!   standing the hip is negative and the knee positive (knee joint points backwards), for every
//!   leg; [`inverse_kinematics`] returns that knee-positive branch.
//! - **Force sign**: `f_n` is the ground reaction force *on the foot* (what the ground pushes
//!   with), in the hip/body frame; a loaded foot has `f_z > 0`, like the MPC's forces. The joint
//!   torques that make the leg push so that the ground reacts with `f` are
//!   `tau = J^T (-f) = -J^T f` ([`joint_torque_from_foot_force`]); the inverse,
//!   `f = -(J^T)^-1 tau` ([`foot_force_from_torque`]), refuses near-singular poses
//!   (`|det J| < `[`FORCE_MAP_MIN_ABS_DET_M3`]).
//! - **Units** are in the names: m, kg, rad, N, N m, s.
//!
//! Parameters come from `config/cyberdog2.toml` ([`RobotParams::cyberdog2`],
//! [`default_config_path`]).

mod kinematics;
pub mod leg_dynamics;
mod params;

pub use kinematics::{
    FORCE_MAP_MIN_ABS_DET_M3, ForceMapError, HIP_IK_WRAP_LOW_RAD, LegIkError,
    foot_force_from_torque, foot_position_body_m, foot_position_hip_m, foot_velocity_hip_m_s,
    inverse_kinematics, joint_torque_from_foot_force, leg_jacobian,
};
pub use leg_dynamics::LegMassModel;
pub use params::{
    ActuatorParams, Geometry, JointLimits, LumpedParams, RigidBodyParams, RobotParams,
    RobotParamsLoadError, RotorParams, StanceParams, default_config_path,
};

/// Number of legs.
pub const NUM_LEGS: usize = 4;
/// Number of actuated joints (3 per leg).
pub const NUM_JOINTS: usize = 12;
/// Joints per leg: abad, hip, knee.
pub const JOINTS_PER_LEG: usize = 3;

/// A leg, in the fixed order used by every array of the project.
#[repr(u8)]
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Leg {
    /// Front right.
    FR = 0,
    /// Front left.
    FL = 1,
    /// Rear right.
    RR = 2,
    /// Rear left.
    RL = 3,
}

impl Leg {
    /// All legs in index order.
    pub const ALL: [Leg; 4] = [Leg::FR, Leg::FL, Leg::RR, Leg::RL];

    /// Index 0..4 into per-leg arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The leg with this index, `None` if `i >= 4`.
    pub fn from_index(i: usize) -> Option<Leg> {
        Leg::ALL.get(i).copied()
    }

    /// -1 for right legs, +1 for left legs (the sign of the leg's body y).
    pub fn side_sign(self) -> f64 {
        match self {
            Leg::FR | Leg::RR => -1.0,
            Leg::FL | Leg::RL => 1.0,
        }
    }

    /// +1 for front legs, -1 for rear legs (the sign of the leg's body x).
    pub fn front_sign(self) -> f64 {
        if self.is_front() { 1.0 } else { -1.0 }
    }

    /// True for FR and FL.
    pub fn is_front(self) -> bool {
        matches!(self, Leg::FR | Leg::FL)
    }

    /// The front leg of this leg's side (FR for FR and RR, FL for FL and RL).
    pub fn front_of_side(self) -> Leg {
        match self {
            Leg::FR | Leg::RR => Leg::FR,
            Leg::FL | Leg::RL => Leg::FL,
        }
    }

    /// "FR", "FL", "RR" or "RL".
    pub fn name(self) -> &'static str {
        ["FR", "FL", "RR", "RL"][self.index()]
    }
}

/// Joint names within a leg, in index order.
pub const JOINT_NAMES: [&str; JOINTS_PER_LEG] = ["abad", "hip", "knee"];

/// "FL hip" for joint index 4; `None` past the last joint.
pub fn joint_label(j: usize) -> Option<String> {
    let leg = Leg::from_index(j / JOINTS_PER_LEG)?;
    Some(format!(
        "{} {}",
        leg.name(),
        JOINT_NAMES[j % JOINTS_PER_LEG]
    ))
}

/// Index of a leg's joint in 12-joint arrays; `joint` is 0 abad, 1 hip, 2 knee.
/// `joint >= 3` is a programming error and gives an index of another leg, so callers use the
/// constants 0..3 only.
pub const fn joint_index(leg: Leg, joint: usize) -> usize {
    JOINTS_PER_LEG * (leg as usize) + joint
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leg_indices_round_trip_and_signs() {
        for (i, leg) in Leg::ALL.iter().enumerate() {
            assert_eq!(leg.index(), i);
            assert_eq!(Leg::from_index(i), Some(*leg));
        }
        assert_eq!(Leg::from_index(4), None);
        let sides: Vec<f64> = Leg::ALL.iter().map(|l| l.side_sign()).collect();
        assert_eq!(sides, vec![-1.0, 1.0, -1.0, 1.0]);
        let fronts: Vec<bool> = Leg::ALL.iter().map(|l| l.is_front()).collect();
        assert_eq!(fronts, vec![true, true, false, false]);
        assert_eq!(joint_index(Leg::RL, 2), NUM_JOINTS - 1);
        assert_eq!(joint_index(Leg::FL, 0), 3);
        assert_eq!(NUM_LEGS * JOINTS_PER_LEG, NUM_JOINTS);
    }
}
