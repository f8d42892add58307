//! `stairdog validate-estimation`: runs lockstep trot scenarios (flat, 10 deg slope) with the
//! simulator recording the estimators' output per tick (`estimates.csv`) next to ground truth
//! (`truth.csv`), joins the two on `tick` and scores the estimates against the targets.
//!
//! Tick alignment: truth row `k` is the state the sim published as sensor tick `k`, and the
//! estimates row `k` holds the messages stamped `k` (computed from that sensor tick), so the two
//! are compared on the same tick with no shift.
//!
//! Conventions (all from ground truth, never from a controller):
//! - a foot is *loaded* when its vertical contact force exceeds [`LOADED_N`] (the sim's own
//!   contact bit uses 1 N, too sensitive for a touchdown reference);
//! - the true support plane is the least-squares plane through the four feet's last loaded
//!   positions (SPEC 2.2), moved from the foot-sphere centres down to the ground by the foot
//!   radius along its normal; the true relative height is the trunk's vertical distance above it
//!   (BodyState.rel_height_m is height above the ground: 0.25 m nominal);
//! - "trotting" = ticks whose GaitState says trot, from [`TROT_SETTLE_S`] after the trot began
//!   until it ends or the robot falls.

use crate::simcmd::{self, SimArgs};
use anyhow::{Context, Result, bail};
use clap::Parser;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Vertical force above which a foot counts as truly loaded (N).
pub const LOADED_N: f64 = 10.0;
/// Trotting ticks skipped after the trot begins (the stand -> trot transition), s.
pub const TROT_SETTLE_S: f64 = 0.5;
/// A truth touchdown needs at least this many unloaded ticks before it (filters impact bounce).
pub const MIN_SWING_TICKS: usize = 10;
/// An estimated touchdown is matched to a true one within this many ticks either side.
pub const MATCH_WINDOW_TICKS: usize = 40;
/// Slope error is scored this long after all four feet first stood on the ramp, s.
pub const SLOPE_SETTLE_S: f64 = 1.0;
const TICK_S: f64 = 0.002;
/// Where the simulator's slope world puts the ramp (services/sim/src/main.rs, `--world slope`).
const RAMP_START_X_M: f64 = 0.8;
const RAMP_LENGTH_M: f64 = 3.0;
/// Feet this close to either end of the ramp do not count as on it.
const RAMP_MARGIN_M: f64 = 0.03;
const SLOPE_DEG: f64 = 10.0;
const TROT_VX_M_S: f64 = 0.5;
/// GaitId codes (shm_types::GaitId) that count as trotting.
const TROT_GAITS: [u8; 2] = [
    shm_types::GaitId::Trot as u8,
    shm_types::GaitId::SlowTrot as u8,
];

