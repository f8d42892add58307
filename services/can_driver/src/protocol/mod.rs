//! Motor wire protocols: one plain frame type and two codecs behind [`MotorProtocol`].
//!
//! Both ends of the bus live here (driver side and motor side) so the simulator's motor
//! model speaks exactly the bytes the driver speaks; there is no second implementation to
//! drift.

mod cybergear;
mod mit;
mod wire;

pub use cybergear::{
    CYBERGEAR_Q_MAX_SAMPLE_CODE_RAD, CYBERGEAR_Q_MAX_TABLES_RAD, CYBERGEAR_RANGES, CyberGear,
    FAULT_ENCODER_HALL, FAULT_ENCODER_MAGNETIC, FAULT_OVER_CURRENT, FAULT_OVER_TEMPERATURE,
    FAULT_UNCALIBRATED, FAULT_UNDER_VOLTAGE, MODE_CALIBRATION, MODE_RESET, MODE_RUN,
};
pub use mit::{
    MIT_RANGES, MIT_REPLY_LEN_BEN_KATZ, MIT_REPLY_LEN_CUBEMARS, MIT_REPLY_TAU_MAX_BEN_KATZ_NM,
    MitCheetah, MitFirmware,
};
pub use wire::{CyberGearWireConfig, MitWireConfig, MotorCodec, PositionHalfRange, WireConfig};

/// `fault_bits` bit 6: a fault without a CyberGear bit of its own (CubeMars error codes 3, 6
/// and unknown ones).
pub const FAULT_OTHER: u8 = 1 << 6;

use serde::Deserialize;

/// Highest motor id either protocol accepts; 0 is reserved (broadcast / host on MIT).
pub const MAX_MOTOR_ID: u8 = 127;

/// `mode` value for protocols whose reply carries no mode (MIT).
pub const MODE_NOT_REPORTED: u8 = 0xFF;

/// A classic CAN 2.0 frame as plain data (no flags, no remote/error frames).
///
/// `id` is the bare 11- or 29-bit identifier; `len` is the DLC (0..=8). Only
/// `data[..len]` is meaningful; constructors zero the rest so frames compare by value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CanFrame {
    pub id: u32,
    pub extended: bool,
    pub len: u8,
    pub data: [u8; 8],
}

impl CanFrame {
    /// Highest 11-bit identifier.
    pub const MAX_STANDARD_ID: u32 = 0x7FF;
    /// Highest 29-bit identifier.
    pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

    /// A frame with an 8-byte payload.
    pub fn new(id: u32, extended: bool, data: [u8; 8]) -> Self {
        Self {
            id,
            extended,
            len: 8,
            data,
        }
    }

    /// The valid part of the payload (never panics, even for a hand-built `len > 8`).
    pub fn payload(&self) -> &[u8] {
        let n = usize::from(self.len).min(self.data.len());
        &self.data[..n]
    }

    /// Whether id and length fit the CAN 2.0 format (a bus refuses anything else).
    pub fn is_well_formed(&self) -> bool {
        let max_id = if self.extended {
            Self::MAX_EXTENDED_ID
        } else {
            Self::MAX_STANDARD_ID
        };
        self.len <= 8 && self.id <= max_id
    }
}

/// One motion command in the motor's own frame (after direction/offset mapping).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorCommand {
    pub q_rad: f64,
    pub dq_rad_s: f64,
    pub kp_nm_rad: f64,
    pub kd_nm_s_rad: f64,
    pub tau_ff_nm: f64,
}

/// One motor reply, decoded.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorFeedback {
    pub q_rad: f64,
    pub dq_rad_s: f64,
    pub tau_nm: f64,
    /// 0.0 where the protocol does not report it (MIT).
    pub temperature_c: f64,
    /// CyberGear fault field (`FAULT_*` bits, 0 = healthy); always 0 on MIT.
    pub fault_bits: u8,
    /// CyberGear mode (`MODE_*`); [`MODE_NOT_REPORTED`] on MIT.
    pub mode: u8,
}

