//! `stairdog validate-estimation`: runs lockstep trot scenarios (flat, 10 deg slope up and down,
//! and a 3-step 0.08 m flight up and down in the blind `stairs` mode) with the simulator recording the estimators' output per tick (`estimates.csv`) next to ground
//! truth (`truth.csv`), joins the two on `tick` and scores the estimates against the targets.
//!
//! Tick alignment: truth row `k` is the state the sim published as sensor tick `k`, and the
//! estimates row `k` holds the messages stamped `k` (computed from that sensor tick), so the two
//! are compared on the same tick with no shift.
//!
//! Conventions (all from ground truth, never from a controller):
//! - a foot is *loaded* when its vertical contact force exceeds [`LOADED_N`] (the sim's own
//!   contact bit uses 1 N, too sensitive for a touchdown reference); it *touches* anything at all
//!   when the force exceeds [`PHYSICAL_CONTACT_N`] (that same 1 N);
//! - the true support plane is the least-squares plane through the four feet's last loaded
//!   positions (SPEC 2.2), moved from the foot-sphere centres down to the ground by the foot
//!   radius along its normal; the true relative height is the trunk's vertical distance above it
//!   (BodyState.rel_height_m is height above the ground: 0.25 m nominal);
//! - the *trot window* = ticks whose GaitState says trot, from [`TROT_SETTLE_S`] after the trot
//!   began until the gait leaves trot or the truth log says `fallen` (the simulator's one
//!   definition of a fall: height above the terrain, tilt, trunk touching the world).
//!
//! What is scored, over the trot window of every scenario, and why:
//! - velocity and relative-height errors per tick (RMS);
//! - touchdowns as events, per leg: a true touchdown is a load rise after the foot was in the air
//!   (touching nothing) for [`MIN_SWING_TICKS`], not a light foot's load dipping and coming
//!   back; an estimated one a rising edge of the contact flag; they are matched one-to-one,
//!   nearest first, within [`MATCH_WINDOW_TICKS`]. The latency percentiles are of the
//!   *absolute* latency, so a flag raised before the foot lands cannot offset late ones; early
//!   and late matches are reported apart. Event precision (matched / estimated touchdowns) and recall (matched / true
//!   touchdowns) catch spurious and missed touchdowns, which per-tick precision/recall hardly
//!   see (one wrong edge is a few wrong ticks);
//! - a contact flag rising while the foot carries at most [`PHYSICAL_CONTACT_N`] (it touches
//!   nothing), or an early-touchdown flag rising while it is not loaded, is a false early
//!   touchdown (judged per minute of trot);
//! - the slope estimate on every tick against the slope of the true support plane (not the
//!   nominal ramp angle), ramp transitions included: that is where the estimate is hardest;
//! - the stairs scenario is judged on its own ([`STAIRS_TARGETS`]: touchdown precision, recall
//!   and latency on the stair gaits' own detector sets), not pooled with the ground-level ones;
//! - `all_pass` also needs every scenario to have trotted to the end of its data without a fall
//!   and with at most [`MAX_MISSING_ESTIMATE_FRACTION`] of its trot ticks lacking an estimate:
//!   a run cut short would otherwise be scored on its easy part only. `fail_reasons` says why.

use crate::simcmd::{self, SimArgs};
use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

mod input;
mod table;
mod touchdown;
pub use input::{read_estimates, read_truth};
use touchdown::{confusion, false_early_events, score_touchdowns};

/// Vertical force above which a foot counts as truly loaded (N).
pub const LOADED_N: f64 = 10.0;
/// Vertical force above which a foot touches anything at all (N): the simulator's own contact
/// threshold (`sim::CONTACT_FORCE_THRESHOLD_N`).
pub const PHYSICAL_CONTACT_N: f64 = 1.0;
/// Trotting ticks skipped after the trot begins (the stand -> trot transition), s.
pub const TROT_SETTLE_S: f64 = 0.5;
/// A truth touchdown needs at least this many ticks in the air before it, touching nothing
/// (filters impact bounce and a light stance foot's load dipping below [`LOADED_N`]).
pub const MIN_SWING_TICKS: usize = 10;
/// An estimated touchdown is matched to a true one within this many ticks either side.
pub const MATCH_WINDOW_TICKS: usize = 40;
/// A scenario fails when more than this fraction of its trot ticks lack an estimate.
pub const MAX_MISSING_ESTIMATE_FRACTION: f64 = 0.005;
const TICK_S: f64 = 0.002;
const SLOPE_DEG: f64 = 10.0;
const TROT_VX_M_S: f64 = 0.5;
/// GaitId codes (shm_types::GaitId) that count as trotting (the stair gaits are trots too).
const TROT_GAITS: [u8; 4] = [
    shm_types::GaitId::Trot as u8,
    shm_types::GaitId::SlowTrot as u8,
    shm_types::GaitId::StairsUp as u8,
    shm_types::GaitId::StairsDown as u8,
];

