//! Where the stair edges are, as the feet found them: a blind robot cannot see a nose, but
//! every tread it stood on bounds the risers around it. Footfalls are grouped into levels by
//! height; between two levels next to each other along the heading there is an edge, no
//! further back than the last foot on the level before it and no further on than the first foot
//! on the level after it. With two edges of one flight the run is known and the next edges
//! ahead are predicted. The planner publishes how many edges it knows (`edges_known`).
//!
//! Measured and not kept (docs/STAIRS.md): moving every landing out of a band around each edge
//! (0.05 m on the nose's side, 0.03 m at a riser's foot) changed nothing at 0.08 m and 0.12 m
//! (20/20 vs 20/20, 7/20 vs 7/20, 6/20 vs 6/20) and halved the 0.15 m runs that climbed the
//! whole flight (3 and 2 of 10 vs 6). The map stays for what uses the edges next (a swing timed
//! to clear a known riser).

use nalgebra::Vector2;
use serde::Deserialize;

use super::footfall::FootfallMemory;
use super::{NON_NEGATIVE, check, nonneg, pos};
use crate::params::PlannerParamsValidateError;

/// Edges kept (measured and predicted).
const MAX_EDGES: usize = 8;
/// Footfalls the memory keeps at most (6 per leg).
const MAX_FALLS: usize = 24;
/// A foot on a nose can have its centre this far short of the edge and stay on the tread.
const NOSE_OVERHANG_M: f64 = 0.01;

/// `[stairs.edges]` of the planner config.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeParams {
    /// Levels whose footfalls overlap by more than this along the heading have no edge between
    /// them (a slope, a turn, the same height on both sides of a landing).
    pub max_overlap_m: f64,
    /// Edges predicted ahead of the last one measured (0: none), when the run is known.
    pub predicted: usize,
    /// The run is believed only in [min_run_m, max_run_m].
    pub min_run_m: f64,
    pub max_run_m: f64,
}

impl EdgeParams {
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        check(
            nonneg(self.max_overlap_m),
            "stairs.edges.max_overlap_m",
            NON_NEGATIVE,
        )?;
        check(
            pos(self.min_run_m) && self.max_run_m.is_finite() && self.max_run_m > self.min_run_m,
            "stairs.edges.min_run_m",
            "must satisfy 0 < min_run_m < max_run_m",
        )?;
        check(
            self.predicted <= 4,
            "stairs.edges.predicted",
            "must be in 0..=4",
        )
    }
}

/// An edge across the heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Position along the model's heading.
    pub s_m: f64,
    /// The upper tread lies ahead (an edge met going up).
    pub upper_ahead: bool,
    /// The levels' heights behind and ahead of the edge.
    pub z_behind_m: f64,
    pub z_ahead_m: f64,
    /// Measured from footfalls on both sides, or predicted from the run.
    pub measured: bool,
}

/// The edges fitted on the newest footfalls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairEdges {
    edges: [Option<Edge>; MAX_EDGES],
    /// The unit heading the edges' `s_m` are measured along.
    heading_xy: [f64; 2],
    /// Where the footfalls end along the heading (heights are known between them).
    s_span_m: (f64, f64),
    pub run_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Level {
    z_sum_m: f64,
    n: usize,
    s_min_m: f64,
    s_max_m: f64,
}

impl Level {
    fn z_m(&self) -> f64 {
        self.z_sum_m / self.n as f64
    }
    fn s_mid_m(&self) -> f64 {
        0.5 * (self.s_min_m + self.s_max_m)
    }
}

impl StairEdges {
    /// No edges known.
    pub fn none() -> Self {
        Self {
            edges: [None; MAX_EDGES],
            heading_xy: [1.0, 0.0],
            s_span_m: (0.0, 0.0),
            run_m: None,
        }
    }

