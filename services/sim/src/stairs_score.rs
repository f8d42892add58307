//! Judging a run on a stair flight from ground truth: which steps were crossed, whether the exit
//! was reached, the speed over the flight, and the truth part of the success verdict.
//!
//! Definitions (one place, so `stairdog sim` and `stairdog bench-stairs` read the same):
//! - A step (an edge of the flight: a riser going up, a drop going down) is **crossed** once every
//!   one of the four feet has stood (truth contact) on ground beyond it: foot-sphere centre past
//!   the edge, and going down past it by [`DOWN_EDGE_CLEAR_M`] so a foot resting on the nose of
//!   the upper tread does not count. The robot does not have to stay there (a later fall is judged
//!   by `fell`). `steps_up` / `steps_down` count the crossed edges of each flight.
//! - The **exit** is reached when the trunk origin is [`EXIT_CLEAR_M`] past the last edge (about
//!   the whole robot on the exit floor: the top landing without `--down`, the floor after the
//!   descent with it), within the flight's width.
//! - The **flight speed** is the trunk's mean forward (world +x) speed from the first tick any foot
//!   stood beyond the first riser to the tick the exit was reached; null if it never was.

use crate::{GroundTruth, StairGeometry};

/// Going down, a foot must be this far past the drop's edge to stand on the lower tread (the
/// foot sphere's radius is 0.02 m, plus a little).
pub const DOWN_EDGE_CLEAR_M: f64 = 0.025;
/// The trunk origin this far past the last edge: on the exit floor.
pub const EXIT_CLEAR_M: f64 = 0.3;
/// |roll| or |pitch| above this at any time from the stand-up on: not a success (issue 13).
pub const STAIRS_TILT_LIMIT_RAD: f64 = 0.6;

/// Step-crossing bookkeeping over a run.
#[derive(Debug, Clone)]
pub struct StairsScore {
    geom: StairGeometry,
    /// Per edge: which feet have stood beyond it.
    up_feet: Vec<[bool; 4]>,
    down_feet: Vec<[bool; 4]>,
    /// (sim time, trunk x) when a foot first stood beyond the first riser.
    flight_start: Option<(f64, f64)>,
    /// (sim time, trunk x) when the exit was first reached.
    exit: Option<(f64, f64)>,
}

impl StairsScore {
    pub fn new(geom: StairGeometry) -> StairsScore {
        StairsScore {
            up_feet: vec![[false; 4]; geom.up_edge_x_m.len()],
            down_feet: vec![[false; 4]; geom.down_edge_x_m.len()],
            geom,
            flight_start: None,
            exit: None,
        }
    }

    pub fn geometry(&self) -> &StairGeometry {
        &self.geom
    }

    /// Takes one tick of truth at sim time `t_s`.
    pub fn record(&mut self, t_s: f64, truth: &GroundTruth) {
        let trunk_x = truth.base_pos_world_m[0];
        for leg in 0..4 {
            if !truth.foot_contact[leg] {
                continue;
            }
            let [x, y, _] = truth.foot_pos_world_m[leg];
            if y.abs() > self.geom.half_width_m {
                continue;
            }
            for (edge, feet) in self.geom.up_edge_x_m.iter().zip(&mut self.up_feet) {
                feet[leg] |= x > *edge;
            }
            for (edge, feet) in self.geom.down_edge_x_m.iter().zip(&mut self.down_feet) {
                feet[leg] |= x > edge + DOWN_EDGE_CLEAR_M;
            }
            if self.flight_start.is_none() && self.up_feet.first().is_some_and(|f| f[leg]) {
                self.flight_start = Some((t_s, trunk_x));
            }
        }
        let on_flight = truth.base_pos_world_m[1].abs() <= self.geom.half_width_m;
        if self.exit.is_none() && on_flight && trunk_x > self.geom.exit_edge_x_m + EXIT_CLEAR_M {
            self.exit = Some((t_s, trunk_x));
        }
    }

    fn crossed(feet: &[[bool; 4]]) -> u32 {
        feet.iter().filter(|f| f.iter().all(|&b| b)).count() as u32
    }

    /// Up risers crossed by all four feet.
    pub fn steps_up(&self) -> u32 {
        Self::crossed(&self.up_feet)
    }

    /// Down edges crossed by all four feet (0 for a flight without descent).
    pub fn steps_down(&self) -> u32 {
        Self::crossed(&self.down_feet)
    }

    /// Every edge of the flight up crossed (the climb done).
    pub fn climbed_all_up(&self) -> bool {
        self.steps_up() as usize == self.up_feet.len()
    }