/// The stairs scenario's flight (the headline target's easy gate: rise 0.08 m, run 0.30 m),
/// walked in the `stairs` mode at this speed for at least this long (up, landing, down, exit).
const STAIRS_FLAGS: [&str; 7] = ["--rise", "0.08", "--run", "0.30", "--steps", "3", "--down"];
const STAIRS_VX_M_S: f64 = 0.3;
const STAIRS_MIN_DURATION_S: f64 = 22.0;

/// Touchdown detection on the stair gaits, judged on the stairs scenario alone (issue 13).
pub const STAIRS_TARGETS: [(&str, f64, bool); 3] = [
    ("touchdown_event_precision", 0.97, false),
    ("touchdown_event_recall", 0.97, false),
    ("touchdown_latency_p99_ticks", 5.0, true),
];

/// Targets: (metric, limit, true = value must be <= limit, false = >= limit).
pub const TARGETS: [(&str, f64, bool); 12] = [
    ("velocity_rms_m_s", 0.05, true),
    ("rel_height_rms_flat_m", 0.01, true),
    ("rel_height_rms_slope_m", 0.01, true),
    ("touchdown_latency_p50_ticks", 2.0, true),
    ("touchdown_latency_p99_ticks", 5.0, true),
    ("touchdown_event_precision", 0.98, false),
    ("touchdown_event_recall", 0.98, false),
    ("contact_precision", 0.98, false),
    ("contact_recall", 0.98, false),
    ("false_early_touchdowns_per_min", 1.0, true),
    ("slope_error_deg", 1.5, true),
    ("slope_error_max_deg", 3.0, true),
];

/// Headline figures that are reported beside the targets but not judged.
pub const REPORTED: [&str; 9] = [
    "touchdown_early_p99_ticks",
    "touchdown_late_p50_ticks",
    "touchdown_late_p99_ticks",
    "touchdowns_early",
    "touchdowns_late",
    "touchdowns_matched",
    "touchdowns_missed",
    "touchdowns_spurious",
    "false_early_touchdowns",
];

/// Flags of `stairdog validate-estimation`.
#[derive(Debug, Clone, clap::Args)]
pub struct ValidateArgs {
    /// Seed of the simulator's noise and geometry.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Sim time of each scenario (s); the trot starts after the stand-up.
    #[arg(long, default_value_t = 12.0)]
    pub duration: f64,
    /// Keep the runs' CSVs here (default: a fresh folder under the temp dir).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Show every service's log lines.
    #[arg(long)]
    pub verbose: bool,
    /// Deployment file to run the scenarios with (default: `stairdog sim`'s, the shipped
    /// orchestrator/config/sim.toml): scores a copy with changed estimator or gait settings.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// One tick of ground truth (the columns of truth.csv used here).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TruthRow {
    pub tick: u64,
    pub p_m: [f64; 3],
    pub rpy_rad: [f64; 3],
    pub v_world_m_s: [f64; 3],
    pub fz_n: [f64; 4],
    pub foot_world_m: [[f64; 3]; 4],
    /// The simulator's fall flag of this tick (truth.csv `fallen`).
    pub fallen: bool,
}

