//! Independent reference: the condensed QP solved by a dense Goldfarb-Idnani active-set solver
//! (`quadprog` crate). Used by tests and the benchmark to check clarabel; allocates per solve.

use crate::model::{RigidBody, Stage};
use crate::params::{MpcParams, MpcParamsValidateError};
use crate::problem::{MAX_HORIZON, MpcOutput, MpcProblemInput, MpcStatus};
use crate::qp::{Condensed, CostLimits, Layout, ROWS_PER_FOOT};
use crate::solver::{discretise_horizon, write_forces};

/// quadprog on the condensed form of the same request.
pub struct ReferenceSolver {
    params: MpcParams,
    body: RigidBody,
    stages: [Stage; MAX_HORIZON],
    cond: Condensed,
    hessian: Vec<f64>,
    amat: Vec<f64>,
    bvec: Vec<f64>,
}

impl ReferenceSolver {
    /// Same parameters as the clarabel solver (only model, weights and limits are used).
    pub fn new(params: MpcParams) -> Result<Self, MpcParamsValidateError> {
        params.validate()?;
        Ok(Self {
            body: RigidBody::new(params.mass_kg, params.inertia_body_kg_m2),
            params,
            stages: [Stage::default(); MAX_HORIZON],
            cond: Condensed::with_max_capacity(),
            hessian: Vec::new(),
            amat: Vec::new(),
            bvec: Vec::new(),
        })
    }

    /// Solve; `iterations` reports the constraints added to the active set.
    pub fn solve(&mut self, input: &MpcProblemInput, out: &mut MpcOutput) -> MpcStatus {
        if let Err(status) = out.begin(input) {
            return status;
        }
        let l = Layout::of(input);
        let cost = CostLimits::from_params(&self.params);
        discretise_horizon(&self.body, input, &mut self.stages);
        self.cond
            .build(&l, &self.stages[..input.horizon], input, &cost);
        let nf = l.n_force;
        let rows = l.n_feet() * ROWS_PER_FOOT;
        self.hessian.clear();
        self.hessian
            .extend_from_slice(&self.cond.hessian[..nf * nf]);
        self.amat.clear();
        self.amat.resize(rows * nf, 0.0);
        self.bvec.clear();
        for foot in 0..l.n_feet() {
            let r0 = foot * ROWS_PER_FOOT;
            let (fx, fy, fz) = (3 * foot, 3 * foot + 1, 3 * foot + 2);
            let row = |r: usize, c: usize| (r0 + r) * nf + c;
            self.amat[row(0, fx)] = 1.0;
            self.amat[row(1, fx)] = -1.0;
            self.amat[row(2, fy)] = 1.0;
            self.amat[row(3, fy)] = -1.0;
            for r in 0..4 {
                self.amat[row(r, fz)] = -input.mu;
            }
            self.amat[row(4, fz)] = 1.0;
            self.bvec
                .extend_from_slice(&[0.0, 0.0, 0.0, 0.0, self.params.f_max_n]);
        }
        match quadprog::solve_qp(
            &mut self.hessian,
            &self.cond.gradient[..nf],
            &self.amat,
            &self.bvec,
            0,
            false,
        ) {
            Ok(sol) => {
                out.iterations = u32::try_from(sol.iter).unwrap_or(u32::MAX);
                write_forces(&l, &sol.sol, 1.0, out);
                out.predicted_x = [[0.0; 12]; MAX_HORIZON];
                self.cond.predict(&sol.sol, 1.0, &mut out.predicted_x);
                MpcStatus::Solved
            }
            Err(_) => {
                out.clear_solution();
                MpcStatus::Failed
            }
        }
    }
}
