//! QP assembly for both forms, into buffers sized for MAX_HORIZON at construction (no
//! allocation per solve). Constraint convention (clarabel): A z + s = b, s in
//! {0}^n_eq x R+^n_ineq, i.e. the first `n_eq` rows are equalities, the rest `A z <= b`.
//!
//! Per stance foot and step, 5 rows: fx - mu fz <= 0, -fx - mu fz <= 0, fy - mu fz <= 0,
//! -fy - mu fz <= 0, fz <= f_max. fz >= 0 is implied by the first two rows (their sum is
//! -2 mu fz <= 0, mu > 0), so it is not a separate row. Swing feet have no variables at all.
//!
//! clarabel sees scaled forces z_f = f / force_scale_n, the pyramid rows multiplied by
//! `friction_row_scale` and the f_max row as f_z / f_max <= 1 (`QpScaling`): the same QP, in
//! units where clarabel's start point and equilibration need fewer iterations (README.md).

// Matrix code indexes several arrays with the same row/column index: kept as index loops.
#![allow(clippy::needless_range_loop)]

use crate::head::Head;
use crate::model::{NX, Stage};
use crate::problem::{MAX_HORIZON, MpcProblemInput};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// Rows per stance foot per step.
pub const ROWS_PER_FOOT: usize = 5;
const MAX_FORCES: usize = MAX_HORIZON * 12;
const MAX_VARS: usize = MAX_HORIZON * NX + MAX_FORCES;

/// Where each step's stance forces live in the force vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Steps.
    pub horizon: usize,
    /// Stance bitmask per step.
    pub masks: [u8; MAX_HORIZON],
    /// Stance legs per step in increasing order (first `count[k]` valid).
    pub legs: [[usize; 4]; MAX_HORIZON],
    /// Stance feet per step.
    pub count: [usize; MAX_HORIZON],
    /// Index of the first force of step k in the force vector.
    pub force_offset: [usize; MAX_HORIZON],
    /// Force variables in total (3 per stance foot and step).
    pub n_force: usize,
}

impl Layout {
    /// Layout of a validated request.
    pub fn of(input: &MpcProblemInput) -> Self {
        let mut l = Self {
            horizon: input.horizon,
            masks: [0; MAX_HORIZON],
            legs: [[0; 4]; MAX_HORIZON],
            count: [0; MAX_HORIZON],
            force_offset: [0; MAX_HORIZON],
            n_force: 0,
        };
        for k in 0..input.horizon {
            l.masks[k] = input.stance_mask(k);
            l.force_offset[k] = l.n_force;
            for leg in 0..4 {
                if l.masks[k] & (1 << leg) != 0 {
                    l.legs[k][l.count[k]] = leg;
                    l.count[k] += 1;
                }
            }
            l.n_force += 3 * l.count[k];
        }
        l
    }

    /// Stance feet over the whole horizon.
    pub fn n_feet(&self) -> usize {
        self.n_force / 3
    }
}

/// One QP in clarabel's CSC form (P upper triangle).
#[derive(Debug, Clone, Default)]
pub struct QpData {
    /// Variables.
    pub n_var: usize,
    /// Equality rows (first).
    pub n_eq: usize,
    /// Inequality rows (after the equalities).
    pub n_ineq: usize,
    /// P column pointers.
    pub p_colptr: Vec<usize>,
    /// P row indices.
    pub p_rowval: Vec<usize>,
    /// P values.
    pub p_nzval: Vec<f64>,
    /// Linear cost.
    pub q: Vec<f64>,
    /// A column pointers.
    pub a_colptr: Vec<usize>,
    /// A row indices.
    pub a_rowval: Vec<usize>,
    /// A values.
    pub a_nzval: Vec<f64>,
    /// Right-hand side.
    pub b: Vec<f64>,
}

impl QpData {
    /// Buffers with capacity for the largest problem of either form.
    pub fn with_max_capacity() -> Self {
        let p_nnz = MAX_FORCES * (MAX_FORCES + 1) / 2 + MAX_VARS;
        let a_nnz = MAX_HORIZON * NX * 4 + MAX_FORCES * 16;
        let rows = MAX_HORIZON * NX + MAX_HORIZON * 4 * ROWS_PER_FOOT;
        Self {
            n_var: 0,
            n_eq: 0,
            n_ineq: 0,
            p_colptr: Vec::with_capacity(MAX_VARS + 1),
            p_rowval: Vec::with_capacity(p_nnz),
            p_nzval: Vec::with_capacity(p_nnz),
            q: Vec::with_capacity(MAX_VARS),
            a_colptr: Vec::with_capacity(MAX_VARS + 1),
            a_rowval: Vec::with_capacity(a_nnz),
            a_nzval: Vec::with_capacity(a_nnz),
            b: Vec::with_capacity(rows),
        }
    }

