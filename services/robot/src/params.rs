//! Robot parameters: the TOML schema, loading and validation.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::Leg;

/// The shipped parameter file, compiled in so [`RobotParams::cyberdog2`] needs no file system.
const CYBERDOG2_TOML: &str = include_str!("../config/cyberdog2.toml");

/// Tolerance on `max_leg_length_m` versus `thigh_m + shank_m` (published values are rounded).
const LEG_LENGTH_TOLERANCE_M: f64 = 1e-3;

/// Relative slack for the inertia triangle inequality (published tensors are rounded).
const INERTIA_TRIANGLE_SLACK: f64 = 1e-6;

/// Why parameters could not be loaded or are not acceptable.
#[derive(Debug, thiserror::Error)]
pub enum RobotParamsLoadError {
    /// The file could not be read.
    #[error("cannot read robot parameter file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid TOML for the schema (the message names the key, e.g. an unknown
    /// or missing field).
    #[error("robot parameters do not parse")]
    Parse {
        /// The TOML/serde error.
        source: toml::de::Error,
    },
    /// A value is out of its physical or logical range.
    #[error("invalid robot parameter `{field}`: {reason}")]
    Invalid {
        /// Dotted key, e.g. `thigh.mass_kg`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Any of the above, in a named file.
    #[error("in {path}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: Box<RobotParamsLoadError>,
    },
}

impl RobotParamsLoadError {
    /// The dotted field name for [`RobotParamsLoadError::Invalid`] (also inside `InFile`).
    pub fn invalid_field(&self) -> Option<&str> {
        match self {
            RobotParamsLoadError::Invalid { field, .. } => Some(field),
            RobotParamsLoadError::InFile { source, .. } => source.invalid_field(),
            _ => None,
        }
    }
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> RobotParamsLoadError {
    RobotParamsLoadError::Invalid {
        field: field.into(),
        reason: reason.into(),
    }
}

/// Fixed leg geometry (see the crate docs for the frames).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Abad axis at +-x from the trunk origin (front +x).
    pub hip_offset_x_m: f64,
    /// Abad axis at +-y from the trunk origin (left +y).
    pub hip_offset_y_m: f64,
    /// Lateral offset from the abad axis to the thigh plane (l1).
    pub abad_link_m: f64,
    /// Hip to knee (l2).
    pub thigh_m: f64,
    /// Knee to foot-sphere centre (l3).
    pub shank_m: f64,
    /// Foot sphere radius.
    pub foot_radius_m: f64,
    /// Hip to foot centre with the leg straight (about l2 + l3).
    pub max_leg_length_m: f64,
}

/// One rigid body: mass, CoM in the body's own frame, inertia about the CoM.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidBodyParams {
    /// Mass.
    pub mass_kg: f64,
    /// Centre of mass in the body frame.
    pub com_m: [f64; 3],
    /// Inertia about the CoM: xx, xy, xz, yy, yz, zz.
    pub inertia_kg_m2: [f64; 6],
}

impl RigidBodyParams {
    /// The full symmetric inertia tensor about the CoM.
    pub fn inertia_matrix_kg_m2(&self) -> Matrix3<f64> {
        let [xx, xy, xz, yy, yz, zz] = self.inertia_kg_m2;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    /// The same body reflected through the x-z plane (y -> -y): leg links are stored for the
    /// left legs, the right legs use this.
    pub fn mirrored_y(&self) -> RigidBodyParams {
        let [xx, xy, xz, yy, yz, zz] = self.inertia_kg_m2;
        let [cx, cy, cz] = self.com_m;
        RigidBodyParams {
            mass_kg: self.mass_kg,
            com_m: [cx, -cy, cz],
            inertia_kg_m2: [xx, -xy, xz, yy, -yz, zz],
        }
    }

    fn validate(&self, section: &str) -> Result<(), RobotParamsLoadError> {
        positive(&format!("{section}.mass_kg"), self.mass_kg)?;
        finite_all(&format!("{section}.com_m"), &self.com_m)?;
        let field = format!("{section}.inertia_kg_m2");
        finite_all(&field, &self.inertia_kg_m2)?;
        validate_inertia(&field, &self.inertia_matrix_kg_m2())
    }
}

/// The motor rotor of one joint, a separate body on the motor side of the gearbox.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorParams {
    /// Mass of one rotor.
    pub mass_kg: f64,
    /// Principal inertia; z is the spin axis.
    pub inertia_diag_kg_m2: [f64; 3],
    /// Motor turns per joint turn.
    pub gear_ratio: f64,
    /// The abad rotor's distance inboard of the abad joint along x, on the abad axis (it is
    /// part of the trunk).
    pub abad_rotor_inboard_m: f64,
    /// The hip rotor's distance out from the abad joint along the abad link (times the side
    /// sign), on the hip axis; it turns with the abad link.
    pub hip_rotor_out_m: f64,
    /// The knee rotor's, likewise; it turns with the thigh.
    pub knee_rotor_out_m: f64,
}

