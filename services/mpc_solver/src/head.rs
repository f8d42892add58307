//! Condensing of the first `m` steps of the sparse form ("head"): x_1..x_m are eliminated,
//! x_j = free_j + Gamma_j u_head, where u_head = the stance forces of steps 0..m-1.
//!
//! Why: clarabel's QDLDL factorisation is bound by its per-row overhead, not by flops (README,
//! "Where the time goes"). Each condensed step removes 12 state columns and 12 dynamics rows
//! from the KKT system; the price is a dense block over the head forces in P, which stays small
//! for a few steps. The QP is the same: only variables are substituted.

// Matrix code indexes several arrays with the same row/column index: kept as index loops.
#![allow(clippy::needless_range_loop)]

use crate::model::{NX, Stage};
use crate::problem::MpcProblemInput;
use crate::qp::{Layout, mat_vec};

/// Most steps that may be condensed (bounds the workspace; `MpcParams` validates against it).
pub const MAX_HEAD_STEPS: usize = 4;
/// Most head force variables: 4 feet x 3 components per condensed step.
pub const MAX_HEAD_FORCES: usize = MAX_HEAD_STEPS * 12;

/// Workspace of the head condensing (fixed size, no allocation).
#[derive(Debug, Clone)]
pub struct Head {
    /// Steps condensed in the current build (<= horizon, <= MAX_HEAD_STEPS).
    pub steps: usize,
    /// Head force variables (3 per stance foot of steps 0..steps-1).
    pub n_force: usize,
    /// free[j] = x_j with zero head forces; free[0] = x0.
    pub free: [[f64; NX]; MAX_HEAD_STEPS + 1],
    /// gamma[j][r][c] = d x_j[r] / d u_head[c] (physical forces), j = 1..=steps.
    pub gamma: [[[f64; MAX_HEAD_FORCES]; NX]; MAX_HEAD_STEPS + 1],
    /// sum_j gamma_j' W gamma_j (n_force x n_force, row-major in the first n_force entries).
    pub hessian: [[f64; MAX_HEAD_FORCES]; MAX_HEAD_FORCES],
    /// sum_j gamma_j' W (free_j - xref_j).
    pub gradient: [f64; MAX_HEAD_FORCES],
    /// a_m gamma_m: how the head forces enter the dynamics rows of x_{m+1}.
    pub coupling: [[f64; MAX_HEAD_FORCES]; NX],
}

impl Default for Head {
    fn default() -> Self {
        Self {
            steps: 0,
            n_force: 0,
            free: [[0.0; NX]; MAX_HEAD_STEPS + 1],
            gamma: [[[0.0; MAX_HEAD_FORCES]; NX]; MAX_HEAD_STEPS + 1],
            hessian: [[0.0; MAX_HEAD_FORCES]; MAX_HEAD_FORCES],
            gradient: [0.0; MAX_HEAD_FORCES],
            coupling: [[0.0; MAX_HEAD_FORCES]; NX],
        }
    }
}

impl Head {
    /// Condense the first `min(steps, horizon, MAX_HEAD_STEPS)` steps of a validated request.
    pub fn build(
        &mut self,
        steps: usize,
        l: &Layout,
        stages: &[Stage],
        input: &MpcProblemInput,
        weights: &[f64; NX],
    ) {
        let m = steps.min(l.horizon).min(MAX_HEAD_STEPS);
        self.steps = m;
        self.n_force = if m < l.horizon {
            l.force_offset[m]
        } else {
            l.n_force
        };
        let nf = self.n_force;
        self.free[0] = input.x0;
        for j in 1..=m {
            let ax = mat_vec(&stages[j - 1].a, &self.free[j - 1]);
            for i in 0..NX {
                self.free[j][i] = ax[i] + stages[j - 1].c[i];
            }
            // gamma_j = a_{j-1} gamma_{j-1} on the earlier forces, b_{j-1} on step j-1's.
            let k = j - 1;
            for r in 0..NX {
                for c in 0..l.force_offset[k] {
                    self.gamma[j][r][c] = (0..NX)
                        .map(|i| stages[k].a[r][i] * self.gamma[k][i][c])
                        .sum();
                }
                for s in 0..l.count[k] {
                    let leg = l.legs[k][s];
                    for comp in 0..3 {
                        self.gamma[j][r][l.force_offset[k] + 3 * s + comp] =
                            stages[k].b[r][3 * leg + comp];
                    }
                }
                // Forces of later head steps do not act on x_j yet.
                let done = l.force_offset[k] + 3 * l.count[k];
                self.gamma[j][r][done..nf].fill(0.0);
            }
        }
        for a in 0..nf {
            for b in 0..nf {
                self.hessian[a][b] = (1..=m)
                    .map(|j| {
                        (0..NX)
                            .map(|r| self.gamma[j][r][a] * weights[r] * self.gamma[j][r][b])
                            .sum::<f64>()
                    })
                    .sum();
            }
            self.gradient[a] = (1..=m)
                .map(|j| {
                    (0..NX)
                        .map(|r| {
                            self.gamma[j][r][a]
                                * weights[r]
                                * (self.free[j][r] - input.x_ref[j - 1][r])
                        })
                        .sum::<f64>()
                })
                .sum();
        }
        if m < l.horizon && m > 0 {
            for r in 0..NX {
                for c in 0..nf {
                    self.coupling[r][c] = (0..NX)
                        .map(|i| stages[m].a[r][i] * self.gamma[m][i][c])
                        .sum();
                }
            }
        }
    }

    /// State x_j (1 <= j <= steps) for head forces `u` given in units of `force_n` newtons.
    pub fn state(&self, j: usize, u: &[f64], force_n: f64) -> [f64; NX] {
        let mut x = self.free[j];
        for (r, xr) in x.iter_mut().enumerate() {
            *xr += (0..self.n_force)
                .map(|c| self.gamma[j][r][c] * u[c] * force_n)
                .sum::<f64>();
        }
        x
    }
}
