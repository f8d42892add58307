//! Leg kinematics (MIT closed form, SPEC.md 3), Jacobian, inverse kinematics and the
//! foot-force map. Conventions are in the crate docs.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use crate::{Geometry, Leg, RobotParams};

/// `foot_force_from_torque` refuses poses with `|det J|` below this (m^3).
///
/// `|det J| = |R| l2 l3 |sin knee|`, R = the leg's length projected in its sagittal plane. At
/// 5e-4 the smallest singular value is ~8 mm, so 1 N m of torque error already maps to
/// ~100 N of force error: below it the force estimate is noise. With the CyberDog 2 geometry
/// this is about 6 deg from a straight knee at stance length, or (inside the knee limits)
/// the foot within ~2.4 cm of the hip's level in the leg plane; standing poses have ~4.8e-3.
pub const FORCE_MAP_MIN_ABS_DET_M3: f64 = 5e-4;

/// [`inverse_kinematics`] returns the hip angle in `[HIP_IK_WRAP_LOW_RAD, +2 pi)`, an interval
/// that contains both hip ranges (rear lower limit -3.1416 is just below -pi).
pub const HIP_IK_WRAP_LOW_RAD: f64 = -PI - 0.5;

/// Why a foot position has no knee-positive joint solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LegIkError {
    /// A coordinate is NaN or infinite.
    #[error("foot position is not finite")]
    NonFinite,
    /// The foot is closer to the abad axis than the abad link's lateral offset.
    #[error(
        "foot is {yz_distance_m:.4} m from the abad axis, inside the {abad_link_m:.4} m abad offset"
    )]
    InsideAbadOffset {
        /// Distance of the foot from the abad axis (in the hip y-z plane).
        yz_distance_m: f64,
        /// The abad link length.
        abad_link_m: f64,
    },
    /// Hip-to-foot distance in the leg plane outside the open interval `(|l3 - l2|, l2 + l3)`
    /// (the end points have a straight or fully folded knee, not in the knee-positive branch).
    #[error(
        "foot out of reach: hip-to-foot distance {distance_m:.4} m not in ({min_m:.4}, {max_m:.4}) m"
    )]
    OutOfReach {
        /// Hip-pitch-axis to foot distance in the leg's sagittal plane.
        distance_m: f64,
        /// `|shank - thigh|`.
        min_m: f64,
        /// `thigh + shank`.
        max_m: f64,
    },
}

/// Why joint torques could not be mapped to a foot force.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ForceMapError {
    /// `|det J| <` [`FORCE_MAP_MIN_ABS_DET_M3`] (straight knee or foot level with the hip).
    #[error("leg Jacobian near singular (det {det:e} m^3)")]
    NearSingular {
        /// The Jacobian determinant.
        det: f64,
    },
    /// The torques or the Jacobian contain NaN or infinity.
    #[error("torque or Jacobian is not finite")]
    NonFinite,
}

/// Foot-centre position in the hip frame for joint angles `q_rad = [abad, hip, knee]`.
pub fn foot_position_hip_m(g: &Geometry, leg: Leg, q_rad: &Vector3<f64>) -> Vector3<f64> {
    let (l1, l2, l3) = (g.abad_link_m, g.thigh_m, g.shank_m);
    let side = leg.side_sign();
    let (s1, c1) = q_rad[0].sin_cos();
    let (s2, c2) = q_rad[1].sin_cos();
    let (s23, c23) = (q_rad[1] + q_rad[2]).sin_cos();
    Vector3::new(
        l3 * s23 + l2 * s2,
        l1 * side * c1 + l3 * s1 * c23 + l2 * c2 * s1,
        l1 * side * s1 - l3 * c1 * c23 - l2 * c1 * c2,
    )
}

/// Foot-centre position in the body frame: hip position + [`foot_position_hip_m`].
pub fn foot_position_body_m(p: &RobotParams, leg: Leg, q_rad: &Vector3<f64>) -> Vector3<f64> {
    p.hip_position_body_m(leg) + foot_position_hip_m(&p.geometry, leg, q_rad)
}

/// `d p_hip / d q`: column j is the foot velocity per unit rate of joint j.
pub fn leg_jacobian(g: &Geometry, leg: Leg, q_rad: &Vector3<f64>) -> Matrix3<f64> {
    let (l1, l2, l3) = (g.abad_link_m, g.thigh_m, g.shank_m);
    let side = leg.side_sign();
    let (s1, c1) = q_rad[0].sin_cos();
    let (s2, c2) = q_rad[1].sin_cos();
    let (s23, c23) = (q_rad[1] + q_rad[2]).sin_cos();
    // R: the leg's reach in its sagittal plane (downwards), shared by several entries.
    let r = l3 * c23 + l2 * c2;
    Matrix3::new(
        0.0,
        r,
        l3 * c23,
        r * c1 - l1 * side * s1,
        -(l3 * s23 + l2 * s2) * s1,
        -l3 * s1 * s23,
        r * s1 + l1 * side * c1,
        (l3 * s23 + l2 * s2) * c1,
        l3 * c1 * s23,
    )
}

