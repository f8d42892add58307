//! A short memory of where the feet landed (odometry frame), so a blind robot learns the flight
//! from its own feet: the hind legs take the height of the tread a front foot found near their
//! landing point, the front legs plan for the last rise they measured.

use nalgebra::Vector3;
use robot::{Leg, NUM_LEGS};

/// Footfalls kept per leg (a front foot takes ~2-3 steps per tread at 0.3 m/s).
const KEPT: usize = 6;
/// Step events kept (the expected rise is the largest of them).
const EVENTS: usize = 4;

/// One landing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footfall {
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
        self.falls[leg.index()]
            .iter()
            .flatten()
            .max_by_key(|f| f.seq)
            .copied()
    }

    /// Records a landing; returns the step event when its height differs from the leg's
    /// previous landing by more than `step_event_m`.
    pub fn record(&mut self, leg: Leg, p_world_m: Vector3<f64>, step_event_m: f64) -> Option<StepEvent> {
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

    /// Height of the newest front-leg footfall within `radius_m` (horizontally) of `p_world_m`:
    /// the tread a front foot found where a hind foot is about to land.
    pub fn front_tread_z_near(&self, p_world_m: &Vector3<f64>, radius_m: f64) -> Option<f64> {
        [Leg::FR, Leg::FL]
            .iter()
            .flat_map(|l| self.falls[l.index()].iter().flatten())
            .filter(|f| {
                let d = f.p_world_m - p_world_m;
                d.x.hypot(d.y) <= radius_m
            })
            .max_by_key(|f| f.seq)
            .map(|f| f.p_world_m.z)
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
    fn a_rise_between_two_landings_of_one_leg_is_a_step_event() {
        let mut m = FootfallMemory::new();
        assert_eq!(m.record(Leg::FR, Vector3::new(0.5, -0.1, 0.0), 0.035), None);
        assert_eq!(m.record(Leg::FR, Vector3::new(0.6, -0.1, 0.01), 0.035), None);
        let e = m.record(Leg::FR, Vector3::new(0.85, -0.1, 0.13), 0.035).unwrap();
        assert_eq!(e.leg, Leg::FR);
        assert!((e.dz_m - 0.12).abs() < 1e-12);
        // Another leg's first landing is no event (nothing to compare with).
        assert_eq!(m.record(Leg::FL, Vector3::new(0.85, 0.1, 0.13), 0.035), None);
        assert!((m.expected_step_m(0.1) - 0.12).abs() < 1e-12);
        let down = m.record(Leg::FR, Vector3::new(1.0, -0.1, 0.02), 0.035).unwrap();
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
        let z = m.front_tread_z_near(&Vector3::new(0.93, -0.12, 0.0), 0.08);
        assert_eq!(z, Some(0.12));
        // Hind footfalls are not treads found ahead.
        m.record(Leg::RR, Vector3::new(0.5, -0.1, 0.0), 0.035);
        assert_eq!(m.front_tread_z_near(&Vector3::new(0.5, -0.1, 0.0), 0.08), None);
        // A newer front footfall at the same place wins.
        m.record(Leg::FR, Vector3::new(0.91, -0.1, 0.125), 0.035);
        let z = m.front_tread_z_near(&Vector3::new(0.93, -0.12, 0.0), 0.08);
        assert_eq!(z, Some(0.125));
    }

    #[test]
    fn old_footfalls_are_forgotten_after_the_ring_wraps() {
        let mut m = FootfallMemory::new();
        m.record(Leg::FL, Vector3::new(0.0, 0.1, 0.0), 0.035);
        for k in 1..=KEPT {
            m.record(Leg::FL, Vector3::new(k as f64, 0.1, 0.0), 0.035);
        }
        assert_eq!(m.front_tread_z_near(&Vector3::new(0.0, 0.1, 0.0), 0.05), None);
        assert_eq!(m.latest(Leg::FL).unwrap().p_world_m.x, KEPT as f64);
    }
}
