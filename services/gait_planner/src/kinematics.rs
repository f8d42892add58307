//! Per-tick kinematic snapshot built once from the (validated) inputs and shared by every part
//! of the tick, plus the sanitised operator command.

use nalgebra::{Matrix3, Vector3};
use robot::{Leg, NUM_LEGS, RobotParams, foot_position_hip_m, leg_jacobian};

use crate::gait::GaitId;
use crate::io::{BodyStateInput, JointStateInput, OperatorCommand, OperatorMode};
use crate::params::CommandLimits;

/// Largest |R^T R - I| entry accepted for the body rotation: a rotation matrix that is not
/// one means a broken estimator message, not a numerical wobble.
const ROTATION_ORTHONORMALITY_TOL: f64 = 1e-3;

/// Body state in nalgebra form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BodyKinematics {
    pub p_world_m: Vector3<f64>,
    pub v_world_m_s: Vector3<f64>,
    pub rpy_rad: Vector3<f64>,
    /// Body to world.
    pub rot_body_to_world: Matrix3<f64>,
    pub omega_body_rad_s: Vector3<f64>,
    pub omega_world_rad_s: Vector3<f64>,
    pub relative_height_m: f64,
}

impl BodyKinematics {
    /// `None` when the message is invalid, non-finite or its rotation is not a rotation.
    pub fn from_input(b: &BodyStateInput) -> Option<Self> {
        if !b.valid {
            return None;
        }
        let r = &b.rotation_body_to_world;
        let rot = Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
        );
        let all_finite = b
            .position_world_m
            .iter()
            .chain(b.velocity_world_m_s.iter())
            .chain(b.rpy_rad.iter())
            .chain(b.omega_body_rad_s.iter())
            .chain(rot.iter())
            .all(|v| v.is_finite())
            && b.relative_height_m.is_finite();
        if !all_finite {
            return None;
        }
        let ortho_err = (rot.transpose() * rot - Matrix3::identity()).abs().max();
        if ortho_err > ROTATION_ORTHONORMALITY_TOL || rot.determinant() <= 0.0 {
            return None;
        }
        let omega_body = Vector3::from(b.omega_body_rad_s);
        Some(Self {
            p_world_m: Vector3::from(b.position_world_m),
            v_world_m_s: Vector3::from(b.velocity_world_m_s),
            rpy_rad: Vector3::from(b.rpy_rad),
            rot_body_to_world: rot,
            omega_body_rad_s: omega_body,
            omega_world_rad_s: rot * omega_body,
            relative_height_m: b.relative_height_m,
        })
    }

    /// World position of a body-frame point.
    pub fn point_to_world(&self, p_body_m: &Vector3<f64>) -> Vector3<f64> {
        self.p_world_m + self.rot_body_to_world * p_body_m
    }
}

/// One leg's measured kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LegKinematics {
    pub q_rad: Vector3<f64>,
    pub dq_rad_s: Vector3<f64>,
    pub jacobian: Matrix3<f64>,
    /// Foot relative to the hip (hip frame = body axes).
    pub p_hip_m: Vector3<f64>,
    /// Foot in the body frame.
    pub p_body_m: Vector3<f64>,
    /// Foot velocity relative to the body, body axes (J dq).
    pub v_rel_body_m_s: Vector3<f64>,
}

/// Measured joints -> legs; `None` if invalid or non-finite.
pub(crate) fn legs_from_joints(
    robot: &RobotParams,
    hips_body_m: &[Vector3<f64>; NUM_LEGS],
    joints: &JointStateInput,
) -> Option<[LegKinematics; NUM_LEGS]> {
    if !joints.valid
        || !joints
            .q_rad
            .iter()
            .chain(joints.dq_rad_s.iter())
            .all(|v| v.is_finite())
    {
        return None;
    }
    Some(Leg::ALL.map(|leg| {
        let i = 3 * leg.index();
        let q = Vector3::new(joints.q_rad[i], joints.q_rad[i + 1], joints.q_rad[i + 2]);
        let dq = Vector3::new(
            joints.dq_rad_s[i],
            joints.dq_rad_s[i + 1],
            joints.dq_rad_s[i + 2],
        );
        let jacobian = leg_jacobian(&robot.geometry, leg, &q);
        let p_hip = foot_position_hip_m(&robot.geometry, leg, &q);
        LegKinematics {
            q_rad: q,
            dq_rad_s: dq,
            jacobian,
            p_hip_m: p_hip,
            p_body_m: hips_body_m[leg.index()] + p_hip,
            v_rel_body_m_s: jacobian * dq,
        }
    }))
}

/// Operator command after validation and clamping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Command {
    pub mode: OperatorMode,
    pub walk_gait: GaitId,
    /// Commanded velocity in the yaw frame (z = 0).
    pub v_yaw_frame_m_s: Vector3<f64>,
    pub yaw_rate_rad_s: f64,
    pub body_height_m: f64,
    pub step_height_m: f64,
}

impl Command {
    /// `None` for a non-finite command (never acted on); otherwise clamped to the limits.
    pub fn sanitise(c: &OperatorCommand, limits: &CommandLimits) -> Option<Self> {
        let values = [
            c.vx_body_m_s,
            c.vy_body_m_s,
            c.yaw_rate_rad_s,
            c.body_height_m,
            c.step_height_m,
        ];
        if !values.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Self {
            mode: c.mode,
            walk_gait: c.walk_gait,
            v_yaw_frame_m_s: Vector3::new(
                c.vx_body_m_s.clamp(-limits.max_vx_m_s, limits.max_vx_m_s),
                c.vy_body_m_s.clamp(-limits.max_vy_m_s, limits.max_vy_m_s),
                0.0,
            ),
            yaw_rate_rad_s: c
                .yaw_rate_rad_s
                .clamp(-limits.max_yaw_rate_rad_s, limits.max_yaw_rate_rad_s),
            body_height_m: c
                .body_height_m
                .clamp(limits.min_body_height_m, limits.max_body_height_m),
            step_height_m: c.step_height_m.clamp(0.0, limits.max_step_height_m),
        })
    }
}

/// Rotation about world z.
pub(crate) fn yaw_rotation(yaw_rad: f64) -> Matrix3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Angle wrapped to (-pi, pi].
pub(crate) fn wrap_angle(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = a_rad - two_pi * ((a_rad + std::f64::consts::PI) / two_pi).floor();
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}
