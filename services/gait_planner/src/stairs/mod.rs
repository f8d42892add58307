//! The blind stair gait (SPEC 2): what the force controller adds in the stair modes.
//!
//! - [`footfall`]: where the feet landed; the hind legs land on the treads the front legs found,
//!   the front legs plan for the last rise measured.
//! - [`decision`]: up, down or flat from the footfalls (the `stairs` operator mode).
//! - [`t_swing`]: the T-shaped swing going up; going down, the Bezier swing that reaches the
//!   expected landing at 60 % and keeps descending by `depth` ([`crate::swing`]).
//! - [`edges`]: the stair edges the footfalls bound; [`heading`]: the trunk turned toward the
//!   flight's axis; [`wait`]: no lift-off while a stance foot still reaches for its tread.
//! - [`lane`]: the trunk kept on the line it was steered along (odometry), against drift.
//! - [`lost_ground`]: a stance foot with no ground under it (slid off a nose, or a false
//!   touchdown) reaches down again.
//! - [`StairsState`]: per-leg swing plans, the blocked-swing reflex and the late-touchdown
//!   reach, used by `force_control` only in the stair modes (the walk mode never calls it).

pub mod decision;
pub mod edges;
pub mod footfall;
pub mod heading;
pub mod lane;
pub mod lost_ground;
pub mod t_swing;
pub mod wait;

use nalgebra::Vector3;
use robot::{Leg, NUM_LEGS};
use serde::Deserialize;

use crate::gait::GaitFamily;
use crate::params::PlannerParamsValidateError;
use crate::swing::{SwingSample, SwingTrajectory};
use decision::StairDecision;
use edges::{EdgeParams, StairEdges};
use footfall::FootfallMemory;
use heading::HeadingParams;
use lane::{Lane, LaneParams};
use lost_ground::{GroundWatch, LostGroundParams};
use t_swing::TSwing;
use wait::{TouchdownWait, WaitParams};

/// The up set's swing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpSetParams {
    /// Apex above the higher of lift-off and the expected landing.
    pub clearance_m: f64,
    /// Swing phase of the apex.
    pub apex_phase: f64,
    /// Swing phases between which the foot moves horizontally (it rises first).
    pub across_from: f64,
    pub across_to: f64,
    /// [behind, past]: a landing this near before a known riser, or on its nose, moves
    /// forward to `past` beyond the edge, onto the upper tread (`StairEdges::clear_up`;
    /// [0, 0]: landings stay where the foothold puts them).
    pub riser_clear_m: [f64; 2],
}

/// The down set's swing: a little up (over the nose it steps off), across while still above
/// the tread it leaves, then straight down past the expected tread by `depth_m` (CyberDog's
/// down swing reaches the landing at 60 % and pushes on by depth; done as a Bezier, its foot
/// was still moving forward at ~1 m/s when it met a tread and the latched foot slid 1.5-3.6 cm
/// in simulation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DownSetParams {
    /// Apex above lift-off.
    pub clearance_m: f64,
    /// The descent ends this far below the expected landing (the tread is searched for).
    pub depth_m: f64,
    /// Swing phase of the apex.
    pub apex_phase: f64,
    /// Swing phases between which the foot moves horizontally.
    pub across_from: f64,
    pub across_to: f64,
}

/// A stance begun without contact: the foot keeps reaching down (out of the support set).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachParams {
    /// Ticks of stance without contact before the reach begins (the touchdown detector's
    /// latency: until then the leg counts as support, as in the ordinary trot).
    pub grace_ticks: u32,
    pub speed_m_s: f64,
    /// Deepest reach below the stance-start position.
    pub max_depth_m: f64,
}

