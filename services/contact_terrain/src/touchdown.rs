//! Touchdown detection per leg (SPEC 2.1) with the sign convention made explicit.
//!
//! f_z is the ground reaction force ON the foot (> 0 when loaded). The seed's public code used the
//! opposite sign (force of the leg on the ground) with mu = -40 N, which made its force term fire
//! only for an unloaded-looking foot; here the constants are positive and mean what they say.
//!
//! Two kinds of evidence, per leg and tick (force valid only):
//! - level: `level = k_dt * P_dt + P_f` (SPEC 2.1). In swing it counts only with
//!   `swing_level_test`: with the plain torque map the swing leg's own dynamics read as
//!   -130..+20 N through `(J^T)^-1 tau`, so a level threshold there fired on every swing (the
//!   momentum observer, `momentum.rs`, leaves about +-5 N).
//! - load rise: `P_rise = erf_probability(rise, load_rise_n, load_rise_sigma_n)`, where `rise` =
//!   f_z minus the lowest f_z of the current window *up to two ticks ago*: a one-tick turn-around
//!   right after a new minimum (the swing command's last tick does this) does not count, while a
//!   landing loads the leg over several ticks. Window = swing past `swing_gate`, or the stance
//!   since its start (the stance command sets a new baseline). In stance the rise counts only
//!   while `f_z > stance_rise_floor_n` (a foot still in the air in stance reads a rising command,
//!   but not a net push). Why: the measured torque is mostly the command, so a foot that lands
//!   reads the swing command (often -30 N) for a few ticks and then a *rise*, long before the
//!   level crosses the threshold.
//!
//! `score = max(level, P_rise)`, `fired = force valid && score > 0.5`.
//! - Swing (phase p): a new swing (stance -> swing, or p decreasing) clears the latch. If
//!   `p > swing_gate && fired` the touchdown latches for the rest of the swing:
//!   early_touchdown = latch. With `stance_requires_force`, a foot that was in contact at the end
//!   of stance stays in contact into the swing until P_f < release_probability (lift-off =
//!   the load dropping, not the schedule). contact = latch || that carried contact; late = false.
//! - Stance: at stance start `confirmed` = latch from the swing just ended. `fired` sets
//!   `confirmed`. late = !confirmed.
//!   - `stance_requires_force` (ordinary gaits): contact turns on when `fired` (or carried
//!     latch), stays on until not fired and P_f < release_probability (hysteresis), can turn on
//!     again.
//!   - otherwise (stair gaits, seed): contact = schedule (true).
//! - Force invalid (joints invalid or singular mapping): P_f = P_dt = P_rise = 0, the rate memory
//!   and the rise window are reset (no spike on recovery), swing keeps its latch without new
//!   detections and drops a carried contact, stance contact falls back to the schedule with
//!   late = false (unknown, not late).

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
    /// P_rise (0 outside a rise window, below the stance floor, or with the rise test off).
    pub rise_probability: f64,
    /// `max(level, P_rise)`, compared with 0.5.
    pub score: f64,
    /// Physical contact estimate.
    pub contact: bool,
    /// Touchdown detected in the scheduled swing past the gate (latched for that swing).
    pub early_touchdown: bool,
    /// Scheduled stance without a touchdown confirmed by force yet.
    pub late: bool,
}

/// Debounced running minimum of f_z over one window (see the module doc).
#[derive(Debug, Clone, Copy, Default)]
struct RiseWindow {
    /// Lowest sample up to two ticks ago.
    min_n: Option<f64>,
    /// Last tick's sample.
    prev_n: Option<f64>,
}

impl RiseWindow {
    /// Rise of `fz` above the debounced minimum (None while the window has < 2 samples), then
    /// takes `fz` in.
    fn push(&mut self, fz: f64) -> Option<f64> {
        let rise = self.min_n.map(|m| fz - m);
        if let Some(p) = self.prev_n {
            self.min_n = Some(self.min_n.map_or(p, |m| m.min(p)));
        }
        self.prev_n = Some(fz);
        rise
    }
}