/// One tick of estimates (the columns of estimates.csv used here); `None` = not published.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EstRow {
    pub tick: u64,
    pub body: Option<EstBody>,
    pub contact: Option<EstContact>,
    pub slope_rad: Option<f64>,
    pub gait: Option<u8>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EstBody {
    pub v_world_m_s: [f64; 3],
    pub yaw_rad: f64,
    pub rel_height_m: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EstContact {
    pub contact: [bool; 4],
    pub early: [bool; 4],
}

// ---------------------------------------------------------------- pure metric math

/// Root mean square; None for no samples.
pub fn rms(e: &[f64]) -> Option<f64> {
    (!e.is_empty()).then(|| (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt())
}

/// Nearest-rank percentile (p in [0, 100]) of unsorted non-negative tick counts (the shared
/// `sd_runtime::percentile`; negative values count as 0).
pub fn percentile(values: &[i64], p: f64) -> Option<u64> {
    sd_runtime::percentile::quantile(
        values.iter().map(|v| u64::try_from(*v).unwrap_or(0)),
        p / 100.0,
    )
}

/// Least-squares plane z = a + b x + c y through >= 3 non-collinear points.
pub fn fit_plane(points: &[[f64; 3]]) -> Option<[f64; 3]> {
    // Normal equations M [a b c]^T = r, solved by Cramer's rule (3x3, well-conditioned for feet).
    let (mut m, mut r) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
    for p in points {
        let row = [1.0, p[0], p[1]];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += row[i] * row[j];
            }
            r[i] += row[i] * p[2];
        }
    }
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(&m);
    if points.len() < 3 || d.abs() < 1e-12 {
        return None;
    }
    let mut abc = [0.0; 3];
    for (k, out) in abc.iter_mut().enumerate() {
        let mut mk = m;
        for i in 0..3 {
            mk[i][k] = r[i];
        }
        *out = det(&mk) / d;
    }
    Some(abc)
}

/// Slope of z = a + b x + c y (rad), as the terrain estimator defines it.
pub fn plane_slope_rad(abc: [f64; 3]) -> f64 {
    abc[1].hypot(abc[2]).atan()
}

/// Tracks each foot's last loaded position; the true support plane once every foot was loaded.
#[derive(Debug, Clone, Default)]
pub struct TrueSupportPlane {
    foot_radius_m: f64,
    last_loaded: [Option<[f64; 3]>; 4],
}

impl TrueSupportPlane {
    /// Feet are spheres of `foot_radius_m`; their centres are what truth.csv records.
    pub fn new(foot_radius_m: f64) -> Self {
        TrueSupportPlane {
            foot_radius_m,
            last_loaded: [None; 4],
        }
    }

    /// Feeds one tick of truth; returns the ground plane under the four last loaded feet.
    pub fn update(&mut self, fz_n: &[f64; 4], foot_world_m: &[[f64; 3]; 4]) -> Option<[f64; 3]> {
        for leg in 0..4 {
            if fz_n[leg] > LOADED_N {
                self.last_loaded[leg] = Some(foot_world_m[leg]);
            }
        }
        let mut pts = [[0.0; 3]; 4];
        for (leg, p) in pts.iter_mut().enumerate() {
            *p = self.last_loaded[leg]?;
        }
        let [a, b, c] = fit_plane(&pts)?;
        // The centres' plane, shifted by r along its unit normal: r * sqrt(1 + b^2 + c^2) vertically.
        Some([a - self.foot_radius_m * (1.0 + b * b + c * c).sqrt(), b, c])
    }
}

/// Rotates a world vector about z by `yaw` (aligns the estimator's odometry frame with truth).
fn rot_z(v: [f64; 3], yaw: f64) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

// ---------------------------------------------------------------- scoring one run

/// How a run's trot window ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum TrotEnd {
    /// The gait never said trot.
    #[default]
    NoTrot,
    /// The trot lasted until the run's data ended (the planned trot).
    DataEnd,
    /// Cut at this tick by a fall (truth.csv `fallen`).
    Fall(u64),
    /// Cut at this tick: the gait left trot (or no GaitState was published for it).
    GaitLeftTrot(u64),
}

/// Raw material of the metrics from one run, poolable across runs (`merge`).
#[derive(Debug, Clone, Default)]
pub struct RunScore {
    pub trot_ticks: u64,
    /// Trot ticks lacking a BodyState, ContactState or TerrainEstimate.
    pub missing_estimate_ticks: u64,
    pub vel_err_m_s: Vec<f64>,
    pub rel_height_err_m: Vec<f64>,
    /// Signed latency (estimated minus true, ticks) of each matched true touchdown.
    pub latencies_ticks: Vec<i64>,
    pub true_touchdowns: usize,
    pub missed_touchdowns: usize,
    /// Estimated touchdowns (rising edges of the contact flags).
    pub est_touchdowns: usize,
    /// Estimated touchdowns with no true touchdown.
    pub spurious_touchdowns: usize,
    pub confusion: (u64, u64, u64),
    pub false_early: u64,
    /// Estimated slope minus the slope of the true support plane (deg), every trot tick.
    pub slope_err_deg: Vec<f64>,
    /// Slope of the truth feet plane over the same ticks (deg): checks the reference itself.
    pub truth_plane_slope_deg: Vec<f64>,
    /// How the trot window ended (a fact of one run: `merge` keeps the receiver's).
    pub trot_end: TrotEnd,
    /// First tick from the start of the trot whose truth says `fallen` (one run: not merged).
    pub first_fallen_tick: Option<u64>,
}

