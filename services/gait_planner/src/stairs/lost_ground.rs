//! A landed stance foot with no ground under it: it reaches down again, out of the support set.
//!
//! Two things leave a stance foot on nothing. A foot that landed on the rounded edge of a tread
//! slides off it (backward going up, forward going down) and falls a riser while its stance goes
//! on; and a touchdown the detector saw where there was none (a riser face brushed, a force
//! spike) begins a stance above the tread. Either way the stance servo pushes the MPC's force
//! into nothing, the MPC counts on a support that is not there, and a leg that runs onto its
//! knee stop reads 100-180 N of "load" from the stop's torque (bench-stairs seed 57 at 0.12 m:
//! a hind foot off a nose, then past 1 rad of roll).
//!
//! So a stance that began with a landing is watched: after `lost_ticks` ticks in a row with no
//! contact (a valid contact estimate that says none) while the foot is `drop_m` below where it
//! landed (odometry), the foot counts as having lost its ground. It leaves the support set and
//! reaches down from where it is, like a late foot, until it lands again
//! (`StairsState::watch_ground`). That landing replaces the last one in the footfall memory (a
//! nose is not a place for a hind foot to follow, and the leg's height chain must start where
//! it now stands) and is no step for the up/down decision. Once per stance.
//!
//! Contact alone is not enough: on the stair gaits a light stance foot (7-13 N) often reads no
//! contact for a few ticks and stays where it is (contact alone fired 24-75 times per successful
//! 0.12 m run and lost: 29/60 against 37/60). With the drop, seed 1 at 0.12 m fired 22 times;
//! against ground truth, 21 had the foot really going down (17 with no load at all, most of them
//! early in a stance whose "landing" had no ground, a few slides off a riser face or a nose) and
//! one was an odometry drop of a foot that stayed (docs/STAIRS.md).

use serde::Deserialize;

use super::{NON_NEGATIVE, check, nonneg};
use crate::params::PlannerParamsValidateError;

/// `[stairs.lost_ground]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LostGroundParams {
    /// Ticks in a row without contact in a landed stance after which the foot has lost its
    /// ground (0: never).
    pub lost_ticks: u32,
    /// ... while the foot is at least this far below its landing.
    pub drop_m: f64,
}

impl LostGroundParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        check(
            self.lost_ticks <= 50,
            "stairs.lost_ground.lost_ticks",
            "must be <= 50 (0.1 s; 0 = off)",
        )?;
        check(
            nonneg(self.drop_m),
            "stairs.lost_ground.drop_m",
            NON_NEGATIVE,
        )
    }
}

/// One leg's watch over its stance (pure state: no clock).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundWatch {
    lost: u32,
    fired: bool,
    /// Height (odometry) of the landing this stance began with.
    landed_z_m: Option<f64>,
}

impl GroundWatch {
    /// A swing: nothing to watch until the next landing.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// A landing at height `z_m` (odometry) begins a stance to watch.
    pub fn landed(&mut self, z_m: f64) {
        *self = Self {
            landed_z_m: Some(z_m),
            ..Self::default()
        };
    }

    /// One tick of a stance, the foot at height `foot_z_m`. `contact`: the estimate, `None`
    /// when it is not valid this tick (which neither counts nor clears). True on the tick the
    /// foot counts as having lost its ground.
    pub fn step(&mut self, p: &LostGroundParams, contact: Option<bool>, foot_z_m: f64) -> bool {
        let Some(landed_z_m) = self.landed_z_m else {
            return false;
        };
        if p.lost_ticks == 0 || self.fired {
            return false;
        }
        match contact {
            Some(true) => self.lost = 0,
            Some(false) => self.lost += 1,
            None => {}
        }
        self.fired = self.lost >= p.lost_ticks && foot_z_m <= landed_z_m - p.drop_m;
        self.fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(lost_ticks: u32) -> LostGroundParams {
        LostGroundParams {
            lost_ticks,
            drop_m: 0.02,
        }
    }

    fn landed() -> GroundWatch {
        let mut w = GroundWatch::default();
        w.landed(0.10);
        w
    }

    #[test]
    fn a_foot_slips_when_it_lost_contact_and_dropped_once_per_stance() {
        let mut w = landed();
        // Contact flickering off for fewer ticks than the limit is no slip.
        for c in [false, false, true, false, false, true] {
            assert!(!w.step(&p(3), Some(c), 0.0));
        }
        // No contact for long, but the foot stays where it landed: a light foot, no slip.
        for _ in 0..10 {
            assert!(!w.step(&p(3), Some(false), 0.085));
        }
        // It drops: slipped, on that tick only.
        assert!(w.step(&p(3), Some(false), 0.079));
        for _ in 0..10 {
            assert!(!w.step(&p(3), Some(false), 0.0));
        }
        // A swing, then a stance that begins without a landing: nothing watched.
        w.reset();
        for _ in 0..10 {
            assert!(!w.step(&p(3), Some(false), 0.0));
        }
    }

    #[test]
    fn an_invalid_contact_estimate_neither_counts_nor_clears_and_zero_is_off() {
        let mut w = landed();
        assert!(!w.step(&p(2), Some(false), 0.0));
        for _ in 0..20 {
            assert!(!w.step(&p(2), None, 0.0));
        }
        assert!(w.step(&p(2), Some(false), 0.0));
        let mut off = landed();
        for _ in 0..100 {
            assert!(!off.step(&p(0), Some(false), 0.0));
        }
    }

    #[test]
    fn bad_settings_are_refused_naming_the_key() {
        assert!(p(50).validate().is_ok());
        assert_eq!(
            p(51).validate().unwrap_err().field,
            "stairs.lost_ground.lost_ticks"
        );
        for d in [-0.01, f64::NAN] {
            let q = LostGroundParams {
                lost_ticks: 5,
                drop_m: d,
            };
            assert_eq!(q.validate().unwrap_err().field, "stairs.lost_ground.drop_m");
        }
    }
}