/// Memory of one leg's detector.
#[derive(Debug, Clone, Copy, Default)]
pub struct TouchdownState {
    in_swing: bool,
    last_swing_phase: f64,
    latched: bool,
    /// Stance contact carried into the swing until the load drops.
    carried: bool,
    confirmed: bool,
    stance_contact: bool,
    prev_fz_n: f64,
    prev_fz_valid: bool,
    rise: RiseWindow,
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
        // Window bookkeeping: a new swing or a new stance opens a fresh rise window.
        let (swing, phase) = match schedule {
            LegSchedule::Swing { phase } => (true, phase),
            LegSchedule::Stance { phase } => (false, phase),
        };
        let new_swing = swing && (!self.in_swing || phase < self.last_swing_phase);
        let new_stance = !swing && self.in_swing;
        let in_window = !swing || phase > params.swing_gate;
        if new_swing || new_stance || !in_window || fz_n.is_none() {
            self.rise = RiseWindow::default();
        }
        let rise_n = match fz_n {
            Some(fz) if in_window => self.rise.push(fz),
            _ => None,
        };
        let p_rise = match (rise_n, fz_n) {
            (Some(r), Some(fz))
                if params.load_rise_n.is_finite() && (swing || fz > params.stance_rise_floor_n) =>
            {
                erf_probability(r, params.load_rise_n, params.load_rise_sigma_n)
            }
            _ => 0.0,
        };
        let level = if swing && !params.swing_level_test {
            0.0
        } else {
            params.k_dt * p_dt + p_f
        };
        let score = level.max(p_rise);
        let fired = fz_n.is_some() && score > 0.5;
        let mut d = TouchdownDecision {
            force_probability: p_f,
            rate_probability: p_dt,
            rise_probability: p_rise,
            score,
            ..TouchdownDecision::default()
        };
        if swing {
            if new_swing {
                self.carried =
                    !self.in_swing && params.stance_requires_force && self.stance_contact;
                self.latched = false;
            }
            self.in_swing = true;
            self.last_swing_phase = phase;
            if phase > params.swing_gate && fired {
                self.latched = true;
            }
            if fz_n.is_none() || p_f < params.release_probability {
                self.carried = false;
            }
            d.contact = self.latched || self.carried;
            d.early_touchdown = self.latched;
            return d;
        }
        if self.in_swing {
            self.in_swing = false;
            self.confirmed = self.latched;
            self.stance_contact = self.latched;
            self.latched = false;
            self.carried = false;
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
            swing_level_test: true,
            load_rise_n: f64::INFINITY,
            load_rise_sigma_n: 1.0,
            stance_rise_floor_n: 0.0,
            stance_requires_force: false,
            release_probability: 0.05,
        }
    }

    /// The shipped flat-ground set.
    fn ordinary() -> TouchdownParams {
        TouchdownParams {
            force_mu_n: 12.0,
            force_sigma_n: 6.0,
            k_dt: 0.0,
            swing_gate: 0.7,
            swing_level_test: false,
            load_rise_n: 8.0,
            stance_requires_force: true,
            ..stairs_up()
        }
    }

    /// Feeds `fz` samples at one schedule; returns the decisions.
    fn feed(
        s: &mut TouchdownState,
        sched: LegSchedule,
        fz: &[Option<f64>],
        p: &TouchdownParams,
    ) -> Vec<TouchdownDecision> {
        fz.iter().map(|f| s.update(sched, *f, p, 0.002)).collect()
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
        // No level test in ordinary swing: a steady 50 N (swing-leg dynamics) is no touchdown.
        let d = s.update(LegSchedule::Swing { phase: 0.99 }, Some(50.0), &p, 0.002);
        assert!(!d.contact && !d.early_touchdown && d.score == 0.0, "{d:?}");
        // P_f(3 N) = Phi(-1.5) = 0.067: not yet.
        let d = s.update(LegSchedule::Stance { phase: 0.0 }, Some(3.0), &p, 0.002);
        assert!(!d.contact && d.late);
        let d = s.update(LegSchedule::Stance { phase: 0.05 }, Some(20.0), &p, 0.002);
        assert!(d.contact && !d.late);
        // P_f(6 N) = Phi(-1) = 0.159 >= 0.05: stays on (rise 6 - 3 = 3 N: P_rise ~ 0).
        let d = s.update(LegSchedule::Stance { phase: 0.9 }, Some(6.0), &p, 0.002);
        assert!(d.contact && d.rise_probability < 1e-6, "{d:?}");
        // P_f(0.5 N) = Phi(-1.917) = 0.028 < 0.05: released.
        let d = s.update(LegSchedule::Stance { phase: 0.95 }, Some(0.5), &p, 0.002);
        assert!(!d.contact);
    }

    #[test]
    fn landing_in_late_swing_is_found_from_the_load_rise() {
        let p = ordinary();
        let mut s = TouchdownState::default();
        let sw = LegSchedule::Swing { phase: 0.9 };
        // Rise vs the lowest sample up to two ticks ago: -, -, -3, +1, +6, +10 N.
        // P_rise(6) = Phi(-2) = 0.023, P_rise(10) = Phi(2) = 0.977.
        let fz = [-30.0, -32.0, -33.0, -31.0, -27.0, -23.0].map(Some);
        let d = feed(&mut s, sw, &fz, &p);
        assert!(d[..5].iter().all(|d| !d.contact), "{d:?}");
        assert!((d[4].rise_probability - 0.022_750_131_948_179).abs() < 1e-12);
        assert!((d[5].rise_probability - 0.977_249_868_051_821).abs() < 1e-12);
        assert!(d[5].contact && d[5].early_touchdown && !d[5].late);
        assert_eq!(d[5].score, d[5].rise_probability);
        // The latch holds for the swing even when the load falls again.
        let d = s.update(sw, Some(-40.0), &p, 0.002);
        assert!(d.contact && d.early_touchdown);
        // The stance that follows is confirmed from the first tick, at 5 N (P_f = 0.12: between
        // release and on, so the carried contact holds).
        let d = s.update(LegSchedule::Stance { phase: 0.0 }, Some(5.0), &p, 0.002);
        assert!(d.contact && !d.late && !d.early_touchdown, "{d:?}");
    }

    #[test]
    fn load_rise_needs_the_gate_and_ignores_a_one_tick_turn_around() {
        let p = ordinary();
        // Same landing before the gate (phase 0.6 < 0.7): the window is closed.
        let mut s = TouchdownState::default();
        let fz = [-30.0, -32.0, -33.0, -31.0, -27.0, -23.0].map(Some);
        let d = feed(&mut s, LegSchedule::Swing { phase: 0.6 }, &fz, &p);
        assert!(d.iter().all(|d| !d.contact && d.rise_probability == 0.0));
        // End of a swing command: new minimum -135 N, then -125 N for one tick. Against the
        // lowest sample up to two ticks ago (-126 N) that is +1 N, not +10 N.
        let mut s = TouchdownState::default();
        let fz = [-120.0, -126.0, -135.0, -125.0].map(Some);
        let d = feed(&mut s, LegSchedule::Swing { phase: 0.95 }, &fz, &p);
        assert!(!d[3].contact && d[3].rise_probability < 1e-9, "{:?}", d[3]);
    }

    #[test]
    fn late_foot_in_stance_needs_a_rise_and_a_net_push() {
        let p = ordinary();
        let mut s = TouchdownState::default();
        s.update(LegSchedule::Swing { phase: 0.99 }, Some(-30.0), &p, 0.002);
        // Stance window: rises -, -, +5, +20, +24, +28 N over the minimum; the floor is 0 N.
        let fz = [-20.0, -25.0, -15.0, -5.0, -1.0, 3.0].map(Some);
        let d = feed(&mut s, LegSchedule::Stance { phase: 0.05 }, &fz, &p);
        assert!(d[..5].iter().all(|d| !d.contact && d.late), "{d:?}");
        assert_eq!(d[3].rise_probability, 0.0, "-5 N is below the floor");
        assert!(d[5].contact && !d[5].late && d[5].rise_probability > 0.999_999);
        // 1 N: rise 26 N above a 0 N floor, still fired although P_f < release.
        let d = s.update(LegSchedule::Stance { phase: 0.1 }, Some(1.0), &p, 0.002);
        assert!(d.contact && d.force_probability < p.release_probability);
        // -1 N: below the floor, P_f = Phi(-2.167) = 0.015 < 0.05: released.
        let d = s.update(LegSchedule::Stance { phase: 0.15 }, Some(-1.0), &p, 0.002);
        assert!(
            !d.contact && !d.late,
            "once confirmed, not late again: {d:?}"
        );
    }

    #[test]
    fn contact_outlasts_the_scheduled_lift_off_until_the_load_drops() {
        let p = ordinary();
        let mut s = TouchdownState::default();
        let d = s.update(LegSchedule::Stance { phase: 0.99 }, Some(30.0), &p, 0.002);
        assert!(d.contact);
        // Swing starts, 5 N left: P_f = Phi(-1.167) = 0.122 >= 0.05, still in contact (not early).
        let d = s.update(LegSchedule::Swing { phase: 0.0 }, Some(5.0), &p, 0.002);
        assert!(d.contact && !d.early_touchdown, "{d:?}");
        // 1 N: P_f = 0.033 < 0.05, released, and it stays released for this swing.
        let d = s.update(LegSchedule::Swing { phase: 0.01 }, Some(1.0), &p, 0.002);
        assert!(!d.contact);
        let d = s.update(LegSchedule::Swing { phase: 0.02 }, Some(5.0), &p, 0.002);
        assert!(!d.contact);
        // Stair gaits keep the seed rule: contact ends with the schedule.
        let p = stairs_up();
        let mut s = TouchdownState::default();
        s.update(LegSchedule::Stance { phase: 0.99 }, Some(80.0), &p, 0.002);
        let d = s.update(LegSchedule::Swing { phase: 0.0 }, Some(80.0), &p, 0.002);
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

    #[test]
    fn invalid_force_restarts_the_rise_window() {
        let p = ordinary();
        let mut s = TouchdownState::default();
        let sw = LegSchedule::Swing { phase: 0.9 };
        // Without the gap, -20 N would be +13 N over -33 N and fire. After it the window starts
        // again: rises -, -, then -10 - (-20) = +10 N.
        let fz = [
            Some(-30.0),
            Some(-32.0),
            Some(-33.0),
            None,
            Some(-20.0),
            Some(-15.0),
            Some(-10.0),
        ];
        let d = feed(&mut s, sw, &fz, &p);
        assert!(d[..6].iter().all(|d| !d.contact), "{d:?}");
        assert!(d[6].contact && d[6].early_touchdown);
    }
}
