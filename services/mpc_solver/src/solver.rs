//! The clarabel MPC solver with a cache of solvers per stance-pattern sequence (update in place).

use crate::head::Head;
use crate::model::{RigidBody, Stage, discretise};
use crate::params::{Formulation, MpcParams, MpcParamsValidateError};
use crate::problem::{MAX_HORIZON, MpcOutput, MpcProblemInput, MpcStatus, OUTPUT_STEPS};
use crate::qp::{
    Condensed, CostLimits, Layout, QpData, QpScaling, build_condensed_qp, build_sparse,
};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use thiserror::Error;

/// Setting up the solver failed.
#[derive(Debug, Error)]
pub enum MpcSetupError {
    /// Parameters invalid.
    #[error(transparent)]
    Params(#[from] MpcParamsValidateError),
    /// clarabel rejected the settings.
    #[error("clarabel settings rejected: {0}")]
    Settings(String),
}

/// Identifies a sparsity pattern: horizon and the number of stance feet per step. Which legs
/// are in stance changes only values, never the pattern: every stance foot's three force columns
/// have the same rows (`b_pattern`, friction rows), whichever leg it is. So all trot windows
/// share one solver, and the left/right and front/back mirror windows of a transition too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PatternKey {
    horizon: usize,
    stance_counts: [usize; MAX_HORIZON],
}

struct CacheEntry {
    key: PatternKey,
    solver: DefaultSolver<f64>,
    last_used: u64,
}

/// Counters for benches and diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolverCounters {
    /// Solves served by updating a cached clarabel solver.
    pub cache_hits: u64,
    /// Solves that had to build a clarabel solver (allocates, ~0.2-0.5 ms).
    pub cache_misses: u64,
}

/// Convex MPC core. `new` builds the workspaces; `solve` maps one request to one answer.
pub struct MpcSolver {
    params: MpcParams,
    body: RigidBody,
    settings: DefaultSettings<f64>,
    stages: [Stage; MAX_HORIZON],
    qp: QpData,
    cond: Condensed,
    head: Box<Head>,
    cache: Vec<CacheEntry>,
    clock: u64,
    counters: SolverCounters,
}

/// clarabel settings derived from the parameters; every departure from clarabel's default is
/// explained on the corresponding `MpcParams` field and in README.md.
pub fn clarabel_settings(p: &MpcParams) -> Result<DefaultSettings<f64>, MpcSetupError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(p.max_iterations)
        .tol_gap_abs(p.tol_gap_abs)
        .tol_gap_rel(p.tol_gap_rel)
        .tol_feas(p.tol_feas)
        .iterative_refinement_enable(p.iterative_refinement)
        .max_step_fraction(p.max_step_fraction)
        .static_regularization_enable(p.static_regularization_constant > 0.0)
        .static_regularization_constant(p.static_regularization_constant)
        .equilibrate_enable(p.equilibrate)
        // Presolve would drop rows and forbid update-in-place; our rows are all meaningful.
        .presolve_enable(false)
        // Structural zeros (e.g. sin(yaw) = 0) must stay so the pattern never changes.
        .input_sparse_dropzeros(false)
        // qdldl: faer-sparse pulls a second faer and was slower (NOTES.md).
        .direct_solve_method("qdldl".to_string())
        .build()
        .map_err(|e| MpcSetupError::Settings(e.to_string()))
}

impl MpcSolver {
    /// Validate the parameters and allocate every workspace.
    pub fn new(params: MpcParams) -> Result<Self, MpcSetupError> {
        params.validate()?;
        let settings = clarabel_settings(&params)?;
        Ok(Self {
            body: RigidBody::new(params.mass_kg, params.inertia_body_kg_m2),
            cache: Vec::with_capacity(params.solver_cache_size),
            params,
            settings,
            stages: [Stage::default(); MAX_HORIZON],
            qp: QpData::with_max_capacity(),
            cond: Condensed::with_max_capacity(),
            head: Box::default(),
            clock: 0,
            counters: SolverCounters::default(),
        })
    }

    /// Parameters in use.
    pub fn params(&self) -> &MpcParams {
        &self.params
    }

    /// Cache counters since `new`.
    pub fn counters(&self) -> SolverCounters {
        self.counters
    }

