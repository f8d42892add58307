//! Configuration: one touchdown parameter set per gait family plus the plane filter.

use serde::Deserialize;

/// Which parameter set the touchdown detector uses (SPEC 2.1: separate sets up and down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitFamily {
    /// Stand, trot and every other flat-ground gait.
    Ordinary,
    StairsUp,
    StairsDown,
}

/// Touchdown model of one gait family. Sign: f_z = ground reaction force on the foot, > 0 loaded.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchdownParams {
    /// Load at which P_f = 0.5 ("loaded with more than ~mu").
    pub force_mu_n: f64,
    pub force_sigma_n: f64,
    /// Load rate at which P_dt = 0.5 ("load rising faster than ~mu_dt").
    pub rate_mu_n_s: f64,
    pub rate_sigma_n_s: f64,
    /// Weight of the rate term in the level score `k_dt * P_dt + P_f`.
    pub k_dt: f64,
    /// Swing phase past which a touchdown may be declared (and the swing rise window opens);
    /// 1.0 = never early.
    pub swing_gate: f64,
    /// Whether the level score may declare a touchdown in swing. Off on flat-ground gaits: the
    /// swing leg's own dynamics read as tens of N through `(J^T)^-1 tau`.
    pub swing_level_test: bool,
    /// Load rise (N, over the lowest f_z of the window up to two ticks ago) at which
    /// P_rise = 0.5; `inf` = off.
    pub load_rise_n: f64,
    pub load_rise_sigma_n: f64,
    /// In stance the rise counts only while f_z is above this (a foot in the air reads the
    /// rising stance command, but not a net push).
    pub stance_rise_floor_n: f64,
    /// true: contact is the physical estimate: stance contact needs a fired score (with
    /// hysteresis) and a stance contact is carried into the swing until the load drops;
    /// false: stance contact is the schedule alone (seed behaviour on stairs).
    pub stance_requires_force: bool,
    /// With `stance_requires_force`, a contact is released when P_f drops below this (and the
    /// score does not fire).
    pub release_probability: f64,
}

/// Support-plane estimator settings (SPEC 2.2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneParams {
    /// Low-pass weight of the newest fit, per tick: A_hat = eta A + (1 - eta) A_hat_prev.
    pub eta: f64,
    /// A foot's row is refreshed only while its stance phase is inside [start, end].
    pub refresh_window: [f64; 2],
    /// Feet spread (m) below which a slope direction counts as undetermined (collinear feet).
    pub min_spread_m: f64,
}

/// How the foot force is estimated from the joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceMethod {
    /// `f = -(J^T)^-1 tau`: the measured torque, the leg's own dynamics included.
    JointTorque,
    /// `f = (J^T)^-1 r`, r = a generalised-momentum observer's external torque (`momentum.rs`).
    MomentumObserver,
}

/// Foot force estimate settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceEstimateParams {
    pub method: ForceMethod,
    /// Observer bandwidth (1/s): time constant 1 / gain; `gain * dt_s` must be in (0, 1].
    pub observer_gain_1_s: f64,
    /// Joint speed over which the modelled dry friction ramps from 0 to full (its size and the
    /// viscous part come from the robot's `actuator` parameters).
    pub friction_band_rad_s: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactTerrainParams {
    pub dt_s: f64,
    pub force_estimate: ForceEstimateParams,
    pub ordinary: TouchdownParams,
    pub stairs_up: TouchdownParams,
    pub stairs_down: TouchdownParams,
    pub plane: PlaneParams,
}

/// A configuration that cannot be used; names the offending field.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ContactTerrainConfigError {
    #[error("config field `{field}` is invalid: {reason}")]
    Invalid { field: String, reason: &'static str },
    #[error("config does not parse: {0}")]
    Parse(String),
    #[error("cannot read config file {path}: {reason}")]
    Read { path: String, reason: String },
}