/// Foot velocity in the hip frame, `J dq`.
pub fn foot_velocity_hip_m_s(j: &Matrix3<f64>, dq_rad_s: &Vector3<f64>) -> Vector3<f64> {
    j * dq_rad_s
}

/// Joint angles that put the foot centre at `p_hip_m`, knee in (0, pi).
///
/// The knee follows from the distance alone. Abad and hip have two candidates: the leg's
/// sagittal reach `R = l2 cos(hip) + l3 cos(hip + knee)` may be `+r` (foot below the hip-pitch
/// axis: every stance, swing and lying pose) or `-r` (leg folded up over the hip). We return the
/// candidate with the smaller `|abad|` (ties: `R >= 0`), the one inside the abad limits
/// whenever only one is; both are inside only if `r < abad_link * tan(abad limit)`
/// (~7.6 cm for CyberDog 2, the foot near hip level). Nothing is clamped: unreachable points are
/// errors.
pub fn inverse_kinematics(
    g: &Geometry,
    leg: Leg,
    p_hip_m: &Vector3<f64>,
) -> Result<Vector3<f64>, LegIkError> {
    if !p_hip_m.iter().all(|v| v.is_finite()) {
        return Err(LegIkError::NonFinite);
    }
    let (l1, l2, l3) = (g.abad_link_m, g.thigh_m, g.shank_m);
    let a = l1 * leg.side_sign();
    let (px, py, pz) = (p_hip_m.x, p_hip_m.y, p_hip_m.z);

    let yz2 = py * py + pz * pz;
    let r2 = yz2 - l1 * l1;
    if r2 < 0.0 {
        return Err(LegIkError::InsideAbadOffset {
            yz_distance_m: yz2.sqrt(),
            abad_link_m: l1,
        });
    }
    let r = r2.sqrt();

    // (py, pz) = Rx(abad) * (a, -R).
    let phi = pz.atan2(py);
    let abad_pos = wrap(phi - (-r).atan2(a), -PI);
    let abad_neg = wrap(phi - r.atan2(a), -PI);
    let (abad, reach) = if abad_neg.abs() < abad_pos.abs() {
        (abad_neg, -r)
    } else {
        (abad_pos, r)
    };

    let d2 = px * px + r2;
    let d = d2.sqrt();
    let (min_m, max_m) = ((l3 - l2).abs(), l2 + l3);
    if d <= min_m || d >= max_m {
        return Err(LegIkError::OutOfReach {
            distance_m: d,
            min_m,
            max_m,
        });
    }
    // |cos| < 1 holds mathematically inside the open interval; the clamp only absorbs rounding.
    let cos_knee = ((d2 - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)).clamp(-1.0, 1.0);
    let knee = cos_knee.acos();
    let sin_knee = knee.sin();

    // (px, R) = rotation of (l3 sin k, l2 + l3 cos k) by the hip angle.
    let hip = wrap(
        px.atan2(reach) - (l3 * sin_knee).atan2(l2 + l3 * cos_knee),
        HIP_IK_WRAP_LOW_RAD,
    );
    Ok(Vector3::new(abad, hip, knee))
}

/// Foot force (ground reaction on the foot) balanced by joint torques: `f = -(J^T)^-1 tau`.
pub fn foot_force_from_torque(
    j: &Matrix3<f64>,
    tau_nm: &Vector3<f64>,
) -> Result<Vector3<f64>, ForceMapError> {
    if !j.iter().chain(tau_nm.iter()).all(|v| v.is_finite()) {
        return Err(ForceMapError::NonFinite);
    }
    let det = j.determinant();
    if det.abs() < FORCE_MAP_MIN_ABS_DET_M3 {
        return Err(ForceMapError::NearSingular { det });
    }
    match j.transpose().lu().solve(tau_nm) {
        Some(x) => Ok(-x),
        None => Err(ForceMapError::NearSingular { det }),
    }
}

/// Joint torques that make the ground react with `f_n` on the foot: `tau = -J^T f`.
pub fn joint_torque_from_foot_force(j: &Matrix3<f64>, f_n: &Vector3<f64>) -> Vector3<f64> {
    -(j.transpose() * f_n)
}

/// `angle` wrapped into `[low, low + 2 pi)`.
fn wrap(angle: f64, low: f64) -> f64 {
    let w = (angle - low).rem_euclid(2.0 * PI) + low;
    // rem_euclid can return exactly 2 pi after rounding.
    if w >= low + 2.0 * PI { w - 2.0 * PI } else { w }
}

#[cfg(test)]
mod tests;
