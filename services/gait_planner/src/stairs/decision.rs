//! Up, down or flat, decided blind from the feet (the `stairs` operator mode).
//!
//! A front foot that lands a step higher than its last landing means a flight up; a step lower,
//! a flight down; a swing blocked by a riser while on flat ground means a flight up begins.
//! Hind-leg steps say "still on the flight" without choosing a direction (they follow the front
//! legs by a body length). After `flat_after_m` of travel with no step, the flat set returns.
//! A reversal (up to down, down to up) needs two front-leg steps in a row that say so: one
//! landing's height is read from the odometry, +-0.03 m between two landings, and a single
//! false "down" in the middle of a 0.12 m climb threw the robot over (simulation, seed 9).
//! The switch itself happens at the gait's next safe boundary (the force controller's rule).
//!
//! The flat after a climb is a landing, and a landing often ends in a flight down the robot
//! cannot see. Its first `landing_set_m` are walked with the down set (the decision still says
//! flat): the down swings reach below the floor they expect, so a front foot that steps off the
//! landing's edge finds the first tread within its swing, at two-thirds of the speed and with
//! three feet down most of the time. With the flat trot there, the first step down was where
//! most runs that had climbed a 0.12 m flight fell (5 of 60 seeds). A riser met on the landing
//! (another flight up) still switches to the up set at once.

use crate::gait::GaitFamily;
use crate::stairs::footfall::StepEvent;

/// The decision and what it is based on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairDecision {
    family: GaitFamily,
    /// A reversal seen once, waiting for a second front step that agrees.
    pending: Option<GaitFamily>,
    travel_since_step_m: f64,
    /// Flat travel after a climb still to walk with the down set (the landing).
    landing_left_m: f64,
    /// Decisions that changed the set (for the counter).
    pub changes: u64,
}

impl Default for StairDecision {
    fn default() -> Self {
        Self::new()
    }
}

impl StairDecision {
    pub fn new() -> Self {
        Self {
            family: GaitFamily::Ordinary,
            pending: None,
            travel_since_step_m: 0.0,
            landing_left_m: 0.0,
            changes: 0,
        }
    }

    /// The parameter set decided on.
    pub fn family(&self) -> GaitFamily {
        self.family
    }

    /// Flat, on the landing after a climb: walked with the down set.
    pub fn walks_landing(&self) -> bool {
        self.family == GaitFamily::Ordinary && self.landing_left_m > 0.0
    }

    fn set(&mut self, f: GaitFamily) {
        if f != self.family {
            self.family = f;
            self.changes += 1;
        }
    }

    /// A step measured by a landing.
    pub fn on_step(&mut self, e: &StepEvent) {
        self.travel_since_step_m = 0.0;
        if !e.leg.is_front() {
            return;
        }
        self.landing_left_m = 0.0;
        let want = if e.dz_m > 0.0 {
            GaitFamily::Up
        } else {
            GaitFamily::Down
        };
        let reversal = self.family != GaitFamily::Ordinary && self.family != want;
        if reversal && self.pending != Some(want) {
            self.pending = Some(want);
            return;
        }
        self.pending = None;
        self.set(want);
    }

    /// A swing blocked by something in front of the foot: on flat ground, a riser.
    pub fn on_blocked_swing(&mut self) {
        self.travel_since_step_m = 0.0;
        self.landing_left_m = 0.0;
        if self.family == GaitFamily::Ordinary {
            self.set(GaitFamily::Up);
        }
    }

