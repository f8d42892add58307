//! The motor protocol as configuration: which codec each motor gets.
//!
//! Two facts of the wire differ between documents and firmwares and must be settled before a
//! real motor is driven (docs/MOTORS.md says how):
//! - CyberGear: the position field's range. The manual's protocol tables say +-4 pi, its own
//!   sample code and most libraries use +-12.5 (a 0.5 % scale error if wrong). Per motor,
//!   `[cybergear] q_max_rad`, default the tables.
//! - MIT: the reply's torque range and length per firmware (`[mit]`): Ben Katz's current
//!   firmware scales the reply torque by +-I_MAX*KT*GR (+-40 N m by default), older firmware
//!   and most libraries by +-18; CubeMars firmware sends 8-byte replies.
//!
//! The simulator's motor model builds its codecs from the same driver config
//! ([`WireConfig::codecs`]), so sim and driver agree by construction.

use serde::Deserialize;

use super::{
    CYBERGEAR_Q_MAX_TABLES_RAD, CanFrame, CyberGear, FrameDecodeError, MIT_RANGES,
    MIT_REPLY_LEN_BEN_KATZ, MIT_REPLY_LEN_CUBEMARS, MIT_REPLY_TAU_MAX_BEN_KATZ_NM, MitCheetah,
    MitFirmware, MotionRanges, MotorFeedback, MotorProtocol, MotorRequest, ProtocolKind,
};
use crate::config::ConfigValidateError;
use crate::{MOTORS_PER_LEG, NUM_LEGS};

/// One motor's codec (a plain value: the driver and the sim hold one per motor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotorCodec {
    CyberGear(CyberGear),
    Mit(MitCheetah),
}

impl MotorCodec {
    fn inner(&self) -> &dyn MotorProtocol {
        match self {
            MotorCodec::CyberGear(c) => c,
            MotorCodec::Mit(m) => m,
        }
    }
}

impl MotorProtocol for MotorCodec {
    fn name(&self) -> &'static str {
        self.inner().name()
    }
    fn ranges(&self) -> &MotionRanges {
        match self {
            MotorCodec::CyberGear(c) => c.ranges(),
            MotorCodec::Mit(m) => m.ranges(),
        }
    }
    fn reply_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        self.inner().reply_motor_id(frame)
    }
    fn request_motor_id(&self, frame: &CanFrame) -> Result<u8, FrameDecodeError> {
        self.inner().request_motor_id(frame)
    }
    fn encode_request(&self, host_id: u8, motor_id: u8, req: &MotorRequest) -> CanFrame {
        self.inner().encode_request(host_id, motor_id, req)
    }
    fn decode_feedback(&self, frame: &CanFrame) -> Result<(u8, MotorFeedback), FrameDecodeError> {
        self.inner().decode_feedback(frame)
    }
    fn decode_request(&self, frame: &CanFrame) -> Result<(u8, MotorRequest), FrameDecodeError> {
        self.inner().decode_request(frame)
    }
    fn encode_feedback(&self, host_id: u8, motor_id: u8, fb: &MotorFeedback) -> CanFrame {
        self.inner().encode_feedback(host_id, motor_id, fb)
    }
}

/// A named half-range of the CyberGear position field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
pub enum NamedHalfRange {
    /// +-4 pi rad: the manual's protocol tables.
    #[serde(rename = "4pi")]
    FourPi,
}

/// `"4pi"` or a number of radians (`12.5`: the manual's sample code and most libraries).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "a cybergear.q_max_rad: \"4pi\" or a half-range in rad (e.g. 12.5)"
)]
pub enum PositionHalfRange {
    Named(NamedHalfRange),
    Rad(f64),
}

impl PositionHalfRange {
    pub fn rad(&self) -> f64 {
        match self {
            PositionHalfRange::Named(NamedHalfRange::FourPi) => CYBERGEAR_Q_MAX_TABLES_RAD,
            PositionHalfRange::Rad(r) => *r,
        }
    }
}

/// `[cybergear]`: per-motor settings of the CyberGear wire.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CyberGearWireConfig {
    /// Position field half-range per motor, `[leg][abad, hip, knee]`.
    pub q_max_rad: [[PositionHalfRange; MOTORS_PER_LEG]; NUM_LEGS],
}

impl Default for CyberGearWireConfig {
    fn default() -> Self {
        Self {
            q_max_rad: [[PositionHalfRange::Named(NamedHalfRange::FourPi); MOTORS_PER_LEG];
                NUM_LEGS],
        }
    }
}

/// `[mit]`: the firmware's ranges and reply length (every motor of the robot alike).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MitWireConfig {
    pub q_max_rad: f64,
    pub dq_max_rad_s: f64,
    pub kp_max_nm_rad: f64,
    pub kd_max_nm_s_rad: f64,
    /// Command torque half-range.
    pub tau_max_nm: f64,
    /// Reply torque half-range (Ben Katz's current firmware: I_MAX*KT*GR = 40).
    pub reply_tau_max_nm: f64,
    /// Reply length: 6 (Ben Katz) or 8 (CubeMars: + temperature and error code).
    pub reply_len: u8,
}

