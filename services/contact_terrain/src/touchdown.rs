//! Touchdown detection per leg (SPEC 2.1) with the sign convention made explicit.
//!
//! f_z is the ground reaction force ON the foot (> 0 when loaded). The seed's public code used the
//! opposite sign (force of the leg on the ground) with mu = -40 N, which made its force term fire
//! only for an unloaded-looking foot; here the constants are positive and mean what they say.
//!
//! Exact rule, per leg and tick (`score = k_dt * P_dt + P_f`, `fired = force valid && score > 0.5`):
//! - Swing (phase p): a new swing (stance -> swing, or p decreasing) clears the latch. If
//!   `p > swing_gate && fired` the touchdown latches for the rest of the swing.
//!   contact = early_touchdown = latch; late = false.
//! - Stance: at stance start `confirmed` = latch from the swing just ended. `fired` sets
//!   `confirmed`. late = !confirmed.
//!   - `stance_requires_force` (ordinary gaits): contact turns on when `fired` (or carried
//!     latch), stays on until P_f < release_probability (hysteresis), can turn on again.
//!   - otherwise (stair gaits, seed): contact = schedule (true).
//! - Force invalid (joints invalid or singular mapping): P_f = P_dt = 0, the rate memory is reset
//!   (no spike on recovery), swing keeps its latch without new detections, stance contact falls
//!   back to the schedule with late = false (unknown, not late).

use crate::config::TouchdownParams;

/// Scheduled state of one leg from the gait planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegSchedule {
    /// Scheduled stance, phase in [0, 1] (permanent stance: report 0.5).
    Stance { phase: f64 },
    /// Scheduled swing, phase in [0, 1].
    Swing { phase: f64 },
}

/// Normal CDF form used by the seed: 0.5 (1 + erf((x - mu) / (sigma sqrt 2))).
pub fn erf_probability(x: f64, mu: f64, sigma: f64) -> f64 {
    0.5 * (1.0 + libm::erf((x - mu) / (sigma * std::f64::consts::SQRT_2)))
}

/// What the detector decided this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TouchdownDecision {
    pub force_probability: f64,
    pub rate_probability: f64,
    pub score: f64,
    pub contact: bool,
    pub early_touchdown: bool,
    pub late: bool,
}

/// Memory of one leg's detector.
#[derive(Debug, Clone, Copy, Default)]
pub struct TouchdownState {
    in_swing: bool,
    last_swing_phase: f64,
    latched: bool,
    confirmed: bool,
    stance_contact: bool,
    prev_fz_n: f64,
    prev_fz_valid: bool,
}

