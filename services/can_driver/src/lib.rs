//! can_driver: the robot's clock and its only link to the motors.
//!
//! - [`protocol`]: CAN frame codecs (CyberGear, MIT mini-cheetah), both directions, so the
//!   simulator's motor model speaks the same bytes.
//! - [`bus`]: the [`bus::CanBus`] transport trait, SocketCAN and an in-memory test double.
//! - [`safety`]: the pure layer that makes every command finite, in range and fresh.
//! - [`core`]: the per-tick core (`DriverCore::step`), no I/O, no allocation after `new`.
//! - [`startup`]: the motor start-up, confirmed by the motors' replies, retried, bounded.
//! - [`config`]: `DriverConfig` (TOML, strict).

// Tests may unwrap; the library itself may not (workspace lints).
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod bus;
pub mod config;
pub mod core;
pub mod protocol;
pub mod safety;
pub mod serve;
pub mod shm_bus;
pub mod startup;

pub use crate::config::{ConfigLoadError, ConfigValidateError, DriverConfig};
pub use crate::core::{BusFrames, DriverCore, SensorOut};
pub use crate::protocol::{
    CanFrame, FrameDecodeError, MotorCommand, MotorFeedback, MotorProtocol, MotorRequest,
    ProtocolKind,
};
pub use crate::safety::{JointMode, JointTarget, JointTargets, SafetyRequest};

/// Legs (= buses), in order FR, FL, RR, RL.
pub const NUM_LEGS: usize = 4;
/// Motors per leg (= per bus): abad, hip, knee.
pub const MOTORS_PER_LEG: usize = 3;
/// Joints in total; index = leg * 3 + motor slot.
pub const NUM_JOINTS: usize = NUM_LEGS * MOTORS_PER_LEG;

// The driver's joint layout is the robot model's.
const _: () = assert!(NUM_LEGS == robot::NUM_LEGS);
const _: () = assert!(MOTORS_PER_LEG == robot::JOINTS_PER_LEG);
const _: () = assert!(NUM_JOINTS == robot::NUM_JOINTS);
