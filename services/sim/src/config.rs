//! Simulator configuration: the scenario (world, start pose, seed) and the model parameters
//! (physics, motor model, IMU noise, bus faults). All strict serde, each with `validate()`.

use std::path::Path;

use serde::Deserialize;

/// A configuration value that failed validation or parsing; names the offending field.
#[derive(Debug, thiserror::Error)]
pub enum SimConfigLoadError {
    #[error("cannot read {path}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot parse {what}")]
    Parse {
        what: String,
        source: Box<toml::de::Error>,
    },
    #[error("invalid value for `{field}`: {reason}")]
    Invalid { field: &'static str, reason: String },
}

fn invalid(field: &'static str, reason: impl Into<String>) -> SimConfigLoadError {
    SimConfigLoadError::Invalid {
        field,
        reason: reason.into(),
    }
}

fn check_range(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), SimConfigLoadError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} is outside [{lo}, {hi}]")))
    }
}

/// Where the robot starts (lying on the ground, legs folded).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

/// The ground the robot walks on. Obstacles start at `start_x_m` along world +x.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Terrain {
    Flat,
    Stairs {
        /// Distance from the world origin to the first riser.
        start_x_m: f64,
        rise_m: f64,
        run_m: f64,
        steps: u32,
        width_m: f64,
        /// Length of the flat top landing.
        landing_m: f64,
        /// Add a mirrored flight back down after the landing.
        down: bool,
        /// Each rise is perturbed by a seeded uniform draw in [-jitter, +jitter].
        rise_jitter_m: f64,
    },
    Slope {
        start_x_m: f64,
        angle_deg: f64,
        length_m: f64,
        width_m: f64,
    },
}

/// One simulated world: terrain, friction, start pose and the seed of every random draw.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    pub seed: u64,
    /// Coulomb friction coefficient of every ground surface.
    pub friction: f64,
    pub start: StartPose,
    pub terrain: Terrain,
}

impl Terrain {
    /// Nominal ground height (m) under world (x, y), ignoring the seeded rise jitter (at most
    /// `steps * rise_jitter_m` off). Used to drop the lying robot onto the ground where it starts.
    pub fn ground_height_m(&self, x: f64, _y: f64) -> f64 {
        match *self {
            Terrain::Flat => 0.0,
            Terrain::Stairs {
                start_x_m,
                rise_m,
                run_m,
                steps,
                landing_m,
                down,
                ..
            } => {
                let up_end = start_x_m + f64::from(steps) * run_m;
                let top = f64::from(steps) * rise_m;
                if x < start_x_m {
                    0.0
                } else if x < up_end {
                    (((x - start_x_m) / run_m).floor() + 1.0) * rise_m
                } else if x < up_end + landing_m || !down {
                    top
                } else {
                    let i = ((x - up_end - landing_m) / run_m).floor();
                    (top - (i + 1.0) * rise_m).max(0.0)
                }
            }
            Terrain::Slope {
                start_x_m,
                angle_deg,
                length_m,
                ..
            } => {
                let th = angle_deg.to_radians();
                let x_top = start_x_m + length_m * th.cos();
                if x < start_x_m {
                    0.0
                } else if x < x_top {
                    (x - start_x_m) * th.tan()
                } else {
                    length_m * th.sin()
                }
            }
        }
    }

    /// Largest deviation of the real geometry from [`Terrain::ground_height_m`].
    pub fn jitter_bound_m(&self) -> f64 {
        match *self {
            Terrain::Stairs {
                steps,
                rise_jitter_m,
                ..
            } => f64::from(steps) * rise_jitter_m,
            _ => 0.0,
        }
    }
}

impl Scenario {
    pub fn from_toml_str(text: &str, what: &str) -> Result<Self, SimConfigLoadError> {
        let s: Scenario = toml::from_str(text).map_err(|e| SimConfigLoadError::Parse {
            what: what.to_owned(),
            source: Box::new(e),
        })?;
        s.validate()?;
        Ok(s)
    }

