//! Fixed-layout messages exchanged between stairdog processes over iceoryx2 shared memory.
//!
//! Rules every type here follows (DESIGN.md section 3):
//! - `#[repr(C)]`, fixed size, only plain numbers and arrays valid for *every* bit pattern: no `bool`,
//!   no Rust enums, no `Option`. Enumerations travel as `u8` and are converted with `TryFrom`, so a
//!   corrupt or foreign value is a rejection, never undefined behaviour.
//! - Explicit padding (`_pad*` fields, always written as zero) and compile-time size/offset checks,
//!   so a layout change is a compile error, not a silent mismatch between processes built apart.
//! - Versioned type names (`…V1`, `#[type_name("stairdog.SensorFrame.v1")]`): iceoryx2 refuses to
//!   connect ports whose type names differ, so an old binary cannot misread a new layout.
//! - Every message starts with a [`Header`]; freshness is judged from `tick`/`seq`, never from the
//!   mere arrival of a sample (a dead publisher's last sample can still be received).
//! - Every reader calls [`Validate::validate`] and treats a rejected message as missing.
//!
//! Units and frames are in the field names: `_rad`, `_m`, `_n`, `_nm`, `_s`, `_ns`; `_world`
//! (odometry frame, z up), `_body` (trunk frame: x forward, y left, z up).

use iceoryx2::prelude::ZeroCopySend;

mod bytes;
mod enums;
mod messages;
pub mod sim_faults;
pub mod topics;
mod validate;

pub mod counters;
pub use bytes::MessageBytes;
pub use enums::*;
pub use messages::*;
pub use sim_faults::{SimFaultKind, SimFaultParseError, SimFaultSpec};
pub use validate::{MessageRejectError, Validate, check_fresh, finite, in_range};

/// Legs, in the project-wide order FR, FL, RR, RL.
pub const NUM_LEGS: usize = 4;
/// Service-specific counters in every heartbeat (meaning documented per service in `counters`).
/// 20 since `Heartbeat.v2` (the driver's safety entry ticks filled the 16 of v1).
pub const HEARTBEAT_COUNTERS: usize = 24;
/// Joints: index = 3 * leg + {0 abad, 1 hip, 2 knee}.
pub const NUM_JOINTS: usize = 12;
/// Largest MPC horizon a message can carry.
pub const MAX_HORIZON: usize = 16;
/// MPC state size (roll, pitch, yaw, p_world, omega_world, v_world); gravity is implicit.
pub const MPC_STATES: usize = 12;
/// Number of forces per leg the solution carries ahead (first steps of the horizon).
pub const MPC_FORCE_STEPS: usize = 2;
/// CAN buses on the robot: one per leg, three motors each.
pub const NUM_BUSES: usize = 4;
/// Frames per bus per tick a batch can carry (3 motion frames + start/stop sequences).
pub const MAX_FRAMES_PER_BUS: usize = 8;
/// The control period: 500 Hz.
pub const TICK_NS: u64 = 2_000_000;
/// The control period in seconds.
pub const TICK_S: f64 = 0.002;

/// The tick of the driver's last CAN batch to the simulator at its shutdown (the motors'
/// damping and stop frames): no control tick's, so tick-keyed consumers skip it.
pub const SHUTDOWN_TICK: u64 = u64::MAX;

/// Common header of every message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("stairdog.Header.v1")]
pub struct Header {
    /// Control tick this message belongs to (the SensorFrame tick it was computed from).
    pub tick: u64,
    /// CLOCK_MONOTONIC time when SensorFrame(tick) was sampled.
    pub t_sensor_ns: u64,
    /// CLOCK_MONOTONIC time when this message was published.
    pub t_publish_ns: u64,
    /// Per-publisher sequence number, +1 per message; a restart starts again at 1.
    pub seq: u64,
    /// Step time (ns) spent on this tick's chain up to this message's publication: the compute
    /// time carried by the input that triggered the producer, plus the producer's own step time
    /// so far (waits excluded). The driver compares the command's value with the command budget,
    /// so a slow chain is visible in lockstep too, where nothing runs late by the wall clock.
    pub compute_ns: u64,
}

/// Size of [`Header`] in bytes (every message starts with one).
pub const HEADER_BYTES: usize = 40;
const _: () = assert!(core::mem::size_of::<Header>() == HEADER_BYTES);
