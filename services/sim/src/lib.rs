//! sim core: a MuJoCo world with the CyberDog 2 model, per-joint motor models and four simulated
//! CAN buses speaking the driver's own codec. The process shell (main.rs) wraps [`SimCore`].

pub mod config;
pub mod core;
pub mod envelope;
pub mod fall;
pub mod faults;
pub mod mjcf;
pub mod motor;
pub mod motor_wire;
pub mod serve;
pub mod stairs;
pub mod stairs_score;
pub mod wire;
pub mod world_flags;

pub use config::{
    BusParams, ImuNoiseParams, MotorModelParams, PhysicsParams, Scenario, SimConfigLoadError,
    SimModelParams, StartPose, Terrain,
};
pub use core::{
    BusReplies, BusTickStats, CONTACT_FORCE_THRESHOLD_N, GroundTruth, ImuSample,
    MAX_FRAMES_PER_BUS, MOTORS_PER_BUS, NUM_BUSES, SimConfig, SimCore, SimSetupError,
    SimTickOutput, TICK_S, leg_mask,
};
pub use motor::MotorActivity;
pub use motor_wire::{MotorWire, MotorWireBuildError, motor_wire};
pub use stairs::{StairGeometry, StairsWorldDraw, draw_stairs_world};