    fn clear(&mut self) {
        self.p_colptr.clear();
        self.p_rowval.clear();
        self.p_nzval.clear();
        self.q.clear();
        self.a_colptr.clear();
        self.a_rowval.clear();
        self.a_nzval.clear();
        self.b.clear();
    }

    fn push_a(&mut self, row: usize, val: f64) {
        self.a_rowval.push(row);
        self.a_nzval.push(val);
    }

    /// Friction-pyramid entries of scaled force component `comp` of the foot whose rows start at
    /// `row0` (pyramid rows times `friction_row`, the f_max row divided by f_max).
    fn push_friction(&mut self, row0: usize, comp: usize, mu: f64, sc: &QpScaling) {
        let fr = sc.friction_row;
        match comp {
            0 => {
                self.push_a(row0, fr);
                self.push_a(row0 + 1, -fr);
            }
            1 => {
                self.push_a(row0 + 2, fr);
                self.push_a(row0 + 3, -fr);
            }
            _ => {
                for r in 0..4 {
                    self.push_a(row0 + r, -mu * fr);
                }
                self.push_a(row0 + 4, sc.force_n / sc.f_max_n);
            }
        }
    }

    fn push_friction_rhs(&mut self, n_feet: usize) {
        for _ in 0..n_feet {
            self.b.extend_from_slice(&[0.0, 0.0, 0.0, 0.0, 1.0]);
        }
    }
}

/// Structural rows of column `i` of a stage's `a` (fixed for every yaw; see tests).
pub const A_PATTERN: [&[usize]; NX] = [
    &[0],
    &[1],
    &[2],
    &[3],
    &[4],
    &[5],
    &[0, 1, 6],
    &[0, 1, 7],
    &[2, 8],
    &[3, 9],
    &[4, 10],
    &[5, 11],
];

/// Structural rows of the `b` column of force component `comp` (fixed for every yaw and foot).
pub fn b_pattern(comp: usize) -> [usize; 8] {
    [0, 1, 2, 3 + comp, 6, 7, 8, 9 + comp]
}

/// How the clarabel QP is scaled (numerics only; the solution is unchanged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpScaling {
    /// Force unit: physical force = `force_n` * QP variable.
    pub force_n: f64,
    /// Factor on the pyramid rows (in scaled units).
    pub friction_row: f64,
    /// Normal-force bound; its row is written f_z / f_max <= 1.
    pub f_max_n: f64,
}

impl QpScaling {
    /// The scaling of a parameter set.
    pub fn from_params(p: &crate::params::MpcParams) -> Self {
        Self {
            force_n: p.force_scale_n,
            friction_row: p.friction_row_scale,
            f_max_n: p.f_max_n,
        }
    }
}

/// Cost weights shared by both forms (the force bound travels in `QpScaling`, which writes
/// the f_max rows).
#[derive(Debug, Clone, Copy)]
pub struct CostLimits {
    /// State weights.
    pub weights: [f64; NX],
    /// Force weight.
    pub alpha: f64,
}

impl CostLimits {
    /// The cost of a parameter set.
    pub fn from_params(p: &crate::params::MpcParams) -> Self {
        Self {
            weights: p.weights,
            alpha: p.alpha_force,
        }
    }
}

pub(crate) fn mat_vec(a: &[[f64; NX]; NX], x: &[f64]) -> [f64; NX] {
    let mut y = [0.0; NX];
    for (yi, row) in y.iter_mut().zip(a) {
        *yi = row.iter().zip(x).map(|(r, v)| r * v).sum();
    }
    y
}