    pub fn load(path: &Path) -> Result<Self, SimConfigLoadError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimConfigLoadError::Read {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    pub fn validate(&self) -> Result<(), SimConfigLoadError> {
        check_range("friction", self.friction, 0.05, 3.0)?;
        check_range("start.x_m", self.start.x_m, -50.0, 50.0)?;
        check_range("start.y_m", self.start.y_m, -50.0, 50.0)?;
        check_range("start.yaw_rad", self.start.yaw_rad, -7.0, 7.0)?;
        match &self.terrain {
            Terrain::Flat => {}
            Terrain::Stairs {
                start_x_m,
                rise_m,
                run_m,
                steps,
                width_m,
                landing_m,
                down: _,
                rise_jitter_m,
            } => {
                check_range("terrain.start_x_m", *start_x_m, 0.3, 50.0)?;
                check_range("terrain.rise_m", *rise_m, 0.01, 0.25)?;
                check_range("terrain.run_m", *run_m, 0.1, 1.0)?;
                check_range("terrain.width_m", *width_m, 0.4, 10.0)?;
                check_range("terrain.landing_m", *landing_m, 0.3, 20.0)?;
                check_range("terrain.rise_jitter_m", *rise_jitter_m, 0.0, 0.5 * rise_m)?;
                if !(1..=40).contains(steps) {
                    return Err(invalid(
                        "terrain.steps",
                        format!("{steps} is outside [1, 40]"),
                    ));
                }
            }
            Terrain::Slope {
                start_x_m,
                angle_deg,
                length_m,
                width_m,
            } => {
                check_range("terrain.start_x_m", *start_x_m, 0.3, 50.0)?;
                // Uphill only: a descent is walked from the plateau with the start yawed by pi.
                check_range("terrain.angle_deg", *angle_deg, 1.0, 30.0)?;
                check_range("terrain.length_m", *length_m, 0.3, 50.0)?;
                check_range("terrain.width_m", *width_m, 0.4, 10.0)?;
            }
        }
        Ok(())
    }
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsParams {
    /// Physics substeps per 2 ms control tick (1 = dt 2 ms); the motor PD law runs every substep.
    pub substeps: u32,
    /// MuJoCo noslip iterations; they remove the creep of PD-stood feet under soft friction.
    pub noslip_iterations: u32,
    /// Seconds of passive settling in `SimCore::new` so the lying start is at rest.
    pub settle_s: f64,
}

/// Motor model (applied in the simulator the way the motor's own controller would).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorModelParams {
    /// Without a motion frame for this long an enabled motor falls back to damping.
    pub command_timeout_s: f64,
    /// Damping gain of that fallback (kp = 0).
    pub timeout_kd_nm_s_rad: f64,
    /// Standard deviation of the gaussian noise on measured torque.
    pub torque_noise_sigma_nm: f64,
    /// Encoder counts per revolution (14 bit = 16384).
    pub encoder_counts_per_rev: u32,
    /// Reported winding temperature.
    pub temperature_c: f64,
    /// A motion frame with a larger kp reaching a motor counts as a bad command
    /// (`crate::envelope`; the driver's safety limits must keep it off the wire).
    pub command_kp_max_nm_rad: f64,
    /// The same for kd.
    pub command_kd_max_nm_s_rad: f64,
}

/// IMU noise: white noise per sample plus a constant bias drawn once from the seed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuNoiseParams {
    /// IMU site on the trunk (body frame); its axes are the trunk's.
    pub position_body_m: [f64; 3],
    pub gyro_noise_sigma_rad_s: f64,
    pub gyro_bias_sigma_rad_s: f64,
    pub accel_noise_sigma_m_s2: f64,
    pub accel_bias_sigma_m_s2: f64,
    /// Small-angle noise on the reported orientation.
    pub orientation_noise_sigma_rad: f64,
}

