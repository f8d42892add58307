//! estimator core (see docs/ARCHITECTURE.md).
