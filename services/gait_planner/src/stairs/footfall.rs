//! A short memory of where the feet landed, so a blind robot learns the flight from its own
//! feet: the hind legs take the height of the tread a front foot found near their landing
//! point, the front legs plan for the last rise they measured.
//!
//! Heights are chained from foot to foot, not read from the odometry z: a landing's height is
//! the stored height of each foot on the ground plus the landing's height above that foot now
//! (leg kinematics and the IMU's attitude at one instant), averaged. The odometry's z drifted
//! 0.2 m over one 5-step flight in simulation and its error between two landings of one leg
//! (0.6 s apart) was +-0.03 m, as large as the steps to be told apart; the chain has no drift
//! while the feet on the ground do not slip. Horizontal positions are the odometry's.

use nalgebra::Vector3;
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

    /// The chained height of a point whose odometry z is `z_m`, from the feet on the ground
    /// now (`grounded[j]`, at `feet_world_m[j]`) that have a landing stored; `None` without one.
    pub fn chained_z(
        &self,
        z_m: f64,
        feet_world_m: &[Vector3<f64>; NUM_LEGS],
        grounded: &[bool; NUM_LEGS],
    ) -> Option<f64> {
        let (mut sum, mut n) = (0.0, 0.0);
        for leg in Leg::ALL {
            let j = leg.index();
            if let (true, Some(f)) = (grounded[j], self.latest(leg)) {
                sum += f.p_world_m.z + (z_m - feet_world_m[j].z);
                n += 1.0;
            }
        }
        (n > 0.0).then(|| sum / n)
    }

    /// Records a landing of `leg` at `p_world_m` (odometry), its height chained from the other
    /// feet on the ground (the odometry z when none has a landing stored yet); returns the step
    /// event when it differs from the leg's previous landing by more than `step_event_m`.
    pub fn record(
        &mut self,
        leg: Leg,
        p_world_m: Vector3<f64>,
        feet_world_m: &[Vector3<f64>; NUM_LEGS],
        grounded: &[bool; NUM_LEGS],
        step_event_m: f64,
    ) -> Option<StepEvent> {
        let mut others = *grounded;
        others[leg.index()] = false;
        let z = self
            .chained_z(p_world_m.z, feet_world_m, &others)
            .unwrap_or(p_world_m.z);
        let p_world_m = Vector3::new(p_world_m.x, p_world_m.y, z);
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

    /// How far above `leg`'s last landing the tread is that the newest front-leg footfall within
    /// `radius_m` (horizontally) of `p_world_m` found: where a hind foot is about to land.
    pub fn front_tread_dz_near(
        &self,
        leg: Leg,
        p_world_m: &Vector3<f64>,
        radius_m: f64,
    ) -> Option<f64> {
        let from = self.latest(leg)?.p_world_m.z;
        self.front_tread_z_near(p_world_m, radius_m)
            .map(|z| z - from)
    }

    /// Chained height of the newest front-leg footfall within `radius_m` of `p_world_m`.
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

    const NONE: [bool; NUM_LEGS] = [false; NUM_LEGS];
    const NONE_FEET: [Vector3<f64>; NUM_LEGS] = [Vector3::new(0.0, 0.0, 0.0); NUM_LEGS];

    #[test]
    fn heights_chain_from_the_feet_on_the_ground_not_from_the_drifting_odometry() {
        let mut m = FootfallMemory::new();
        // Four feet land on the floor; the odometry says z = 0.
        let mut feet = [
            Vector3::new(0.2, -0.1, 0.0),
            Vector3::new(0.2, 0.1, 0.0),
            Vector3::new(-0.2, -0.1, 0.0),
            Vector3::new(-0.2, 0.1, 0.0),
        ];
        for l in Leg::ALL {
            m.record(l, feet[l.index()], &feet, &NONE, 0.04);
        }
        // The odometry drifts up 0.05 m; FR lands 0.08 above the other feet (on a step).
        for f in &mut feet {
            f.z += 0.05;
        }
        let landing = Vector3::new(0.4, -0.1, 0.13);
        let grounded = [false, true, true, true];
        let e = m.record(Leg::FR, landing, &feet, &grounded, 0.04).unwrap();
        assert!((e.dz_m - 0.08).abs() < 1e-12, "{e:?}");
        assert!((m.latest(Leg::FR).unwrap().p_world_m.z - 0.08).abs() < 1e-12);
        // A hind foot about to land there is 0.08 below that tread.
        let dz = m.front_tread_dz_near(Leg::RR, &Vector3::new(0.41, -0.1, 0.0), 0.05);
        assert!((dz.unwrap() - 0.08).abs() < 1e-12);
    }

    #[test]
    fn a_rise_between_two_landings_of_one_leg_is_a_step_event() {
        let mut m = FootfallMemory::new();
        assert_eq!(
            m.record(
                Leg::FR,
                Vector3::new(0.5, -0.1, 0.0),
                &NONE_FEET,
                &NONE,
                0.035
            ),
            None
        );
        assert_eq!(
            m.record(
                Leg::FR,
                Vector3::new(0.6, -0.1, 0.01),
                &NONE_FEET,
                &NONE,
                0.035
            ),
            None
        );
        let e = m
            .record(
                Leg::FR,
                Vector3::new(0.85, -0.1, 0.13),
                &NONE_FEET,
                &NONE,
                0.035,
            )
            .unwrap();
        assert_eq!(e.leg, Leg::FR);
        assert!((e.dz_m - 0.12).abs() < 1e-12);
        // Another leg's first landing is no event (nothing to compare with).
        assert_eq!(
            m.record(
                Leg::FL,
                Vector3::new(0.85, 0.1, 0.13),
                &NONE_FEET,
                &NONE,
                0.035
            ),
            None
        );
        assert!((m.expected_step_m(0.1) - 0.12).abs() < 1e-12);
        let down = m
            .record(
                Leg::FR,
                Vector3::new(1.0, -0.1, 0.02),
                &NONE_FEET,
                &NONE,
                0.035,
            )
            .unwrap();
        assert!(down.dz_m < 0.0);
        assert!((m.expected_step_m(0.1) - 0.12).abs() < 1e-12);
    }

    #[test]
    fn a_hind_foot_finds_the_newest_front_footfall_near_its_landing() {
        let mut m = FootfallMemory::new();
        assert_eq!(m.expected_step_m(0.1), 0.1);
        m.record(
            Leg::FR,
            Vector3::new(0.9, -0.1, 0.12),
            &NONE_FEET,
            &NONE,
            0.035,
        );
        m.record(
            Leg::FL,
            Vector3::new(1.2, 0.1, 0.24),
            &NONE_FEET,
            &NONE,
            0.035,
        );
        // A hind landing near the FR footfall takes its tread height.
        let z = m.front_tread_z_near(&Vector3::new(0.93, -0.12, 0.0), 0.08);
        assert_eq!(z, Some(0.12));
        // Hind footfalls are not treads found ahead.
        m.record(
            Leg::RR,
            Vector3::new(0.5, -0.1, 0.0),
            &NONE_FEET,
            &NONE,
            0.035,
        );
        assert_eq!(
            m.front_tread_z_near(&Vector3::new(0.5, -0.1, 0.0), 0.08),
            None
        );
        // A newer front footfall at the same place wins.
        m.record(
            Leg::FR,
            Vector3::new(0.91, -0.1, 0.125),
            &NONE_FEET,
            &NONE,
            0.035,
        );
        let z = m.front_tread_z_near(&Vector3::new(0.93, -0.12, 0.0), 0.08);
        assert_eq!(z, Some(0.125));
    }

    #[test]
    fn old_footfalls_are_forgotten_after_the_ring_wraps() {
        let mut m = FootfallMemory::new();
        m.record(
            Leg::FL,
            Vector3::new(0.0, 0.1, 0.0),
            &NONE_FEET,
            &NONE,
            0.035,
        );
        for k in 1..=KEPT {
            m.record(
                Leg::FL,
                Vector3::new(k as f64, 0.1, 0.0),
                &NONE_FEET,
                &NONE,
                0.035,
            );
        }
        assert_eq!(
            m.front_tread_z_near(&Vector3::new(0.0, 0.1, 0.0), 0.05),
            None
        );
        assert_eq!(m.latest(Leg::FL).unwrap().p_world_m.x, KEPT as f64);
    }
}