impl RotorParams {
    /// Rotor spin inertia seen at the joint (`I_zz * N^2`), the joint armature.
    pub fn reflected_inertia_kg_m2(&self) -> f64 {
        self.inertia_diag_kg_m2[2] * self.gear_ratio * self.gear_ratio
    }
}

/// Joint-side actuator model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorParams {
    /// Peak joint torque.
    pub torque_max_nm: f64,
    /// Full torque is available up to this joint speed.
    pub full_torque_speed_rad_s: f64,
    /// Available torque falls linearly to zero at this joint speed.
    pub zero_torque_speed_rad_s: f64,
    /// Viscous joint damping.
    pub damping_nm_s_rad: f64,
    /// Coulomb joint friction.
    pub dry_friction_nm: f64,
}

impl ActuatorParams {
    /// Torque magnitude available at joint speed `dq_rad_s` (either sign): flat to
    /// `full_torque_speed`, then linear to zero at `zero_torque_speed`.
    pub fn torque_limit_nm(&self, dq_rad_s: f64) -> f64 {
        let w = dq_rad_s.abs();
        if w <= self.full_torque_speed_rad_s {
            self.torque_max_nm
        } else if w >= self.zero_torque_speed_rad_s {
            0.0
        } else {
            self.torque_max_nm * (self.zero_torque_speed_rad_s - w)
                / (self.zero_torque_speed_rad_s - self.full_torque_speed_rad_s)
        }
    }
}

/// Controller-convention joint limits, `[lower, upper]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Abad, every leg.
    pub abad_rad: [f64; 2],
    /// Hip of FR and FL.
    pub front_hip_rad: [f64; 2],
    /// Hip of RR and RL.
    pub rear_hip_rad: [f64; 2],
    /// Knee, every leg; must lie in (0, pi), the branch [`crate::inverse_kinematics`] returns.
    pub knee_rad: [f64; 2],
}

/// Whole-robot single-rigid-body model used by the MPC.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LumpedParams {
    /// Total mass used by the MPC.
    pub mass_kg: f64,
    /// Principal inertia about the lumped CoM, body axes.
    pub inertia_diag_kg_m2: [f64; 3],
    /// CoM ahead of the trunk origin.
    pub com_offset_x_m: f64,
}

/// Body heights and poses used by the gaits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StanceParams {
    /// Trunk height above the ground on flat ground.
    pub nominal_height_m: f64,
    /// Trunk height above the support plane on stairs.
    pub stairs_height_m: f64,
    /// Stair-up parameter height.
    pub upstairs_height_m: f64,
    /// Stair-down parameter height.
    pub downstairs_height_m: f64,
    /// Abad, hip, knee with the legs folded (lying down / recovery).
    pub lying_pose_rad: [f64; 3],
}

/// Every robot parameter; the TOML file has one section per field.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotParams {
    /// Leg geometry.
    pub geometry: Geometry,
    /// Trunk body.
    pub trunk: RigidBodyParams,
    /// Abad link (left legs; mirror y for the right).
    pub abad: RigidBodyParams,
    /// Thigh link (left legs; mirror y for the right).
    pub thigh: RigidBodyParams,
    /// Shank link including the foot (left legs; mirror y for the right).
    pub shank: RigidBodyParams,
    /// One joint's rotor.
    pub rotor: RotorParams,
    /// Joint actuator.
    pub actuator: ActuatorParams,
    /// Joint limits.
    pub limits: JointLimits,
    /// MPC lumped model.
    pub mpc: LumpedParams,
    /// Stance heights and poses.
    pub stance: StanceParams,
}

impl RobotParams {
    /// Parse and validate parameters from TOML text (unknown keys are rejected).
    pub fn from_toml_str(s: &str) -> Result<Self, RobotParamsLoadError> {
        let params: RobotParams =
            toml::from_str(s).map_err(|source| RobotParamsLoadError::Parse { source })?;
        params.validate()?;
        Ok(params)
    }