/// Targets: (metric, limit, true = value must be <= limit, false = >= limit).
const TARGETS: [(&str, f64, bool); 8] = [
    ("velocity_rms_m_s", 0.05, true),
    ("rel_height_rms_flat_m", 0.01, true),
    ("rel_height_rms_slope_m", 0.01, true),
    ("touchdown_latency_p50_ticks", 2.0, true),
    ("touchdown_latency_p99_ticks", 5.0, true),
    ("contact_precision", 0.98, false),
    ("contact_recall", 0.98, false),
    ("slope_error_deg", 1.5, true),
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

/// Nearest-rank percentile (p in [0, 100]) of unsorted values.
pub fn percentile(values: &[i64], p: f64) -> Option<i64> {
    let mut v = values.to_vec();
    v.sort_unstable();
    let n = v.len();
    if n == 0 {
        return None;
    }
    let rank = ((p / 100.0) * n as f64).ceil().max(1.0) as usize;
    v.get(rank.min(n) - 1).copied()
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

    /// The last loaded positions (None until that foot was loaded once).
    pub fn feet(&self) -> &[Option<[f64; 3]>; 4] {
        &self.last_loaded
    }
}

/// Touchdown matching of one leg: signed latencies (estimated minus true rising edge, ticks) of
/// the matched true touchdowns, and how many true touchdowns had no estimated one near them.
pub fn touchdown_latencies(truth_loaded: &[bool], est_contact: &[bool]) -> (Vec<i64>, usize) {
    let rising =
        |s: &[bool]| -> Vec<usize> { (1..s.len()).filter(|&t| s[t] && !s[t - 1]).collect() };
    let est_edges = rising(est_contact);
    let (mut lat, mut missed) = (Vec::new(), 0usize);
    let mut unloaded_run = 0usize;
    for t in 0..truth_loaded.len() {
        if !truth_loaded[t] {
            unloaded_run += 1;
            continue;
        }
        let is_touchdown = t > 0 && !truth_loaded[t - 1] && unloaded_run >= MIN_SWING_TICKS;
        unloaded_run = 0;
        if !is_touchdown {
            continue;
        }
        let nearest = est_edges
            .iter()
            .filter(|&&e| e.abs_diff(t) <= MATCH_WINDOW_TICKS)
            .min_by_key(|&&e| (e.abs_diff(t), e))
            .map(|&e| e as i64 - t as i64);
        match nearest {
            Some(l) => lat.push(l),
            None => missed += 1,
        }
    }
    (lat, missed)
}

/// Per-tick confusion counts of contact flags against truth: (true pos, false pos, false neg).
pub fn confusion(truth_loaded: &[bool], est_contact: &[bool]) -> (u64, u64, u64) {
    let (mut tp, mut fp, mut fneg) = (0, 0, 0);
    for (&t, &e) in truth_loaded.iter().zip(est_contact) {
        match (t, e) {
            (true, true) => tp += 1,
            (false, true) => fp += 1,
            (true, false) => fneg += 1,
            (false, false) => {}
        }
    }
    (tp, fp, fneg)
}

/// Early-touchdown flags raised (rising edges) while the true foot was not loaded.
pub fn false_early_events(truth_loaded: &[bool], early: &[bool]) -> u64 {
    (0..early.len().min(truth_loaded.len()))
        .filter(|&t| early[t] && (t == 0 || !early[t - 1]) && !truth_loaded[t])
        .count() as u64
}

/// Rotates a world vector about z by `yaw` (aligns the estimator's odometry frame with truth).
fn rot_z(v: [f64; 3], yaw: f64) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

// ---------------------------------------------------------------- CSV input

/// Column name -> index, and the rows (unparsable fields as NaN).
type Table = (HashMap<String, usize>, Vec<Vec<f64>>);

fn read_table(path: &Path) -> Result<Table> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .with_context(|| format!("{} is empty", path.display()))?;
    let cols = header
        .split(',')
        .enumerate()
        .map(|(i, c)| (c.to_owned(), i))
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    Ok((cols, rows))
}

/// Column accessor that names the missing column.
fn col(cols: &HashMap<String, usize>, name: &str, path: &Path) -> Result<usize> {
    cols.get(name)
        .copied()
        .with_context(|| format!("{}: no column {name}", path.display()))
}

const LEGS: [&str; 4] = ["fr", "fl", "rr", "rl"];

/// Reads truth.csv.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>> {
    let (cols, rows) = read_table(path)?;
    let c = |n: &str| col(&cols, n, path);
    let base = [
        c("tick")?,
        c("x_m")?,
        c("y_m")?,
        c("z_m")?,
        c("roll_rad")?,
        c("pitch_rad")?,
        c("yaw_rad")?,
    ];
    let v = [c("vx_m_s")?, c("vy_m_s")?, c("vz_m_s")?];
    let mut fz = [0usize; 4];
    let mut foot = [[0usize; 3]; 4];
    for (leg, name) in LEGS.iter().enumerate() {
        fz[leg] = c(&format!("fz_{name}_n"))?;
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            foot[leg][k] = c(&format!("foot_{axis}_{name}_m"))?;
        }
    }
    let g = |r: &Vec<f64>, i: usize| r.get(i).copied().unwrap_or(f64::NAN);
    Ok(rows
        .iter()
        .map(|r| TruthRow {
            tick: g(r, base[0]) as u64,
            p_m: [g(r, base[1]), g(r, base[2]), g(r, base[3])],
            rpy_rad: [g(r, base[4]), g(r, base[5]), g(r, base[6])],
            v_world_m_s: v.map(|i| g(r, i)),
            fz_n: fz.map(|i| g(r, i)),
            foot_world_m: foot.map(|f| f.map(|i| g(r, i))),
        })
        .collect())
}