fn invalid(field: impl Into<String>, reason: &'static str) -> ContactTerrainConfigError {
    ContactTerrainConfigError::Invalid {
        field: field.into(),
        reason,
    }
}

fn positive(field: &str, v: f64) -> Result<(), ContactTerrainConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be finite and > 0"))
    }
}

fn finite(field: &str, v: f64) -> Result<(), ContactTerrainConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, "must be finite"))
    }
}

impl TouchdownParams {
    fn validate(&self, set: &str) -> Result<(), ContactTerrainConfigError> {
        finite(&format!("{set}.force_mu_n"), self.force_mu_n)?;
        positive(&format!("{set}.force_sigma_n"), self.force_sigma_n)?;
        finite(&format!("{set}.rate_mu_n_s"), self.rate_mu_n_s)?;
        positive(&format!("{set}.rate_sigma_n_s"), self.rate_sigma_n_s)?;
        if !(self.k_dt.is_finite() && (0.0..=1.0).contains(&self.k_dt)) {
            return Err(invalid(format!("{set}.k_dt"), "must be in [0, 1]"));
        }
        if !(self.swing_gate.is_finite() && (0.0..=1.0).contains(&self.swing_gate)) {
            return Err(invalid(format!("{set}.swing_gate"), "must be in [0, 1]"));
        }
        if self.load_rise_n.is_nan() || self.load_rise_n <= 0.0 {
            return Err(invalid(
                format!("{set}.load_rise_n"),
                "must be > 0 (inf = off)",
            ));
        }
        positive(&format!("{set}.load_rise_sigma_n"), self.load_rise_sigma_n)?;
        finite(
            &format!("{set}.stance_rise_floor_n"),
            self.stance_rise_floor_n,
        )?;
        if !(self.release_probability.is_finite() && (0.0..0.5).contains(&self.release_probability))
        {
            return Err(invalid(
                format!("{set}.release_probability"),
                "must be in [0, 0.5) (below the 0.5 contact threshold)",
            ));
        }
        Ok(())
    }
}