/// Sparse form: z = [x_{m+1}..x_N, u_0..u_{N-1} (stance only)], the first m = `head.steps`
/// states condensed by `Head::build` (m = 0: every state is a variable); cost
/// sum (x-xref)'W(x-xref) + alpha|u|^2 written as 1/2 z'Pz + q'z (the constant dropped), forces
/// scaled by `sc`. Row block b holds x_{m+b+1} - a x_{m+b} - b u_{m+b} = c (+ a_m free_m).
pub fn build_sparse(
    l: &Layout,
    stages: &[Stage],
    input: &MpcProblemInput,
    cost: &CostLimits,
    sc: &QpScaling,
    head: &Head,
    qp: &mut QpData,
) {
    let cond = &head.cond;
    let n = l.horizon;
    let m = head.steps;
    let nxv = (n - m) * NX;
    // The head's forces (cond.cols, 0 when m = 0) come first in the force vector; cond holds
    // their condensed cost, 2 (Gamma'W Gamma + alpha I) and 2 Gamma'W (free - xref), in
    // physical units.
    let (hf, s) = (cond.cols, sc.force_n);
    qp.clear();
    qp.n_var = nxv + l.n_force;
    qp.n_eq = nxv;
    qp.n_ineq = l.n_feet() * ROWS_PER_FOOT;
    // P and q: states diagonal, head forces a dense block, the other forces diagonal.
    for j in 0..nxv {
        qp.p_colptr.push(qp.p_rowval.len());
        qp.p_rowval.push(j);
        let (k, i) = (j / NX + m, j % NX);
        qp.p_nzval.push(2.0 * cost.weights[i]);
        qp.q.push(-2.0 * cost.weights[i] * input.x_ref[k][i]);
    }
    let alpha = 2.0 * cost.alpha * s * s;
    for f in 0..l.n_force {
        qp.p_colptr.push(qp.p_rowval.len());
        if f < hf {
            for g in 0..=f {
                qp.p_rowval.push(nxv + g);
                qp.p_nzval.push(s * s * cond.hessian[f * hf + g]);
            }
            qp.q.push(s * cond.gradient[f]);
        } else {
            qp.p_rowval.push(nxv + f);
            qp.p_nzval.push(alpha);
            qp.q.push(0.0);
        }
    }
    qp.p_colptr.push(qp.p_rowval.len());
    // A: state columns x_t, t = m+1..N.
    for t in m + 1..=n {
        for i in 0..NX {
            qp.a_colptr.push(qp.a_rowval.len());
            qp.push_a((t - m - 1) * NX + i, 1.0);
            if t < n {
                for &r in A_PATTERN[i] {
                    qp.push_a((t - m) * NX + r, -stages[t].a[r][i]);
                }
            }
        }
    }
    // A: force columns (dynamics entries, then friction rows). Head forces act on x_{m+1}
    // through a_m gamma_m, whose rows stay inside b_pattern (property test in tests/model.rs).
    let mut foot = 0;
    for k in 0..n {
        for st in 0..l.count[k] {
            let leg = l.legs[k][st];
            for comp in 0..3 {
                qp.a_colptr.push(qp.a_rowval.len());
                if k >= m {
                    for r in b_pattern(comp) {
                        qp.push_a((k - m) * NX + r, -stages[k].b[r][3 * leg + comp] * s);
                    }
                } else if m < n {
                    let c = l.force_offset[k] + 3 * st + comp;
                    for r in b_pattern(comp) {
                        qp.push_a(r, -head.coupling[r][c] * s);
                    }
                }
                qp.push_friction(nxv + foot * ROWS_PER_FOOT, comp, input.mu, sc);
            }
            foot += 1;
        }
    }
    qp.a_colptr.push(qp.a_rowval.len());
    // b.
    if m < n {
        let a_free = mat_vec(&stages[m].a, &head.free_last);
        for i in 0..NX {
            qp.b.push(stages[m].c[i] + a_free[i]);
        }
        for k in m + 1..n {
            qp.b.extend_from_slice(&stages[k].c);
        }
    }
    qp.push_friction_rhs(l.n_feet());
}

/// Dense condensing workspace: X = free + Gamma U (states 1..n stacked, column-major Gamma),
/// n = the horizon (the condensed form) or its first steps (the sparse form's head, `head.rs`).
#[derive(Debug, Clone)]
pub struct Condensed {
    /// Free response (U = 0), 12 per condensed step.
    pub free: Vec<f64>,
    /// Gamma, rows x cols, column-major.
    pub gamma: Vec<f64>,
    /// sqrt(W) Gamma, same shape.
    weighted: Vec<f64>,
    /// Hessian 2(Gamma'W Gamma + alpha I), n_force^2, column-major (symmetric).
    pub hessian: Vec<f64>,
    /// Gradient 2 Gamma' W (free - xref).
    pub gradient: Vec<f64>,
    /// Rows of Gamma (12 per condensed step).
    pub rows: usize,
    /// Columns of Gamma (the forces of the condensed steps).
    pub cols: usize,
}

impl Condensed {
    /// Workspace for the largest horizon.
    pub fn with_max_capacity() -> Self {
        Self::with_capacity(MAX_HORIZON)
    }

    /// Workspace for condensing up to `steps` steps (four feet in each).
    pub fn with_capacity(steps: usize) -> Self {
        let (r, f) = (steps * NX, steps * 12);
        Self {
            free: vec![0.0; r],
            gamma: vec![0.0; r * f],
            weighted: vec![0.0; r * f],
            hessian: vec![0.0; f * f],
            gradient: vec![0.0; f],
            rows: 0,
            cols: 0,
        }
    }