    /// Read, parse and validate a parameter file; every error names the file.
    /// Loads `path`, or the shipped CyberDog 2 file when no path is given (services' `--robot-config`).
    pub fn load_or_shipped(path: Option<&Path>) -> Result<Self, RobotParamsLoadError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::load(&crate::default_config_path()),
        }
    }

    pub fn load(path: &Path) -> Result<Self, RobotParamsLoadError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotParamsLoadError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| RobotParamsLoadError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// The shipped CyberDog 2 parameters (`config/cyberdog2.toml`, compiled in). A unit test
    /// loads them, so an `Err` here means a broken build, reported rather than hidden.
    pub fn cyberdog2() -> Result<Self, RobotParamsLoadError> {
        Self::from_toml_str(CYBERDOG2_TOML).map_err(|e| RobotParamsLoadError::InFile {
            path: PathBuf::from("config/cyberdog2.toml (built in)"),
            source: Box::new(e),
        })
    }

    /// Check every value's range; the error names the first bad field.
    pub fn validate(&self) -> Result<(), RobotParamsLoadError> {
        let g = &self.geometry;
        positive("geometry.hip_offset_x_m", g.hip_offset_x_m)?;
        positive("geometry.hip_offset_y_m", g.hip_offset_y_m)?;
        positive("geometry.abad_link_m", g.abad_link_m)?;
        positive("geometry.thigh_m", g.thigh_m)?;
        positive("geometry.shank_m", g.shank_m)?;
        positive("geometry.foot_radius_m", g.foot_radius_m)?;
        positive("geometry.max_leg_length_m", g.max_leg_length_m)?;
        let reach_m = g.thigh_m + g.shank_m;
        if g.max_leg_length_m > reach_m + LEG_LENGTH_TOLERANCE_M
            || g.max_leg_length_m <= (g.thigh_m - g.shank_m).abs()
        {
            return Err(invalid(
                "geometry.max_leg_length_m",
                format!(
                    "{} m is not reachable with thigh + shank = {reach_m} m",
                    g.max_leg_length_m
                ),
            ));
        }

        self.trunk.validate("trunk")?;
        self.abad.validate("abad")?;
        self.thigh.validate("thigh")?;
        self.shank.validate("shank")?;

        let r = &self.rotor;
        positive("rotor.mass_kg", r.mass_kg)?;
        for (i, v) in r.inertia_diag_kg_m2.iter().enumerate() {
            positive(&format!("rotor.inertia_diag_kg_m2[{i}]"), *v)?;
        }
        positive("rotor.gear_ratio", r.gear_ratio)?;
        positive("rotor.abad_rotor_inboard_m", r.abad_rotor_inboard_m)?;
        positive("rotor.hip_rotor_out_m", r.hip_rotor_out_m)?;
        positive("rotor.knee_rotor_out_m", r.knee_rotor_out_m)?;

        let a = &self.actuator;
        positive("actuator.torque_max_nm", a.torque_max_nm)?;
        positive(
            "actuator.full_torque_speed_rad_s",
            a.full_torque_speed_rad_s,
        )?;
        positive(
            "actuator.zero_torque_speed_rad_s",
            a.zero_torque_speed_rad_s,
        )?;
        if a.zero_torque_speed_rad_s <= a.full_torque_speed_rad_s {
            return Err(invalid(
                "actuator.zero_torque_speed_rad_s",
                "must exceed full_torque_speed_rad_s",
            ));
        }
        non_negative("actuator.damping_nm_s_rad", a.damping_nm_s_rad)?;
        non_negative("actuator.dry_friction_nm", a.dry_friction_nm)?;

        let l = &self.limits;
        let full_turn = 2.0 * std::f64::consts::PI;
        limit_pair("limits.abad_rad", l.abad_rad, -full_turn, full_turn)?;
        limit_pair(
            "limits.front_hip_rad",
            l.front_hip_rad,
            -full_turn,
            full_turn,
        )?;
        limit_pair("limits.rear_hip_rad", l.rear_hip_rad, -full_turn, full_turn)?;
        // Strictly inside (0, pi): the knee-positive IK branch must cover the whole range.
        limit_pair("limits.knee_rad", l.knee_rad, 0.0, std::f64::consts::PI)?;
        if l.knee_rad[0] <= 0.0 || l.knee_rad[1] >= std::f64::consts::PI {
            return Err(invalid(
                "limits.knee_rad",
                "must lie strictly inside (0, pi)",
            ));
        }

        let m = &self.mpc;
        positive("mpc.mass_kg", m.mass_kg)?;
        for (i, v) in m.inertia_diag_kg_m2.iter().enumerate() {
            positive(&format!("mpc.inertia_diag_kg_m2[{i}]"), *v)?;
        }
        finite("mpc.com_offset_x_m", m.com_offset_x_m)?;

        let s = &self.stance;
        for (field, h) in [
            ("stance.nominal_height_m", s.nominal_height_m),
            ("stance.stairs_height_m", s.stairs_height_m),
            ("stance.upstairs_height_m", s.upstairs_height_m),
            ("stance.downstairs_height_m", s.downstairs_height_m),
        ] {
            positive(field, h)?;
            if h >= g.max_leg_length_m {
                return Err(invalid(
                    field,
                    format!("{h} m is beyond max_leg_length_m {}", g.max_leg_length_m),
                ));
            }
        }
        finite_all("stance.lying_pose_rad", &s.lying_pose_rad)?;
        for leg in [Leg::FR, Leg::RR] {
            let lim = self.joint_limits_rad(leg);
            for (j, q) in s.lying_pose_rad.iter().enumerate() {
                if *q < lim[j][0] || *q > lim[j][1] {
                    return Err(invalid(
                        format!("stance.lying_pose_rad[{j}]"),
                        format!(
                            "{q} rad is outside the {} joint limits [{}, {}]",
                            if leg.is_front() { "front" } else { "rear" },
                            lim[j][0],
                            lim[j][1]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Total mass of the articulated model: trunk + 4 * (abad + thigh + shank) + 12 rotors.
    /// The rotors are separate bodies in the public description (URDF total 8.52 kg); the
    /// MPC's lumped mass ([`LumpedParams::mass_kg`]) is a separate, slightly smaller figure.
    pub fn total_mass_kg(&self) -> f64 {
        self.trunk.mass_kg
            + crate::NUM_LEGS as f64 * (self.abad.mass_kg + self.thigh.mass_kg + self.shank.mass_kg)
            + crate::NUM_JOINTS as f64 * self.rotor.mass_kg
    }

    /// `[abad, hip, knee]` as `[lower, upper]`, with the front or rear hip range.
    pub fn joint_limits_rad(&self, leg: Leg) -> [[f64; 2]; 3] {
        let hip = if leg.is_front() {
            self.limits.front_hip_rad
        } else {
            self.limits.rear_hip_rad
        };
        [self.limits.abad_rad, hip, self.limits.knee_rad]
    }

    /// The abad, thigh and shank bodies of `leg` in its own link frames: as stored for the left
    /// legs, mirrored through the x-z plane for the right ones.
    pub fn leg_links(&self, leg: Leg) -> [RigidBodyParams; 3] {
        let links = [self.abad, self.thigh, self.shank];
        if leg.side_sign() > 0.0 {
            links
        } else {
            links.map(|l| l.mirrored_y())
        }
    }

    /// The abad axis location (hip-frame origin) in the body frame.
    pub fn hip_position_body_m(&self, leg: Leg) -> Vector3<f64> {
        Vector3::new(
            leg.front_sign() * self.geometry.hip_offset_x_m,
            leg.side_sign() * self.geometry.hip_offset_y_m,
            0.0,
        )
    }
}

/// `CARGO_MANIFEST_DIR/config/cyberdog2.toml`, the shipped file, for tests and tools.
pub fn default_config_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config")
        .join("cyberdog2.toml")
}

fn finite(field: &str, v: f64) -> Result<(), RobotParamsLoadError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} is not finite")))
    }
}

fn finite_all(field: &str, v: &[f64]) -> Result<(), RobotParamsLoadError> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

fn positive(field: &str, v: f64) -> Result<(), RobotParamsLoadError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} must be > 0")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), RobotParamsLoadError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} must be >= 0")))
    }
}

