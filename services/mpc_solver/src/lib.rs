//! mpc_solver core (see docs/ARCHITECTURE.md).