    /// Every edge of the flight crossed.
    pub fn all_steps_crossed(&self) -> bool {
        self.steps_up() as usize == self.up_feet.len()
            && self.steps_down() as usize == self.down_feet.len()
    }

    pub fn reached_exit_at_s(&self) -> Option<f64> {
        self.exit.map(|(t, _)| t)
    }

    /// Mean forward speed from the first foot on the first tread to the exit (None: no exit).
    pub fn mean_speed_flight_m_s(&self) -> Option<f64> {
        let ((t0, x0), (t1, x1)) = (self.flight_start?, self.exit?);
        (t1 > t0).then(|| (x1 - x0) / (t1 - t0))
    }
}

/// The ground-truth figures a stairs verdict reads (the safety stops come from the driver:
/// `stairdog sim` combines them, `orchestrator/src/simcmd.rs` `stairs_success`).
#[derive(Debug, Clone, Copy)]
pub struct TruthVerdictInput {
    pub all_steps_crossed: bool,
    /// Every edge up crossed before the first fall ([`StairsScore::climbed_all_up`]).
    pub climbed_all_up: bool,
    pub reached_exit: bool,
    pub fell: bool,
    /// None: the robot never stood.
    pub trunk_contacts: Option<u64>,
    pub max_abs_roll_rad: Option<f64>,
    pub max_abs_pitch_rad: Option<f64>,
}

/// Why ground truth fails a stairs run: the first rule of [`stairs_failure`] it breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StairsFailure {
    /// No stand-up: no tilt or contact data, nothing crossed.
    NeverStood,
    /// Fell before the last edge up was crossed.
    FellOnClimb,
    /// Fell after the climb: on the top landing, the descent or the exit floor.
    FellAfterClimb,
    /// The trunk touched the world without a fall being counted.
    TrunkContact,
    /// Stayed up and crossed, but |roll| or |pitch| went past [`STAIRS_TILT_LIMIT_RAD`].
    TiltOverLimit,
    /// Stayed up within the tilt limit but did not cross every edge or reach the exit in time.
    NotAcross,
}

impl StairsFailure {
    /// Every reason, in the order of the rules.
    pub const ALL: [StairsFailure; 6] = [
        StairsFailure::NeverStood,
        StairsFailure::FellOnClimb,
        StairsFailure::FellAfterClimb,
        StairsFailure::TrunkContact,
        StairsFailure::TiltOverLimit,
        StairsFailure::NotAcross,
    ];

    /// Position in [`StairsFailure::ALL`] (an exhaustive match: a new reason must be placed).
    pub fn rule_index(self) -> usize {
        match self {
            StairsFailure::NeverStood => 0,
            StairsFailure::FellOnClimb => 1,
            StairsFailure::FellAfterClimb => 2,
            StairsFailure::TrunkContact => 3,
            StairsFailure::TiltOverLimit => 4,
            StairsFailure::NotAcross => 5,
        }
    }
}

/// The verdict of ground truth: None is a success (every step crossed, exit reached, no fall, no
/// trunk contact, tilt within [`STAIRS_TILT_LIMIT_RAD`]), else the first rule broken in the
/// order of [`StairsFailure`]. A robot that never stood has no tilt or contact data and fails.
pub fn stairs_failure(v: &TruthVerdictInput) -> Option<StairsFailure> {
    let tilt_ok = |a: Option<f64>| a.is_some_and(|a| a <= STAIRS_TILT_LIMIT_RAD);
    if v.trunk_contacts.is_none() {
        Some(StairsFailure::NeverStood)
    } else if v.fell && !v.climbed_all_up {
        Some(StairsFailure::FellOnClimb)
    } else if v.fell {
        Some(StairsFailure::FellAfterClimb)
    } else if v.trunk_contacts != Some(0) {
        Some(StairsFailure::TrunkContact)
    } else if !(tilt_ok(v.max_abs_roll_rad) && tilt_ok(v.max_abs_pitch_rad)) {
        Some(StairsFailure::TiltOverLimit)
    } else if !(v.all_steps_crossed && v.reached_exit) {
        Some(StairsFailure::NotAcross)
    } else {
        None
    }
}

/// Success as far as ground truth can tell: no [`stairs_failure`].
pub fn truth_success(v: &TruthVerdictInput) -> bool {
    stairs_failure(v).is_none()
}

#[cfg(test)]
#[path = "stairs_score_tests.rs"]
mod tests;
