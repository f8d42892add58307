//! Pictures of a simulated run, drawn by the orchestrator after the run from the files of its
//! run folder (never in a 500 Hz loop):
//! - `side_view.svg`: the world seen from the side (the stair flight as built, or the ground
//!   under the trunk on other worlds), the trunk's and the feet's paths, every touchdown (ground
//!   truth) and the estimator's early / late touchdowns in their own colours;
//! - `attitude.svg`: roll, pitch and height over time, ground truth against the estimator and
//!   the support plane it fitted.
//!
//! Inputs: `truth.csv` and `summary.json` (always written by the sim with `--out`) and
//! `estimates.csv` (with `--record-estimates`; without it the estimate lines and the early /
//! late markers are absent and the pictures say so).

mod attitude;
mod side_view;
mod table;

use anyhow::{Context, Result};
use serde_json::Value;
use std::path::{Path, PathBuf};
use table::Table;

/// File names of the pictures in a run folder.
pub const SIDE_VIEW: &str = "side_view.svg";
pub const ATTITUDE: &str = "attitude.svg";

/// Leg names in shm_types leg order (the CSV column suffixes).
const LEGS: [&str; 4] = ["fr", "fl", "rr", "rl"];

/// Lines are drawn through every DECIMATE-th tick (100 Hz): the pictures stay small, while
/// touchdown markers use every tick.
const DECIMATE: usize = 5;

/// Draws the run's pictures into `dir` (its run folder); returns their paths.
pub fn write_run_pictures(dir: &Path) -> Result<Vec<PathBuf>> {
    let run = RunData::load(dir)?;
    let side = dir.join(SIDE_VIEW);
    side_view::draw(&run, &side).with_context(|| format!("drawing {}", side.display()))?;
    let att = dir.join(ATTITUDE);
    attitude::draw(&run, &att).with_context(|| format!("drawing {}", att.display()))?;
    Ok(vec![side, att])
}

/// Where a touchdown marker goes: the foot's position (world x, z) at that tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touchdown {
    pub leg: usize,
    pub x_m: f64,
    pub z_m: f64,
}

/// The estimator's view of the run, joined to the truth rows by tick.
pub struct Estimates {
    /// Truth row of each estimate row.
    pub row: Vec<usize>,
    pub roll_rad: Vec<Option<f64>>,
    pub pitch_rad: Vec<Option<f64>>,
    pub rel_height_m: Vec<Option<f64>>,
    /// Roll / pitch of the fitted support plane seen along the estimated heading.
    pub plane_roll_rad: Vec<Option<f64>>,
    pub plane_pitch_rad: Vec<Option<f64>>,
    /// Early touchdowns (the early flag rising) and late ones (the late flag falling: the
    /// contact that came after the scheduled stance began).
    pub early: Vec<Touchdown>,
    pub late: Vec<Touchdown>,
}

/// What the pictures are drawn from.
pub struct RunData {
    pub scenario: String,
    pub seed: u64,
    pub t_s: Vec<f64>,
    pub x_m: Vec<f64>,
    pub z_m: Vec<f64>,
    pub roll_rad: Vec<f64>,
    pub pitch_rad: Vec<f64>,
    pub height_above_ground_m: Vec<f64>,
    pub ground_z_m: Vec<f64>,
    /// Per leg, the foot-sphere centre (x, z).
    pub foot_x_m: [Vec<f64>; 4],
    pub foot_z_m: [Vec<f64>; 4],
    /// Touchdowns from ground truth (the contact flag rising).
    pub touchdowns: Vec<Touchdown>,
    /// Stairs: the ground profile as built, (x, z) corners along +x.
    pub stairs_profile: Option<Vec<(f64, f64)>>,
    pub estimates: Option<Estimates>,
}

impl RunData {
    /// Reads `truth.csv`, `summary.json` and, when present, `estimates.csv` from `dir`.
    pub fn load(dir: &Path) -> Result<RunData> {
        let truth = Table::load(&dir.join("truth.csv"))?;
        let summary_path = dir.join("summary.json");
        let summary: Value = serde_json::from_str(
            &std::fs::read_to_string(&summary_path)
                .with_context(|| format!("reading {}", summary_path.display()))?,
        )
        .with_context(|| format!("parsing {}", summary_path.display()))?;
        let est_path = dir.join("estimates.csv");
        let est = if est_path.is_file() {
            Some(Table::load(&est_path)?)
        } else {
            None
        };
        RunData::from_tables(&truth, &summary, est.as_ref())
    }

    /// The run's data from its parsed files.
    pub fn from_tables(truth: &Table, summary: &Value, est: Option<&Table>) -> Result<RunData> {
        let col = |n: &str| truth.col(n).map(<[f64]>::to_vec);
        let foot = |axis: &str| -> Result<[Vec<f64>; 4]> {
            let mut v: [Vec<f64>; 4] = Default::default();
            for (leg, name) in LEGS.iter().enumerate() {
                v[leg] = col(&format!("foot_{axis}_{name}_m"))?;
            }
            Ok(v)
        };
        let foot_x_m = foot("x")?;
        let foot_z_m = foot("z")?;
        let contacts = truth.col("contacts")?;
        let touchdowns = rising_edges(contacts.len(), |row, leg| {
            (contacts[row] as u32) & (1 << leg) != 0
        })
        .map(|(row, leg)| Touchdown {
            leg,
            x_m: foot_x_m[leg][row],
            z_m: foot_z_m[leg][row],
        })
        .collect();
        let mut run = RunData {
            scenario: summary["scenario"].as_str().unwrap_or("?").to_owned(),
            seed: summary["seed"].as_u64().unwrap_or(0),
            t_s: col("t_s")?,
            x_m: col("x_m")?,
            z_m: col("z_m")?,
            roll_rad: col("roll_rad")?,
            pitch_rad: col("pitch_rad")?,
            height_above_ground_m: col("height_above_ground_m")?,
            ground_z_m: col("ground_z_m")?,
            foot_x_m,
            foot_z_m,
            touchdowns,
            stairs_profile: stairs_profile(&summary["world"]),
            estimates: None,
        };
        if let Some(e) = est {
            run.estimates = Some(run.join_estimates(truth.col("tick")?, e)?);
        }
        Ok(run)
    }

