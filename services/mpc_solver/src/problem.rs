//! Request / answer types (plain fixed-size data for the shm wire) and input validation.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Longest horizon the fixed-size messages can carry.
pub const MAX_HORIZON: usize = 16;
/// Legs in message order.
pub const LEGS: [&str; 4] = ["FR", "FL", "RR", "RL"];
/// Steps of the horizon whose forces are returned.
pub const OUTPUT_STEPS: usize = 2;

/// One MPC request. All vectors in the world frame, z up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcProblemInput {
    /// Tick of the request; echoed in `MpcOutput::tick` so the consumer can judge freshness.
    pub tick: u64,
    /// Steps in the horizon, 1..=MAX_HORIZON.
    pub horizon: usize,
    /// Step length (s), > 0.
    pub dt_s: f64,
    /// Friction coefficient of the pyramid, > 0.
    pub mu: f64,
    /// roll pitch yaw (rad), p_world (m), omega_world (rad/s), v_world (m/s).
    pub x0: [f64; 12],
    /// Reference for steps 1..=horizon (entry k is step k+1); entries past `horizon` ignored.
    pub x_ref: [[f64; 12]; MAX_HORIZON],
    /// 1 = stance, 0 = swing, per step 0..horizon-1 (legs FR, FL, RR, RL). Step 0 must have a
    /// stance foot (a request for pure flight has nothing to optimise); later all-swing steps
    /// (flight phases) are allowed.
    pub contact: [[u8; 4]; MAX_HORIZON],
    /// Foot position minus CoM, world frame, held over the horizon.
    pub r_foot_world_m: [[f64; 3]; 4],
}

impl MpcProblemInput {
    /// A standing request at rest: all feet down, reference = x0. Handy base for tests and benches.
    pub fn standing(horizon: usize, dt_s: f64, mu: f64, x0: [f64; 12]) -> Self {
        Self {
            tick: 0,
            horizon,
            dt_s,
            mu,
            x0,
            x_ref: [x0; MAX_HORIZON],
            contact: [[1; 4]; MAX_HORIZON],
            r_foot_world_m: [
                [0.164, -0.136, -0.25],
                [0.164, 0.136, -0.25],
                [-0.164, -0.136, -0.25],
                [-0.164, 0.136, -0.25],
            ],
        }
    }

    /// Bitmask of stance legs at `step` (bit i = leg i).
    pub fn stance_mask(&self, step: usize) -> u8 {
        let mut m = 0u8;
        for (leg, &c) in self.contact[step].iter().enumerate() {
            if c == 1 {
                m |= 1 << leg;
            }
        }
        m
    }

    /// Reject bad requests before any work; see `MpcInputError`.
    pub fn validate(&self) -> Result<(), MpcInputError> {
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(MpcInputError::HorizonOutOfRange {
                horizon: self.horizon,
            });
        }
        if !self.dt_s.is_finite() {
            return Err(MpcInputError::NonFinite { field: "dt_s" });
        }
        if self.dt_s <= 0.0 {
            return Err(MpcInputError::DtNotPositive);
        }
        if !self.mu.is_finite() {
            return Err(MpcInputError::NonFinite { field: "mu" });
        }
        if self.mu <= 0.0 {
            return Err(MpcInputError::MuNotPositive);
        }
        if !self.x0.iter().all(|v| v.is_finite()) {
            return Err(MpcInputError::NonFinite { field: "x0" });
        }
        if !self.x_ref[..self.horizon]
            .iter()
            .all(|x| x.iter().all(|v| v.is_finite()))
        {
            return Err(MpcInputError::NonFinite { field: "x_ref" });
        }
        if !self
            .r_foot_world_m
            .iter()
            .all(|r| r.iter().all(|v| v.is_finite()))
        {
            return Err(MpcInputError::NonFinite {
                field: "r_foot_world_m",
            });
        }
        for (step, row) in self.contact[..self.horizon].iter().enumerate() {
            for (leg, &c) in row.iter().enumerate() {
                if c > 1 {
                    return Err(MpcInputError::BadContactFlag {
                        step,
                        leg,
                        value: c,
                    });
                }
            }
        }
        if self.stance_mask(0) == 0 {
            return Err(MpcInputError::NoStanceInFirstStep);
        }
        Ok(())
    }
}