/// The blocked-swing reflex.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockedParams {
    /// Ground force against the swing direction above this: blocked.
    pub frontal_force_n: f64,
    /// Or: the foot behind its target along the swing direction by more than this while it
    /// advances slower than `stalled_speed_m_s` (a fast swing lags its target by centimetres
    /// while moving; a blocked foot stops).
    pub tracking_error_m: f64,
    pub stalled_speed_m_s: f64,
    /// Only before this swing phase (later the foot is landing anyway).
    pub until_phase: f64,
    /// The re-planned swing starts this far back from where the foot was stopped.
    pub backoff_m: f64,
    /// Reflexes per swing at most.
    pub max_per_swing: u32,
}

/// `[stairs]` of the planner config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StairsParams {
    /// A landing this much above or below the same leg's previous one is a step.
    pub step_event_m: f64,
    /// Travel with no step after which the flat set returns.
    pub flat_after_m: f64,
    /// After a climb, the first this much of flat is walked with the down set (the landing;
    /// `decision`), 0: the flat set at once.
    pub landing_set_m: f64,
    /// Rise planned for before one was measured.
    pub default_rise_m: f64,
    /// Largest rise the gait plans for (caps the apex).
    pub max_rise_m: f64,
    /// A hind foot lands on a front footfall's tread within this horizontal distance.
    pub tread_match_m: f64,
    /// No apex closer than this below the leg's hip: the knee folds to 2.53 rad at most, so
    /// the foot cannot come nearer than ~0.10 m to the hip (thigh 0.12, shank 0.174); planned
    /// nearer, the knee saturates, the swing lags and the force estimate reads the leg's own
    /// torques as a 50-300 N contact (measured in simulation).
    pub min_hip_to_apex_m: f64,
    /// On the up and down sets ([up, down]) the trunk takes this fraction of the flight's
    /// roll and pitch (the plane fitted over the footfalls, `slope_footfalls` newest spanning
    /// `slope_min_span_m`; the support plane's until then), and stands `body_height_m` [up,
    /// down] above its feet.
    pub attitude_scale: [f64; 2],
    pub slope_footfalls: usize,
    pub slope_min_span_m: f64,
    pub body_height_m: [f64; 2],
    /// On the up and down sets the commanded speed is scaled by this ([up, down]).
    pub speed_scale: [f64; 2],
    pub up: UpSetParams,
    pub down: DownSetParams,
    pub reach: ReachParams,
    pub blocked: BlockedParams,
    pub edges: EdgeParams,
    pub heading: HeadingParams,
    pub wait: WaitParams,
    pub lost_ground: LostGroundParams,
    pub lane: LaneParams,
}

fn bad(field: &'static str, reason: &'static str) -> PlannerParamsValidateError {
    PlannerParamsValidateError { field, reason }
}

fn check(
    ok: bool,
    field: &'static str,
    reason: &'static str,
) -> Result<(), PlannerParamsValidateError> {
    if ok { Ok(()) } else { Err(bad(field, reason)) }
}