/// Reads estimates.csv.
pub fn read_estimates(path: &Path) -> Result<Vec<EstRow>> {
    let (cols, rows) = read_table(path)?;
    let c = |n: &str| col(&cols, n, path);
    let (tick, body_ok, contact_ok, terrain_ok, gait_ok) = (
        c("tick")?,
        c("body_ok")?,
        c("contact_ok")?,
        c("terrain_ok")?,
        c("gait_ok")?,
    );
    let v = [c("vx_m_s")?, c("vy_m_s")?, c("vz_m_s")?];
    let (yaw, rel_h, slope, gait) = (
        c("yaw_rad")?,
        c("rel_height_m")?,
        c("slope_rad")?,
        c("gait")?,
    );
    let mut flag = [0usize; 4];
    let mut early = [0usize; 4];
    for (leg, name) in LEGS.iter().enumerate() {
        flag[leg] = c(&format!("contact_{name}"))?;
        early[leg] = c(&format!("early_{name}"))?;
    }
    let g = |r: &Vec<f64>, i: usize| r.get(i).copied().unwrap_or(f64::NAN);
    let on = |r: &Vec<f64>, i: usize| g(r, i) == 1.0;
    Ok(rows
        .iter()
        .map(|r| EstRow {
            tick: g(r, tick) as u64,
            body: on(r, body_ok).then(|| EstBody {
                v_world_m_s: v.map(|i| g(r, i)),
                yaw_rad: g(r, yaw),
                rel_height_m: g(r, rel_h),
            }),
            contact: on(r, contact_ok).then(|| EstContact {
                contact: flag.map(|i| on(r, i)),
                early: early.map(|i| on(r, i)),
            }),
            slope_rad: on(r, terrain_ok).then(|| g(r, slope)),
            gait: on(r, gait_ok).then(|| g(r, gait) as u8),
        })
        .collect())
}

// ---------------------------------------------------------------- scoring one run

/// Raw material of the metrics from one run, poolable across runs.
#[derive(Debug, Clone, Default)]
pub struct RunScore {
    pub trot_ticks: u64,
    pub missing_estimate_ticks: u64,
    pub vel_err_m_s: Vec<f64>,
    pub rel_height_err_m: Vec<f64>,
    pub latencies_ticks: Vec<i64>,
    pub missed_touchdowns: usize,
    pub confusion: (u64, u64, u64),
    pub false_early: u64,
    /// Estimated minus true slope (deg), after `SLOPE_SETTLE_S` on the ramp.
    pub slope_err_deg: Vec<f64>,
    /// Slope of the truth feet plane over the same ticks (deg): checks the reference itself.
    pub truth_plane_slope_deg: Vec<f64>,
}