    /// Fits the edges on every footfall of `memory`, along `heading_xy` (a unit vector);
    /// footfalls whose heights differ by more than `level_gap_m` are on different levels.
    /// `foot_radius_m`: a foot against a riser has its centre this far in front of the face.
    pub fn fit(
        p: &EdgeParams,
        memory: &FootfallMemory,
        heading_xy: [f64; 2],
        level_gap_m: f64,
        foot_radius_m: f64,
    ) -> Self {
        let mut out = Self {
            heading_xy,
            ..Self::none()
        };
        let h = Vector2::new(heading_xy[0], heading_xy[1]);
        // (s, z) of every footfall, sorted by height.
        let mut sz = [(0.0, 0.0); MAX_FALLS];
        let mut n = 0;
        for f in memory.all().take(MAX_FALLS) {
            sz[n] = (h.dot(&f.p_world_m.xy()), f.p_world_m.z);
            n += 1;
        }
        if n == 0 {
            return out;
        }
        let sz = &mut sz[..n];
        sz.sort_unstable_by(|a, b| a.1.total_cmp(&b.1));
        out.s_span_m = sz.iter().fold((f64::MAX, f64::MIN), |(lo, hi), (s, _)| {
            (lo.min(*s), hi.max(*s))
        });
        // Levels: runs of heights without a gap.
        let mut levels = [Level::default(); MAX_FALLS];
        let mut k = 0;
        for (i, &(s, z)) in sz.iter().enumerate() {
            if i > 0 && z - sz[i - 1].1 > level_gap_m {
                k += 1;
            }
            let l = &mut levels[k];
            if l.n == 0 {
                (l.s_min_m, l.s_max_m) = (s, s);
            }
            l.z_sum_m += z;
            l.n += 1;
            l.s_min_m = l.s_min_m.min(s);
            l.s_max_m = l.s_max_m.max(s);
        }
        let levels = &mut levels[..=k];
        levels.sort_unstable_by(|a, b| a.s_mid_m().total_cmp(&b.s_mid_m()));
        // An edge between each pair of levels next to each other along the heading.
        let mut m = 0;
        for w in levels.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b.s_min_m < a.s_max_m - p.max_overlap_m || m == MAX_EDGES {
                continue;
            }
            let upper_ahead = b.z_m() > a.z_m();
            // Going up the last foot behind may stand against the riser and the first ahead
            // on the nose; going down the other way round.
            let (lo, hi) = if upper_ahead {
                (a.s_max_m + foot_radius_m, b.s_min_m + NOSE_OVERHANG_M)
            } else {
                (a.s_max_m - NOSE_OVERHANG_M, b.s_min_m - foot_radius_m)
            };
            out.edges[m] = Some(Edge {
                s_m: 0.5 * (lo + hi),
                upper_ahead,
                z_behind_m: a.z_m(),
                z_ahead_m: b.z_m(),
                measured: true,
            });
            m += 1;
        }
        out.run_m = out.fit_run(p, m);
        if let (Some(run), Some(last)) = (out.run_m, m.checked_sub(1).and_then(|i| out.edges[i])) {
            let dz = last.z_ahead_m - last.z_behind_m;
            let mut z = last.z_ahead_m;
            for k in 1..=p.predicted {
                let s = last.s_m + run * k as f64;
                // Feet stood past a predicted edge at the same height: no edge there.
                if m == MAX_EDGES || s < out.s_span_m.1 {
                    continue;
                }
                out.edges[m] = Some(Edge {
                    s_m: s,
                    upper_ahead: last.upper_ahead,
                    z_behind_m: z,
                    z_ahead_m: z + dz,
                    measured: false,
                });
                z += dz;
                m += 1;
            }
        }
        out
    }

    /// The run: the mean spacing of consecutive measured edges of one direction, when it is a
    /// plausible run.
    fn fit_run(&self, p: &EdgeParams, m: usize) -> Option<f64> {
        let (mut sum, mut n) = (0.0, 0);
        for i in 1..m {
            let (a, b) = (self.edges[i - 1]?, self.edges[i]?);
            if a.upper_ahead == b.upper_ahead {
                sum += b.s_m - a.s_m;
                n += 1;
            }
        }
        let run = sum / n as f64;
        (n > 0 && (p.min_run_m..=p.max_run_m).contains(&run)).then_some(run)
    }

    /// Going up, a landing at `xy_m` (world) within `behind_m` before an edge with its upper
    /// tread ahead, or less than `past_m` past it (on the nose), is moved forward along the
    /// fit's heading to `past_m` past the edge: the moved landing's xy and the upper level's
    /// height. None where no edge is that near, or for edges met going down.
    pub fn clear_up(&self, xy_m: [f64; 2], behind_m: f64, past_m: f64) -> Option<([f64; 2], f64)> {
        let h = self.heading_xy;
        let s_m = h[0] * xy_m[0] + h[1] * xy_m[1];
        self.edges()
            .find(|e| e.upper_ahead && s_m >= e.s_m - behind_m && s_m < e.s_m + past_m)
            .map(|e| {
                let ds = e.s_m + past_m - s_m;
                ([xy_m[0] + ds * h[0], xy_m[1] + ds * h[1]], e.z_ahead_m)
            })
    }

    pub fn edges(&self) -> impl Iterator<Item = Edge> + '_ {
        self.edges.iter().flatten().copied()
    }

    /// Height of the level at `s_m`, where the footfalls tell it (between the first and the
    /// last footfall along the heading).
    pub fn level_z_m(&self, s_m: f64) -> Option<f64> {
        if s_m < self.s_span_m.0 || s_m > self.s_span_m.1 {
            return None;
        }
        let mut z = None;
        for e in self.edges().filter(|e| e.measured) {
            if s_m < e.s_m {
                return Some(z.unwrap_or(e.z_behind_m));
            }
            z = Some(e.z_ahead_m);
        }
        z
    }
}

#[cfg(test)]
#[path = "edges_tests.rs"]
mod tests;