    /// The trunk moved `d_m` horizontally; a climb that ends is followed by `landing_set_m` of
    /// flat walked with the down set.
    pub fn on_travel(&mut self, d_m: f64, flat_after_m: f64, landing_set_m: f64) {
        self.travel_since_step_m += d_m.abs();
        if self.family == GaitFamily::Ordinary {
            self.landing_left_m = (self.landing_left_m - d_m.abs()).max(0.0);
        }
        if self.travel_since_step_m >= flat_after_m {
            self.pending = None;
            if self.family == GaitFamily::Up {
                self.landing_left_m = landing_set_m;
            }
            self.set(GaitFamily::Ordinary);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::Leg;

    fn step(leg: Leg, dz_m: f64) -> StepEvent {
        StepEvent { leg, dz_m }
    }

    #[test]
    fn a_flight_with_a_landing_reads_up_then_flat_then_down_then_flat() {
        let mut d = StairDecision::new();
        d.on_travel(0.3, 0.5, 0.0);
        assert_eq!(d.family(), GaitFamily::Ordinary);
        d.on_step(&step(Leg::FR, 0.12));
        assert_eq!(d.family(), GaitFamily::Up);
        // Travel between steps shorter than the flat distance keeps the set.
        for _ in 0..5 {
            d.on_travel(0.2, 0.5, 0.0);
            d.on_step(&step(Leg::RL, 0.12));
        }
        assert_eq!(d.family(), GaitFamily::Up);
        // The landing: no step for 0.5 m.
        d.on_travel(0.3, 0.5, 0.0);
        assert_eq!(d.family(), GaitFamily::Up);
        d.on_travel(0.3, 0.5, 0.0);
        assert_eq!(d.family(), GaitFamily::Ordinary);
        // Hind legs stepping down do not choose the direction; a front foot does.
        d.on_step(&step(Leg::RR, -0.12));
        assert_eq!(d.family(), GaitFamily::Ordinary);
        d.on_step(&step(Leg::FL, -0.12));
        assert_eq!(d.family(), GaitFamily::Down);
        d.on_travel(0.6, 0.5, 0.0);
        assert_eq!(d.family(), GaitFamily::Ordinary);
        assert_eq!(d.changes, 4);
    }

    #[test]
    fn one_contrary_front_step_in_a_flight_is_not_a_reversal_two_are() {
        let mut d = StairDecision::new();
        d.on_step(&step(Leg::FR, 0.12));
        assert_eq!(d.family(), GaitFamily::Up);
        // A false "down" (odometry noise) between true steps up is ignored.
        d.on_step(&step(Leg::FL, -0.05));
        assert_eq!(d.family(), GaitFamily::Up);
        d.on_step(&step(Leg::FR, 0.12));
        d.on_step(&step(Leg::FL, -0.05));
        assert_eq!(
            d.family(),
            GaitFamily::Up,
            "the earlier contrary step was forgotten"
        );
        // The top of a flight going straight down: two front steps down switch.
        d.on_step(&step(Leg::FR, -0.12));
        assert_eq!(d.family(), GaitFamily::Down);
        assert_eq!(d.changes, 2);
    }

    #[test]
    fn a_blocked_swing_on_flat_ground_starts_the_up_set_but_not_on_the_way_down() {
        let mut d = StairDecision::new();
        d.on_blocked_swing();
        assert_eq!(d.family(), GaitFamily::Up);
        d.on_step(&step(Leg::FR, -0.1));
        d.on_step(&step(Leg::FL, -0.1));
        d.on_blocked_swing();
        assert_eq!(d.family(), GaitFamily::Down);
    }

    #[test]
    fn the_landing_after_a_climb_is_walked_with_the_down_set_until_a_step_or_its_length() {
        let climb = || {
            let mut d = StairDecision::new();
            d.on_step(&step(Leg::FR, 0.12));
            d.on_travel(0.3, 0.5, 0.6);
            assert!(!d.walks_landing(), "still on the flight");
            d.on_travel(0.3, 0.5, 0.6);
            assert_eq!(d.family(), GaitFamily::Ordinary, "the decision says flat");
            assert!(d.walks_landing());
            d
        };
        // The landing ends in a flight down: the first front step down decides it.
        let mut d = climb();
        d.on_travel(0.4, 0.5, 0.6);
        assert!(d.walks_landing());
        d.on_step(&step(Leg::FL, -0.12));
        assert_eq!(d.family(), GaitFamily::Down);
        assert!(!d.walks_landing());
        // It ends in a flat floor: the flat set after 0.6 m of it.
        let mut d = climb();
        d.on_travel(0.59, 0.5, 0.6);
        assert!(d.walks_landing());
        d.on_travel(0.02, 0.5, 0.6);
        assert!(!d.walks_landing());
        assert_eq!(d.family(), GaitFamily::Ordinary);
        // It ends in another flight up: a step up or a blocked swing is the up set at once.
        let mut d = climb();
        d.on_step(&step(Leg::FR, 0.12));
        assert_eq!(d.family(), GaitFamily::Up);
        let mut d = climb();
        d.on_blocked_swing();
        assert_eq!(d.family(), GaitFamily::Up);
        assert!(!d.walks_landing());
        // A descent that ends is followed by the flat set, and 0 m turns the landing off.
        let mut d = StairDecision::new();
        d.on_step(&step(Leg::FR, -0.12));
        d.on_travel(0.6, 0.5, 0.6);
        assert!(!d.walks_landing());
        let mut d = StairDecision::new();
        d.on_step(&step(Leg::FR, 0.12));
        d.on_travel(0.6, 0.5, 0.0);
        assert!(!d.walks_landing());
    }
}