/// Scores one run: `truth` and `est` joined on tick; `true_slope_deg` = Some on the slope world.
pub fn score_run(
    truth: &[TruthRow],
    est: &[EstRow],
    true_slope_deg: Option<f64>,
    foot_radius_m: f64,
) -> RunScore {
    let by_tick: HashMap<u64, &EstRow> = est.iter().map(|e| (e.tick, e)).collect();
    let joined: Vec<(&TruthRow, Option<&EstRow>)> = truth
        .iter()
        .map(|t| (t, by_tick.get(&t.tick).copied()))
        .collect();
    let mut s = RunScore::default();
    // Trot window: the first continuous trot, after the settle time, until a fall.
    let is_trot = |e: Option<&EstRow>| {
        e.and_then(|e| e.gait)
            .is_some_and(|g| TROT_GAITS.contains(&g))
    };
    let Some(start) = joined.iter().position(|(_, e)| is_trot(*e)) else {
        return s;
    };
    let settle = (TROT_SETTLE_S / TICK_S).round() as usize;
    let end = joined[start..]
        .iter()
        .position(|(t, e)| {
            !is_trot(*e) || t.p_m[2] < 0.12 || t.rpy_rad[0].abs() > 1.0 || t.rpy_rad[1].abs() > 1.0
        })
        .map_or(joined.len(), |n| start + n);
    let first = start + settle;
    if first >= end {
        return s;
    }
    // Support-plane truth is tracked from the start of the run, so it is warm in the window.
    let mut plane = TrueSupportPlane::new(foot_radius_m);
    let mut planes = Vec::with_capacity(joined.len());
    for (t, _) in &joined {
        planes.push(
            plane
                .update(&t.fz_n, &t.foot_world_m)
                .map(|p| (p, *plane.feet())),
        );
    }
    // Align the odometry frame's yaw with truth at the first estimate.
    let yaw0 = joined
        .iter()
        .find_map(|(t, e)| e.and_then(|e| e.body).map(|b| t.rpy_rad[2] - b.yaw_rad))
        .unwrap_or(0.0);
    let window = &joined[first..end];
    s.trot_ticks = window.len() as u64;
    let mut loaded: [Vec<bool>; 4] = Default::default();
    let mut flag: [Vec<bool>; 4] = Default::default();
    let mut early: [Vec<bool>; 4] = Default::default();
    let ramp_end_x =
        RAMP_START_X_M + RAMP_LENGTH_M * true_slope_deg.unwrap_or(0.0).to_radians().cos();
    let mut on_ramp_since: Option<usize> = None;
    for (i, (t, e)) in window.iter().enumerate() {
        let (body, contact) = (e.and_then(|e| e.body), e.and_then(|e| e.contact));
        if body.is_none() || contact.is_none() {
            s.missing_estimate_ticks += 1;
        }
        if let Some(b) = body {
            let v = rot_z(b.v_world_m_s, yaw0);
            s.vel_err_m_s.push(
                (0..3)
                    .map(|k| (v[k] - t.v_world_m_s[k]).powi(2))
                    .sum::<f64>()
                    .sqrt(),
            );
            if let Some((abc, _)) = planes[first + i] {
                let h_true = t.p_m[2] - (abc[0] + abc[1] * t.p_m[0] + abc[2] * t.p_m[1]);
                s.rel_height_err_m.push(b.rel_height_m - h_true);
            }
        }
        let c = contact.unwrap_or_default();
        for leg in 0..4 {
            loaded[leg].push(t.fz_n[leg] > LOADED_N);
            flag[leg].push(c.contact[leg]);
            early[leg].push(c.early[leg]);
        }
        if let (Some(slope_deg), Some((abc, feet))) = (true_slope_deg, planes[first + i]) {
            let on_ramp = feet.iter().flatten().all(|p| {
                p[0] > RAMP_START_X_M + RAMP_MARGIN_M && p[0] < ramp_end_x - RAMP_MARGIN_M
            });
            on_ramp_since = if on_ramp {
                on_ramp_since.or(Some(i))
            } else {
                None
            };
            let settled =
                on_ramp_since.is_some_and(|i0| (i - i0) as f64 * TICK_S >= SLOPE_SETTLE_S);
            if let (true, Some(est_slope)) = (settled, e.and_then(|e| e.slope_rad)) {
                s.slope_err_deg.push(est_slope.to_degrees() - slope_deg);
                s.truth_plane_slope_deg
                    .push(plane_slope_rad(abc).to_degrees());
            }
        }
    }
    for leg in 0..4 {
        let (lat, missed) = touchdown_latencies(&loaded[leg], &flag[leg]);
        s.latencies_ticks.extend(lat);
        s.missed_touchdowns += missed;
        let (tp, fp, fneg) = confusion(&loaded[leg], &flag[leg]);
        s.confusion = (s.confusion.0 + tp, s.confusion.1 + fp, s.confusion.2 + fneg);
        s.false_early += false_early_events(&loaded[leg], &early[leg]);
    }
    s
}

impl RunScore {
    /// Pools another run's samples into this one.
    pub fn merge(&mut self, o: &RunScore) {
        self.trot_ticks += o.trot_ticks;
        self.missing_estimate_ticks += o.missing_estimate_ticks;
        self.vel_err_m_s.extend(&o.vel_err_m_s);
        self.rel_height_err_m.extend(&o.rel_height_err_m);
        self.latencies_ticks.extend(&o.latencies_ticks);
        self.missed_touchdowns += o.missed_touchdowns;
        self.confusion = (
            self.confusion.0 + o.confusion.0,
            self.confusion.1 + o.confusion.1,
            self.confusion.2 + o.confusion.2,
        );
        self.false_early += o.false_early;
        self.slope_err_deg.extend(&o.slope_err_deg);
        self.truth_plane_slope_deg.extend(&o.truth_plane_slope_deg);
    }