fn pos(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn nonneg(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

const POSITIVE: &str = "must be finite and > 0";
const NON_NEGATIVE: &str = "must be finite and >= 0";

/// A stair swing's phases: apex inside the swing, the horizontal move a sub-interval of it.
fn check_shape(
    (apex, from, to): (f64, f64, f64),
    (apex_field, across_field): (&'static str, &'static str),
) -> Result<(), PlannerParamsValidateError> {
    check(0.0 < apex && apex < 1.0, apex_field, "must be in (0, 1)")?;
    check(
        0.0 <= from && from < to && to <= 1.0,
        across_field,
        "must satisfy 0 <= across_from < across_to <= 1",
    )
}

impl StairsParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        const P: &str = POSITIVE;
        check(pos(self.step_event_m), "stairs.step_event_m", P)?;
        check(pos(self.flat_after_m), "stairs.flat_after_m", P)?;
        check(
            nonneg(self.landing_set_m),
            "stairs.landing_set_m",
            NON_NEGATIVE,
        )?;
        check(pos(self.default_rise_m), "stairs.default_rise_m", P)?;
        check(
            pos(self.max_rise_m) && self.max_rise_m >= self.default_rise_m,
            "stairs.max_rise_m",
            "must be >= default_rise_m",
        )?;
        check(pos(self.tread_match_m), "stairs.tread_match_m", P)?;
        check(pos(self.min_hip_to_apex_m), "stairs.min_hip_to_apex_m", P)?;
        check(
            self.attitude_scale.iter().all(|a| (0.0..=1.0).contains(a)),
            "stairs.attitude_scale",
            "must be in [0, 1]",
        )?;
        check(
            self.body_height_m.iter().all(|h| pos(*h)),
            "stairs.body_height_m",
            P,
        )?;
        check(
            (3..=24).contains(&self.slope_footfalls),
            "stairs.slope_footfalls",
            "must be in 3..=24 (the memory keeps 6 per leg)",
        )?;
        check(pos(self.slope_min_span_m), "stairs.slope_min_span_m", P)?;
        check(
            self.speed_scale.iter().all(|k| *k > 0.0 && *k <= 1.0),
            "stairs.speed_scale",
            "must be in (0, 1]",
        )?;
        let u = &self.up;
        check(pos(u.clearance_m), "stairs.up.clearance_m", P)?;
        check(
            u.riser_clear_m.iter().all(|d| (0.0..=0.1).contains(d)),
            "stairs.up.riser_clear_m",
            "must be in [0, 0.1] m",
        )?;
        check_shape(
            (u.apex_phase, u.across_from, u.across_to),
            ("stairs.up.apex_phase", "stairs.up.across_from"),
        )?;
        let d = &self.down;
        check(pos(d.clearance_m), "stairs.down.clearance_m", P)?;
        check(pos(d.depth_m), "stairs.down.depth_m", P)?;
        check_shape(
            (d.apex_phase, d.across_from, d.across_to),
            ("stairs.down.apex_phase", "stairs.down.across_from"),
        )?;
        check(pos(self.reach.speed_m_s), "stairs.reach.speed_m_s", P)?;
        check(pos(self.reach.max_depth_m), "stairs.reach.max_depth_m", P)?;
        let b = &self.blocked;
        check(pos(b.frontal_force_n), "stairs.blocked.frontal_force_n", P)?;
        check(
            pos(b.tracking_error_m),
            "stairs.blocked.tracking_error_m",
            P,
        )?;
        check(
            pos(b.stalled_speed_m_s),
            "stairs.blocked.stalled_speed_m_s",
            P,
        )?;
        check(
            b.until_phase > 0.0 && b.until_phase < 1.0,
            "stairs.blocked.until_phase",
            "must be in (0, 1)",
        )?;
        check(
            nonneg(b.backoff_m),
            "stairs.blocked.backoff_m",
            NON_NEGATIVE,
        )?;
        self.edges.validate()?;
        self.heading.validate()?;
        self.wait.validate()?;
        self.lost_ground.validate()?;
        self.lane.validate()
    }
}

/// A swing trajectory of either shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SwingShape {
    Bezier(SwingTrajectory),
    T(TSwing),
}

impl SwingShape {
    /// Where the swing ends.
    pub fn landing_world_m(&self) -> Vector3<f64> {
        match self {
            SwingShape::Bezier(b) => b.landing_world_m,
            SwingShape::T(t) => t.landing_world_m,
        }
    }

    pub fn sample(&self, phase: f64) -> SwingSample {
        match self {
            SwingShape::Bezier(b) => b.sample(phase),
            SwingShape::T(t) => t.sample(phase),
        }
    }
}

/// What one leg's swing is doing in the stair gait.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct StairLeg {
    /// Re-planned by the reflex: from this swing phase on, this T (its phase 0 = that phase).
    replan: Option<(f64, TSwing)>,
    reflexes: u32,
    /// A stance begun without contact: from here, reaching from this tick on.
    reach_from: Option<(Vector3<f64>, u64)>,
    ground: GroundWatch,
    /// The reach is one of a foot that lost its ground: its landing replaces the last one.
    regrounding: bool,
}

