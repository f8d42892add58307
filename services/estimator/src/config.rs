//! Estimator configuration (noise parameters); strict serde plus `validate()`.

use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationParams {
    /// Time constant of the gyro-bias average; 0 disables the bias estimate.
    pub gyro_bias_time_constant_s: f64,
    /// Bias estimate clamp per axis.
    pub gyro_bias_max_rad_s: f64,
    /// Reject a quaternion whose norm differs from 1 by more than this.
    pub quat_norm_tolerance: f64,
    /// The IMU is frozen after this many successive samples with its counter (or, without
    /// one, its gyro and accelerometer values) repeated (`frozen_imu`). >= 3: in realtime the
    /// driver may pass one sample on for two ticks.
    pub imu_frozen_after_ticks: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KalmanParams {
    pub position_process_std_m_sqrt_s: f64,
    pub velocity_process_std_m_s_sqrt_s: f64,
    pub foot_process_std_m_sqrt_s: f64,
    pub foot_position_std_m: f64,
    pub foot_velocity_std_m_s: f64,
    pub foot_height_std_m: f64,
    /// Velocity / height measurement noise multiplier `1 + (1 - trust) * this` (MIT).
    pub swing_suspect_factor: f64,
    /// Foot process noise multiplier at trust 0 (`this^(1 - trust)`): a swing foot is free.
    pub swing_foot_process_factor: f64,
    /// Fraction of stance at each end over which trust ramps 0 -> 1 -> 0.
    pub trust_window: f64,
    pub initial_position_std_m: f64,
    pub initial_velocity_std_m_s: f64,
    pub initial_foot_std_m: f64,
    /// Position/velocity reported invalid above this velocity standard deviation.
    pub max_velocity_std_m_s: f64,
    /// Start-up placement of feet of invalid legs (below their hips).
    pub nominal_height_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorParams {
    pub dt_s: f64,
    pub gravity_m_s2: f64,
    pub orientation: OrientationParams,
    pub kf: KalmanParams,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EstimatorConfigError {
    #[error("config field `{field}` is invalid: {reason}")]
    Invalid {
        field: &'static str,
        reason: &'static str,
    },
    #[error("config does not parse: {0}")]
    Parse(String),
    #[error("cannot read config file {path}: {reason}")]
    Read { path: String, reason: String },
}

fn check(ok: bool, field: &'static str, reason: &'static str) -> Result<(), EstimatorConfigError> {
    if ok {
        Ok(())
    } else {
        Err(EstimatorConfigError::Invalid { field, reason })
    }
}

fn pos(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl EstimatorParams {
    pub fn validate(&self) -> Result<(), EstimatorConfigError> {
        const POS: &str = "must be finite and > 0";
        check(pos(self.dt_s), "dt_s", POS)?;
        check(pos(self.gravity_m_s2), "gravity_m_s2", POS)?;
        let o = &self.orientation;
        check(
            o.gyro_bias_time_constant_s.is_finite() && o.gyro_bias_time_constant_s >= 0.0,
            "orientation.gyro_bias_time_constant_s",
            "must be finite and >= 0 (0 disables)",
        )?;
        check(
            o.gyro_bias_max_rad_s.is_finite() && o.gyro_bias_max_rad_s >= 0.0,
            "orientation.gyro_bias_max_rad_s",
            "must be finite and >= 0",
        )?;
        check(
            o.quat_norm_tolerance.is_finite()
                && o.quat_norm_tolerance > 0.0
                && o.quat_norm_tolerance < 1.0,
            "orientation.quat_norm_tolerance",
            "must be in (0, 1)",
        )?;
        check(
            (3..=500).contains(&o.imu_frozen_after_ticks),
            "orientation.imu_frozen_after_ticks",
            "must be in 3..=500 (the driver may pass one sample on for two ticks)",
        )?;
        let k = &self.kf;
        let fields = [
            (
                k.position_process_std_m_sqrt_s,
                "kf.position_process_std_m_sqrt_s",
            ),
            (
                k.velocity_process_std_m_s_sqrt_s,
                "kf.velocity_process_std_m_s_sqrt_s",
            ),
            (k.foot_process_std_m_sqrt_s, "kf.foot_process_std_m_sqrt_s"),
            (k.foot_position_std_m, "kf.foot_position_std_m"),
            (k.foot_velocity_std_m_s, "kf.foot_velocity_std_m_s"),
            (k.foot_height_std_m, "kf.foot_height_std_m"),
            (k.initial_position_std_m, "kf.initial_position_std_m"),
            (k.initial_velocity_std_m_s, "kf.initial_velocity_std_m_s"),
            (k.initial_foot_std_m, "kf.initial_foot_std_m"),
            (k.max_velocity_std_m_s, "kf.max_velocity_std_m_s"),
            (k.nominal_height_m, "kf.nominal_height_m"),
        ];
        for (v, field) in fields {
            check(pos(v), field, POS)?;
        }
        check(
            k.swing_suspect_factor.is_finite() && k.swing_suspect_factor >= 0.0,
            "kf.swing_suspect_factor",
            "must be finite and >= 0",
        )?;
        check(
            k.swing_foot_process_factor.is_finite() && k.swing_foot_process_factor >= 1.0,
            "kf.swing_foot_process_factor",
            "must be finite and >= 1",
        )?;
        check(
            k.trust_window.is_finite() && k.trust_window > 0.0 && k.trust_window <= 0.5,
            "kf.trust_window",
            "must be in (0, 0.5]",
        )?;
        Ok(())
    }

    pub fn from_toml_str(text: &str) -> Result<Self, EstimatorConfigError> {
        let p: Self =
            toml::from_str(text).map_err(|e| EstimatorConfigError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    pub fn load(path: &std::path::Path) -> Result<Self, EstimatorConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| EstimatorConfigError::Read {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&text)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/estimator.toml");

    #[test]
    fn shipped_config_loads() {
        let p = EstimatorParams::load(std::path::Path::new(PATH)).unwrap();
        assert_eq!(p.dt_s, 0.002);
        assert_eq!(p.kf.swing_suspect_factor, 100.0);
    }

    #[test]
    fn unknown_and_invalid_fields_are_rejected() {
        let text = std::fs::read_to_string(PATH).unwrap();
        let bad = text.replace("dt_s = 0.002", "dt_s = 0.002\nextra = 3");
        assert!(matches!(
            EstimatorParams::from_toml_str(&bad),
            Err(EstimatorConfigError::Parse(_))
        ));
        let bad = text.replace("foot_height_std_m = 0.03", "foot_height_std_m = -1.0");
        assert_eq!(
            EstimatorParams::from_toml_str(&bad),
            Err(EstimatorConfigError::Invalid {
                field: "kf.foot_height_std_m",
                reason: "must be finite and > 0"
            })
        );
        let bad = text.replace("trust_window = 0.2", "trust_window = 0.7");
        assert!(matches!(
            EstimatorParams::from_toml_str(&bad),
            Err(EstimatorConfigError::Invalid {
                field: "kf.trust_window",
                ..
            })
        ));
    }
}
