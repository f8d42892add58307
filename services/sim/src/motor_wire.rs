//! Which codec each simulated motor speaks: the driver's configured wire (protocol and
//! per-motor ranges, can_driver's `WireConfig`), so sim and driver agree by construction.

use can_driver::protocol::{MotorCodec, ProtocolKind, WireConfig};
use can_driver::{DriverConfig, MOTORS_PER_LEG, NUM_LEGS};

use crate::core::{MOTORS_PER_BUS, NUM_BUSES};

const _: () = assert!(MOTORS_PER_BUS == MOTORS_PER_LEG && NUM_BUSES == NUM_LEGS);

/// The driver's motor layout is not the simulator's.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotorWireBuildError {
    #[error(
        "joints.motor_ids[{leg}] is {ids:?}: the simulated motors of a bus answer to ids 1, 2, 3 \
         (abad, hip, knee)"
    )]
    MotorIds {
        leg: usize,
        ids: [u8; MOTORS_PER_LEG],
    },
}

/// One codec per simulated motor, indexed like the sim's joints (bus * 3 + motor id - 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorWire {
    pub codecs: [MotorCodec; NUM_BUSES * MOTORS_PER_BUS],
}

impl MotorWire {
    /// The codecs of `wire` (its motor slot k answers to id k + 1).
    pub fn new(wire: &WireConfig) -> Self {
        let c = wire.codecs();
        Self {
            codecs: std::array::from_fn(|j| c[j / MOTORS_PER_BUS][j % MOTORS_PER_BUS]),
        }
    }

    /// A protocol with its default settings (tests, tools).
    pub fn defaults(kind: ProtocolKind) -> Self {
        Self::new(&WireConfig::defaults(kind))
    }
}

/// The sim's codecs from the driver's config (whose motor ids must be the sim's 1, 2, 3).
pub fn motor_wire(driver: &DriverConfig) -> Result<MotorWire, MotorWireBuildError> {
    for (leg, ids) in driver.joints.motor_ids.iter().enumerate() {
        if *ids != [1, 2, 3] {
            return Err(MotorWireBuildError::MotorIds { leg, ids: *ids });
        }
    }
    Ok(MotorWire::new(&driver.wire()))
}
