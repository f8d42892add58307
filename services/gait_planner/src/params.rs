//! Planner configuration: every gain, timing and gait table comes from TOML (no defaults for
//! gains), checked by [`PlannerParams::validate`] so a bad file fails at start-up with the field
//! named.

use std::path::Path;

use serde::Deserialize;

use crate::gait::GaitTable;
use crate::io::MAX_HORIZON;
use crate::stairs::StairsParams;

/// A configuration value that failed validation; `field` is its TOML path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("planner config field `{field}`: {reason}")]
pub struct PlannerParamsValidateError {
    /// TOML path of the offending field, e.g. `swing.kp_cartesian_n_m`.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

/// Loading the planner TOML failed.
#[derive(Debug, thiserror::Error)]
pub enum PlannerParamsLoadError {
    /// The file could not be read.
    #[error("cannot read planner config {path}")]
    Read {
        /// File path as given.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for [`PlannerParams`] (unknown or missing fields included).
    #[error("cannot parse planner config")]
    Parse(#[from] toml::de::Error),
    /// Parsed, but a value is out of range.
    #[error(transparent)]
    Validate(#[from] PlannerParamsValidateError),
}

/// Loop timing and MPC cadence.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingParams {
    /// Control tick (the driver's period).
    pub tick_s: f64,
    /// Ticks between MPC requests; also the length of one gait segment.
    pub mpc_period_ticks: u32,
    /// MPC horizon in segments (<= MAX_HORIZON).
    pub mpc_horizon: usize,
    /// A solution older than this (ticks since its request) is stale: static fallback.
    pub mpc_stale_after_ticks: u32,
}

/// Values forwarded to the MPC and used by the fallback force distribution.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcParams {
    /// Friction coefficient of the cone.
    pub friction_coefficient: f64,
    /// Upper bound on a foot's normal force; also used to reject absurd solutions.
    pub max_normal_force_n: f64,
    /// Gravity magnitude.
    pub gravity_m_s2: f64,
}

/// An operator command value outside [`CommandLimits`]: which one, what it was, the range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitViolation {
    pub field: &'static str,
    pub value: f64,
    pub range: [f64; 2],
}

impl std::fmt::Display for LimitViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} is outside the robot's range [{}, {}]",
            self.field, self.value, self.range[0], self.range[1]
        )
    }
}

/// Clamps applied to the operator command before anything uses it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandLimits {
    /// |vx| limit, body (yaw) frame.
    pub max_vx_m_s: f64,
    /// |vy| limit, body (yaw) frame.
    pub max_vy_m_s: f64,
    /// |yaw rate| limit.
    pub max_yaw_rate_rad_s: f64,
    /// Lowest body height above the support plane.
    pub min_body_height_m: f64,
    /// Highest body height above the support plane.
    pub max_body_height_m: f64,
    /// Largest swing apex above the higher of lift-off and landing.
    pub max_step_height_m: f64,
}

impl CommandLimits {
    /// The first value of `c` outside these limits (a non-finite value is outside every range);
    /// `None` when the command is within the robot's range. The planner refuses such a command
    /// (keeps the previous one) instead of walking at a clamped speed the operator did not ask for.
    pub fn violation(&self, c: &crate::OperatorCommand) -> Option<LimitViolation> {
        let checks = [
            ("vx_m_s", c.vx_body_m_s, [-self.max_vx_m_s, self.max_vx_m_s]),
            ("vy_m_s", c.vy_body_m_s, [-self.max_vy_m_s, self.max_vy_m_s]),
            (
                "wz_rad_s",
                c.yaw_rate_rad_s,
                [-self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s],
            ),
            (
                "body_height_m",
                c.body_height_m,
                [self.min_body_height_m, self.max_body_height_m],
            ),
            (
                "step_height_m",
                c.step_height_m,
                [0.0, self.max_step_height_m],
            ),
        ];
        checks
            .into_iter()
            .find(|(_, v, [lo, hi])| !(v >= lo && v <= hi))
            .map(|(field, value, range)| LimitViolation {
                field,
                value,
                range,
            })
    }
}

/// Stand-up interpolation and joint PD hold.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandUpParams {
    /// Duration of the minimum-jerk interpolation from the measured pose to the stand pose.
    pub duration_s: f64,
    /// Joint kp during the interpolation, per joint [abad, hip, knee].
    pub kp_nm_rad: [f64; 3],
    /// Joint kd during the interpolation, per joint [abad, hip, knee].
    pub kd_nm_s_rad: [f64; 3],
    /// Joint kp of the hold after the interpolation.
    pub hold_kp_nm_rad: [f64; 3],
    /// Joint kd of the hold after the interpolation.
    pub hold_kd_nm_s_rad: [f64; 3],
    /// Fraction of the static m g / 4 foot load fed forward, ramped in with the interpolation.
    pub gravity_ff_fraction: f64,
    /// Hold time in joint PD before a requested force stand/walk may take over.
    pub settle_s: f64,
    /// When true, a plain `stand` command also hands over to the force-based stand after settling.
    pub force_stand_enabled: bool,
    /// Blend time from joint PD hold to force control (PD fades out, forces fade in).
    pub force_blend_s: f64,
}