impl TouchdownState {
    /// One tick. `fz_n` is None when the force is invalid.
    pub fn update(
        &mut self,
        schedule: LegSchedule,
        fz_n: Option<f64>,
        params: &TouchdownParams,
        dt_s: f64,
    ) -> TouchdownDecision {
        let (p_f, p_dt) = match fz_n {
            Some(fz) => {
                let p_f = erf_probability(fz, params.force_mu_n, params.force_sigma_n);
                let p_dt = if self.prev_fz_valid {
                    let rate = (fz - self.prev_fz_n) / dt_s;
                    erf_probability(rate, params.rate_mu_n_s, params.rate_sigma_n_s)
                } else {
                    0.0
                };
                self.prev_fz_n = fz;
                self.prev_fz_valid = true;
                (p_f, p_dt)
            }
            None => {
                self.prev_fz_valid = false;
                (0.0, 0.0)
            }
        };
        let score = params.k_dt * p_dt + p_f;
        let fired = fz_n.is_some() && score > 0.5;
        let mut d = TouchdownDecision {
            force_probability: p_f,
            rate_probability: p_dt,
            score,
            ..TouchdownDecision::default()
        };
        match schedule {
            LegSchedule::Swing { phase } => {
                if !self.in_swing || phase < self.last_swing_phase {
                    self.latched = false;
                }
                self.in_swing = true;
                self.last_swing_phase = phase;
                if phase > params.swing_gate && fired {
                    self.latched = true;
                }
                d.contact = self.latched;
                d.early_touchdown = self.latched;
            }
            LegSchedule::Stance { .. } => {
                if self.in_swing {
                    self.in_swing = false;
                    self.confirmed = self.latched;
                    self.stance_contact = self.latched;
                    self.latched = false;
                }
                if fz_n.is_none() {
                    d.contact = true;
                    d.late = false;
                    return d;
                }
                if fired {
                    self.confirmed = true;
                }
                if params.stance_requires_force {
                    if fired {
                        self.stance_contact = true;
                    } else if p_f < params.release_probability {
                        self.stance_contact = false;
                    }
                    d.contact = self.stance_contact;
                } else {
                    d.contact = true;
                }
                d.late = !self.confirmed;
            }
        }
        d
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn stairs_up() -> TouchdownParams {
        TouchdownParams {
            force_mu_n: 40.0,
            force_sigma_n: 35.0,
            rate_mu_n_s: 8000.0,
            rate_sigma_n_s: 1400.0,
            k_dt: 1.0,
            swing_gate: 0.6,
            stance_requires_force: false,
            release_probability: 0.05,
        }
    }

    fn ordinary() -> TouchdownParams {
        TouchdownParams {
            force_mu_n: 12.0,
            force_sigma_n: 6.0,
            k_dt: 0.0,
            swing_gate: 1.0,
            stance_requires_force: true,
            ..stairs_up()
        }
    }

    #[test]
    fn erf_probability_matches_hand_values() {
        // erf(0) = 0, erf(1/sqrt2) = 0.682689492137 (one sigma), erf(sqrt2) = 0.954499736104.
        assert!((erf_probability(40.0, 40.0, 35.0) - 0.5).abs() < 1e-15);
        let one_sigma = 0.5 * (1.0 + 0.682_689_492_137_086);
        assert!((erf_probability(75.0, 40.0, 35.0) - one_sigma).abs() < 1e-12);
        assert!((erf_probability(5.0, 40.0, 35.0) - (1.0 - one_sigma)).abs() < 1e-12);
        let two_sigma = 0.5 * (1.0 + 0.954_499_736_103_642);
        assert!((erf_probability(10_800.0, 8000.0, 1400.0) - two_sigma).abs() < 1e-12);
        // Loaded foot -> high probability; an unloaded foot -> low (the sign is the point).
        assert!(erf_probability(120.0, 40.0, 35.0) > 0.98);
        assert!(erf_probability(0.0, 40.0, 35.0) < 0.13);
    }

    #[test]
    fn stair_touchdown_fires_only_past_the_gate() {
        let p = stairs_up();
        let mut s = TouchdownState::default();
        // Force jumps 0 -> 30 N within one tick (15000 N/s) at swing phase 0.5: before the gate.
        s.update(LegSchedule::Swing { phase: 0.49 }, Some(0.0), &p, 0.002);
        let d = s.update(LegSchedule::Swing { phase: 0.5 }, Some(30.0), &p, 0.002);
        assert!(d.score > 0.5, "rate term should be high: {d:?}");
        assert!(!d.contact && !d.early_touchdown);
        // Same event past the gate latches, and the latch holds for the swing.
        s.update(LegSchedule::Swing { phase: 0.7 }, Some(0.0), &p, 0.002);
        let d = s.update(LegSchedule::Swing { phase: 0.71 }, Some(30.0), &p, 0.002);
        assert!(d.contact && d.early_touchdown && !d.late);
        let d = s.update(LegSchedule::Swing { phase: 0.72 }, Some(30.0), &p, 0.002);
        assert!(d.contact && d.early_touchdown, "latch must hold: {d:?}");
        // Stance after a latched swing: confirmed, not late.
        let d = s.update(LegSchedule::Stance { phase: 0.0 }, Some(30.0), &p, 0.002);
        assert!(d.contact && !d.late && !d.early_touchdown);
        // A new swing clears the latch.
        let d = s.update(LegSchedule::Swing { phase: 0.65 }, Some(0.0), &p, 0.002);
        assert!(!d.contact);
    }

    #[test]
    fn going_down_ignores_the_rate_term() {
        let p = TouchdownParams {
            k_dt: 0.0,
            ..stairs_up()
        };
        let mut s = TouchdownState::default();
        s.update(LegSchedule::Swing { phase: 0.7 }, Some(0.0), &p, 0.002);
        let d = s.update(LegSchedule::Swing { phase: 0.71 }, Some(30.0), &p, 0.002);
        assert!(d.rate_probability > 0.99 && !d.contact, "{d:?}");
        let d = s.update(LegSchedule::Swing { phase: 0.72 }, Some(60.0), &p, 0.002);
        assert!(d.contact, "P_f(60 N) > 0.5 must fire: {d:?}");
    }

    #[test]
    fn late_stair_foot_is_flagged_until_loaded() {
        let p = stairs_up();
        let mut s = TouchdownState::default();
        s.update(LegSchedule::Swing { phase: 0.99 }, Some(0.0), &p, 0.002);
        let d = s.update(LegSchedule::Stance { phase: 0.01 }, Some(1.0), &p, 0.002);
        assert!(
            d.late && d.contact,
            "stairs: schedule contact, flagged late"
        );
        let d = s.update(LegSchedule::Stance { phase: 0.02 }, Some(60.0), &p, 0.002);
        assert!(!d.late);
    }

    #[test]
    fn ordinary_stance_is_confirmed_with_hysteresis() {
        let p = ordinary();
        let mut s = TouchdownState::default();
        // Ordinary gate 1.0: a loaded swing foot never reports an early touchdown.
        let d = s.update(LegSchedule::Swing { phase: 0.99 }, Some(50.0), &p, 0.002);
        assert!(!d.contact && !d.early_touchdown);
        let d = s.update(LegSchedule::Stance { phase: 0.0 }, Some(3.0), &p, 0.002);
        assert!(!d.contact && d.late);
        let d = s.update(LegSchedule::Stance { phase: 0.05 }, Some(20.0), &p, 0.002);
        assert!(d.contact && !d.late);
        // Between release (~2 N) and on (12 N): stays on.
        let d = s.update(LegSchedule::Stance { phase: 0.9 }, Some(6.0), &p, 0.002);
        assert!(d.contact);
        let d = s.update(LegSchedule::Stance { phase: 0.95 }, Some(0.5), &p, 0.002);
        assert!(!d.contact);
    }

    #[test]
    fn invalid_force_falls_back_to_schedule_and_resets_rate() {
        let p = stairs_up();
        let mut s = TouchdownState::default();
        s.update(LegSchedule::Swing { phase: 0.7 }, Some(0.0), &p, 0.002);
        let d = s.update(LegSchedule::Swing { phase: 0.71 }, None, &p, 0.002);
        assert!(!d.contact && d.score == 0.0);
        // First valid sample after a gap has no rate term: 30 N alone does not fire.
        let d = s.update(LegSchedule::Swing { phase: 0.72 }, Some(30.0), &p, 0.002);
        assert!(d.rate_probability == 0.0 && !d.contact, "{d:?}");
        let d = s.update(LegSchedule::Stance { phase: 0.1 }, None, &p, 0.002);
        assert!(d.contact && !d.late);
    }
}