/// What a stance leg's reach does this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReachNow {
    No,
    /// Stance begun without contact, within the grace ticks: still a support leg.
    Waiting,
    /// The first reaching tick: target position and velocity (world).
    Began(Vector3<f64>, Vector3<f64>),
    Reaching(Vector3<f64>, Vector3<f64>),
    /// Over this tick: the foot found the ground (`landed`, a landing to record) or reached
    /// as deep as allowed (then it is a stance leg wherever it is).
    Ended {
        landed: bool,
    },
}

impl ReachNow {
    /// Out of the support set.
    pub fn reaching(&self) -> bool {
        matches!(self, ReachNow::Began(..) | ReachNow::Reaching(..))
    }

    /// Foot target and its velocity while reaching.
    pub fn target(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match *self {
            ReachNow::Began(p, v) | ReachNow::Reaching(p, v) => Some((p, v)),
            _ => None,
        }
    }
}

/// Stair-gait state of one force-control session.
#[derive(Debug, Clone)]
pub(crate) struct StairsState {
    pub memory: FootfallMemory,
    pub decision: StairDecision,
    pub edges: StairEdges,
    pub wait: TouchdownWait,
    pub lane: Lane,
    legs: [StairLeg; NUM_LEGS],
    last_body_xy_m: Option<[f64; 2]>,
}

impl StairsState {
    pub fn new() -> Self {
        Self {
            memory: FootfallMemory::new(),
            decision: StairDecision::new(),
            edges: StairEdges::none(),
            wait: TouchdownWait::default(),
            lane: Lane::default(),
            legs: [StairLeg::default(); NUM_LEGS],
            last_body_xy_m: None,
        }
    }

    /// The trunk's horizontal travel since the last tick feeds the flat decision.
    pub fn on_body(&mut self, p: &StairsParams, body_world_m: &Vector3<f64>) {
        let xy = [body_world_m.x, body_world_m.y];
        if let Some(prev) = self.last_body_xy_m {
            let d = (xy[0] - prev[0]).hypot(xy[1] - prev[1]);
            self.decision.on_travel(d, p.flat_after_m, p.landing_set_m);
        }
        self.last_body_xy_m = Some(xy);
    }

    /// A foot landed (a stance begun in contact, latched or not, or a reach ended) at
    /// `p_world_m` (odometry); the edges are refitted along `heading_xy`.
    pub fn on_landing(
        &mut self,
        p: &StairsParams,
        leg: Leg,
        p_world_m: Vector3<f64>,
        heading_xy: [f64; 2],
        foot_radius_m: f64,
    ) {
        let l = &mut self.legs[leg.index()];
        l.ground.landed(p_world_m.z);
        if std::mem::take(&mut l.regrounding) {
            self.memory.replace_latest(leg, p_world_m);
        } else if let Some(e) = self.memory.record(leg, p_world_m, p.step_event_m) {
            self.decision.on_step(&e);
        }
        self.edges = StairEdges::fit(
            &p.edges,
            &self.memory,
            heading_xy,
            p.step_event_m,
            foot_radius_m,
        );
    }

    /// A new swing begins: forget the last one's reflexes.
    pub fn on_swing_start(&mut self, leg: Leg) {
        let l = &mut self.legs[leg.index()];
        l.replan = None;
        l.reflexes = 0;
        l.reach_from = None;
        l.ground.reset();
        l.regrounding = false;
    }

    /// A tick of a stance that began with a landing (`lost_ground`): true when the foot was
    /// found with no ground under it this tick and now reaches down from `foot_world_m`, out of
    /// the support set.
    pub fn watch_ground(
        &mut self,
        p: &StairsParams,
        leg: Leg,
        contact: Option<bool>,
        foot_world_m: Vector3<f64>,
        tick: u64,
    ) -> bool {
        let l = &mut self.legs[leg.index()];
        if l.reach_from.is_some() || !l.ground.step(&p.lost_ground, contact, foot_world_m.z) {
            return false;
        }
        l.reach_from = Some((foot_world_m, tick));
        l.regrounding = true;
        true
    }