    /// Solve one request. Rejected input: no solve, `out` keeps its data except tick/horizon.
    /// Unusable solves (max iterations, failure) zero `out`'s forces and prediction.
    pub fn solve(&mut self, input: &MpcProblemInput, out: &mut MpcOutput) -> MpcStatus {
        if let Err(status) = out.begin(input) {
            return status;
        }
        let layout = Layout::of(input);
        let cost = CostLimits::from_params(&self.params);
        let scaling = QpScaling::from_params(&self.params);
        discretise_horizon(&self.body, input, &mut self.stages);
        let stages = &self.stages[..input.horizon];
        match self.params.formulation {
            Formulation::Sparse => {
                let m = self.params.condensed_head_steps;
                self.head.build(m, &layout, stages, input, &cost);
                let head = &self.head;
                build_sparse(&layout, stages, input, &cost, &scaling, head, &mut self.qp);
            }
            Formulation::Condensed => {
                self.cond.build(&layout, stages, input, &cost);
                build_condensed_qp(&layout, &self.cond, input.mu, &scaling, &mut self.qp);
            }
        }
        let key = PatternKey {
            horizon: input.horizon,
            stance_counts: layout.count,
        };
        let Some(idx) = self.prepare_solver(key) else {
            out.clear_solution();
            return MpcStatus::Failed;
        };
        let solver = &mut self.cache[idx].solver;
        solver.solve();
        let sol = &solver.solution;
        out.iterations = sol.iterations;
        let status = match sol.status {
            SolverStatus::Solved => MpcStatus::Solved,
            SolverStatus::AlmostSolved => MpcStatus::AlmostSolved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => MpcStatus::MaxIterations,
            _ => MpcStatus::Failed,
        };
        if !status.is_usable() || !sol.x.iter().all(|v| v.is_finite()) {
            out.clear_solution();
            return if status.is_usable() {
                MpcStatus::Failed
            } else {
                status
            };
        }
        let x = &sol.x;
        match self.params.formulation {
            Formulation::Sparse => {
                let m = self.head.steps;
                let nxv = (input.horizon - m) * 12;
                let u = &x[nxv..];
                write_forces(&layout, u, scaling.force_n, out);
                out.predicted_x = [[0.0; 12]; MAX_HORIZON];
                // The condensed head's states x_1..x_m (none when m = 0).
                self.head
                    .cond
                    .predict(u, scaling.force_n, &mut out.predicted_x);
                for (k, row) in out.predicted_x[m..input.horizon].iter_mut().enumerate() {
                    row.copy_from_slice(&x[k * 12..(k + 1) * 12]);
                }
            }
            Formulation::Condensed => {
                write_forces(&layout, x, scaling.force_n, out);
                out.predicted_x = [[0.0; 12]; MAX_HORIZON];
                self.cond.predict(x, scaling.force_n, &mut out.predicted_x);
            }
        }
        status
    }

    /// Find (and update in place) or build the clarabel solver for `key`; index into the cache.
    fn prepare_solver(&mut self, key: PatternKey) -> Option<usize> {
        self.clock += 1;
        if let Some(i) = self.cache.iter().position(|e| e.key == key) {
            let qp = &self.qp;
            let s = &mut self.cache[i].solver;
            let updated = s.update_P(&qp.p_nzval).is_ok()
                && s.update_q(&qp.q).is_ok()
                && s.update_A(&qp.a_nzval).is_ok()
                && s.update_b(&qp.b).is_ok();
            if updated {
                self.cache[i].last_used = self.clock;
                self.counters.cache_hits += 1;
                return Some(i);
            }
            self.cache.swap_remove(i);
        }
        self.counters.cache_misses += 1;
        let solver = self.build_solver()?;
        let entry = CacheEntry {
            key,
            solver,
            last_used: self.clock,
        };
        if self.cache.len() < self.params.solver_cache_size {
            self.cache.push(entry);
            Some(self.cache.len() - 1)
        } else {
            let lru = self
                .cache
                .iter()
                .enumerate()
                .min_by_key(|(_, e)| e.last_used)
                .map(|(i, _)| i)?;
            self.cache[lru] = entry;
            Some(lru)
        }
    }

    fn build_solver(&self) -> Option<DefaultSolver<f64>> {
        let qp = &self.qp;
        let p = CscMatrix::new(
            qp.n_var,
            qp.n_var,
            qp.p_colptr.clone(),
            qp.p_rowval.clone(),
            qp.p_nzval.clone(),
        );
        let a = CscMatrix::new(
            qp.n_eq + qp.n_ineq,
            qp.n_var,
            qp.a_colptr.clone(),
            qp.a_rowval.clone(),
            qp.a_nzval.clone(),
        );
        let mut cones = Vec::with_capacity(2);
        if qp.n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(qp.n_eq));
        }
        cones.push(SupportedConeT::NonnegativeConeT(qp.n_ineq));
        DefaultSolver::new(&p, &qp.q, &a, &qp.b, &cones, self.settings.clone()).ok()
    }
}

/// Discretise every stage, linearised at the reference yaw of its start (x0 for step 0).
pub fn discretise_horizon(
    body: &RigidBody,
    input: &MpcProblemInput,
    stages: &mut [Stage; MAX_HORIZON],
) {
    for (k, st) in stages[..input.horizon].iter_mut().enumerate() {
        let yaw = if k == 0 {
            input.x0[2]
        } else {
            input.x_ref[k - 1][2]
        };
        discretise(body, yaw, &input.r_foot_world_m, input.dt_s, st);
    }
}

/// Scatter the first steps' stance forces (force vector order of `Layout`, in units of
/// `force_n` newtons) into `out`.
pub fn write_forces(l: &Layout, u: &[f64], force_n: f64, out: &mut MpcOutput) {
    out.forces_world_n = [[[0.0; 3]; 4]; OUTPUT_STEPS];
    for k in 0..OUTPUT_STEPS.min(l.horizon) {
        for s in 0..l.count[k] {
            let o = l.force_offset[k] + 3 * s;
            out.forces_world_n[k][l.legs[k][s]] =
                [u[o] * force_n, u[o + 1] * force_n, u[o + 2] * force_n];
        }
    }
}
