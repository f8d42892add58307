//! Foothold heuristic (MIT / CyberDog convex-MPC style): the hip where it will be at mid-stance,
//! plus a Raibert term and a capture term, landing on the estimated support plane.

use nalgebra::{Rotation3, Vector3};

use crate::params::FootholdParams;

/// What the foothold needs to know, all in the world frame unless named otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootholdInput {
    /// Trunk origin now.
    pub body_position_world_m: Vector3<f64>,
    /// Measured trunk velocity.
    pub body_velocity_world_m_s: Vector3<f64>,
    /// Measured yaw.
    pub yaw_rad: f64,
    /// Commanded horizontal velocity, world frame.
    pub v_cmd_world_m_s: Vector3<f64>,
    /// Commanded yaw rate.
    pub yaw_rate_cmd_rad_s: f64,
    /// Nominal foot position under the hip, body frame (only x, y are used).
    pub nominal_foot_body_m: Vector3<f64>,
    /// Time left in the current swing.
    pub swing_remaining_s: f64,
    /// Stance duration that follows the landing.
    pub stance_s: f64,
    /// Support plane z = a + b x + c y (the ground the feet touch).
    pub plane_abc: [f64; 3],
    /// Foot sphere radius: the foot centre lands this far above the plane.
    pub foot_radius_m: f64,
}

/// Result: the landing point and the hip reference it was built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foothold {
    /// Landing point of the foot centre (one foot radius above the support plane).
    pub foothold_world_m: Vector3<f64>,
    /// Nominal foot centre under the hip at mid-stance (z one foot radius above the plane).
    pub hip_reference_world_m: Vector3<f64>,
}

/// Height of the support plane at (x, y).
pub fn plane_height_m(plane_abc: &[f64; 3], x_m: f64, y_m: f64) -> f64 {
    plane_abc[0] + plane_abc[1] * x_m + plane_abc[2] * y_m
}

/// Foothold = hip at the mid-stance yaw, advanced by the commanded velocity over the remaining
/// swing, plus `raibert_gain v T_stance + k (v - v_cmd)` clamped per axis.
pub fn compute_foothold(params: &FootholdParams, input: &FootholdInput) -> Foothold {
    let yaw_mid_stance_rad =
        input.yaw_rad + input.yaw_rate_cmd_rad_s * (input.swing_remaining_s + 0.5 * input.stance_s);
    let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw_mid_stance_rad);
    let nominal_xy_body = Vector3::new(
        input.nominal_foot_body_m.x,
        input.nominal_foot_body_m.y,
        0.0,
    );
    let mut hip = input.body_position_world_m
        + input.v_cmd_world_m_s * input.swing_remaining_s
        + rot * nominal_xy_body;
    let v = input.body_velocity_world_m_s;
    let v_err = v - input.v_cmd_world_m_s;
    let limit = params.max_offset_from_hip_m;
    let offset_x = (params.raibert_gain * v.x * input.stance_s
        + params.capture_gain_s[0] * v_err.x)
        .clamp(-limit, limit);
    let offset_y = (params.raibert_gain * v.y * input.stance_s
        + params.capture_gain_s[1] * v_err.y)
        .clamp(-limit, limit);
    let r = input.foot_radius_m;
    hip.z = plane_height_m(&input.plane_abc, hip.x, hip.y) + r;
    let x = hip.x + offset_x;
    let y = hip.y + offset_y;
    Foothold {
        foothold_world_m: Vector3::new(x, y, plane_height_m(&input.plane_abc, x, y) + r),
        hip_reference_world_m: hip,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> FootholdParams {
        FootholdParams {
            raibert_gain: 0.5,
            capture_gain_s: [0.06, 0.05],
            max_offset_from_hip_m: 0.35,
        }
    }

    fn input() -> FootholdInput {
        FootholdInput {
            body_position_world_m: Vector3::new(1.0, 2.0, 0.3),
            body_velocity_world_m_s: Vector3::zeros(),
            yaw_rad: 0.0,
            v_cmd_world_m_s: Vector3::zeros(),
            yaw_rate_cmd_rad_s: 0.0,
            nominal_foot_body_m: Vector3::new(0.164, -0.136, -0.25),
            swing_remaining_s: 0.1,
            stance_s: 0.15,
            plane_abc: [0.05, 0.1, -0.2],
            foot_radius_m: 0.019,
        }
    }

    #[test]
    fn at_rest_the_foot_lands_under_the_hip_on_the_plane() {
        let f = compute_foothold(&params(), &input());
        let p = f.foothold_world_m;
        assert!((p.x - 1.164).abs() < 1e-12 && (p.y - 1.864).abs() < 1e-12);
        assert!((p.z - (0.05 + 0.1 * p.x - 0.2 * p.y + 0.019)).abs() < 1e-12);
    }

    #[test]
    fn raibert_and_capture_terms_follow_the_formula() {
        let mut i = input();
        i.body_velocity_world_m_s = Vector3::new(0.4, -0.2, 0.0);
        i.v_cmd_world_m_s = Vector3::new(0.3, 0.0, 0.0);
        let f = compute_foothold(&params(), &i);
        let d = f.foothold_world_m - f.hip_reference_world_m;
        assert!((d.x - (0.5 * 0.4 * 0.15 + 0.06 * 0.1)).abs() < 1e-12);
        assert!((d.y - (0.5 * -0.2 * 0.15 + 0.05 * -0.2)).abs() < 1e-12);
        // The hip itself moved with the command over the remaining swing.
        assert!((f.hip_reference_world_m.x - (1.0 + 0.3 * 0.1 + 0.164)).abs() < 1e-12);
    }

    #[test]
    fn offset_from_the_hip_is_clamped() {
        let mut i = input();
        i.body_velocity_world_m_s = Vector3::new(30.0, -40.0, 0.0);
        let f = compute_foothold(&params(), &i);
        let d = f.foothold_world_m - f.hip_reference_world_m;
        assert!((d.x - 0.35).abs() < 1e-12 && (d.y + 0.35).abs() < 1e-12);
    }

    #[test]
    fn yaw_rate_rotates_the_hip_to_its_mid_stance_heading() {
        let mut i = input();
        i.yaw_rate_cmd_rad_s = 1.0;
        let f = compute_foothold(&params(), &i);
        let yaw: f64 = 0.1 + 0.075;
        let r = f.hip_reference_world_m - i.body_position_world_m;
        let expected = Vector3::new(
            0.164 * yaw.cos() + 0.136 * yaw.sin(),
            0.164 * yaw.sin() - 0.136 * yaw.cos(),
            0.0,
        );
        assert!((r.xy() - expected.xy()).norm() < 1e-12);
    }
}
