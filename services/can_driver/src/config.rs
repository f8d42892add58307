//! Driver configuration (`config/sim.toml`, `config/robot.toml`).

use std::path::Path;

use serde::Deserialize;

use crate::protocol::{
    CyberGearWireConfig, MAX_MOTOR_ID, MitWireConfig, MotorCodec, MotorProtocol, ProtocolKind,
    WireConfig,
};
use crate::safety::SafetyConfig;
use crate::startup::StartupConfig;
use crate::{MOTORS_PER_LEG, NUM_LEGS};

/// A config value that cannot be used; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigValidateError {
    #[error("config field `{field}`: {reason}")]
    Invalid { field: String, reason: String },
}

/// Reading a config file failed.
#[derive(Debug, thiserror::Error)]
pub enum ConfigLoadError {
    #[error("cannot read driver config {path}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("driver config {path} does not parse")]
    Parse {
        path: String,
        #[source]
        source: toml::de::Error,
    },
    #[error("driver config {path}")]
    Invalid {
        path: String,
        #[source]
        source: ConfigValidateError,
    },
}

/// Which transport the shell opens for the four buses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
pub enum BusKind {
    /// Linux SocketCAN (`can0`..`can3` on the robot).
    #[serde(rename = "socketcan")]
    SocketCan,
    /// Shared-memory bus to the simulator (names are the simulator's bus names).
    #[serde(rename = "sim")]
    Sim,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    pub kind: BusKind,
    /// One per leg, in leg order FR, FL, RR, RL.
    pub interfaces: [String; NUM_LEGS],
}

