//! Solver parameters (model, weights, limits, clarabel settings), loaded from TOML.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Which QP form is handed to clarabel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// States and forces are variables, dynamics are equalities (banded KKT, sparse factor).
    Sparse,
    /// States eliminated (MIT form): dense Hessian over the forces only.
    Condensed,
}

/// Parameters of the convex MPC. Every field is required in the TOML (no serde defaults):
/// weights and limits shape the forces sent to the motors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcParams {
    /// Lumped single-rigid-body mass.
    pub mass_kg: f64,
    /// Principal body inertia diag(Ixx, Iyy, Izz) in the body frame.
    pub inertia_body_kg_m2: [f64; 3],
    /// State weights (roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz); >= 0.
    pub weights: [f64; 12],
    /// Force weight (per N^2, every force component); > 0 keeps the condensed Hessian definite.
    pub alpha_force: f64,
    /// Upper bound on every stance foot's normal force.
    pub f_max_n: f64,
    /// clarabel iteration cap; hitting it is reported as `MpcStatus::MaxIterations`.
    pub max_iterations: u32,
    /// Which QP form clarabel solves (see README: sparse is faster at p99).
    pub formulation: Formulation,
    /// clarabel `tol_gap_abs` (default 1e-8). 1e-4 is ample: the objective is in N^2*weights,
    /// a gap of 1e-4 moves first-step forces by far less than 0.1 N.
    pub tol_gap_abs: f64,
    /// clarabel `tol_gap_rel` (default 1e-8). Kept tiny on purpose: the sparse objective carries a
    /// large constant offset, so a loose relative gap stops early with forces several N off.
    pub tol_gap_rel: f64,
    /// clarabel `tol_feas` (default 1e-8). 1e-4 m / rad residual in the dynamics is far below
    /// the model error of the single rigid body.
    pub tol_feas: f64,
    /// clarabel iterative refinement of each KKT solve (default on). Off: measured ~30 % cost for
    /// no accuracy gain at these tolerances.
    pub iterative_refinement: bool,
    /// clarabel `max_step_fraction` (default 0.99): the share of the step to the cone boundary
    /// taken each iteration. Bolder steps save iterations on this well-conditioned QP (see
    /// README.md "clarabel settings" for the measurement).
    pub max_step_fraction: f64,
    /// clarabel static KKT regularisation constant (default 1e-8).
    pub static_regularization_constant: f64,
    /// clarabel Ruiz equilibration (default on). Note that update-in-place keeps the scaling
    /// computed when a cached solver was built.
    pub equilibrate: bool,
    /// Unit of the QP's force variables (f = force_scale_n * z_f). Numerics only: the solution
    /// is the same, but with forces of order 1 clarabel's start point and equilibration fit
    /// better (README.md "Scaling": 8.19 -> 6.4 iterations with `friction_row_scale`).
    pub force_scale_n: f64,
    /// Factor on every friction-pyramid row (in scaled force units); numerics only, measured
    /// (README.md "Scaling"). The f_max row is always normalised to f_z / f_max <= 1.
    pub friction_row_scale: f64,
    /// Sparse form: how many leading steps are condensed (their states substituted, see
    /// `head.rs`); 0..=4. Fewer KKT rows, a small dense block in P; same QP (README, "Head").
    pub condensed_head_steps: usize,
    /// How many clarabel solvers (one per distinct stance-pattern sequence) are kept for
    /// update-in-place; a miss rebuilds one (allocates). >= 1.
    pub solver_cache_size: usize,
}

/// A parameter failed validation; names the field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MpcParamsValidateError {
    /// Field is NaN/inf or out of its allowed range.
    #[error("mpc parameter `{field}` out of range: {reason}")]
    OutOfRange {
        /// Field name as in the TOML.
        field: &'static str,
        /// What is required.
        reason: &'static str,
    },
}