/// Scores one run: `truth` and `est` joined on tick.
pub fn score_run(truth: &[TruthRow], est: &[EstRow], foot_radius_m: f64) -> RunScore {
    let by_tick: HashMap<u64, &EstRow> = est.iter().map(|e| (e.tick, e)).collect();
    // The state after the run's last step (truth row N) has no estimates by construction: the
    // simulator stops before the chain could compute tick N. The data ends at the last estimate.
    let last_est_tick = est.iter().map(|e| e.tick).max().unwrap_or(0);
    let joined: Vec<(&TruthRow, Option<&EstRow>)> = truth
        .iter()
        .take_while(|t| t.tick <= last_est_tick)
        .map(|t| (t, by_tick.get(&t.tick).copied()))
        .collect();
    let mut s = RunScore::default();
    // Trot window: the first continuous trot, after the settle time, until the gait leaves trot
    // or the truth says fallen (the simulator's fall, measured from the terrain under the trunk).
    let is_trot = |e: Option<&EstRow>| {
        e.and_then(|e| e.gait)
            .is_some_and(|g| TROT_GAITS.contains(&g))
    };
    let Some(start) = joined.iter().position(|(_, e)| is_trot(*e)) else {
        return s;
    };
    s.first_fallen_tick = joined[start..]
        .iter()
        .find(|(t, _)| t.fallen)
        .map(|(t, _)| t.tick);
    let cut = joined[start..]
        .iter()
        .position(|(t, e)| t.fallen || !is_trot(*e))
        .map(|n| start + n);
    s.trot_end = match cut {
        None => TrotEnd::DataEnd,
        Some(k) if joined[k].0.fallen => TrotEnd::Fall(joined[k].0.tick),
        Some(k) => TrotEnd::GaitLeftTrot(joined[k].0.tick),
    };
    let end = cut.unwrap_or(joined.len());
    let first = start + (TROT_SETTLE_S / TICK_S).round() as usize;
    if first >= end {
        return s;
    }
    // Support-plane truth is tracked from the start of the run, so it is warm in the window.
    let mut plane = TrueSupportPlane::new(foot_radius_m);
    let planes: Vec<Option<[f64; 3]>> = joined
        .iter()
        .map(|(t, _)| plane.update(&t.fz_n, &t.foot_world_m))
        .collect();
    // Align the odometry frame's yaw with truth at the first estimate.
    let yaw0 = joined
        .iter()
        .find_map(|(t, e)| e.and_then(|e| e.body).map(|b| t.rpy_rad[2] - b.yaw_rad))
        .unwrap_or(0.0);
    // Contact series over the whole run (events near the window's edges need the ticks around
    // it); a tick without a ContactState has every flag low.
    let mut fz: [Vec<f64>; 4] = Default::default();
    let mut loaded: [Vec<bool>; 4] = Default::default();
    let mut touching: [Vec<bool>; 4] = Default::default();
    let mut flag: [Vec<bool>; 4] = Default::default();
    let mut early: [Vec<bool>; 4] = Default::default();
    for (t, e) in &joined {
        let c = e.and_then(|e| e.contact).unwrap_or_default();
        for leg in 0..4 {
            fz[leg].push(t.fz_n[leg]);
            loaded[leg].push(t.fz_n[leg] > LOADED_N);
            touching[leg].push(t.fz_n[leg] > PHYSICAL_CONTACT_N);
            flag[leg].push(c.contact[leg]);
            early[leg].push(c.early[leg]);
        }
    }
    s.trot_ticks = (end - first) as u64;
    for (k, (t, e)) in joined.iter().enumerate().take(end).skip(first) {
        let body = e.and_then(|e| e.body);
        let slope = e.and_then(|e| e.slope_rad);
        if body.is_none() || e.and_then(|e| e.contact).is_none() || slope.is_none() {
            s.missing_estimate_ticks += 1;
        }
        if let Some(b) = body {
            let v = rot_z(b.v_world_m_s, yaw0);
            s.vel_err_m_s.push(
                (0..3)
                    .map(|i| (v[i] - t.v_world_m_s[i]).powi(2))
                    .sum::<f64>()
                    .sqrt(),
            );
            if let Some(abc) = planes[k] {
                let h_true = t.p_m[2] - (abc[0] + abc[1] * t.p_m[0] + abc[2] * t.p_m[1]);
                s.rel_height_err_m.push(b.rel_height_m - h_true);
            }
        }
        if let (Some(abc), Some(est_slope)) = (planes[k], slope) {
            let true_deg = plane_slope_rad(abc).to_degrees();
            s.slope_err_deg.push(est_slope.to_degrees() - true_deg);
            s.truth_plane_slope_deg.push(true_deg);
        }
    }
    for leg in 0..4 {
        let td = score_touchdowns(&loaded[leg], &touching[leg], &flag[leg], first..end);
        s.true_touchdowns += td.true_touchdowns;
        s.missed_touchdowns += td.missed();
        s.est_touchdowns += td.est_touchdowns;
        s.spurious_touchdowns += td.spurious();
        s.latencies_ticks.extend(td.latencies_ticks);
        let (tp, fp, fneg) = confusion(&loaded[leg][first..end], &flag[leg][first..end]);
        s.confusion = (s.confusion.0 + tp, s.confusion.1 + fp, s.confusion.2 + fneg);
        s.false_early += false_early_events(&fz[leg], &flag[leg], &early[leg], first..end);
    }
    s
}