/// Nominal stance geometry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StanceParams {
    /// Outward lateral offset of the nominal foot from the abad axis (the abad link length puts
    /// the foot straight under the thigh with abad = 0).
    pub foot_lateral_offset_m: f64,
    /// Stance Cartesian damping on the foot velocity relative to its commanded value (body frame).
    pub kd_cartesian_n_s_m: [f64; 3],
    /// Joint-space kd on stance legs (on top of the Cartesian damping).
    pub joint_kd_nm_s_rad: [f64; 3],
    /// Torque clamp applied to every feed-forward torque.
    pub tau_limit_nm: f64,
    /// Add the torque that holds the leg's own links against gravity, so the foot pushes the
    /// ground with the MPC force and not with the force plus part of the leg's weight.
    pub leg_gravity_compensation: bool,
    /// Fraction of the actuator's dry friction (robot `actuator.dry_friction_nm`) fed forward
    /// in the direction of each stance joint's velocity; 0 disables.
    pub friction_compensation_fraction: f64,
    /// Joint speed over which the friction feed-forward ramps from 0 to full (no chatter at rest).
    pub friction_compensation_band_rad_s: f64,
}

/// Swing leg control and trajectory shape.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwingParams {
    /// Cartesian kp on the foot position error (body frame axes), mapped by J^T.
    pub kp_cartesian_n_m: [f64; 3],
    /// Cartesian kd on the foot velocity error.
    pub kd_cartesian_n_s_m: [f64; 3],
    /// Joint kp toward the IK of the swing target (motor-side PD, runs at every substep).
    pub joint_kp_nm_rad: [f64; 3],
    /// Joint kd toward the swing target's joint velocity.
    pub joint_kd_nm_s_rad: [f64; 3],
    /// Swing trajectory: extra descent after the nominal landing (stairs down); 0 on flat.
    pub depth_m: f64,
    /// Fraction of the swing given to the descent when depth > 0 (SPEC: last 40 %).
    pub descent_fraction: f64,
    /// Gains are scaled by this after an early touchdown (SPEC 2.5).
    pub early_touchdown_gain_scale: f64,
    /// Swing phase past which an early touchdown is accepted, per family [ordinary, up, down];
    /// 1.0 = never early.
    pub contact_gate_phase: [f64; 3],
    /// Feed the trajectory's acceleration through the leg's joint-space inertia (links and
    /// rotors): without it the PD lags the minimum-jerk stop and the leg lands with its joints
    /// still turning at 3-4 rad/s, a momentum the ground then absorbs (extra lift and drag).
    pub inertia_feed_forward: bool,
}

/// Foothold heuristic (Raibert + capture term).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FootholdParams {
    /// Multiplier of v T_stance (0.5 = symmetric stance).
    pub raibert_gain: f64,
    /// Capture gains on (v - v_cmd), x and y.
    pub capture_gain_s: [f64; 2],
    /// Per-axis clamp of the heuristic offset from the hip's landing position.
    pub max_offset_from_hip_m: f64,
}

/// Static force distribution used when the MPC solution is stale or missing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FallbackParams {
    /// Height PD, force per metre of error.
    pub height_kp_n_m: f64,
    /// Height PD, force per m/s.
    pub height_kd_n_s_m: f64,
    /// Horizontal velocity damping toward the command, force per m/s.
    pub velocity_kd_n_s_m: f64,
    /// Attitude PD [roll, pitch, yaw], torque per rad.
    pub attitude_kp_nm_rad: [f64; 3],
    /// Attitude PD [roll, pitch, yaw] on the world angular velocity.
    pub attitude_kd_nm_s_rad: [f64; 3],
    /// Damping of the least-squares wrench distribution (keeps two-foot support well posed).
    pub wrench_damping: f64,
    /// The integrated desired yaw stays within this of the measured yaw (no wind-up).
    pub max_yaw_error_rad: f64,
}

/// Degraded output and recovery.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DegradedParams {
    /// Joint kd of the damping command sent while inputs are invalid.
    pub damping_kd_nm_s_rad: f64,
    /// A glitch at most this long resumes the previous mode; longer restarts with a stand-up.
    pub resume_within_ticks: u32,
}

/// The gait tables (MIT offset/duration style, in MPC segments).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitsParams {
    /// Four-feet stance.
    pub stand: GaitTable,
    /// Fast trot.
    pub trot: GaitTable,
    /// Slow trot.
    pub slow_trot: GaitTable,
    /// The stair gait going up (family `up`).
    pub stairs_up: GaitTable,
    /// The stair gait going down (family `down`).
    pub stairs_down: GaitTable,
}

