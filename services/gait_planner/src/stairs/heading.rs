//! On a flight the trunk turns toward the flight's fall line. A blind robot told only "forward"
//! walks along the heading it had when it met the stairs; a few degrees off the flight's axis
//! take it sideways off a 1.5 m wide flight within one flight up, a landing and one down
//! (measured in simulation, 0.08 m stairs, 20 seeds: the four failures had a foot past the
//! flight's side, start yaw 3.8-4.7 deg). The plane the footfalls span on a flight
//! ([`super::footfall::FootfallMemory::flight_slopes`]) rises along the stairs' axis: its
//! gradient, seen in the heading frame, is the heading error.
//!
//! Ships off (`gain_per_s` 0): scored against ground truth on 0.12 m flights, the gradient's
//! direction was off by 0.13 rad (median; 90th percentile 0.42) while start yaws are within
//! 0.09 rad. A trot's left and right feet sample the treads at different places, and the
//! staircase's sawtooth about the plane tilts the fit sideways. `lane.rs` holds the heading and
//! the line instead; when this is on, the lane turns with it.

use serde::Deserialize;

use super::{NON_NEGATIVE, POSITIVE, check, nonneg, pos};
use crate::params::PlannerParamsValidateError;

/// `[stairs.heading]` of the planner config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingParams {
    /// Yaw rate per radian of heading error.
    pub gain_per_s: f64,
    /// The correction's yaw rate is clamped to this.
    pub max_yaw_rate_rad_s: f64,
    /// No correction while the flight's slope along the heading is below this (|dz/ds|): the
    /// gradient of a near-level plane points anywhere.
    pub min_slope: f64,
    /// The plane is fitted for the heading only once its footfalls span this much along the
    /// heading (more than the attitude's `slope_min_span_m`): over the first tread, one front
    /// foot up and the other not, the plane's cross slope turned the trunk by 0.28 rad on one
    /// run and walked another off the side of the flight.
    pub min_span_m: f64,
    /// Heading errors are clamped to this (start yaws are within 5 deg).
    pub max_error_rad: f64,
}

impl HeadingParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        let (n, p) = (NON_NEGATIVE, POSITIVE);
        check(nonneg(self.gain_per_s), "stairs.heading.gain_per_s", n)?;
        check(
            nonneg(self.max_yaw_rate_rad_s),
            "stairs.heading.max_yaw_rate_rad_s",
            n,
        )?;
        check(pos(self.min_slope), "stairs.heading.min_slope", p)?;
        check(pos(self.min_span_m), "stairs.heading.min_span_m", p)?;
        check(pos(self.max_error_rad), "stairs.heading.max_error_rad", p)
    }
}

/// The heading error to the flight's axis: the gradient's angle from the heading, going up;
/// going down (the plane falls ahead) the angle of the descent, its opposite. Positive: the
/// axis is to the left (turn left). `along`, `across`: the plane's slopes along and to the left
/// of the heading.
pub fn heading_error_rad(along: f64, across: f64) -> f64 {
    (across * along.signum()).atan2(along.abs())
}

/// The yaw rate that turns the trunk toward the flight's axis (0 on a near-level plane).
pub fn align_yaw_rate_rad_s(p: &HeadingParams, along: f64, across: f64) -> f64 {
    if !(along.is_finite() && across.is_finite()) || along.abs() < p.min_slope {
        return 0.0;
    }
    let e = heading_error_rad(along, across).clamp(-p.max_error_rad, p.max_error_rad);
    (p.gain_per_s * e).clamp(-p.max_yaw_rate_rad_s, p.max_yaw_rate_rad_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> HeadingParams {
        HeadingParams {
            gain_per_s: 1.0,
            max_yaw_rate_rad_s: 0.2,
            min_slope: 0.1,
            min_span_m: 0.5,
            max_error_rad: 0.15,
        }
    }

    /// The slopes along and across a heading `yaw_off` (rad, left of the axis) of a flight
    /// rising `slope` along its axis.
    fn seen(slope: f64, yaw_off: f64) -> (f64, f64) {
        // Plane z = slope * X; the heading is the axis turned by yaw_off.
        (slope * yaw_off.cos(), -slope * yaw_off.sin())
    }

    #[test]
    fn the_error_is_the_angle_to_the_axis_going_up_and_down() {
        for off in [-0.3, -0.07, 0.0, 0.05, 0.2] {
            // Going up, heading `off` left of the axis: the axis is `off` to the right.
            let (a, c) = seen(0.46, off);
            assert!((heading_error_rad(a, c) + off).abs() < 1e-12, "{off}");
            // Going down the same flight: the heading is the axis reversed, turned by `off`.
            let (a, c) = seen(0.46, std::f64::consts::PI + off);
            assert!((heading_error_rad(a, c) + off).abs() < 1e-9, "{off}");
        }
    }

    #[test]
    fn the_correction_turns_toward_the_axis_clamped_and_not_on_the_level() {
        let p = params();
        let (a, c) = seen(0.46, 0.07);
        assert!((align_yaw_rate_rad_s(&p, a, c) + 0.07).abs() < 1e-12);
        let (a, c) = seen(0.46, -0.5);
        assert_eq!(align_yaw_rate_rad_s(&p, a, c), 0.15, "the error is clamped");
        let fast = HeadingParams {
            gain_per_s: 3.0,
            ..p.clone()
        };
        assert_eq!(
            align_yaw_rate_rad_s(&fast, a, c),
            0.2,
            "the rate is clamped"
        );
        // A level or nearly level plane gives no direction.
        let (a, c) = seen(0.05, 0.3);
        assert_eq!(align_yaw_rate_rad_s(&p, a, c), 0.0);
        assert_eq!(align_yaw_rate_rad_s(&p, f64::NAN, 0.0), 0.0);
    }
}