impl RunScore {
    /// Pools another run's samples into this one (the per-run `trot_end` and
    /// `first_fallen_tick` are not pooled).
    pub fn merge(&mut self, o: &RunScore) {
        self.trot_ticks += o.trot_ticks;
        self.missing_estimate_ticks += o.missing_estimate_ticks;
        self.vel_err_m_s.extend(&o.vel_err_m_s);
        self.rel_height_err_m.extend(&o.rel_height_err_m);
        self.latencies_ticks.extend(&o.latencies_ticks);
        self.true_touchdowns += o.true_touchdowns;
        self.missed_touchdowns += o.missed_touchdowns;
        self.est_touchdowns += o.est_touchdowns;
        self.spurious_touchdowns += o.spurious_touchdowns;
        self.confusion = (
            self.confusion.0 + o.confusion.0,
            self.confusion.1 + o.confusion.1,
            self.confusion.2 + o.confusion.2,
        );
        self.false_early += o.false_early;
        self.slope_err_deg.extend(&o.slope_err_deg);
        self.truth_plane_slope_deg.extend(&o.truth_plane_slope_deg);
    }

    /// The trot lasted until the run's data ended, after the settle time.
    pub fn trot_complete(&self) -> bool {
        self.trot_end == TrotEnd::DataEnd && self.trot_ticks > 0
    }

    /// Fraction of the trot ticks lacking an estimate (None: no trot ticks).
    pub fn missing_estimate_fraction(&self) -> Option<f64> {
        (self.trot_ticks > 0).then(|| self.missing_estimate_ticks as f64 / self.trot_ticks as f64)
    }

    /// Every metric this score supports (null where it has no samples).
    pub fn stats(&self) -> Value {
        let (tp, fp, fneg) = self.confusion;
        let ratio = |n: usize, d: usize| (d > 0).then(|| n as f64 / d as f64);
        let minutes = self.trot_ticks as f64 * TICK_S / 60.0;
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let lat = &self.latencies_ticks;
        let abs: Vec<i64> = lat.iter().map(|l| l.abs()).collect();
        let early: Vec<i64> = lat.iter().filter(|&&l| l < 0).map(|l| -l).collect();
        let late: Vec<i64> = lat.iter().copied().filter(|&l| l >= 0).collect();
        let est_matched = self.est_touchdowns - self.spurious_touchdowns;
        json!({
            "velocity_rms_m_s": rms(&self.vel_err_m_s),
            "rel_height_rms_m": rms(&self.rel_height_err_m),
            "rel_height_bias_m": mean(&self.rel_height_err_m),
            "touchdown_latency_p50_ticks": percentile(&abs, 50.0),
            "touchdown_latency_p99_ticks": percentile(&abs, 99.0),
            "touchdown_latency_min_ticks": lat.iter().min(),
            "touchdown_latency_max_ticks": lat.iter().max(),
            "touchdown_early_p99_ticks": percentile(&early, 99.0),
            "touchdown_late_p50_ticks": percentile(&late, 50.0),
            "touchdown_late_p99_ticks": percentile(&late, 99.0),
            "touchdowns_early": early.len(),
            "touchdowns_late": late.len(),
            "touchdowns_true": self.true_touchdowns,
            "touchdowns_estimated": self.est_touchdowns,
            "touchdowns_matched": lat.len(),
            "touchdowns_missed": self.missed_touchdowns,
            "touchdowns_spurious": self.spurious_touchdowns,
            "touchdown_event_precision": ratio(est_matched, self.est_touchdowns),
            "touchdown_event_recall": ratio(lat.len(), self.true_touchdowns),
            "contact_precision": ratio(tp as usize, (tp + fp) as usize),
            "contact_recall": ratio(tp as usize, (tp + fneg) as usize),
            "contact_confusion_tp_fp_fn": [tp, fp, fneg],
            "false_early_touchdowns": self.false_early,
            "false_early_touchdowns_per_min": (minutes > 0.0).then(|| self.false_early as f64 / minutes),
            "trot_minutes": minutes,
            "slope_error_deg": rms(&self.slope_err_deg),
            "slope_error_max_deg": self.slope_err_deg.iter().map(|e| e.abs()).reduce(f64::max),
            "slope_scored_ticks": self.slope_err_deg.len(),
            "truth_feet_plane_slope_deg": mean(&self.truth_plane_slope_deg),
            "truth_feet_plane_slope_max_deg": self.truth_plane_slope_deg.iter().copied().reduce(f64::max),
        })
    }
}