    /// The swing to fly for `family`. `ordinary` is the walk mode's swing (lift-off, foothold,
    /// duration): flown as it is on the flat set, its ends and duration used by the stair
    /// sets, which land at the foothold's horizontal position; no stair apex above
    /// `apex_cap_z_m` (world: the hip's height less `min_hip_to_apex_m`).
    pub fn plan_swing(
        &self,
        p: &StairsParams,
        family: GaitFamily,
        leg: Leg,
        ordinary: &SwingTrajectory,
        apex_cap_z_m: f64,
    ) -> SwingShape {
        let liftoff_world_m = ordinary.start_world_m;
        let foothold_world_m = ordinary.landing_world_m;
        let swing_s = ordinary.duration_s;
        let rise = self
            .memory
            .expected_step_m(p.default_rise_m)
            .min(p.max_rise_m);
        // A hind foot lands where the front foot of its side stood, when one stood near its
        // foothold: a place proven to carry the leg, on a tread and not on a nose (planned
        // blind, hind feet landed on noses, slid off and pitched the trunk past 0.6 rad).
        // The tread height comes from that footfall, else from the newest front footfall
        // near the foothold.
        let (followed, tread) = if leg.is_front() {
            (None, None)
        } else {
            let m = &self.memory;
            let followed = m.footfall_near(leg.front_of_side(), &foothold_world_m, p.tread_match_m);
            let tread =
                followed.or_else(|| m.front_footfall_near(&foothold_world_m, p.tread_match_m));
            (followed, tread)
        };
        let landing_xy = followed.map_or([foothold_world_m.x, foothold_world_m.y], |f| {
            [f.p_world_m.x, f.p_world_m.y]
        });
        let tread_z = tread
            .and_then(|f| self.memory.height_above_last(leg, &f))
            .map(|dz| liftoff_world_m.z + dz);
        let at = |z: f64| Vector3::new(landing_xy[0], landing_xy[1], z);
        match family {
            GaitFamily::Ordinary => SwingShape::Bezier(*ordinary),
            GaitFamily::Up => {
                // Aim low (the same tread): a higher tread is met on the way down and latched.
                let mut landing = at(tread_z.unwrap_or(liftoff_world_m.z));
                let mut expected_z = tread_z.unwrap_or(liftoff_world_m.z + rise);
                // Not at a riser's foot nor on a nose the feet found: onto the upper tread.
                let [behind, past] = p.up.riser_clear_m;
                if let Some(([x, y], z_up)) =
                    self.edges.clear_up([landing.x, landing.y], behind, past)
                {
                    landing = Vector3::new(x, y, z_up);
                    expected_z = z_up;
                }
                SwingShape::T(TSwing {
                    start_world_m: liftoff_world_m,
                    landing_world_m: landing,
                    apex_z_m: (liftoff_world_m.z.max(expected_z) + p.up.clearance_m)
                        .min(apex_cap_z_m),
                    apex_phase: p.up.apex_phase,
                    across_from: p.up.across_from,
                    across_to: p.up.across_to,
                    duration_s: swing_s,
                })
            }
            GaitFamily::Down => SwingShape::T(TSwing {
                start_world_m: liftoff_world_m,
                landing_world_m: at(tread_z.unwrap_or(liftoff_world_m.z - rise) - p.down.depth_m),
                apex_z_m: (liftoff_world_m.z + p.down.clearance_m).min(apex_cap_z_m),
                apex_phase: p.down.apex_phase,
                across_from: p.down.across_from,
                across_to: p.down.across_to,
                duration_s: swing_s,
            }),
        }
    }

    /// The swing target at `phase`: the plan, or the reflex's re-plan once there is one.
    pub fn sample(&self, leg: Leg, plan: &SwingShape, phase: f64) -> SwingSample {
        match self.legs[leg.index()].replan {
            Some((from, t)) if phase >= from => t.sample((phase - from) / (1.0 - from)),
            _ => plan.sample(phase),
        }
    }