impl ContactTerrainParams {
    pub fn validate(&self) -> Result<(), ContactTerrainConfigError> {
        positive("dt_s", self.dt_s)?;
        positive(
            "force_estimate.friction_band_rad_s",
            self.force_estimate.friction_band_rad_s,
        )?;
        let k_dt = self.force_estimate.observer_gain_1_s * self.dt_s;
        if !(k_dt.is_finite() && k_dt > 0.0 && k_dt <= 1.0) {
            return Err(invalid(
                "force_estimate.observer_gain_1_s",
                "gain * dt_s must be in (0, 1]",
            ));
        }
        self.ordinary.validate("ordinary")?;
        self.stairs_up.validate("stairs_up")?;
        self.stairs_down.validate("stairs_down")?;
        let p = &self.plane;
        if !(p.eta.is_finite() && p.eta > 0.0 && p.eta <= 1.0) {
            return Err(invalid("plane.eta", "must be in (0, 1]"));
        }
        let [lo, hi] = p.refresh_window;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0) {
            return Err(invalid(
                "plane.refresh_window",
                "must satisfy 0 <= start < end <= 1",
            ));
        }
        positive("plane.min_spread_m", p.min_spread_m)?;
        Ok(())
    }

    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ContactTerrainConfigError> {
        let params: Self =
            toml::from_str(text).map_err(|e| ContactTerrainConfigError::Parse(e.to_string()))?;
        params.validate()?;
        Ok(params)
    }

    /// Reads, parses and validates a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Self, ContactTerrainConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ContactTerrainConfigError::Read {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&text)
    }

    /// The touchdown set for a gait family.
    pub fn touchdown(&self, family: GaitFamily) -> &TouchdownParams {
        match family {
            GaitFamily::Ordinary => &self.ordinary,
            GaitFamily::StairsUp => &self.stairs_up,
            GaitFamily::StairsDown => &self.stairs_down,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn shipped_text() -> String {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/contact_terrain.toml");
        std::fs::read_to_string(path).unwrap()
    }

    #[test]
    fn shipped_config_loads_with_force_based_stair_sets() {
        let path = std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/contact_terrain.toml"
        ));
        let p = ContactTerrainParams::load(path).unwrap();
        // The stair sets see a late foot (stance contact from force, not the schedule) and
        // accept a landing where the stair swings meet a tread (down earlier than up).
        for set in [&p.stairs_up, &p.stairs_down] {
            assert!(set.stance_requires_force && set.load_rise_n.is_finite());
        }
        assert_eq!(p.touchdown(GaitFamily::StairsDown).swing_gate, 0.35);
        assert!(p.stairs_down.swing_gate < p.stairs_up.swing_gate);
        // Flat ground: early touchdowns from the load rise only.
        assert!(p.ordinary.load_rise_n.is_finite() && !p.ordinary.swing_level_test);
        assert!(p.ordinary.swing_gate < 1.0);
    }

    #[test]
    fn observer_gain_and_friction_band_are_checked() {
        // gain * dt_s = 1.2: the discrete lag would overshoot.
        let text = shipped_text().replace("observer_gain_1_s = 400.0", "observer_gain_1_s = 600.0");
        match ContactTerrainParams::from_toml_str(&text) {
            Err(ContactTerrainConfigError::Invalid { field, .. }) => {
                assert_eq!(field, "force_estimate.observer_gain_1_s")
            }
            other => panic!("expected invalid observer gain, got {other:?}"),
        }
        let text = shipped_text().replace("friction_band_rad_s = 0.1", "friction_band_rad_s = 0.0");
        assert!(ContactTerrainParams::from_toml_str(&text).is_err());
        let text = shipped_text().replace("method = \"momentum_observer\"", "method = \"magic\"");
        assert!(matches!(
            ContactTerrainParams::from_toml_str(&text),
            Err(ContactTerrainConfigError::Parse(_))
        ));
    }

    #[test]
    fn rise_threshold_must_be_positive_or_inf() {
        let text = shipped_text().replacen("load_rise_n = 16.0", "load_rise_n = 0.0", 1);
        match ContactTerrainParams::from_toml_str(&text) {
            Err(ContactTerrainConfigError::Invalid { field, .. }) => {
                assert_eq!(field, "ordinary.load_rise_n")
            }
            other => panic!("expected invalid load_rise_n, got {other:?}"),
        }
        let text = shipped_text().replacen("load_rise_n = 16.0", "load_rise_n = nan", 1);
        assert!(ContactTerrainParams::from_toml_str(&text).is_err());
    }

    #[test]
    fn unknown_field_is_rejected() {
        let text = shipped_text().replace("dt_s = 0.002", "dt_s = 0.002\nbogus = 1");
        assert!(matches!(
            ContactTerrainParams::from_toml_str(&text),
            Err(ContactTerrainConfigError::Parse(_))
        ));
    }

    #[test]
    fn invalid_value_names_the_field() {
        let text = shipped_text().replace("eta = 0.1", "eta = 1.5");
        match ContactTerrainParams::from_toml_str(&text) {
            Err(ContactTerrainConfigError::Invalid { field, .. }) => assert_eq!(field, "plane.eta"),
            other => panic!("expected invalid plane.eta, got {other:?}"),
        }
        let text = shipped_text().replace(
            "[stairs_up]\nforce_mu_n = 12.0\nforce_sigma_n = 6.0",
            "[stairs_up]\nforce_mu_n = 12.0\nforce_sigma_n = 0.0",
        );
        match ContactTerrainParams::from_toml_str(&text) {
            Err(ContactTerrainConfigError::Invalid { field, .. }) => {
                assert_eq!(field, "stairs_up.force_sigma_n")
            }
            other => panic!("expected invalid sigma, got {other:?}"),
        }
    }
}