// ---------------------------------------------------------------- judging

/// One scored scenario, as `metrics` judges it.
#[derive(Debug, Clone, Copy)]
pub struct Scenario<'a> {
    pub name: &'a str,
    /// A ramp world: its relative height counts as "slope", not "flat".
    pub on_slope: bool,
    /// The stairs world: judged on its own targets ([`STAIRS_TARGETS`]), not pooled.
    pub on_stairs: bool,
    /// The simulator's summary (summary.json plus what `stairdog sim` adds); `fell` is read.
    pub summary: &'a Value,
    pub score: &'a RunScore,
}

/// Formats a metric value for a fail reason.
fn show(v: &Value) -> String {
    match v.as_f64() {
        None => "n/a (no samples)".to_owned(),
        Some(_) if v.is_i64() || v.is_u64() => v.to_string(),
        Some(f) => format!("{f:.4}"),
    }
}

/// A scenario's run checks (fall, gaps, trot length) as a JSON object, and why it fails.
fn scenario_checks(sc: &Scenario) -> (Value, Vec<String>) {
    let s = sc.score;
    let sim_fell = sc.summary["fell"].as_bool();
    let fell = sim_fell != Some(false) || s.first_fallen_tick.is_some();
    let missing = s.missing_estimate_fraction();
    let missing_ok = missing.is_some_and(|f| f <= MAX_MISSING_ESTIMATE_FRACTION);
    let complete = s.trot_complete();
    let mut why = Vec::new();
    let name = sc.name;
    match sim_fell {
        Some(true) => why.push(format!("{name}: the simulator's summary says it fell")),
        Some(false) => {}
        None => why.push(format!("{name}: the simulator's summary has no fell flag")),
    }
    if let Some(t) = s.first_fallen_tick {
        why.push(format!("{name}: truth.csv says fallen from tick {t}"));
    }
    match missing {
        Some(f) if !missing_ok => why.push(format!(
            "{name}: {} of {} trot ticks ({:.2} %) lack an estimate (at most {} % allowed)",
            s.missing_estimate_ticks,
            s.trot_ticks,
            100.0 * f,
            100.0 * MAX_MISSING_ESTIMATE_FRACTION
        )),
        _ => {}
    }
    match s.trot_end {
        TrotEnd::NoTrot => why.push(format!("{name}: the gait never trotted")),
        TrotEnd::Fall(t) => why.push(format!("{name}: trot cut by a fall at tick {t}")),
        TrotEnd::GaitLeftTrot(t) => why.push(format!(
            "{name}: trot cut at tick {t}: the gait left trot (or was not published)"
        )),
        TrotEnd::DataEnd if s.trot_ticks == 0 => why.push(format!(
            "{name}: the trot was shorter than the {TROT_SETTLE_S} s settle time"
        )),
        TrotEnd::DataEnd => {}
    }
    let trot_end = match s.trot_end {
        TrotEnd::NoTrot => json!("no_trot"),
        TrotEnd::DataEnd => json!("data_end"),
        TrotEnd::Fall(t) => json!({ "fall_at_tick": t }),
        TrotEnd::GaitLeftTrot(t) => json!({ "gait_left_trot_at_tick": t }),
    };
    let checks = json!({
        "fell": fell,
        "fell_in_sim_summary": sc.summary["fell"],
        "first_fallen_tick": s.first_fallen_tick,
        "missing_estimate_fraction": missing,
        "trot_complete": complete,
        "trot_end": trot_end,
        "pass": {
            "no_fall": !fell,
            "missing_estimates": missing_ok,
            "trot_complete": complete,
        },
        "all_pass": !fell && missing_ok && complete,
    });
    (checks, why)
}

