//! In the stairs mode the trunk keeps to a lane: the line through where the operator last
//! steered it (or where the mode began), along the heading it had then. A blind robot cannot
//! see the flight's sides, and the footfalls do not tell its axis well enough to steer by
//! (the plane fitted over them, `heading`, points 0.13 rad off, median, on 0.12 m flights:
//! ground truth over 60 seeds, 90th percentile 0.42 rad), but the odometry knows
//! how far the trunk has moved sideways (within 5 cm over a 17 s run in simulation). Slips,
//! nose strikes and yaw upsets push the trunk sideways or turn it; unheld, the drift took runs
//! off the side of a 1.5 m wide flight. So the trunk is steered back onto the lane (a lateral
//! speed) and back to the lane's heading (a yaw rate), both clamped. The operator steering
//! (a lateral speed or a yaw rate commanded) moves the lane with the trunk.

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use super::{NON_NEGATIVE, check, nonneg};
use crate::kinematics::{wrap_angle, yaw_rotation};
use crate::params::PlannerParamsValidateError;

/// `[stairs.lane]` of the planner config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaneParams {
    /// Lateral speed per metre off the lane (0: no lateral hold).
    pub gain_per_s: f64,
    /// |lateral speed| of the hold at most.
    pub max_speed_m_s: f64,
    /// Yaw rate per radian between the trunk's desired heading and the lane's (0: none).
    pub yaw_gain_per_s: f64,
    /// |yaw rate| of the return at most.
    pub max_yaw_rate_rad_s: f64,
}

impl LaneParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        let n = NON_NEGATIVE;
        check(nonneg(self.gain_per_s), "stairs.lane.gain_per_s", n)?;
        check(nonneg(self.max_speed_m_s), "stairs.lane.max_speed_m_s", n)?;
        check(nonneg(self.yaw_gain_per_s), "stairs.lane.yaw_gain_per_s", n)?;
        check(
            nonneg(self.max_yaw_rate_rad_s),
            "stairs.lane.max_yaw_rate_rad_s",
            n,
        )
    }
}

/// What the lane adds to the operator's command this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaneSteer {
    /// Velocity toward the lane, in the yaw frame (x forward, y left).
    pub v_yaw_frame_m_s: [f64; 2],
    /// Yaw rate toward the lane's heading.
    pub yaw_rate_rad_s: f64,
    /// Signed distance of the trunk left of the lane.
    pub offset_m: f64,
}

/// The lane: a point on it and its heading (odometry frame), once anchored.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Lane {
    anchor: Option<(Vector2<f64>, f64)>,
}

impl Lane {
    /// Forget the lane (the mode left the stairs, or the trunk is not walking).
    pub fn reset(&mut self) {
        self.anchor = None;
    }

