//! Condensing of the first `m` steps of the sparse form ("head"): x_1..x_m are eliminated,
//! x_j = free_j + Gamma_j u_head, where u_head = the stance forces of steps 0..m-1.
//!
//! Why: clarabel's QDLDL factorisation is bound by its per-row overhead, not by flops (README,
//! "Where the time goes"). Each condensed step removes 12 state columns and 12 dynamics rows
//! from the KKT system; the price is a dense block over the head forces in P, which stays small
//! for a few steps. The QP is the same: only variables are substituted. The condensing itself
//! is `qp::Condensed::build_first`; this adds how the head enters the first kept state.

// Matrix code indexes several arrays with the same row/column index: kept as index loops.
#![allow(clippy::needless_range_loop)]

use crate::model::{NX, Stage};
use crate::problem::MpcProblemInput;
use crate::qp::{Condensed, CostLimits, Layout};

/// Most steps that may be condensed (bounds the workspace; `MpcParams` validates against it).
pub const MAX_HEAD_STEPS: usize = 4;
/// Most head force variables: 4 feet x 3 components per condensed step.
pub const MAX_HEAD_FORCES: usize = MAX_HEAD_STEPS * 12;

/// The head of one request (no allocation after `new`).
#[derive(Debug, Clone)]
pub struct Head {
    /// The condensing of the head steps (their states, forces and cost).
    pub cond: Condensed,
    /// Steps condensed in the current build (<= horizon, <= MAX_HEAD_STEPS).
    pub steps: usize,
    /// x_m with zero head forces (x0 when m = 0): the affine part of the first kept state's row.
    pub free_last: [f64; NX],
    /// a_m gamma_m: how the head forces (physical units) enter the dynamics rows of x_{m+1}.
    pub coupling: [[f64; MAX_HEAD_FORCES]; NX],
}

impl Default for Head {
    fn default() -> Self {
        Self {
            cond: Condensed::with_capacity(MAX_HEAD_STEPS),
            steps: 0,
            free_last: [0.0; NX],
            coupling: [[0.0; MAX_HEAD_FORCES]; NX],
        }
    }
}

impl Head {
    /// Condense the first `min(steps, horizon, MAX_HEAD_STEPS)` steps of a validated request
    /// and derive the head's coupling into x_{m+1}.
    pub fn build(
        &mut self,
        steps: usize,
        l: &Layout,
        stages: &[Stage],
        input: &MpcProblemInput,
        cost: &CostLimits,
    ) {
        let m = steps.min(l.horizon).min(MAX_HEAD_STEPS);
        self.steps = m;
        let cond = &mut self.cond;
        cond.build_first(m, l, stages, input, cost);
        if m == 0 {
            self.free_last = input.x0;
            return;
        }
        self.free_last
            .copy_from_slice(&cond.free[(m - 1) * NX..m * NX]);
        if m < l.horizon {
            let rows = cond.rows;
            for r in 0..NX {
                for c in 0..cond.cols {
                    let g = &cond.gamma[c * rows + (m - 1) * NX..c * rows + m * NX];
                    self.coupling[r][c] = (0..NX).map(|i| stages[m].a[r][i] * g[i]).sum();
                }
            }
        }
    }
}
