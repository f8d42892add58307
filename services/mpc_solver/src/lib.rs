//! mpc_solver core: MIT/CyberDog-style convex MPC on a single rigid body, solved by clarabel.
//! See README.md for the formulation and the clarabel settings.

pub mod bench;
pub mod head;
pub mod model;
pub mod params;
pub mod problem;
pub mod qp;
pub mod reference;
pub mod scenario;
pub mod serve;
pub mod solver;
pub mod wire;

pub use bench::{BLOCK_SOLVES, BenchConfig, BenchReport, BlockStats, SolverStats, run_benchmark};
pub use params::{Formulation, MpcParams, MpcParamsLoadError, MpcParamsValidateError};
pub use problem::{MAX_HORIZON, MpcInputError, MpcOutput, MpcProblemInput, MpcStatus};
pub use reference::ReferenceSolver;
pub use scenario::TrotScenario;
pub use solver::{MpcSetupError, MpcSolver, SolverCounters};