    /// Condense the request: free response, Gamma, Hessian (faer GEMM) and gradient.
    pub fn build(
        &mut self,
        l: &Layout,
        stages: &[Stage],
        input: &MpcProblemInput,
        cost: &CostLimits,
    ) {
        self.build_first(l.horizon, l, stages, input, cost);
    }

    /// Condense only the first `steps` (<= horizon) steps: states x_1..x_steps as functions of
    /// the forces of steps 0..steps-1, and the cost of those states and forces.
    pub fn build_first(
        &mut self,
        steps: usize,
        l: &Layout,
        stages: &[Stage],
        input: &MpcProblemInput,
        cost: &CostLimits,
    ) {
        let n = steps.min(l.horizon);
        let rows = n * NX;
        let cols = if n < l.horizon {
            l.force_offset[n]
        } else {
            l.n_force
        };
        self.rows = rows;
        self.cols = cols;
        let mut x = input.x0;
        for k in 0..n {
            let ax = mat_vec(&stages[k].a, &x);
            for i in 0..NX {
                x[i] = ax[i] + stages[k].c[i];
            }
            self.free[k * NX..(k + 1) * NX].copy_from_slice(&x);
        }
        let gamma = &mut self.gamma[..rows * cols];
        gamma.fill(0.0);
        for j in 0..n {
            for s in 0..l.count[j] {
                let leg = l.legs[j][s];
                for comp in 0..3 {
                    let col = l.force_offset[j] + 3 * s + comp;
                    let c = &mut gamma[col * rows..(col + 1) * rows];
                    for i in 0..NX {
                        c[j * NX + i] = stages[j].b[i][3 * leg + comp];
                    }
                    for k in j + 1..n {
                        let y = mat_vec(&stages[k].a, &c[(k - 1) * NX..k * NX]);
                        c[k * NX..(k + 1) * NX].copy_from_slice(&y);
                    }
                }
            }
        }
        let sw = cost.weights.map(f64::sqrt);
        let weighted = &mut self.weighted[..rows * cols];
        for (idx, (w, g)) in weighted.iter_mut().zip(gamma.iter()).enumerate() {
            *w = g * sw[(idx % rows) % NX];
        }
        let wref = MatRef::from_column_major_slice(&weighted[..], rows, cols);
        let h = MatMut::from_column_major_slice_mut(&mut self.hessian[..cols * cols], cols, cols);
        matmul(h, Accum::Replace, wref.transpose(), wref, 2.0, Par::Seq);
        for i in 0..cols {
            self.hessian[i * cols + i] += 2.0 * cost.alpha;
        }
        for col in 0..cols {
            let c = &gamma[col * rows..(col + 1) * rows];
            let mut acc = 0.0;
            for (r, g) in c.iter().enumerate() {
                let (k, i) = (r / NX, r % NX);
                acc += g * cost.weights[i] * (self.free[r] - input.x_ref[k][i]);
            }
            self.gradient[col] = 2.0 * acc;
        }
    }

    /// Predicted states X = free + Gamma (force_n U) into `out` (12 per step); `u` in units of
    /// `force_n` newtons.
    pub fn predict(&self, u: &[f64], force_n: f64, out: &mut [[f64; NX]; MAX_HORIZON]) {
        for (r, f) in self.free[..self.rows].iter().enumerate() {
            let acc: f64 = (0..self.cols)
                .map(|c| self.gamma[c * self.rows + r] * u[c] * force_n)
                .sum();
            out[r / NX][r % NX] = f + acc;
        }
    }
}

/// Condensed form for clarabel: z = U / force_n, P = force_n^2 Hessian (upper triangle, every
/// entry structural), A = friction rows only.
pub fn build_condensed_qp(l: &Layout, cond: &Condensed, mu: f64, sc: &QpScaling, qp: &mut QpData) {
    let nf = l.n_force;
    qp.clear();
    qp.n_var = nf;
    qp.n_eq = 0;
    qp.n_ineq = l.n_feet() * ROWS_PER_FOOT;
    let s = sc.force_n;
    for j in 0..nf {
        qp.p_colptr.push(qp.p_rowval.len());
        for i in 0..=j {
            qp.p_rowval.push(i);
            qp.p_nzval.push(cond.hessian[j * nf + i] * s * s);
        }
        qp.q.push(cond.gradient[j] * s);
    }
    qp.p_colptr.push(qp.p_rowval.len());
    for j in 0..nf {
        qp.a_colptr.push(qp.a_rowval.len());
        qp.push_friction((j / 3) * ROWS_PER_FOOT, j % 3, mu, sc);
    }
    qp.a_colptr.push(qp.a_rowval.len());
    qp.push_friction_rhs(l.n_feet());
}