/// Everything the planner core needs besides the robot model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerParams {
    pub timing: TimingParams,
    pub mpc: MpcParams,
    pub command_limits: CommandLimits,
    pub stand_up: StandUpParams,
    pub stance: StanceParams,
    pub swing: SwingParams,
    pub foothold: FootholdParams,
    pub fallback: FallbackParams,
    pub degraded: DegradedParams,
    pub gaits: GaitsParams,
    pub stairs: StairsParams,
}

fn err(field: &'static str, reason: &'static str) -> PlannerParamsValidateError {
    PlannerParamsValidateError { field, reason }
}

fn positive(field: &'static str, v: f64) -> Result<(), PlannerParamsValidateError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(field, "must be finite and > 0"))
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), PlannerParamsValidateError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(field, "must be finite and >= 0"))
    }
}

fn non_negative_all(field: &'static str, v: &[f64]) -> Result<(), PlannerParamsValidateError> {
    v.iter().try_for_each(|x| non_negative(field, *x))
}

fn unit_interval(field: &'static str, v: f64) -> Result<(), PlannerParamsValidateError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(err(field, "must be in [0, 1]"))
    }
}

impl PlannerParams {
    /// Parse and validate a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, PlannerParamsLoadError> {
        let params: PlannerParams = toml::from_str(text)?;
        params.validate()?;
        Ok(params)
    }

    /// Read, parse and validate a TOML file.
    pub fn load(path: &Path) -> Result<Self, PlannerParamsLoadError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| PlannerParamsLoadError::Read {
                path: path.display().to_string(),
                source,
            })?;
        Self::from_toml_str(&text)
    }

    /// The shipped CyberDog 2 configuration path (`config/planner.toml` of this crate).
    pub fn default_config_path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config")
            .join("planner.toml")
    }

    /// Duration of one MPC segment.
    pub fn segment_s(&self) -> f64 {
        self.timing.tick_s * f64::from(self.timing.mpc_period_ticks)
    }

    /// Range and consistency checks; the error names the first offending field.
    pub fn validate(&self) -> Result<(), PlannerParamsValidateError> {
        let t = &self.timing;
        positive("timing.tick_s", t.tick_s)?;
        if t.mpc_period_ticks == 0 {
            return Err(err("timing.mpc_period_ticks", "must be >= 1"));
        }
        if t.mpc_horizon == 0 || t.mpc_horizon > MAX_HORIZON {
            return Err(err("timing.mpc_horizon", "must be in 1..=MAX_HORIZON (16)"));
        }
        if t.mpc_stale_after_ticks < t.mpc_period_ticks {
            return Err(err(
                "timing.mpc_stale_after_ticks",
                "must be >= mpc_period_ticks",
            ));
        }
        let m = &self.mpc;
        positive("mpc.friction_coefficient", m.friction_coefficient)?;
        positive("mpc.max_normal_force_n", m.max_normal_force_n)?;
        positive("mpc.gravity_m_s2", m.gravity_m_s2)?;
        let c = &self.command_limits;
        non_negative("command_limits.max_vx_m_s", c.max_vx_m_s)?;
        non_negative("command_limits.max_vy_m_s", c.max_vy_m_s)?;
        non_negative("command_limits.max_yaw_rate_rad_s", c.max_yaw_rate_rad_s)?;
        positive("command_limits.min_body_height_m", c.min_body_height_m)?;
        positive("command_limits.max_body_height_m", c.max_body_height_m)?;
        if c.min_body_height_m > c.max_body_height_m {
            return Err(err(
                "command_limits.min_body_height_m",
                "must be <= max_body_height_m",
            ));
        }
        non_negative("command_limits.max_step_height_m", c.max_step_height_m)?;
        let s = &self.stand_up;
        positive("stand_up.duration_s", s.duration_s)?;
        non_negative_all("stand_up.kp_nm_rad", &s.kp_nm_rad)?;
        non_negative_all("stand_up.kd_nm_s_rad", &s.kd_nm_s_rad)?;
        non_negative_all("stand_up.hold_kp_nm_rad", &s.hold_kp_nm_rad)?;
        non_negative_all("stand_up.hold_kd_nm_s_rad", &s.hold_kd_nm_s_rad)?;
        unit_interval("stand_up.gravity_ff_fraction", s.gravity_ff_fraction)?;
        non_negative("stand_up.settle_s", s.settle_s)?;
        non_negative("stand_up.force_blend_s", s.force_blend_s)?;
        let st = &self.stance;
        non_negative("stance.foot_lateral_offset_m", st.foot_lateral_offset_m)?;
        non_negative_all("stance.kd_cartesian_n_s_m", &st.kd_cartesian_n_s_m)?;
        non_negative_all("stance.joint_kd_nm_s_rad", &st.joint_kd_nm_s_rad)?;
        positive("stance.tau_limit_nm", st.tau_limit_nm)?;
        unit_interval(
            "stance.friction_compensation_fraction",
            st.friction_compensation_fraction,
        )?;
        positive(
            "stance.friction_compensation_band_rad_s",
            st.friction_compensation_band_rad_s,
        )?;
        let sw = &self.swing;
        non_negative_all("swing.kp_cartesian_n_m", &sw.kp_cartesian_n_m)?;
        non_negative_all("swing.kd_cartesian_n_s_m", &sw.kd_cartesian_n_s_m)?;
        non_negative_all("swing.joint_kp_nm_rad", &sw.joint_kp_nm_rad)?;
        non_negative_all("swing.joint_kd_nm_s_rad", &sw.joint_kd_nm_s_rad)?;
        non_negative("swing.depth_m", sw.depth_m)?;
        if !(sw.descent_fraction > 0.0 && sw.descent_fraction < 1.0) {
            return Err(err("swing.descent_fraction", "must be in (0, 1)"));
        }
        unit_interval(
            "swing.early_touchdown_gain_scale",
            sw.early_touchdown_gain_scale,
        )?;
        for g in sw.contact_gate_phase {
            unit_interval("swing.contact_gate_phase", g)?;
        }
        let f = &self.foothold;
        non_negative("foothold.raibert_gain", f.raibert_gain)?;
        non_negative_all("foothold.capture_gain_s", &f.capture_gain_s)?;
        non_negative("foothold.max_offset_from_hip_m", f.max_offset_from_hip_m)?;
        let fb = &self.fallback;
        non_negative("fallback.height_kp_n_m", fb.height_kp_n_m)?;
        non_negative("fallback.height_kd_n_s_m", fb.height_kd_n_s_m)?;
        non_negative("fallback.velocity_kd_n_s_m", fb.velocity_kd_n_s_m)?;
        non_negative_all("fallback.attitude_kp_nm_rad", &fb.attitude_kp_nm_rad)?;
        non_negative_all("fallback.attitude_kd_nm_s_rad", &fb.attitude_kd_nm_s_rad)?;
        positive("fallback.wrench_damping", fb.wrench_damping)?;
        non_negative("fallback.max_yaw_error_rad", fb.max_yaw_error_rad)?;
        non_negative(
            "degraded.damping_kd_nm_s_rad",
            self.degraded.damping_kd_nm_s_rad,
        )?;
        self.gaits.stand.validate("gaits.stand")?;
        self.gaits.trot.validate("gaits.trot")?;
        self.gaits.slow_trot.validate("gaits.slow_trot")?;
        self.gaits.stairs_up.validate("gaits.stairs_up")?;
        self.gaits.stairs_down.validate("gaits.stairs_down")?;
        if self.gaits.stairs_up.family != crate::GaitFamily::Up
            || self.gaits.stairs_down.family != crate::GaitFamily::Down
        {
            return Err(err(
                "gaits.stairs_up",
                "the stair gaits must be of family up and down",
            ));
        }
        self.stairs.validate()?;
        if self
            .stairs
            .body_height_m
            .iter()
            .any(|h| *h < c.min_body_height_m || *h > c.max_body_height_m)
        {
            return Err(err(
                "stairs.body_height_m",
                "must lie within command_limits' body heights",
            ));
        }
        if !self.gaits.stand.is_full_stance() {
            return Err(err(
                "gaits.stand",
                "every leg must be in stance for the whole cycle",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::OperatorCommand;

    #[test]
    fn commands_outside_the_limits_are_named() {
        let p = PlannerParams::load(&PlannerParams::default_config_path()).unwrap();
        let l = &p.command_limits;
        let ok = OperatorCommand {
            vx_body_m_s: 0.5,
            body_height_m: 0.25,
            step_height_m: 0.05,
            ..OperatorCommand::default()
        };
        assert_eq!(l.violation(&ok), None);
        let fast = OperatorCommand {
            vx_body_m_s: 9.0,
            ..ok
        };
        let v = l.violation(&fast).unwrap();
        assert_eq!((v.field, v.value, v.range), ("vx_m_s", 9.0, [-0.8, 0.8]));
        assert!(v.to_string().contains("[-0.8, 0.8]"));
        let nan = OperatorCommand {
            yaw_rate_rad_s: f64::NAN,
            ..ok
        };
        assert_eq!(l.violation(&nan).unwrap().field, "wz_rad_s");
        let low = OperatorCommand {
            body_height_m: 0.1,
            ..ok
        };
        assert_eq!(l.violation(&low).unwrap().field, "body_height_m");
    }
}
