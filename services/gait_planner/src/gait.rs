//! Offset/duration gait tables over MPC segments (MIT Cheetah style) and the per-leg phase they
//! imply. One segment = one MPC step, so the contact schedule of the horizon is read straight
//! from the table.

use robot::NUM_LEGS;
use serde::Deserialize;

use crate::params::PlannerParamsValidateError;

/// Which gait is running. `u8` values are the wire encoding.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitId {
    /// All four feet in stance.
    Stand = 0,
    /// 0.3 s trot (CyberDog: duty 0.5).
    Trot = 1,
    /// 0.6 s trot (CyberDog: duty 0.6).
    SlowTrot = 2,
    /// The stair gait going up (family up).
    StairsUp = 3,
    /// The stair gait going down (family down).
    StairsDown = 4,
}

impl TryFrom<u8> for GaitId {
    type Error = u8;
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(GaitId::Stand),
            1 => Ok(GaitId::Trot),
            2 => Ok(GaitId::SlowTrot),
            3 => Ok(GaitId::StairsUp),
            4 => Ok(GaitId::StairsDown),
            other => Err(other),
        }
    }
}

/// Parameter family of a gait: selects the contact gate (and, later, the stair parameters).
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GaitFamily {
    /// Flat ground.
    Ordinary = 0,
    /// Going up stairs.
    Up = 1,
    /// Going down stairs.
    Down = 2,
}

impl GaitFamily {
    /// Index into per-family parameter arrays.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl TryFrom<u8> for GaitFamily {
    type Error = u8;
    fn try_from(v: u8) -> Result<Self, u8> {
        match v {
            0 => Ok(GaitFamily::Ordinary),
            1 => Ok(GaitFamily::Up),
            2 => Ok(GaitFamily::Down),
            other => Err(other),
        }
    }
}

/// One gait: a cycle of `segments` MPC segments; leg i is in stance for `durations[i]`
/// segments starting at segment `offsets[i]` (wrapping), in swing for the rest.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitTable {
    /// Segments per cycle.
    pub segments: u32,
    /// Stance start per leg (FR, FL, RR, RL), in segments.
    pub offsets: [u32; NUM_LEGS],
    /// Stance length per leg, in segments (= segments: always stance).
    pub durations: [u32; NUM_LEGS],
    /// Parameter family.
    pub family: GaitFamily,
}

/// Where a leg is in its cycle at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegPhase {
    /// Scheduled stance (true) or swing (false).
    pub stance: bool,
    /// Progress through the current stance or swing, in [0, 1).
    pub phase: f64,
    /// Length of this leg's stance in the cycle.
    pub stance_s: f64,
    /// Length of this leg's swing in the cycle (0 for always-stance legs).
    pub swing_s: f64,
    /// Time left in the current stance or swing.
    pub remaining_s: f64,
}

impl GaitTable {
    /// Checks the table is well formed and can be entered at its segment 0.
    pub fn validate(&self, field: &'static str) -> Result<(), PlannerParamsValidateError> {
        let bad = |reason| Err(PlannerParamsValidateError { field, reason });
        if self.segments == 0 {
            return bad("segments must be >= 1");
        }
        for leg in 0..NUM_LEGS {
            if self.offsets[leg] >= self.segments {
                return bad("offsets must be < segments");
            }
            if self.durations[leg] == 0 || self.durations[leg] > self.segments {
                return bad("durations must be in 1..=segments");
            }
        }
        if !self.is_safe_boundary(0) {
            return bad("a leg is mid-swing at segment 0: the gait cannot be entered safely");
        }
        Ok(())
    }

    /// True when every leg is in stance over the whole cycle.
    pub fn is_full_stance(&self) -> bool {
        self.durations.iter().all(|d| *d == self.segments)
    }

    /// Segment position of `segment` relative to the leg's stance start, in 0..segments.
    fn rel_segment(&self, leg: usize, segment: u32) -> u32 {
        (segment % self.segments + self.segments - self.offsets[leg]) % self.segments
    }

    /// Scheduled stance of `leg` during segment `segment` (wraps).
    pub fn stance_in_segment(&self, leg: usize, segment: u32) -> bool {
        self.rel_segment(leg, segment) < self.durations[leg]
    }

    /// A segment boundary is safe for a gait switch when no leg is strictly inside a swing
    /// there (lift-off and touchdown instants are fine: the foot is on the ground).
    pub fn is_safe_boundary(&self, segment: u32) -> bool {
        (0..NUM_LEGS).all(|leg| {
            let rel = self.rel_segment(leg, segment);
            // rel < durations: stance; == durations: swing starts now; 0: swing just ended.
            rel <= self.durations[leg]
        })
    }