    /// Every metric this score supports (null where it has no samples).
    pub fn stats(&self) -> Value {
        let (tp, fp, fneg) = self.confusion;
        let ratio = |n: u64, d: u64| (d > 0).then(|| n as f64 / d as f64);
        let minutes = self.trot_ticks as f64 * TICK_S / 60.0;
        let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let lat = &self.latencies_ticks;
        json!({
            "velocity_rms_m_s": rms(&self.vel_err_m_s),
            "rel_height_rms_m": rms(&self.rel_height_err_m),
            "rel_height_bias_m": mean(&self.rel_height_err_m),
            "touchdown_latency_p50_ticks": percentile(lat, 50.0),
            "touchdown_latency_p99_ticks": percentile(lat, 99.0),
            "touchdown_latency_min_ticks": lat.iter().min(),
            "touchdown_latency_max_ticks": lat.iter().max(),
            "touchdowns_matched": lat.len(),
            "touchdowns_missed": self.missed_touchdowns,
            "contact_precision": ratio(tp, tp + fp),
            "contact_recall": ratio(tp, tp + fneg),
            "contact_confusion_tp_fp_fn": [tp, fp, fneg],
            "false_early_touchdowns": self.false_early,
            "false_early_touchdowns_per_min": (minutes > 0.0).then(|| self.false_early as f64 / minutes),
            "trot_minutes": minutes,
            "slope_error_deg": rms(&self.slope_err_deg),
            "slope_error_max_abs_deg": self.slope_err_deg.iter().map(|e| e.abs()).reduce(f64::max),
            "slope_scored_ticks": self.slope_err_deg.len(),
            "truth_feet_plane_slope_deg": mean(&self.truth_plane_slope_deg),
        })
    }
}

/// The headline metrics with targets and pass/fail: contact and velocity metrics pooled over
/// every run, relative height split flat / slope, slope error pooled over the slope runs.
pub fn metrics(flat: &RunScore, slopes: &[&RunScore]) -> Value {
    let mut slope = RunScore::default();
    for s in slopes {
        slope.merge(s);
    }
    let mut all = flat.clone();
    all.merge(&slope);
    let (a, f, sl) = (all.stats(), flat.stats(), slope.stats());
    let mut m = json!({
        "velocity_rms_m_s": a["velocity_rms_m_s"],
        "rel_height_rms_flat_m": f["rel_height_rms_m"],
        "rel_height_rms_slope_m": sl["rel_height_rms_m"],
        "touchdown_latency_p50_ticks": a["touchdown_latency_p50_ticks"],
        "touchdown_latency_p99_ticks": a["touchdown_latency_p99_ticks"],
        "contact_precision": a["contact_precision"],
        "contact_recall": a["contact_recall"],
        "false_early_touchdowns_per_min": a["false_early_touchdowns_per_min"],
        "slope_error_deg": sl["slope_error_deg"],
    });
    let mut targets = serde_json::Map::new();
    let mut pass = serde_json::Map::new();
    for (name, limit, at_most) in TARGETS {
        let mut t = serde_json::Map::new();
        t.insert(if at_most { "max" } else { "min" }.into(), json!(limit));
        targets.insert(name.into(), Value::Object(t));
        let ok = m[name]
            .as_f64()
            .is_some_and(|v| if at_most { v <= limit } else { v >= limit });
        pass.insert(name.into(), json!(ok));
    }
    // No target was set for false early touchdowns: reported, not judged.
    targets.insert("false_early_touchdowns_per_min".into(), Value::Null);
    pass.insert("false_early_touchdowns_per_min".into(), Value::Null);
    let all_pass = pass.values().all(|v| v.as_bool() != Some(false));
    m["targets"] = Value::Object(targets);
    m["pass"] = Value::Object(pass);
    m["all_pass"] = json!(all_pass);
    m["pooled"] = a;
    m
}

// ---------------------------------------------------------------- the command

/// Parses `stairdog sim` flags, so that fields added to SimArgs later keep their defaults.
#[derive(Parser)]
struct SimFlags {
    #[command(flatten)]
    a: SimArgs,
}

/// The scenarios: (name, sim world, walk down from the plateau).
const SCENARIOS: [(&str, &str, bool); 3] = [
    ("flat", "flat", false),
    ("slope_up", "slope", false),
    ("slope_down", "slope", true),
];