/// The headline metrics with targets and pass/fail, the per-scenario checks, `all_pass` and
/// `fail_reasons`. Relative height is split flat / slope; everything else is pooled over every
/// scenario. `all_pass` needs every target met and every scenario's checks passed.
pub fn metrics(scenarios: &[Scenario]) -> Value {
    let (mut all, mut flat, mut slope) = (
        RunScore::default(),
        RunScore::default(),
        RunScore::default(),
    );
    for sc in scenarios.iter().filter(|sc| !sc.on_stairs) {
        all.merge(sc.score);
        if sc.on_slope { &mut slope } else { &mut flat }.merge(sc.score);
    }
    let (a, f, sl) = (all.stats(), flat.stats(), slope.stats());
    let mut m = serde_json::Map::new();
    for (name, _, _) in TARGETS {
        let v = match name {
            "rel_height_rms_flat_m" => f["rel_height_rms_m"].clone(),
            "rel_height_rms_slope_m" => sl["rel_height_rms_m"].clone(),
            _ => a[name].clone(),
        };
        m.insert(name.into(), v);
    }
    for name in REPORTED {
        m.insert(name.into(), a[name].clone());
    }
    let mut targets = serde_json::Map::new();
    let mut pass = serde_json::Map::new();
    let mut fail_reasons = Vec::new();
    for (name, limit, at_most) in TARGETS {
        let (op, key) = if at_most {
            ("<=", "max")
        } else {
            (">=", "min")
        };
        targets.insert(name.into(), json!({ key: limit }));
        let ok = m[name]
            .as_f64()
            .is_some_and(|v| if at_most { v <= limit } else { v >= limit });
        pass.insert(name.into(), json!(ok));
        if !ok {
            fail_reasons.push(format!("{name} = {} (target {op} {limit})", show(&m[name])));
        }
    }
    let mut per_scenario = Vec::new();
    for sc in scenarios {
        let (mut checks, why) = scenario_checks(sc);
        fail_reasons.extend(why);
        let s = sc.score;
        checks["name"] = json!(sc.name);
        checks["trot_ticks"] = json!(s.trot_ticks);
        checks["missing_estimate_ticks"] = json!(s.missing_estimate_ticks);
        for k in ["mean_vx_m_s", "final_x_m", "deadline_misses"] {
            checks[k] = sc.summary[k].clone();
        }
        checks["metrics"] = s.stats();
        per_scenario.push(checks);
    }
    if scenarios.is_empty() {
        fail_reasons.push("no scenario was run".to_owned());
    }
    let stairs = stairs_block(scenarios, &mut fail_reasons);
    let mut m = Value::Object(m);
    m["stairs"] = stairs;
    m["targets"] = Value::Object(targets);
    m["pass"] = Value::Object(pass);
    m["all_pass"] = json!(fail_reasons.is_empty());
    m["fail_reasons"] = json!(fail_reasons);
    m["pooled"] = a;
    m["scenarios"] = Value::Array(per_scenario);
    m
}

/// The stairs scenario's touchdown figures against [`STAIRS_TARGETS`] (null when not run).
fn stairs_block(scenarios: &[Scenario], fail_reasons: &mut Vec<String>) -> Value {
    let mut st = RunScore::default();
    let mut any = false;
    for sc in scenarios.iter().filter(|sc| sc.on_stairs) {
        st.merge(sc.score);
        any = true;
    }
    if !any {
        return Value::Null;
    }
    let stats = st.stats();
    let mut out = serde_json::Map::new();
    let mut pass = serde_json::Map::new();
    let mut targets = serde_json::Map::new();
    for (name, limit, at_most) in STAIRS_TARGETS {
        let v = stats[name].clone();
        let ok = v
            .as_f64()
            .is_some_and(|x| if at_most { x <= limit } else { x >= limit });
        let (op, key) = if at_most {
            ("<=", "max")
        } else {
            (">=", "min")
        };
        if !ok {
            fail_reasons.push(format!(
                "stairs {name} = {} (target {op} {limit})",
                show(&v)
            ));
        }
        targets.insert(name.into(), json!({ key: limit }));
        pass.insert(name.into(), json!(ok));
        out.insert(name.into(), v);
    }
    out.insert("targets".into(), Value::Object(targets));
    out.insert("pass".into(), Value::Object(pass));
    Value::Object(out)
}

