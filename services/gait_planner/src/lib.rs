//! gait_planner core (see docs/ARCHITECTURE.md).