impl Default for MitWireConfig {
    /// Ben Katz's current firmware.
    fn default() -> Self {
        let r = MIT_RANGES;
        Self {
            q_max_rad: r.q_rad[1],
            dq_max_rad_s: r.dq_rad_s[1],
            kp_max_nm_rad: r.kp_nm_rad[1],
            kd_max_nm_s_rad: r.kd_nm_s_rad[1],
            tau_max_nm: r.tau_nm[1],
            reply_tau_max_nm: MIT_REPLY_TAU_MAX_BEN_KATZ_NM,
            reply_len: MIT_REPLY_LEN_BEN_KATZ,
        }
    }
}

impl MitWireConfig {
    pub fn firmware(&self) -> MitFirmware {
        let sym = |m: f64| [-m, m];
        MitFirmware {
            ranges: MotionRanges {
                q_rad: sym(self.q_max_rad),
                dq_rad_s: sym(self.dq_max_rad_s),
                kp_nm_rad: [0.0, self.kp_max_nm_rad],
                kd_nm_s_rad: [0.0, self.kd_max_nm_s_rad],
                tau_nm: sym(self.tau_max_nm),
                reply_tau_nm: sym(self.reply_tau_max_nm),
            },
            reply_len: self.reply_len,
        }
    }
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ConfigValidateError {
    ConfigValidateError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// A half-range must be a positive finite number (and not absurdly wide: a field's quantum
/// above 1e-3 of its span would make it useless; 1e6 is a generous bound).
fn check_half_range(field: &str, v: f64) -> Result<(), ConfigValidateError> {
    if !(v.is_finite() && v > 0.0 && v <= 1e6) {
        return Err(invalid(
            field,
            format!("{v} must be finite, > 0 and <= 1e6"),
        ));
    }
    Ok(())
}

/// The protocol and its per-motor settings (the driver config's `protocol`, `[cybergear]` and
/// `[mit]`; a missing table means its defaults).
#[derive(Clone, Debug, PartialEq)]
pub struct WireConfig {
    pub protocol: ProtocolKind,
    pub cybergear: Option<CyberGearWireConfig>,
    pub mit: Option<MitWireConfig>,
}

impl WireConfig {
    /// A protocol with its default settings.
    pub fn defaults(protocol: ProtocolKind) -> Self {
        Self {
            protocol,
            cybergear: None,
            mit: None,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        match self.protocol {
            ProtocolKind::CyberGear if self.mit.is_some() => {
                return Err(invalid(
                    "mit",
                    "a [mit] table with protocol = \"cybergear\"",
                ));
            }
            ProtocolKind::Mit if self.cybergear.is_some() => {
                return Err(invalid(
                    "cybergear",
                    "a [cybergear] table with protocol = \"mit\"",
                ));
            }
            _ => {}
        }
        if let Some(c) = &self.cybergear {
            for (leg, row) in c.q_max_rad.iter().enumerate() {
                for (m, q) in row.iter().enumerate() {
                    check_half_range(&format!("cybergear.q_max_rad[{leg}][{m}]"), q.rad())?;
                }
            }
        }
        if let Some(m) = &self.mit {
            for (field, v) in [
                ("mit.q_max_rad", m.q_max_rad),
                ("mit.dq_max_rad_s", m.dq_max_rad_s),
                ("mit.kp_max_nm_rad", m.kp_max_nm_rad),
                ("mit.kd_max_nm_s_rad", m.kd_max_nm_s_rad),
                ("mit.tau_max_nm", m.tau_max_nm),
                ("mit.reply_tau_max_nm", m.reply_tau_max_nm),
            ] {
                check_half_range(field, v)?;
            }
            if m.reply_len != MIT_REPLY_LEN_BEN_KATZ && m.reply_len != MIT_REPLY_LEN_CUBEMARS {
                return Err(invalid(
                    "mit.reply_len",
                    format!(
                        "{} is neither {MIT_REPLY_LEN_BEN_KATZ} (Ben Katz) nor \
                         {MIT_REPLY_LEN_CUBEMARS} (CubeMars)",
                        m.reply_len
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Each motor's codec, `[leg][abad, hip, knee]` (call on a validated config).
    pub fn codecs(&self) -> [[MotorCodec; MOTORS_PER_LEG]; NUM_LEGS] {
        match self.protocol {
            ProtocolKind::CyberGear => {
                let c = self.cybergear.clone().unwrap_or_default();
                std::array::from_fn(|leg| {
                    std::array::from_fn(|m| {
                        MotorCodec::CyberGear(CyberGear::new(c.q_max_rad[leg][m].rad()))
                    })
                })
            }
            ProtocolKind::Mit => {
                let fw = self.mit.clone().unwrap_or_default().firmware();
                [[MotorCodec::Mit(MitCheetah::new(fw)); MOTORS_PER_LEG]; NUM_LEGS]
            }
        }
    }
}

#[cfg(test)]
#[path = "wire_tests.rs"]
mod tests;