/// Motor <-> joint mapping per leg (`[leg][abad, hip, knee]`).
///
/// `q_joint = direction * q_motor + zero_offset_rad`; velocities and torques follow the
/// direction only; gains are unchanged.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointMapConfig {
    pub motor_ids: [[u8; MOTORS_PER_LEG]; NUM_LEGS],
    pub direction: [[i8; MOTORS_PER_LEG]; NUM_LEGS],
    pub zero_offset_rad: [[f64; MOTORS_PER_LEG]; NUM_LEGS],
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverConfig {
    pub protocol: ProtocolKind,
    /// CyberGear wire settings (per-motor position range); absent = the manual's tables.
    #[serde(default)]
    pub cybergear: Option<CyberGearWireConfig>,
    /// MIT firmware's ranges and reply length; absent = Ben Katz's current firmware.
    #[serde(default)]
    pub mit: Option<MitWireConfig>,
    /// Our id on the bus (CyberGear host id, MIT reply id).
    pub host_id: u8,
    /// A joint with no good reply for this many ticks is stale (its leg unhealthy).
    pub motor_timeout_ticks: u32,
    /// Send "set zero" at start-up: only for calibration on a jig, never in normal runs.
    pub set_zero_on_startup: bool,
    pub startup: StartupConfig,
    pub bus: BusConfig,
    pub joints: JointMapConfig,
    pub safety: SafetyConfig,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> ConfigValidateError {
    ConfigValidateError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// Linux interface names are at most 15 bytes (IFNAMSIZ - 1).
const MAX_IFACE_NAME: usize = 15;

impl DriverConfig {
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigLoadError> {
        let cfg: Self = toml::from_str(text).map_err(|source| ConfigLoadError::Parse {
            path: origin.to_owned(),
            source,
        })?;
        cfg.validate().map_err(|source| ConfigLoadError::Invalid {
            path: origin.to_owned(),
            source,
        })?;
        Ok(cfg)
    }

    pub fn load(path: &Path) -> Result<Self, ConfigLoadError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigLoadError::Read {
            path: shown.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &shown)
    }

    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        if self.motor_timeout_ticks == 0 {
            return Err(invalid("motor_timeout_ticks", "must be >= 1"));
        }
        self.wire().validate()?;
        self.startup.validate()?;
        self.validate_buses()?;
        self.validate_joints()?;
        self.safety.validate()?;
        self.validate_against_protocol()
    }

    /// The protocol and its settings (what the sim's motor model is built from too).
    pub fn wire(&self) -> WireConfig {
        WireConfig {
            protocol: self.protocol,
            cybergear: self.cybergear.clone(),
            mit: self.mit.clone(),
        }
    }

    /// Each motor's codec, `[leg][abad, hip, knee]`.
    pub fn codecs(&self) -> [[MotorCodec; MOTORS_PER_LEG]; NUM_LEGS] {
        self.wire().codecs()
    }

    fn validate_buses(&self) -> Result<(), ConfigValidateError> {
        for (i, name) in self.bus.interfaces.iter().enumerate() {
            let field = format!("bus.interfaces[{i}]");
            if name.is_empty() {
                return Err(invalid(field, "empty name"));
            }
            if self.bus.kind == BusKind::SocketCan && name.len() > MAX_IFACE_NAME {
                return Err(invalid(field, "interface names are at most 15 bytes"));
            }
            if self.bus.interfaces[..i].contains(name) {
                return Err(invalid(field, format!("`{name}` is listed twice")));
            }
        }
        Ok(())
    }

    fn validate_joints(&self) -> Result<(), ConfigValidateError> {
        let j = &self.joints;
        for leg in 0..NUM_LEGS {
            for m in 0..MOTORS_PER_LEG {
                let id = j.motor_ids[leg][m];
                let field = format!("joints.motor_ids[{leg}][{m}]");
                if !(1..=MAX_MOTOR_ID).contains(&id) {
                    return Err(invalid(
                        field,
                        format!("{id} is outside 1..={MAX_MOTOR_ID}"),
                    ));
                }
                if id == self.host_id {
                    return Err(invalid(field, "equals host_id"));
                }
                if j.motor_ids[leg][..m].contains(&id) {
                    return Err(invalid(field, format!("id {id} used twice on one bus")));
                }
                let d = j.direction[leg][m];
                if d != 1 && d != -1 {
                    return Err(invalid(
                        format!("joints.direction[{leg}][{m}]"),
                        format!("must be 1 or -1, got {d}"),
                    ));
                }
                if !j.zero_offset_rad[leg][m].is_finite() {
                    return Err(invalid(
                        format!("joints.zero_offset_rad[{leg}][{m}]"),
                        "must be finite",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The safety limits must lie inside the robot model's joint and torque limits.
    pub fn validate_against_robot(
        &self,
        robot: &robot::RobotParams,
    ) -> Result<(), ConfigValidateError> {
        if self.safety.tau_max_nm > robot.actuator.torque_max_nm {
            return Err(invalid(
                "safety.tau_max_nm",
                format!(
                    "exceeds the actuator limit {}",
                    robot.actuator.torque_max_nm
                ),
            ));
        }
        for leg in robot::Leg::ALL {
            let model = robot.joint_limits_rad(leg);
            for (m, [lo, hi]) in self.safety.joint_limits_rad[leg.index()].iter().enumerate() {
                let [mlo, mhi] = model[m];
                if *lo < mlo || *hi > mhi {
                    return Err(invalid(
                        format!("safety.joint_limits_rad[{}][{m}]", leg.index()),
                        format!("[{lo}, {hi}] is outside the robot model's [{mlo}, {mhi}]"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every value the safety layer lets through must be representable on each motor's wire.
    fn validate_against_protocol(&self) -> Result<(), ConfigValidateError> {
        let s = &self.safety;
        for (leg, row) in self.codecs().iter().enumerate() {
            for (m, codec) in row.iter().enumerate() {
                let r = codec.ranges();
                let checks = [
                    ("safety.kp_max_nm_rad", s.kp_max_nm_rad, r.kp_nm_rad[1]),
                    (
                        "safety.kd_max_nm_s_rad",
                        s.kd_max_nm_s_rad,
                        r.kd_nm_s_rad[1],
                    ),
                    (
                        "safety.tau_max_nm",
                        s.tau_max_nm,
                        r.tau_nm[1].min(-r.tau_nm[0]),
                    ),
                    (
                        "safety.dq_max_rad_s",
                        s.dq_max_rad_s,
                        r.dq_rad_s[1].min(-r.dq_rad_s[0]),
                    ),
                ];
                for (field, v, max) in checks {
                    if v > max {
                        return Err(invalid(
                            field,
                            format!("{v} exceeds the {} wire range {max}", codec.name()),
                        ));
                    }
                }
                let d = f64::from(self.joints.direction[leg][m]);
                let off = self.joints.zero_offset_rad[leg][m];
                for q in s.joint_limits_rad[leg][m] {
                    let q_motor = d * (q - off);
                    if !(r.q_rad[0]..=r.q_rad[1]).contains(&q_motor) {
                        return Err(invalid(
                            format!("safety.joint_limits_rad[{leg}][{m}]"),
                            format!(
                                "limit {q} maps to motor angle {q_motor}, outside the wire range"
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