// ---------------------------------------------------------------- the command

/// The scenarios: (name, sim world, walk down from the plateau / come back down the flight).
const SCENARIOS: [(&str, &str, bool); 4] = [
    ("flat", "flat", false),
    ("slope_up", "slope", false),
    ("slope_down", "slope", true),
    ("stairs", "stairs", true),
];

/// How a scenario walks: (operator mode, forward speed, sim time), from `--duration`.
fn walk_of(world: &str, duration_s: f64) -> (&'static str, f64, f64) {
    if world == "stairs" {
        (
            "stairs",
            STAIRS_VX_M_S,
            duration_s.max(STAIRS_MIN_DURATION_S),
        )
    } else {
        ("walk", TROT_VX_M_S, duration_s)
    }
}

/// Runs one scenario; returns the sim summary and the score.
fn run_scenario(
    (world, down): (&str, bool),
    a: &ValidateArgs,
    foot_radius_m: f64,
    dir: &Path,
    shutdown: &Arc<AtomicBool>,
) -> Result<(Value, RunScore)> {
    let mut flags: Vec<String> = vec!["--world".into(), world.into()];
    let stairs = world == "stairs";
    let (mode, vx, duration) = walk_of(world, a.duration);
    flags.extend(["--mode".into(), mode.into(), "--vx".into(), vx.to_string()]);
    if stairs {
        flags.extend(STAIRS_FLAGS.iter().map(|f| (*f).to_owned()));
    }
    flags.extend([
        "--duration".into(),
        duration.to_string(),
        "--seed".into(),
        a.seed.to_string(),
    ]);
    flags.extend([
        "--out".into(),
        dir.display().to_string(),
        "--record-estimates".into(),
    ]);
    let slope = (world == "slope").then_some(SLOPE_DEG);
    if let Some(d) = slope {
        flags.extend(["--slope-deg".into(), d.to_string()]);
    }
    if down && !stairs {
        flags.push("--down".into());
    }
    if a.verbose {
        flags.push("--verbose".into());
    }
    if let Some(c) = &a.config {
        flags.extend(["--config".into(), c.display().to_string()]);
    }
    let sim = SimArgs::from_flags(&flags)?;
    let summary = simcmd::run(&sim, shutdown.clone()).with_context(|| format!("{world} run"))?;
    let truth = read_truth(&dir.join("truth.csv"))?;
    let est = read_estimates(&dir.join("estimates.csv"))?;
    Ok((summary, score_run(&truth, &est, foot_radius_m)))
}

/// `stairdog validate-estimation`.
pub fn run(a: &ValidateArgs, shutdown: Arc<AtomicBool>) -> Result<()> {
    if !(a.duration.is_finite() && a.duration > 0.0) {
        bail!("--duration {}: must be > 0 s", a.duration);
    }
    let root = a.out.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!(
            "stairdog-validate-{}-seed{}",
            std::process::id(),
            a.seed
        ))
    });
    // The simulator builds its feet from the default robot file too.
    let robot_path = robot::default_config_path();
    let robot = robot::RobotParams::load(&robot_path)
        .with_context(|| format!("loading {}", robot_path.display()))?;
    let mut runs = Vec::new();
    for (name, world, down) in SCENARIOS {
        let dir = root.join(name);
        if !a.json {
            let (_, vx, t) = walk_of(world, a.duration);
            eprintln!(
                "validate-estimation: {name}: trot at {vx} m/s for {t} s -> {}",
                dir.display()
            );
        }
        let (summary, score) = run_scenario(
            (world, down),
            a,
            robot.geometry.foot_radius_m,
            &dir,
            &shutdown,
        )?;
        runs.push((name, world, dir, summary, score));
    }
    let scenarios: Vec<Scenario> = runs
        .iter()
        .map(|(name, world, _, summary, score)| Scenario {
            name,
            on_slope: *world == "slope",
            on_stairs: *world == "stairs",
            summary,
            score,
        })
        .collect();
    let mut m = metrics(&scenarios);
    m["seed"] = json!(a.seed);
    m["duration_s"] = json!(a.duration);
    if let Some(per) = m["scenarios"].as_array_mut() {
        for (s, (_, _, dir, _, _)) in per.iter_mut().zip(&runs) {
            s["dir"] = json!(dir.display().to_string());
        }
    }
    if a.json {
        println!("{m}");
    } else {
        print!("{}", table::table(&m));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