/// Loading the TOML file failed.
#[derive(Debug, Error)]
pub enum MpcParamsLoadError {
    /// File could not be read.
    #[error("cannot read mpc config {path}")]
    Io {
        /// Path tried.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax or schema error (unknown or missing field).
    #[error("cannot parse mpc config")]
    Parse(#[from] toml::de::Error),
    /// Parsed but invalid.
    #[error(transparent)]
    Invalid(#[from] MpcParamsValidateError),
}

fn check(
    ok: bool,
    field: &'static str,
    reason: &'static str,
) -> Result<(), MpcParamsValidateError> {
    if ok {
        Ok(())
    } else {
        Err(MpcParamsValidateError::OutOfRange { field, reason })
    }
}

impl MpcParams {
    /// CyberDog 2 values from the public controller (SPEC.md section 3) and NOTES.md tuning.
    pub fn cyberdog2_defaults() -> Self {
        Self {
            mass_kg: 8.3644,
            inertia_body_kg_m2: [0.0764, 0.1784, 0.1976],
            weights: [
                1.25, 1.25, 2.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 1.5, 1.5, 0.2,
            ],
            alpha_force: 4e-5,
            f_max_n: 150.0,
            max_iterations: 50,
            formulation: Formulation::Sparse,
            tol_gap_abs: 1e-4,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-4,
            iterative_refinement: false,
            max_step_fraction: 0.999,
            force_scale_n: 30.0,
            friction_row_scale: 7.5,
            condensed_head_steps: 2,
            static_regularization_constant: 1e-8,
            equilibrate: true,
            solver_cache_size: 64,
        }
    }

    /// Parse and validate a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, MpcParamsLoadError> {
        let p: Self = toml::from_str(text)?;
        p.validate()?;
        Ok(p)
    }

    /// Read, parse and validate a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Self, MpcParamsLoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| MpcParamsLoadError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text)
    }

    /// Check every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), MpcParamsValidateError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        check(pos(self.mass_kg), "mass_kg", "finite and > 0")?;
        check(
            self.inertia_body_kg_m2.iter().all(|&v| pos(v)),
            "inertia_body_kg_m2",
            "finite and > 0",
        )?;
        check(
            self.weights.iter().all(|&v| v.is_finite() && v >= 0.0),
            "weights",
            "finite and >= 0",
        )?;
        check(pos(self.alpha_force), "alpha_force", "finite and > 0")?;
        check(pos(self.f_max_n), "f_max_n", "finite and > 0")?;
        check(
            (1..=1000).contains(&self.max_iterations),
            "max_iterations",
            "1..=1000",
        )?;
        let tol = |v: f64| v.is_finite() && v > 0.0 && v < 1.0;
        check(tol(self.tol_gap_abs), "tol_gap_abs", "in (0, 1)")?;
        check(tol(self.tol_gap_rel), "tol_gap_rel", "in (0, 1)")?;
        check(tol(self.tol_feas), "tol_feas", "in (0, 1)")?;
        check(
            self.max_step_fraction.is_finite()
                && self.max_step_fraction >= 0.5
                && self.max_step_fraction < 1.0,
            "max_step_fraction",
            "in [0.5, 1)",
        )?;
        let scale = |v: f64| v.is_finite() && (1e-3..=1e3).contains(&v);
        check(scale(self.force_scale_n), "force_scale_n", "in [1e-3, 1e3]")?;
        check(
            scale(self.friction_row_scale),
            "friction_row_scale",
            "in [1e-3, 1e3]",
        )?;
        check(
            self.static_regularization_constant.is_finite()
                && self.static_regularization_constant >= 0.0
                && self.static_regularization_constant < 1e-2,
            "static_regularization_constant",
            "in [0, 1e-2)",
        )?;
        check(
            self.condensed_head_steps <= crate::head::MAX_HEAD_STEPS,
            "condensed_head_steps",
            "0..=4",
        )?;
        check(
            (1..=256).contains(&self.solver_cache_size),
            "solver_cache_size",
            "1..=256",
        )?;
        Ok(())
    }
}