    /// One tick. `xy_m`: the trunk (odometry); `yaw_rad`: its yaw; `desired_yaw_rad`: the
    /// heading it is steered to; `steering`: the operator commands a lateral speed or a yaw
    /// rate (the lane follows the trunk); `turn_rad`: the lane turns by this about the trunk's
    /// place on it (the flight-axis correction, `heading`, when on).
    pub fn steer(
        &mut self,
        p: &LaneParams,
        xy_m: [f64; 2],
        yaw_rad: f64,
        desired_yaw_rad: f64,
        steering: bool,
        turn_rad: f64,
    ) -> LaneSteer {
        let here = Vector2::new(xy_m[0], xy_m[1]);
        if !(here.iter().all(|v| v.is_finite()) && yaw_rad.is_finite()) {
            return LaneSteer::default();
        }
        let (point, heading) = match self.anchor {
            Some(a) if !steering => a,
            _ => {
                self.anchor = Some((here, desired_yaw_rad));
                return LaneSteer::default();
            }
        };
        let left = |h: f64| Vector2::new(-h.sin(), h.cos());
        let offset_m = (here - point).dot(&left(heading));
        // Turned about the trunk's place: the new lane keeps the trunk's offset.
        let heading = wrap_angle(heading + turn_rad);
        if turn_rad != 0.0 {
            self.anchor = Some((here - offset_m * left(heading), heading));
        }
        let v_lat = (-p.gain_per_s * offset_m).clamp(-p.max_speed_m_s, p.max_speed_m_s);
        // The lateral speed along the lane's left, seen in the trunk's yaw frame.
        let v_world = v_lat * left(heading);
        let v = yaw_rotation(yaw_rad).transpose() * Vector3::new(v_world.x, v_world.y, 0.0);
        let yaw_err = wrap_angle(heading - desired_yaw_rad);
        LaneSteer {
            v_yaw_frame_m_s: [v.x, v.y],
            yaw_rate_rad_s: (p.yaw_gain_per_s * yaw_err)
                .clamp(-p.max_yaw_rate_rad_s, p.max_yaw_rate_rad_s),
            offset_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> LaneParams {
        LaneParams {
            gain_per_s: 0.5,
            max_speed_m_s: 0.05,
            yaw_gain_per_s: 1.0,
            max_yaw_rate_rad_s: 0.2,
        }
    }

    #[test]
    fn the_first_tick_anchors_and_steers_nothing() {
        let mut lane = Lane::default();
        let s = lane.steer(&params(), [1.0, 2.0], 0.3, 0.3, false, 0.0);
        assert_eq!(s, LaneSteer::default());
        // Still on the lane, heading held: nothing to do.
        let s = lane.steer(
            &params(),
            [1.0 + 0.3f64.cos(), 2.0 + 0.3f64.sin()],
            0.3,
            0.3,
            false,
            0.0,
        );
        assert!(s.offset_m.abs() < 1e-12 && s.yaw_rate_rad_s.abs() < 1e-12);
        assert!(s.v_yaw_frame_m_s.iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn a_trunk_pushed_left_is_steered_right_clamped() {
        let p = params();
        let mut lane = Lane::default();
        lane.steer(&p, [0.0, 0.0], 0.0, 0.0, false, 0.0);
        let s = lane.steer(&p, [0.5, 0.04], 0.0, 0.0, false, 0.0);
        assert!((s.offset_m - 0.04).abs() < 1e-12);
        assert!((s.v_yaw_frame_m_s[1] + 0.02).abs() < 1e-12, "{s:?}");
        assert!(s.v_yaw_frame_m_s[0].abs() < 1e-12);
        let s = lane.steer(&p, [0.5, -0.5], 0.0, 0.0, false, 0.0);
        assert_eq!(s.v_yaw_frame_m_s[1], 0.05, "clamped");
        // Turned 0.2 rad left of the lane: the world's rightward speed, seen in its yaw frame,
        // is rotated by -0.2 rad (partly backward).
        let s = lane.steer(&p, [0.5, 0.04], 0.2, 0.2, false, 0.0);
        let v = s.v_yaw_frame_m_s;
        assert!((v[0] - (-0.02 * 0.2f64.sin())).abs() < 1e-12, "{v:?}");
        assert!((v[1] - (-0.02 * 0.2f64.cos())).abs() < 1e-12, "{v:?}");
        // And is turned back toward the lane's heading.
        assert!((s.yaw_rate_rad_s + 0.2).abs() < 1e-12);
    }

    #[test]
    fn the_operator_steering_moves_the_lane() {
        let p = params();
        let mut lane = Lane::default();
        lane.steer(&p, [0.0, 0.0], 0.0, 0.0, false, 0.0);
        // Side-stepped 0.3 m and turned 0.5 rad under command: that is the new lane.
        assert_eq!(
            lane.steer(&p, [0.0, 0.3], 0.5, 0.5, true, 0.0),
            LaneSteer::default()
        );
        let s = lane.steer(&p, [0.0, 0.3], 0.5, 0.5, false, 0.0);
        assert!(s.offset_m.abs() < 1e-12 && s.yaw_rate_rad_s.abs() < 1e-12);
        // Reset: the next tick anchors again.
        lane.reset();
        assert_eq!(
            lane.steer(&p, [5.0, 5.0], 0.0, 0.0, false, 0.0),
            LaneSteer::default()
        );
    }

    #[test]
    fn a_turned_lane_keeps_the_offset_and_takes_the_new_heading() {
        let p = params();
        let mut lane = Lane::default();
        lane.steer(&p, [0.0, 0.0], 0.0, 0.0, false, 0.0);
        let s = lane.steer(&p, [1.0, 0.1], 0.0, 0.0, false, 0.05);
        assert!((s.offset_m - 0.1).abs() < 1e-12);
        // The lane now heads 0.05 rad left: the trunk at heading 0 turns toward it.
        assert!((s.yaw_rate_rad_s - 0.05).abs() < 1e-12);
        // 1 m further along the new heading, still 0.1 m left of it.
        let h = 0.05f64;
        let at = [1.0 + h.cos(), 0.1 + h.sin()];
        let s = lane.steer(&p, at, h, h, false, 0.0);
        assert!((s.offset_m - 0.1).abs() < 1e-12, "{}", s.offset_m);
    }

    #[test]
    fn bad_input_steers_nothing_and_bad_settings_are_named() {
        let mut lane = Lane::default();
        lane.steer(&params(), [0.0, 0.0], 0.0, 0.0, false, 0.0);
        let s = lane.steer(&params(), [f64::NAN, 0.0], 0.0, 0.0, false, 0.0);
        assert_eq!(s, LaneSteer::default());
        let mut p = params();
        p.max_speed_m_s = -0.1;
        assert_eq!(p.validate().unwrap_err().field, "stairs.lane.max_speed_m_s");
        p = params();
        p.gain_per_s = f64::NAN;
        assert_eq!(p.validate().unwrap_err().field, "stairs.lane.gain_per_s");
        assert!(params().validate().is_ok());
    }
}
