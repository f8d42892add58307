//! Waiting for a late foot: the trot does not lift a diagonal while a foot of the other has
//! not found its tread yet.
//!
//! On 0.12 m stairs most climbs that fell did so the same way: a front foot's stance began
//! above its tread (it kept reaching down, out of the support set), the schedule lifted the
//! other diagonal two segments later all the same, and the trunk, left on one hind foot and a
//! reaching front one for 0.2-0.3 s, tipped back past 0.6 rad. The schedule is a clock; a
//! blind robot on stairs needs it to wait for the touchdown it is counting on.
//!
//! At a segment boundary where a leg would lift off while another stance leg is still
//! reaching (its stance began without contact and it has not landed), the gait repeats the
//! segment it is leaving instead of starting the next one, when every leg is in stance there
//! (no swing is replayed: only stance phases step back by one segment), at most
//! `max_segments` times in a row. Whole segments keep the MPC's 30 ms grid: requests stay on
//! segment boundaries and the solution's contact schedule stays that of the running gait.
//!
//! Measured (docs/STAIRS.md): [3, 3] gave 7/20 at 0.12 m against 7/20 without, and the runs
//! that fell fell at the same times with no wait triggered, so the premise above is not what
//! fails those climbs; `planner.toml` ships `[0, 0]` (off).

use serde::Deserialize;

use crate::gait::GaitTable;
use crate::params::PlannerParamsValidateError;
use robot::NUM_LEGS;

/// How long the gait may wait for a late foot.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaitParams {
    /// Segments repeated in a row at most, [up, down] (0: never wait).
    pub max_segments: [u32; 2],
}

impl WaitParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        if self.max_segments.iter().all(|n| *n <= 10) {
            Ok(())
        } else {
            Err(PlannerParamsValidateError {
                field: "stairs.wait.max_segments",
                reason: "must be <= 10 (0.3 s of 30 ms segments)",
            })
        }
    }
}

/// The consecutive repeats so far (pure state: no clock).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TouchdownWait {
    repeats: u32,
    /// Segments repeated since start.
    pub total: u64,
}

impl TouchdownWait {
    /// At the boundary where segment `next` of `table` would begin: true when the segment
    /// before it should run again instead. `pending[leg]`: that leg's stance began without
    /// contact and it has not landed yet.
    pub fn repeat(
        &mut self,
        table: &GaitTable,
        next: u32,
        pending: [bool; NUM_LEGS],
        max_segments: u32,
    ) -> bool {
        let prev = (next + table.segments - 1) % table.segments;
        let all_stance_before = (0..NUM_LEGS).all(|l| table.stance_in_segment(l, prev));
        let lifts = (0..NUM_LEGS).any(|l| !table.stance_in_segment(l, next));
        // The late foot stays in stance through the next segment (it is not the one lifting).
        let waiting_on = (0..NUM_LEGS).any(|l| pending[l] && table.stance_in_segment(l, next));
        let wait = all_stance_before && lifts && waiting_on && self.repeats < max_segments;
        if wait {
            self.repeats += 1;
            self.total += 1;
        } else {
            self.repeats = 0;
        }
        wait
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitFamily;

    /// The up gait: 20 segments, FR+RL stance 0..12, FL+RR stance 10..22 (= 10..20, 0..2).
    fn up() -> GaitTable {
        GaitTable {
            segments: 20,
            offsets: [0, 10, 10, 0],
            durations: [12, 12, 12, 12],
            family: GaitFamily::Up,
        }
    }

    const FL: usize = 1;
    const FR: usize = 0;

    #[test]
    fn a_late_front_foot_holds_the_other_diagonal_on_the_ground() {
        let mut w = TouchdownWait::default();
        let mut late = [false; NUM_LEGS];
        late[FL] = true; // FL's stance began at segment 10 without contact
        // Segment 12 would lift FR and RL: segment 11 (all four in stance) runs again.
        assert!(w.repeat(&up(), 12, late, 3));
        assert!(w.repeat(&up(), 12, late, 3));
        assert!(w.repeat(&up(), 12, late, 3));
        assert!(
            !w.repeat(&up(), 12, late, 3),
            "at most max_segments in a row"
        );
        assert_eq!(w.total, 3);
        // The count restarts once the gait went on.
        assert!(w.repeat(&up(), 12, late, 3));
    }

    #[test]
    fn no_wait_without_a_late_foot_or_where_nothing_lifts() {
        let mut w = TouchdownWait::default();
        assert!(!w.repeat(&up(), 12, [false; NUM_LEGS], 3), "nobody late");
        let mut late = [false; NUM_LEGS];
        late[FL] = true;
        assert!(!w.repeat(&up(), 11, late, 3), "segment 11 lifts nobody");
        assert!(!w.repeat(&up(), 12, late, 0), "waiting off");
        // A late FR (its stance ends at 12 anyway) is no reason to hold FR itself down; and
        // segment 13's predecessor has two legs in swing: never replayed.
        let mut late_fr = [false; NUM_LEGS];
        late_fr[FR] = true;
        assert!(!w.repeat(&up(), 12, late_fr, 3));
        assert!(!w.repeat(&up(), 13, late, 3));
        assert_eq!(w.total, 0);
    }

    #[test]
    fn the_limit_is_validated() {
        assert!(
            WaitParams {
                max_segments: [3, 2]
            }
            .validate()
            .is_ok()
        );
        assert!(
            WaitParams {
                max_segments: [11, 0]
            }
            .validate()
            .is_err()
        );
    }
}