fn limit_pair(field: &str, v: [f64; 2], min: f64, max: f64) -> Result<(), RobotParamsLoadError> {
    finite_all(field, &v)?;
    if v[0] >= v[1] {
        return Err(invalid(
            field,
            format!("lower {} must be below upper {}", v[0], v[1]),
        ));
    }
    if v[0] < min || v[1] > max {
        return Err(invalid(
            field,
            format!("[{}, {}] leaves [{min}, {max}]", v[0], v[1]),
        ));
    }
    Ok(())
}

/// A physical inertia tensor is symmetric positive definite and its principal moments obey the
/// triangle inequality (no moment exceeds the sum of the other two).
fn validate_inertia(field: &str, inertia: &Matrix3<f64>) -> Result<(), RobotParamsLoadError> {
    let eig = inertia.symmetric_eigen().eigenvalues;
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a <= 0.0 || b <= 0.0 || c <= 0.0 {
        return Err(invalid(
            field,
            format!("not positive definite (principal moments {a:e}, {b:e}, {c:e})"),
        ));
    }
    let slack = INERTIA_TRIANGLE_SLACK * (a + b + c);
    if a > b + c + slack || b > a + c + slack || c > a + b + slack {
        return Err(invalid(
            field,
            format!("principal moments {a:e}, {b:e}, {c:e} violate the triangle inequality"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message and its causes, as a binary prints it (`{:#}` of anyhow).
    fn chain(e: &dyn std::error::Error) -> String {
        std::iter::successors(Some(e), |e| e.source())
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(": ")
    }

    fn shipped() -> RobotParams {
        match RobotParams::cyberdog2() {
            Ok(p) => p,
            Err(e) => panic!("shipped parameters do not load: {e}"),
        }
    }

    #[test]
    fn shipped_file_loads_validates_and_matches_the_file_on_disk() {
        let built_in = shipped();
        let from_disk = match RobotParams::load(&default_config_path()) {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(built_in, from_disk);
        assert!(built_in.validate().is_ok());
        // Spot values against SPEC.md section 3.
        assert_eq!(built_in.geometry.shank_m, 0.17391);
        assert_eq!(built_in.limits.knee_rad[1], 2.5307);
        assert_eq!(built_in.limits.rear_hip_rad[1], 0.9774);
        assert_eq!(built_in.mpc.mass_kg, 8.3644);
    }

    #[test]
    fn total_mass_is_close_to_the_published_8_4_kg() {
        let m = shipped().total_mass_kg();
        assert!((m - 8.4).abs() < 0.5, "total mass {m} kg");
        // trunk 4.03 + 4 * 0.952 + 12 * 0.0567
        assert!((m - 8.5184).abs() < 1e-9, "total mass {m} kg");
    }

    fn replace_line(key_line: &str, new_line: &str) -> String {
        assert!(CYBERDOG2_TOML.contains(key_line), "{key_line} not in file");
        CYBERDOG2_TOML.replacen(key_line, new_line, 1)
    }

    #[test]
    fn unknown_key_is_rejected_by_name() {
        let text = replace_line("thigh_m = 0.12", "thigh_m = 0.12\nthigh_lenght_m = 0.12");
        let err = match RobotParams::from_toml_str(&text) {
            Ok(_) => panic!("unknown key accepted"),
            Err(e) => e,
        };
        assert!(matches!(err, RobotParamsLoadError::Parse { .. }));
        assert!(chain(&err).contains("thigh_lenght_m"), "{}", chain(&err));
    }

    #[test]
    fn missing_key_is_rejected_by_name() {
        let text = replace_line("dry_friction_nm = 0.246\n", "");
        let err = match RobotParams::from_toml_str(&text) {
            Ok(_) => panic!("missing key accepted"),
            Err(e) => e,
        };
        assert!(chain(&err).contains("dry_friction_nm"), "{}", chain(&err));
    }

    #[test]
    fn negative_mass_is_rejected_by_name() {
        let text = replace_line("mass_kg = 0.482", "mass_kg = -0.482");
        let err = match RobotParams::from_toml_str(&text) {
            Ok(_) => panic!("negative mass accepted"),
            Err(e) => e,
        };
        assert_eq!(err.invalid_field(), Some("thigh.mass_kg"), "{err}");
        assert!(chain(&err).contains("thigh.mass_kg"), "{}", chain(&err));
    }

    #[test]
    fn inverted_limit_is_rejected_by_name() {
        let text = replace_line("knee_rad = [0.5236, 2.5307]", "knee_rad = [2.5307, 0.5236]");
        let err = match RobotParams::from_toml_str(&text) {
            Ok(_) => panic!("inverted limit accepted"),
            Err(e) => e,
        };
        assert_eq!(err.invalid_field(), Some("limits.knee_rad"), "{err}");
    }

    #[test]
    fn other_invalid_values_are_rejected_by_name() {
        let mut p = shipped();
        p.trunk.inertia_kg_m2[1] = 0.1; // xy larger than the diagonal: not positive definite
        assert_eq!(
            p.validate().err().as_ref().and_then(|e| e.invalid_field()),
            Some("trunk.inertia_kg_m2")
        );
        let mut p = shipped();
        p.limits.knee_rad = [-0.1, 2.0]; // knee-negative branch not supported
        assert_eq!(
            p.validate().err().as_ref().and_then(|e| e.invalid_field()),
            Some("limits.knee_rad")
        );
        let mut p = shipped();
        p.actuator.zero_torque_speed_rad_s = 5.0;
        assert_eq!(
            p.validate().err().as_ref().and_then(|e| e.invalid_field()),
            Some("actuator.zero_torque_speed_rad_s")
        );
        let mut p = shipped();
        p.stance.nominal_height_m = 0.4;
        assert_eq!(
            p.validate().err().as_ref().and_then(|e| e.invalid_field()),
            Some("stance.nominal_height_m")
        );
        let mut p = shipped();
        p.geometry.thigh_m = f64::NAN;
        assert_eq!(
            p.validate().err().as_ref().and_then(|e| e.invalid_field()),
            Some("geometry.thigh_m")
        );
    }

    #[test]
    fn load_errors_name_the_file() {
        let missing = Path::new("/nonexistent/robot.toml");
        let err = match RobotParams::load(missing) {
            Ok(_) => panic!("missing file loaded"),
            Err(e) => e,
        };
        assert!(
            chain(&err).contains("/nonexistent/robot.toml"),
            "{}",
            chain(&err)
        );

        let dir = std::env::temp_dir().join(format!("robot_params_test_{}", std::process::id()));
        assert!(std::fs::create_dir_all(&dir).is_ok());
        let bad = dir.join("bad.toml");
        let text = replace_line("mass_kg = 4.03", "mass_kg = -4.03");
        assert!(std::fs::write(&bad, text).is_ok());
        let err = match RobotParams::load(&bad) {
            Ok(_) => panic!("bad file loaded"),
            Err(e) => e,
        };
        let msg = chain(&err);
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            msg.contains("bad.toml") && msg.contains("trunk.mass_kg"),
            "{msg}"
        );
    }

    #[test]
    fn limits_hips_and_mirroring() {
        let p = shipped();
        assert_eq!(p.joint_limits_rad(Leg::FL)[1], p.limits.front_hip_rad);
        assert_eq!(p.joint_limits_rad(Leg::RR)[1], p.limits.rear_hip_rad);
        assert_eq!(p.joint_limits_rad(Leg::RL)[2], p.limits.knee_rad);
        let hips: Vec<[f64; 3]> = Leg::ALL
            .iter()
            .map(|l| {
                let h = p.hip_position_body_m(*l);
                [h.x, h.y, h.z]
            })
            .collect();
        assert_eq!(
            hips,
            vec![
                [0.164, -0.042, 0.0],
                [0.164, 0.042, 0.0],
                [-0.164, -0.042, 0.0],
                [-0.164, 0.042, 0.0]
            ]
        );
        // Mirroring is an involution and flips exactly the y-coupled terms.
        let m = p.thigh.mirrored_y();
        assert_eq!(m.mirrored_y(), p.thigh);
        assert_eq!(m.com_m[1], -p.thigh.com_m[1]);
        let (a, b) = (p.thigh.inertia_matrix_kg_m2(), m.inertia_matrix_kg_m2());
        let s = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!((s * a * s - b).norm() < 1e-15);
        // Left legs use the stored links, right legs their mirror images.
        let stored = [p.abad, p.thigh, p.shank];
        assert_eq!(p.leg_links(Leg::FL), stored);
        assert_eq!(p.leg_links(Leg::RL), stored);
        for leg in [Leg::FR, Leg::RR] {
            for (l, st) in p.leg_links(leg).iter().zip(&stored) {
                assert_eq!(l.com_m[1], -st.com_m[1], "{leg:?}");
                assert_eq!(l.mirrored_y(), *st, "{leg:?}");
            }
        }
        assert!((p.rotor.reflected_inertia_kg_m2() - 2.871e-3).abs() < 1e-5);
    }

    #[test]
    fn torque_speed_curve() {
        let a = shipped().actuator;
        assert_eq!(a.torque_limit_nm(0.0), 12.0);
        assert_eq!(a.torque_limit_nm(-11.0), 12.0);
        assert!((a.torque_limit_nm(21.26) - 6.0).abs() < 1e-9);
        assert_eq!(a.torque_limit_nm(-40.0), 0.0);
    }
}