/// Runs one scenario; returns the sim summary and the score.
fn run_scenario(
    (world, down): (&str, bool),
    a: &ValidateArgs,
    foot_radius_m: f64,
    dir: &Path,
    shutdown: &Arc<AtomicBool>,
) -> Result<(Value, RunScore)> {
    let mut flags: Vec<String> = vec!["stairdog-sim".into(), "--world".into(), world.into()];
    flags.extend([
        "--mode".into(),
        "walk".into(),
        "--vx".into(),
        TROT_VX_M_S.to_string(),
    ]);
    flags.extend([
        "--duration".into(),
        a.duration.to_string(),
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
    if down {
        flags.push("--down".into());
    }
    if a.verbose {
        flags.push("--verbose".into());
    }
    let sim = SimFlags::try_parse_from(&flags)
        .context("building the sim flags")?
        .a;
    let summary = simcmd::run(&sim, shutdown.clone()).with_context(|| format!("{world} run"))?;
    let truth = read_truth(&dir.join("truth.csv"))?;
    let est = read_estimates(&dir.join("estimates.csv"))?;
    Ok((summary, score_run(&truth, &est, slope, foot_radius_m)))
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
            eprintln!(
                "validate-estimation: {name}: trot at {TROT_VX_M_S} m/s for {} s -> {}",
                a.duration,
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
        runs.push((name, dir, summary, score));
    }
    let slopes: Vec<&RunScore> = runs[1..].iter().map(|r| &r.3).collect();
    let mut m = metrics(&runs[0].3, &slopes);
    m["seed"] = json!(a.seed);
    m["duration_s"] = json!(a.duration);
    m["scenarios"] = Value::Array(
        runs.iter()
            .map(|(name, dir, sum, s)| {
                json!({
                    "name": name, "dir": dir.display().to_string(), "trot_ticks": s.trot_ticks,
                    "missing_estimate_ticks": s.missing_estimate_ticks, "fell": sum["fell"],
                    "mean_vx_m_s": sum["mean_vx_m_s"], "final_x_m": sum["final_x_m"],
                    "deadline_misses": sum["deadline_misses"], "metrics": s.stats(),
                })
            })
            .collect(),
    );
    if a.json {
        println!("{m}");
    } else {
        print_table(&m);
    }
    Ok(())
}

fn print_table(m: &Value) {
    let num = |v: &Value| v.as_f64().map_or("n/a".to_owned(), |v| format!("{v:.4}"));
    println!(
        "stairdog validate-estimation: seed {}, {} s per scenario",
        m["seed"], m["duration_s"]
    );
    for s in m["scenarios"].as_array().into_iter().flatten() {
        println!(
            "  {:<10} trot {:>5} ticks, missing estimates {}, fell {}, mean vx {} m/s, final x {} m, deadline misses {}\n             data in {}",
            s["name"].as_str().unwrap_or("?"),
            s["trot_ticks"],
            s["missing_estimate_ticks"],
            s["fell"],
            num(&s["mean_vx_m_s"]),
            num(&s["final_x_m"]),
            s["deadline_misses"],
            s["dir"].as_str().unwrap_or("?")
        );
    }
    println!(
        "  {:<32} {:>10} {:>9}  result  | {:>10} {:>10} {:>10}",
        "metric", "value", "target", "flat", "slope_up", "slope_down"
    );
    let names = TARGETS
        .iter()
        .map(|t| t.0)
        .chain(["false_early_touchdowns_per_min"]);
    for name in names {
        let t = match m["targets"][name].as_object().and_then(|o| o.iter().next()) {
            Some((k, l)) => format!("{} {}", if k == "max" { "<=" } else { ">=" }, l),
            None => "-".to_owned(),
        };
        let r = match m["pass"][name].as_bool() {
            Some(true) => "PASS",
            Some(false) => "FAIL",
            None => "-",
        };
        // The per-scenario value of the same metric (relative height has one name per run).
        let key = if name.starts_with("rel_height") {
            "rel_height_rms_m"
        } else {
            name
        };
        let per: Vec<String> = m["scenarios"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|s| format!("{:>10}", num(&s["metrics"][key])))
            .collect();
        println!(
            "  {name:<32} {:>10} {t:>9}  {r:<6}  | {}",
            num(&m[name]),
            per.join(" ")
        );
    }
    let p = &m["pooled"];
    println!(
        "  touchdowns matched {}, missed {}, latency min/max {}/{} ticks; contact tp/fp/fn {}; rel-height bias flat {} m",
        p["touchdowns_matched"],
        p["touchdowns_missed"],
        p["touchdown_latency_min_ticks"],
        p["touchdown_latency_max_ticks"],
        p["contact_confusion_tp_fp_fn"],
        num(&m["scenarios"][0]["metrics"]["rel_height_bias_m"])
    );
    println!("  all targets met: {}", m["all_pass"]);
}

#[cfg(test)]
mod tests;
