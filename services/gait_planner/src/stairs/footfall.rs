//! A short memory of where the feet landed, so a blind robot learns the flight from its own
//! feet: the hind legs take the height of the tread a front foot found near their landing
//! point, the front legs plan for the last rise they measured, and the trunk pitches with the
//! plane fitted through the footfalls.
//!
//! Positions are the odometry's (the estimator's trunk pose plus leg kinematics). Measured in
//! simulation on six 0.12 m steps: the odometry's height error moved by +-0.07 m over the whole
//! climb and +-0.03 m between two landings of a leg. Heights chained from foot to foot (each
//! landing from the stored heights of the feet still standing) were tried first and drifted
//! +0.3 m over the same climb: a foot latched at its first touch sank or slid off a nose after
//! it was recorded, and every landing chained from it read high, enough to see "up" steps on
//! the way down. A single landing can still read 0.03 m off, so the decision asks two front
//! steps before it reverses (decision.rs).

use nalgebra::{Matrix3, Vector2, Vector3};
use robot::{Leg, NUM_LEGS};

/// Footfalls kept per leg (a front foot takes ~2-3 steps per tread at 0.3 m/s).
const KEPT: usize = 6;
/// Step events kept (the expected rise is the largest of them).
const EVENTS: usize = 4;

/// One landing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footfall {
    /// Odometry x, y; z is the chained height.
    pub p_world_m: Vector3<f64>,
    /// Order of recording (larger = newer).
    pub seq: u64,
}

/// A footfall that differs in height from the previous one of the same leg by more than the
/// step threshold: the foot went up or down a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEvent {
    pub leg: Leg,
    /// Signed height change (> 0 up).
    pub dz_m: f64,
}

/// The flight's plane through the newest footfalls: slopes along and to the left of a heading,
/// and how far the footfalls span along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPlane {
    pub along: f64,
    pub across: f64,
    pub span_m: f64,
}

/// Ring buffers of footfalls per leg plus the recent step heights.
#[derive(Debug, Clone)]
pub struct FootfallMemory {
    falls: [[Option<Footfall>; KEPT]; NUM_LEGS],
    next: [usize; NUM_LEGS],
    seq: u64,
    events_abs_dz_m: [f64; EVENTS],
    next_event: usize,
}

impl Default for FootfallMemory {
    fn default() -> Self {
        Self::new()
    }
}

impl FootfallMemory {
    pub fn new() -> Self {
        Self {
            falls: [[None; KEPT]; NUM_LEGS],
            next: [0; NUM_LEGS],
            seq: 0,
            events_abs_dz_m: [0.0; EVENTS],
            next_event: 0,
        }
    }

    /// The newest footfall of `leg`.
    pub fn latest(&self, leg: Leg) -> Option<Footfall> {
        self.newest_slot(leg.index())
            .and_then(|k| self.falls[leg.index()][k])
    }

    /// The ring slot of leg `i`'s newest footfall.
    fn newest_slot(&self, i: usize) -> Option<usize> {
        (0..KEPT)
            .filter_map(|k| self.falls[i][k].map(|f| (k, f.seq)))
            .max_by_key(|&(_, seq)| seq)
            .map(|(k, _)| k)
    }

    /// Records a landing of `leg` at `p_world_m` (odometry); returns the step event when it
    /// differs in height from the leg's previous landing by more than `step_event_m`.
    pub fn record(
        &mut self,
        leg: Leg,
        p_world_m: Vector3<f64>,
        step_event_m: f64,
    ) -> Option<StepEvent> {
        let prev = self.latest(leg);
        let i = leg.index();
        self.seq += 1;
        self.falls[i][self.next[i]] = Some(Footfall {
            p_world_m,
            seq: self.seq,
        });
        self.next[i] = (self.next[i] + 1) % KEPT;
        let dz_m = p_world_m.z - prev?.p_world_m.z;
        if dz_m.abs() <= step_event_m {
            return None;
        }
        self.events_abs_dz_m[self.next_event] = dz_m.abs();
        self.next_event = (self.next_event + 1) % EVENTS;
        Some(StepEvent { leg, dz_m })
    }