/// Simulated CAN buses.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusParams {
    pub bitrate_bit_s: f64,
    /// Host id put into feedback frames.
    pub host_id: u8,
    /// Probability that a frame (request or reply) is lost.
    pub drop_rate: f64,
    /// Probability that one bit of a reply's data is flipped (undetected corruption).
    pub corrupt_rate: f64,
}

/// Everything about the simulator that is not the world: one TOML file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimModelParams {
    pub physics: PhysicsParams,
    pub motor: MotorModelParams,
    pub imu: ImuNoiseParams,
    pub bus: BusParams,
}

impl SimModelParams {
    pub fn from_toml_str(text: &str, what: &str) -> Result<Self, SimConfigLoadError> {
        let p: SimModelParams = toml::from_str(text).map_err(|e| SimConfigLoadError::Parse {
            what: what.to_owned(),
            source: Box::new(e),
        })?;
        p.validate()?;
        Ok(p)
    }

    pub fn load(path: &Path) -> Result<Self, SimConfigLoadError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimConfigLoadError::Read {
            path: path.display().to_string(),
            source: e,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    pub fn validate(&self) -> Result<(), SimConfigLoadError> {
        if !(1..=20).contains(&self.physics.substeps) {
            return Err(invalid("physics.substeps", "must be in [1, 20]"));
        }
        if self.physics.noslip_iterations > 50 {
            return Err(invalid("physics.noslip_iterations", "must be <= 50"));
        }
        check_range("physics.settle_s", self.physics.settle_s, 0.0, 10.0)?;
        let m = &self.motor;
        check_range("motor.command_timeout_s", m.command_timeout_s, 0.002, 10.0)?;
        check_range(
            "motor.timeout_kd_nm_s_rad",
            m.timeout_kd_nm_s_rad,
            0.0,
            10.0,
        )?;
        check_range(
            "motor.torque_noise_sigma_nm",
            m.torque_noise_sigma_nm,
            0.0,
            2.0,
        )?;
        check_range("motor.temperature_c", m.temperature_c, -40.0, 150.0)?;
        check_range(
            "motor.command_kp_max_nm_rad",
            m.command_kp_max_nm_rad,
            0.0,
            500.0,
        )?;
        check_range(
            "motor.command_kd_max_nm_s_rad",
            m.command_kd_max_nm_s_rad,
            0.0,
            50.0,
        )?;
        if !(256..=1 << 24).contains(&m.encoder_counts_per_rev) {
            return Err(invalid(
                "motor.encoder_counts_per_rev",
                "must be in [256, 2^24]",
            ));
        }
        let i = &self.imu;
        for v in i.position_body_m {
            check_range("imu.position_body_m", v, -0.3, 0.3)?;
        }
        check_range(
            "imu.gyro_noise_sigma_rad_s",
            i.gyro_noise_sigma_rad_s,
            0.0,
            1.0,
        )?;
        check_range(
            "imu.gyro_bias_sigma_rad_s",
            i.gyro_bias_sigma_rad_s,
            0.0,
            1.0,
        )?;
        check_range(
            "imu.accel_noise_sigma_m_s2",
            i.accel_noise_sigma_m_s2,
            0.0,
            5.0,
        )?;
        check_range(
            "imu.accel_bias_sigma_m_s2",
            i.accel_bias_sigma_m_s2,
            0.0,
            5.0,
        )?;
        check_range(
            "imu.orientation_noise_sigma_rad",
            i.orientation_noise_sigma_rad,
            0.0,
            0.2,
        )?;
        let b = &self.bus;
        check_range("bus.bitrate_bit_s", b.bitrate_bit_s, 1e4, 8e6)?;
        check_range("bus.drop_rate", b.drop_rate, 0.0, 1.0)?;
        check_range("bus.corrupt_rate", b.corrupt_rate, 0.0, 1.0)?;
        Ok(())
    }
}