    /// The blocked-swing reflex: the foot is pushed back (ground force against the swing
    /// direction) or lags its target along it without advancing, early in the swing. Re-plans the rest of the
    /// swing as a T from a little behind the foot, over the highest rise planned for, to the
    /// same landing. Returns true when it fired.
    #[allow(clippy::too_many_arguments)]
    pub fn check_blocked(
        &mut self,
        p: &StairsParams,
        leg: Leg,
        phase: f64,
        swing_s: f64,
        target: &SwingSample,
        foot_world_m: &Vector3<f64>,
        foot_v_world_m_s: &Vector3<f64>,
        force_world_n: Option<Vector3<f64>>,
        liftoff_world_m: &Vector3<f64>,
        landing_world_m: &Vector3<f64>,
        apex_cap_z_m: f64,
    ) -> bool {
        let b = &p.blocked;
        let l = &mut self.legs[leg.index()];
        if phase >= b.until_phase || l.reflexes >= b.max_per_swing {
            return false;
        }
        let dir = Vector3::new(
            landing_world_m.x - liftoff_world_m.x,
            landing_world_m.y - liftoff_world_m.y,
            0.0,
        );
        let Some(dir) = dir.try_normalize(1e-3) else {
            return false;
        };
        let pushed_back_n = force_world_n.map_or(0.0, |f| -f.dot(&dir));
        let lag_m = (target.p_world_m - foot_world_m).dot(&dir);
        let stalled =
            lag_m > b.tracking_error_m && foot_v_world_m_s.dot(&dir) < b.stalled_speed_m_s;
        if pushed_back_n <= b.frontal_force_n && !stalled {
            return false;
        }
        let start = foot_world_m - dir * b.backoff_m;
        let apex_z = liftoff_world_m.z.max(landing_world_m.z) + p.max_rise_m + p.up.clearance_m;
        l.reflexes += 1;
        l.replan = Some((
            phase,
            TSwing {
                start_world_m: start,
                landing_world_m: *landing_world_m,
                apex_z_m: apex_z
                    .max(foot_world_m.z + p.up.clearance_m)
                    .min(apex_cap_z_m),
                apex_phase: p.up.apex_phase,
                across_from: p.up.across_from,
                across_to: p.up.across_to,
                duration_s: (1.0 - phase) * swing_s,
            },
        ));
        self.decision.on_blocked_swing();
        true
    }

    /// A stance begun without contact: reach down from where the foot is, after the grace.
    pub fn start_reach(
        &mut self,
        p: &StairsParams,
        leg: Leg,
        foot_world_m: Vector3<f64>,
        tick: u64,
    ) {
        self.legs[leg.index()].reach_from =
            Some((foot_world_m, tick + u64::from(p.reach.grace_ticks)));
    }

    /// Whether `leg`'s stance began without contact and it has not landed (nor given up).
    pub fn reach_pending(&self, leg: Leg) -> bool {
        self.legs[leg.index()].reach_from.is_some()
    }

    /// The reach of a stance leg this tick.
    pub fn reach_now(
        &mut self,
        p: &StairsParams,
        leg: Leg,
        tick: u64,
        tick_s: f64,
        contact: bool,
    ) -> ReachNow {
        let l = &mut self.legs[leg.index()];
        let Some((from, t0)) = l.reach_from else {
            return ReachNow::No;
        };
        if contact {
            l.reach_from = None;
            return ReachNow::Ended { landed: true };
        }
        if tick < t0 {
            return ReachNow::Waiting;
        }
        let depth = (tick - t0) as f64 * tick_s * p.reach.speed_m_s;
        if depth > p.reach.max_depth_m {
            l.reach_from = None;
            return ReachNow::Ended { landed: false };
        }
        let target = from - Vector3::new(0.0, 0.0, depth);
        let v = Vector3::new(0.0, 0.0, -p.reach.speed_m_s);
        if tick == t0 {
            ReachNow::Began(target, v)
        } else {
            ReachNow::Reaching(target, v)
        }
    }
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