/// What the host can ask of a motor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotorRequest {
    Motion(MotorCommand),
    Enable,
    /// MIT has no fault clearing: `clear_faults` is not on its wire (decodes as `false`).
    Stop {
        clear_faults: bool,
    },
    /// Makes the present position the motor's zero. Dangerous: only on explicit config.
    SetZero,
}

/// Why a received frame was not accepted. The caller counts it; it is never fatal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameDecodeError {
    #[error("payload is {got} bytes, expected {expected}")]
    WrongLength { expected: u8, got: u8 },
    #[error("frame has a {} id, the protocol uses {} ids",
        if *.extended { "29-bit" } else { "11-bit" },
        if *.extended { "11-bit" } else { "29-bit" })]
    WrongIdFormat { extended: bool },
    #[error("identifier {0:#x} does not fit its format")]
    IdOutOfRange(u32),
    #[error("unknown or unexpected frame type {0}")]
    UnknownType(u8),
    #[error("motor id {0} is outside 1..=127")]
    BadMotorId(u32),
    #[error("payload is not valid for frame type {0}")]
    BadPayload(u8),
}

/// Value ranges of a protocol's motion fields (the uint mapping spans exactly these).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionRanges {
    pub q_rad: [f64; 2],
    pub dq_rad_s: [f64; 2],
    pub kp_nm_rad: [f64; 2],
    pub kd_nm_s_rad: [f64; 2],
    /// Torque of the motion command.
    pub tau_nm: [f64; 2],
    /// Torque of the reply (wider than the command's on Ben Katz's current MIT firmware).
    pub reply_tau_nm: [f64; 2],
}

/// A motor wire protocol, both directions.
///
/// Encoders never panic: non-finite or out-of-range inputs are clamped into range and NaN
/// maps to the in-range value nearest zero (rejecting them is the safety layer's job).
pub trait MotorProtocol: Send + Sync {
    /// Human-readable name for logs.
    fn name(&self) -> &'static str;
    /// Ranges of the motion fields on this wire.
    fn ranges(&self) -> &MotionRanges;
    /// Driver side: the id of the motor that sent a reply (the frame's envelope checked, its
    /// values not decoded), to pick that motor's codec before [`MotorProtocol::decode_feedback`].
    fn reply_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError>;
    /// Motor side: the id a request is addressed to (envelope checked, values not decoded).
    fn request_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError>;
    /// Driver side: a request to one motor.
    fn encode_request(&self, host_id: u8, motor_id: u8, req: &MotorRequest) -> CanFrame;
    /// Driver side: a motor reply -> (motor id, feedback).
    fn decode_feedback(&self, frame: &CanFrame) -> Result<(u8, MotorFeedback), FrameDecodeError>;
    /// Motor side: a host request -> (addressed motor id, request).
    fn decode_request(&self, frame: &CanFrame) -> Result<(u8, MotorRequest), FrameDecodeError>;
    /// Motor side: a reply from `motor_id` to the host.
    fn encode_feedback(&self, host_id: u8, motor_id: u8, fb: &MotorFeedback) -> CanFrame;
}

/// Protocol selection in config: `protocol = "cybergear" | "mit"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
pub enum ProtocolKind {
    #[serde(rename = "cybergear")]
    CyberGear,
    #[serde(rename = "mit")]
    Mit,
}

impl ProtocolKind {
    /// The codec of this kind with its default settings (CyberGear: the manual's tables;
    /// MIT: Ben Katz's current firmware). Configured codecs come from [`WireConfig`].
    pub fn default_codec(&self) -> MotorCodec {
        match self {
            ProtocolKind::CyberGear => MotorCodec::CyberGear(CyberGear::TABLES),
            ProtocolKind::Mit => MotorCodec::Mit(MitCheetah::BEN_KATZ),
        }
    }
}