/// Why a request was rejected (no solve attempted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error, Serialize)]
pub enum MpcInputError {
    /// `horizon` is 0 or above MAX_HORIZON.
    #[error("horizon {horizon} outside 1..={MAX_HORIZON}")]
    HorizonOutOfRange {
        /// Requested horizon.
        horizon: usize,
    },
    /// A NaN or infinity in the named field.
    #[error("non-finite value in {field}")]
    NonFinite {
        /// Field name.
        field: &'static str,
    },
    /// `dt_s <= 0`.
    #[error("dt_s must be > 0")]
    DtNotPositive,
    /// `mu <= 0`.
    #[error("mu must be > 0")]
    MuNotPositive,
    /// A contact flag other than 0/1 (inconsistent schedule).
    #[error("contact flag {value} at step {step} leg {leg} is not 0 or 1")]
    BadContactFlag {
        /// Step index.
        step: usize,
        /// Leg index.
        leg: usize,
        /// The bad value.
        value: u8,
    },
    /// No stance foot in the first step.
    #[error("no stance foot in the first step")]
    NoStanceInFirstStep,
}

impl MpcInputError {
    /// Wire code (1..); 0 is never used.
    pub fn code(&self) -> u8 {
        match self {
            Self::HorizonOutOfRange { .. } => 1,
            Self::NonFinite { .. } => 2,
            Self::DtNotPositive => 3,
            Self::MuNotPositive => 4,
            Self::BadContactFlag { .. } => 5,
            Self::NoStanceInFirstStep => 6,
        }
    }
}

/// Outcome of one solve. Degraded outcomes are values, never panics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum MpcStatus {
    /// Converged to the configured tolerances.
    Solved,
    /// Converged to clarabel's reduced tolerances; forces usable.
    AlmostSolved,
    /// Iteration cap hit; output forces are zeroed (do not use).
    MaxIterations,
    /// Numerical failure / infeasibility certificate; output forces zeroed.
    Failed,
    /// Bad input; nothing solved; output untouched except `tick`/`horizon`.
    RejectedInput(MpcInputError),
}

impl MpcStatus {
    /// Wire code: 0 Solved, 1 AlmostSolved, 2 MaxIterations, 3 Failed, 16 + input error code.
    pub fn code(&self) -> u8 {
        match self {
            Self::Solved => 0,
            Self::AlmostSolved => 1,
            Self::MaxIterations => 2,
            Self::Failed => 3,
            Self::RejectedInput(e) => 16 + e.code(),
        }
    }

    /// True when the output forces may be applied.
    pub fn is_usable(&self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

/// Answer to one request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpcOutput {
    /// Tick of the request this answers.
    pub tick: u64,
    /// Ground reaction forces ON the robot, world frame, for steps 0 and 1; swing feet exactly 0.
    pub forces_world_n: [[[f64; 3]; 4]; OUTPUT_STEPS],
    /// Predicted state after steps 1..=horizon (entries past `horizon` are 0).
    pub predicted_x: [[f64; 12]; MAX_HORIZON],
    /// Solver iterations (clarabel IPM iterations; quadprog: constraints added).
    pub iterations: u32,
    /// Horizon of the request.
    pub horizon: usize,
}

impl Default for MpcOutput {
    fn default() -> Self {
        Self {
            tick: 0,
            forces_world_n: [[[0.0; 3]; 4]; OUTPUT_STEPS],
            predicted_x: [[0.0; 12]; MAX_HORIZON],
            iterations: 0,
            horizon: 0,
        }
    }
}

impl MpcOutput {
    /// Common start of every solver's `solve`: echo the request's tick and horizon, reset the
    /// iteration count, and validate the input (a rejection is returned as the solve's status).
    pub fn begin(&mut self, input: &MpcProblemInput) -> Result<(), MpcStatus> {
        self.tick = input.tick;
        self.horizon = input.horizon;
        self.iterations = 0;
        input.validate().map_err(MpcStatus::RejectedInput)
    }

    /// Zero forces and prediction (used when a solve is not usable).
    pub fn clear_solution(&mut self) {
        self.forces_world_n = [[[0.0; 3]; 4]; OUTPUT_STEPS];
        self.predicted_x = [[0.0; 12]; MAX_HORIZON];
    }
}