    /// `leg`'s newest footfall was not a place to stand (the foot slipped from it): it now
    /// stands at `p_world_m`, which is no step (records it when the leg has no footfall yet).
    pub fn replace_latest(&mut self, leg: Leg, p_world_m: Vector3<f64>) {
        let i = leg.index();
        let newest = self.newest_slot(i);
        self.seq += 1;
        let slot = newest.unwrap_or(self.next[i]);
        if newest.is_none() {
            self.next[i] = (self.next[i] + 1) % KEPT;
        }
        self.falls[i][slot] = Some(Footfall {
            p_world_m,
            seq: self.seq,
        });
    }

    /// Every footfall kept, in no particular order.
    pub fn all(&self) -> impl Iterator<Item = &Footfall> + '_ {
        self.falls.iter().flatten().flatten()
    }

    /// How far the footfall `f` is above `leg`'s last landing (a tread as seen from a leg).
    pub fn height_above_last(&self, leg: Leg, f: &Footfall) -> Option<f64> {
        Some(f.p_world_m.z - self.latest(leg)?.p_world_m.z)
    }

    /// The newest footfall of `leg` within `radius_m` (horizontally) of `p_world_m`.
    pub fn footfall_near(
        &self,
        leg: Leg,
        p_world_m: &Vector3<f64>,
        radius_m: f64,
    ) -> Option<Footfall> {
        self.falls[leg.index()]
            .iter()
            .flatten()
            .filter(|f| {
                let d = f.p_world_m - p_world_m;
                d.x.hypot(d.y) <= radius_m
            })
            .max_by_key(|f| f.seq)
            .copied()
    }

    /// The newest front-leg footfall within `radius_m` of `p_world_m`: the tread a front foot
    /// found where a hind foot is about to land.
    pub fn front_footfall_near(&self, p_world_m: &Vector3<f64>, radius_m: f64) -> Option<Footfall> {
        [Leg::FR, Leg::FL]
            .iter()
            .filter_map(|l| self.footfall_near(*l, p_world_m, radius_m))
            .max_by_key(|f| f.seq)
    }

    /// The flight's plane as the feet found it: the least-squares plane z = a + b s + c l
    /// through the newest `newest` footfalls (every leg), s their distance along `heading_xy`
    /// (a unit vector) and l to its left; returns `(b, c)`, the slopes along and across the
    /// heading. `None` while the footfalls span less than `min_span_m` along the heading.
    ///
    /// Why not the support plane: on a flight the stance feet straddle one tread or two (the
    /// hips are 0.33 m apart, a run is 0.25-0.30 m), so the plane through them jumped between
    /// ~0.35 and ~0.65 rad of pitch on 0.12 / 0.26 m stairs (inclination 0.43 rad), and rolled
    /// by up to 0.5 rad when the diagonal feet of a trot stood on different treads; the trunk
    /// followed both past 0.6 rad. A fit over two strides of footfalls sees the flight.
    pub fn flight_slopes(
        &self,
        heading_xy: [f64; 2],
        newest: usize,
        min_span_m: f64,
    ) -> Option<(f64, f64)> {
        self.flight_plane(heading_xy, newest)
            .filter(|f| f.span_m >= min_span_m)
            .map(|f| (f.along, f.across))
    }

    /// The fit of [`Self::flight_slopes`] with the footfalls' span along the heading, so that
    /// one fit serves several span thresholds (the trunk's attitude and its heading).
    pub fn flight_plane(&self, heading_xy: [f64; 2], newest: usize) -> Option<FlightPlane> {
        let mut all = [None::<Footfall>; KEPT * NUM_LEGS];
        for (slot, f) in all.iter_mut().zip(self.falls.iter().flatten()) {
            *slot = *f;
        }
        // Newest first; empty slots last.
        all.sort_unstable_by_key(|f| std::cmp::Reverse(f.map_or(0, |f| f.seq)));
        let (h, l) = (
            Vector2::new(heading_xy[0], heading_xy[1]),
            Vector2::new(-heading_xy[1], heading_xy[0]),
        );
        let (mut ata, mut atz) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        let (mut s_min, mut s_max) = (f64::MAX, f64::MIN);
        for f in all.iter().take(newest).flatten() {
            let xy = Vector2::new(f.p_world_m.x, f.p_world_m.y);
            let row = Vector3::new(1.0, h.dot(&xy), l.dot(&xy));
            ata += row * row.transpose();
            atz += row * f.p_world_m.z;
            s_min = s_min.min(row.y);
            s_max = s_max.max(row.y);
        }
        // Feet on one line (too few, or all on one side): no plane.
        let x = ata.cholesky()?.solve(&atz);
        (x.iter().all(|v| v.is_finite())).then_some(FlightPlane {
            along: x.y,
            across: x.z,
            span_m: s_max - s_min,
        })
    }

    /// The largest step height measured recently, `default_m` before any.
    pub fn expected_step_m(&self, default_m: f64) -> f64 {
        let seen = self.events_abs_dz_m.iter().copied().fold(0.0, f64::max);
        if seen > 0.0 { seen } else { default_m }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slipped_footfall_is_replaced_where_the_foot_now_stands() {
        let mut m = FootfallMemory::new();
        m.record(Leg::FR, Vector3::new(0.8, -0.1, 0.13), 0.04);
        m.record(Leg::RR, Vector3::new(0.5, -0.1, 0.01), 0.04);
        // RR followed FR onto the nose, then slid 0.12 m down and back.
        m.record(Leg::RR, Vector3::new(0.8, -0.1, 0.13), 0.04);
        m.replace_latest(Leg::RR, Vector3::new(0.76, -0.1, 0.01));
        let rr = m.latest(Leg::RR).unwrap();
        assert_eq!(rr.p_world_m, Vector3::new(0.76, -0.1, 0.01));
        // The nose is no longer RR's footfall, and its older one is kept.
        assert_eq!(
            m.footfall_near(Leg::RR, &Vector3::new(0.8, -0.1, 0.0), 0.02),
            None
        );
        assert_eq!(m.all().count(), 3);
        // Its next landing on the upper tread is a step from where it stood.
        let e = m
            .record(Leg::RR, Vector3::new(0.9, -0.1, 0.13), 0.04)
            .unwrap();
        assert!((e.dz_m - 0.12).abs() < 1e-12);
        // A leg with no footfall yet gets one.
        m.replace_latest(Leg::FL, Vector3::new(0.7, 0.1, 0.0));
        assert_eq!(m.latest(Leg::FL).unwrap().p_world_m.x, 0.7);
    }

    #[test]
    fn a_hind_foot_about_to_land_finds_the_height_of_the_tread_a_front_foot_found() {
        let mut m = FootfallMemory::new();
        for (l, x, y) in [
            (Leg::FR, 0.2, -0.1),
            (Leg::FL, 0.2, 0.1),
            (Leg::RR, -0.2, -0.1),
            (Leg::RL, -0.2, 0.1),
        ] {
            assert_eq!(m.record(l, Vector3::new(x, y, 0.01), 0.04), None);
        }
        // FR lands 0.08 above its last landing (on a step).
        let e = m
            .record(Leg::FR, Vector3::new(0.4, -0.1, 0.09), 0.04)
            .unwrap();
        assert!((e.dz_m - 0.08).abs() < 1e-12, "{e:?}");
        // A hind foot about to land there is 0.08 below that tread.
        let tread = m.front_footfall_near(&Vector3::new(0.41, -0.1, 0.0), 0.05);
        let dz = m.height_above_last(Leg::RR, &tread.unwrap());
        assert!((dz.unwrap() - 0.08).abs() < 1e-12);
    }

    #[test]
    fn a_rise_between_two_landings_of_one_leg_is_a_step_event() {
        let mut m = FootfallMemory::new();
        assert_eq!(m.record(Leg::FR, Vector3::new(0.5, -0.1, 0.0), 0.035), None);
        assert_eq!(
            m.record(Leg::FR, Vector3::new(0.6, -0.1, 0.01), 0.035),
            None
        );
        let e = m
            .record(Leg::FR, Vector3::new(0.85, -0.1, 0.13), 0.035)
            .unwrap();
        assert_eq!(e.leg, Leg::FR);
        assert!((e.dz_m - 0.12).abs() < 1e-12);
        // Another leg's first landing is no event (nothing to compare with).
        assert_eq!(
            m.record(Leg::FL, Vector3::new(0.85, 0.1, 0.13), 0.035),
            None
        );
        assert!((m.expected_step_m(0.1) - 0.12).abs() < 1e-12);
        let down = m
            .record(Leg::FR, Vector3::new(1.0, -0.1, 0.02), 0.035)
            .unwrap();
        assert!(down.dz_m < 0.0);
        assert!((m.expected_step_m(0.1) - 0.12).abs() < 1e-12);
    }

    #[test]
    fn a_hind_foot_finds_the_newest_front_footfall_near_its_landing() {
        let mut m = FootfallMemory::new();
        assert_eq!(m.expected_step_m(0.1), 0.1);
        m.record(Leg::FR, Vector3::new(0.9, -0.1, 0.12), 0.035);
        m.record(Leg::FL, Vector3::new(1.2, 0.1, 0.24), 0.035);
        // A hind landing near the FR footfall takes its tread height.
        let z = m
            .front_footfall_near(&Vector3::new(0.93, -0.12, 0.0), 0.08)
            .map(|f| f.p_world_m.z);
        assert_eq!(z, Some(0.12));
        // Hind footfalls are not treads found ahead.
        m.record(Leg::RR, Vector3::new(0.5, -0.1, 0.0), 0.035);
        assert_eq!(
            m.front_footfall_near(&Vector3::new(0.5, -0.1, 0.0), 0.08)
                .map(|f| f.p_world_m.z),
            None
        );
        // A newer front footfall at the same place wins.
        m.record(Leg::FR, Vector3::new(0.91, -0.1, 0.125), 0.035);
        let z = m
            .front_footfall_near(&Vector3::new(0.93, -0.12, 0.0), 0.08)
            .map(|f| f.p_world_m.z);
        assert_eq!(z, Some(0.125));
    }

    #[test]
    fn the_flight_plane_is_fitted_over_the_footfalls_not_the_feet_standing_now() {
        let mut m = FootfallMemory::new();
        assert_eq!(m.flight_slopes([1.0, 0.0], 12, 0.3), None);
        // Stairs of rise 0.12 / run 0.26 m (0.43 rad), level across: a trot's feet land on
        // treads at many x, the left and right feet on different treads.
        let tread_z = |x: f64| (x / 0.26).floor() * 0.12;
        let mut x = 0.05;
        for k in 0..16 {
            let leg = Leg::ALL[k % 4];
            let y = if leg.index().is_multiple_of(2) {
                -0.1
            } else {
                0.1
            };
            let xf = x + if k % 2 == 0 { 0.0 } else { 0.13 };
            m.record(leg, Vector3::new(xf, y, tread_z(xf)), 0.04);
            x += 0.09;
        }
        let (b, c) = m.flight_slopes([1.0, 0.0], 12, 0.3).unwrap();
        assert!(
            (b.atan() - (0.12f64 / 0.26).atan()).abs() < 0.08,
            "{}",
            b.atan()
        );
        assert!(c.abs() < 0.15, "a level flight read a cross slope {c}");
        // Walking the other way the flight goes down.
        let (b, _) = m.flight_slopes([-1.0, 0.0], 12, 0.3).unwrap();
        assert!(b < -0.3, "{b}");
        // Along the treads the footfalls span too little: no estimate.
        assert_eq!(m.flight_slopes([0.0, 1.0], 12, 0.3), None);
    }

    #[test]
    fn old_footfalls_are_forgotten_after_the_ring_wraps() {
        let mut m = FootfallMemory::new();
        m.record(Leg::FL, Vector3::new(0.0, 0.1, 0.0), 0.035);
        for k in 1..=KEPT {
            m.record(Leg::FL, Vector3::new(k as f64, 0.1, 0.0), 0.035);
        }
        assert_eq!(
            m.front_footfall_near(&Vector3::new(0.0, 0.1, 0.0), 0.05)
                .map(|f| f.p_world_m.z),
            None
        );
        assert_eq!(m.latest(Leg::FL).unwrap().p_world_m.x, KEPT as f64);
    }
}