/// Maps `x` in `[min, max]` onto `0..=2^bits-1`, rounding to nearest.
///
/// Saturates out-of-range input; NaN becomes the in-range value nearest 0. The vendor
/// firmwares truncate instead; rounding halves the worst error and stays within one
/// quantum of either convention.
pub(crate) fn float_to_uint(x: f64, min: f64, max: f64, bits: u32) -> u32 {
    let max_int = f64::from((1u32 << bits) - 1);
    let x = if x.is_nan() { 0.0 } else { x };
    let x = x.clamp(min, max);
    let v = ((x - min) * max_int / (max - min)).round();
    // `as` saturates, and v is already within [0, max_int].
    v as u32
}

/// Inverse of [`float_to_uint`].
pub(crate) fn uint_to_float(u: u32, min: f64, max: f64, bits: u32) -> f64 {
    let max_int = f64::from((1u32 << bits) - 1);
    f64::from(u) * (max - min) / max_int + min
}

/// One least-significant bit of a `bits`-wide field over `range`.
pub fn quantum(range: [f64; 2], bits: u32) -> f64 {
    (range[1] - range[0]) / f64::from((1u32 << bits) - 1)
}

pub(crate) fn check_motor_id(id: u32) -> Result<u8, FrameDecodeError> {
    match u8::try_from(id) {
        Ok(m) if (1..=MAX_MOTOR_ID).contains(&m) => Ok(m),
        _ => Err(FrameDecodeError::BadMotorId(id)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_saturates_and_maps_nan_to_nearest_zero() {
        assert_eq!(float_to_uint(1e9, -12.0, 12.0, 16), 65535);
        assert_eq!(float_to_uint(f64::INFINITY, -12.0, 12.0, 16), 65535);
        assert_eq!(float_to_uint(f64::NEG_INFINITY, -12.0, 12.0, 16), 0);
        // NaN -> 0 N m (mid code, 32767.5 rounds to 32768), and kp NaN -> 0.
        assert_eq!(float_to_uint(f64::NAN, -12.0, 12.0, 16), 32768);
        assert_eq!(float_to_uint(f64::NAN, 0.0, 500.0, 12), 0);
        assert_eq!(float_to_uint(f64::NAN, 0.5, 2.0, 12), 0);
    }

    #[test]
    fn quantisation_endpoints_are_exact() {
        for bits in [12, 16] {
            let top = (1u32 << bits) - 1;
            assert_eq!(uint_to_float(0, -4.0, 4.0, bits), -4.0);
            assert_eq!(uint_to_float(top, -4.0, 4.0, bits), 4.0);
            assert_eq!(float_to_uint(-4.0, -4.0, 4.0, bits), 0);
            assert_eq!(float_to_uint(4.0, -4.0, 4.0, bits), top);
        }
    }

    #[test]
    fn motor_id_check() {
        assert_eq!(check_motor_id(1), Ok(1));
        assert_eq!(check_motor_id(127), Ok(127));
        assert_eq!(check_motor_id(0), Err(FrameDecodeError::BadMotorId(0)));
        assert_eq!(check_motor_id(128), Err(FrameDecodeError::BadMotorId(128)));
        assert_eq!(check_motor_id(300), Err(FrameDecodeError::BadMotorId(300)));
    }

    #[test]
    fn payload_never_panics() {
        let mut f = CanFrame::new(1, false, [1, 2, 3, 4, 5, 6, 7, 8]);
        f.len = 200;
        assert_eq!(f.payload().len(), 8);
        assert!(!f.is_well_formed());
        f.len = 3;
        assert_eq!(f.payload(), &[1, 2, 3]);
        assert!(f.is_well_formed());
        f.id = 0x800;
        assert!(!f.is_well_formed());
    }

    #[test]
    fn protocol_kind_parses_and_selects() {
        #[derive(serde::Deserialize)]
        struct W {
            protocol: ProtocolKind,
        }
        let w: W = toml::from_str("protocol = \"mit\"").unwrap();
        assert_eq!(w.protocol.default_codec().name(), "mit");
        let w: W = toml::from_str("protocol = \"cybergear\"").unwrap();
        assert_eq!(w.protocol.default_codec().name(), "cybergear");
        assert!(toml::from_str::<W>("protocol = \"can\"").is_err());
    }
}

#[cfg(test)]
mod props;