    fn join_estimates(&self, truth_tick: &[f64], e: &Table) -> Result<Estimates> {
        let by_tick: std::collections::HashMap<u64, usize> = truth_tick
            .iter()
            .enumerate()
            .map(|(row, t)| (*t as u64, row))
            .collect();
        let tick = e.col("tick")?;
        let keep: Vec<(usize, usize)> = tick
            .iter()
            .enumerate()
            .filter_map(|(i, t)| by_tick.get(&(*t as u64)).map(|row| (i, *row)))
            .collect();
        let gated = |ok: &[f64], v: &[f64]| -> Vec<Option<f64>> {
            keep.iter()
                .map(|&(i, _)| (ok[i] > 0.5).then_some(v[i]))
                .collect()
        };
        let body_ok = e.col("body_ok")?;
        let terrain_ok = e.col("terrain_ok")?;
        let contact_ok = e.col("contact_ok")?;
        let (yaw, b, c) = (e.col("yaw_rad")?, e.col("plane_b")?, e.col("plane_c")?);
        let plane = |along: &dyn Fn(f64, f64, f64) -> f64| -> Vec<Option<f64>> {
            keep.iter()
                .map(|&(i, _)| {
                    (terrain_ok[i] > 0.5 && body_ok[i] > 0.5).then(|| along(yaw[i], b[i], c[i]))
                })
                .collect()
        };
        let mut early = Vec::new();
        let mut late = Vec::new();
        for (leg, name) in LEGS.iter().enumerate() {
            let ef = e.col(&format!("early_{name}"))?;
            let lf = e.col(&format!("late_{name}"))?;
            let on = |f: &[f64], k: usize| contact_ok[k] > 0.5 && f[k] > 0.5;
            let mark = |k: usize| {
                let row = keep[k].1;
                Touchdown {
                    leg,
                    x_m: self.foot_x_m[leg][row],
                    z_m: self.foot_z_m[leg][row],
                }
            };
            for k in 1..keep.len() {
                let (i, p) = (keep[k].0, keep[k - 1].0);
                if on(ef, i) && !on(ef, p) {
                    early.push(mark(k));
                }
                if on(lf, p) && !on(lf, i) && contact_ok[i] > 0.5 {
                    late.push(mark(k));
                }
            }
        }
        Ok(Estimates {
            row: keep.iter().map(|&(_, row)| row).collect(),
            roll_rad: gated(body_ok, e.col("roll_rad")?),
            pitch_rad: gated(body_ok, e.col("pitch_rad")?),
            rel_height_m: gated(body_ok, e.col("rel_height_m")?),
            // ZYX angles: nose up (the plane rising along the heading) is a negative pitch, the
            // plane rising to the left a positive roll.
            plane_roll_rad: plane(&|yaw, b, c| (-b * yaw.sin() + c * yaw.cos()).atan()),
            plane_pitch_rad: plane(&|yaw, b, c| -(b * yaw.cos() + c * yaw.sin()).atan()),
            early,
            late,
        })
    }
}

/// (row, leg) of every rising edge of `on(row, leg)`; row 0 is no edge (nothing before it).
fn rising_edges(
    rows: usize,
    on: impl Fn(usize, usize) -> bool,
) -> impl Iterator<Item = (usize, usize)> {
    (1..rows).flat_map(move |row| {
        (0..4)
            .filter(|&leg| on(row, leg) && !on(row - 1, leg))
            .map(move |leg| (row, leg))
            .collect::<Vec<_>>()
    })
}

/// The stair flight of `summary.json`'s `world`, as (x, z) corners starting on the floor at
/// x = -inf (the caller clips), or None on other worlds.
fn stairs_profile(world: &Value) -> Option<Vec<(f64, f64)>> {
    let nums = |k: &str| -> Option<Vec<f64>> {
        world[k]
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
    };
    let mut edges = nums("up_edge_x_m")?;
    let mut treads = nums("up_tread_z_m")?;
    edges.extend(nums("down_edge_x_m").unwrap_or_default());
    treads.extend(nums("down_tread_z_m").unwrap_or_default());
    let mut corners = vec![(f64::NEG_INFINITY, 0.0)];
    let mut z = 0.0;
    for (x, next) in edges.iter().zip(&treads) {
        corners.push((*x, z));
        corners.push((*x, *next));
        z = *next;
    }
    corners.push((f64::INFINITY, z));
    Some(corners)
}

/// Every DECIMATE-th index of `n` rows, and the last one.
fn decimated(n: usize) -> impl Iterator<Item = usize> {
    (0..n)
        .step_by(DECIMATE)
        .chain((n > 0 && !(n - 1).is_multiple_of(DECIMATE)).then_some(n - 1))
}

/// Smallest and largest finite value of the series, padded by `pad` (or `fallback` when empty).
fn range_of<'a>(
    series: impl IntoIterator<Item = &'a f64>,
    pad: f64,
    fallback: (f64, f64),
) -> (f64, f64) {
    let (lo, hi) = series
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        fallback
    } else {
        (lo - pad, hi + pad)
    }
}

#[cfg(test)]
#[path = "tests.rs"]
mod tests;