    /// Phase of `leg` after `ticks_in_cycle` ticks (< segments * ticks_per_segment).
    pub fn leg_phase(
        &self,
        leg: usize,
        ticks_in_cycle: u64,
        ticks_per_segment: u32,
        tick_s: f64,
    ) -> LegPhase {
        let seg_ticks = u64::from(ticks_per_segment);
        let cycle_ticks = u64::from(self.segments) * seg_ticks;
        let start = u64::from(self.offsets[leg]) * seg_ticks;
        let rel = (ticks_in_cycle % cycle_ticks + cycle_ticks - start) % cycle_ticks;
        let stance_ticks = u64::from(self.durations[leg]) * seg_ticks;
        let swing_ticks = cycle_ticks - stance_ticks;
        let stance_s = stance_ticks as f64 * tick_s;
        let swing_s = swing_ticks as f64 * tick_s;
        if rel < stance_ticks {
            LegPhase {
                stance: true,
                phase: rel as f64 / stance_ticks as f64,
                stance_s,
                swing_s,
                remaining_s: (stance_ticks - rel) as f64 * tick_s,
            }
        } else {
            let in_swing = rel - stance_ticks;
            LegPhase {
                stance: false,
                phase: in_swing as f64 / swing_ticks as f64,
                stance_s,
                swing_s,
                remaining_s: (swing_ticks - in_swing) as f64 * tick_s,
            }
        }
    }

    /// Duty factor of `leg`.
    pub fn duty(&self, leg: usize) -> f64 {
        f64::from(self.durations[leg]) / f64::from(self.segments)
    }

    /// Cycle length in ticks.
    pub fn cycle_ticks(&self, ticks_per_segment: u32) -> u64 {
        u64::from(self.segments) * u64::from(ticks_per_segment)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trot() -> GaitTable {
        GaitTable {
            segments: 10,
            offsets: [0, 5, 5, 0],
            durations: [5, 5, 5, 5],
            family: GaitFamily::Ordinary,
        }
    }

    #[test]
    fn trot_pairs_are_diagonal_and_opposite() {
        let g = trot();
        for tick in 0..g.cycle_ticks(15) {
            let p: Vec<LegPhase> = (0..4).map(|l| g.leg_phase(l, tick, 15, 0.002)).collect();
            // FR (0) with RL (3), FL (1) with RR (2).
            assert_eq!(p[0].stance, p[3].stance, "tick {tick}");
            assert_eq!(p[1].stance, p[2].stance, "tick {tick}");
            assert_ne!(p[0].stance, p[1].stance, "tick {tick}");
            for lp in &p {
                assert!((0.0..1.0).contains(&lp.phase));
            }
        }
    }

    #[test]
    fn duty_factor_matches_table_by_counting_ticks() {
        let slow = GaitTable {
            segments: 20,
            offsets: [0, 10, 10, 0],
            durations: [12, 12, 12, 12],
            family: GaitFamily::Ordinary,
        };
        for g in [trot(), slow] {
            let cycle = g.cycle_ticks(15);
            for leg in 0..4 {
                let stance = (0..cycle)
                    .filter(|t| g.leg_phase(leg, *t, 15, 0.002).stance)
                    .count();
                let measured = stance as f64 / cycle as f64;
                assert!((measured - g.duty(leg)).abs() < 1e-12);
            }
        }
        // Cycle lengths from the SPEC: 0.3 s and 0.6 s with 30 ms segments.
        assert!((trot().cycle_ticks(15) as f64 * 0.002 - 0.3).abs() < 1e-12);
    }

    #[test]
    fn phase_is_continuous_within_stance_and_swing() {
        let g = trot();
        let mut prev = g.leg_phase(1, 0, 15, 0.002);
        for tick in 1..g.cycle_ticks(15) {
            let p = g.leg_phase(1, tick, 15, 0.002);
            if p.stance == prev.stance {
                assert!(p.phase > prev.phase);
                assert!((p.remaining_s - (prev.remaining_s - 0.002)).abs() < 1e-12);
            } else {
                assert!(p.phase == 0.0 && prev.phase > 0.9);
            }
            prev = p;
        }
    }

    #[test]
    fn safe_boundaries_of_trot_are_half_cycles() {
        let g = trot();
        let safe: Vec<u32> = (0..10).filter(|s| g.is_safe_boundary(*s)).collect();
        assert_eq!(safe, vec![0, 5]);
        assert!(g.validate("t").is_ok());
        let bad = GaitTable {
            offsets: [3, 8, 8, 3],
            ..trot()
        };
        assert!(bad.validate("t").is_err());
    }

    #[test]
    fn segment_schedule_matches_tick_phase() {
        let g = trot();
        for seg in 0..20u32 {
            for leg in 0..4 {
                let tick = u64::from(seg % 10) * 15 + 7;
                assert_eq!(
                    g.stance_in_segment(leg, seg),
                    g.leg_phase(leg, tick, 15, 0.002).stance
                );
            }
        }
    }
}
