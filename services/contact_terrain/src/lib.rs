//! contact_terrain core (SPEC 2.1 touchdown detection, 2.2 support plane).
//!
//! Pure: `ContactTerrain::new(params, robot)`, then `step(&input) -> &output` every 2 ms tick,
//! no allocation, no clocks, no I/O. Foot forces come from the measured joint torques
//! (`f = -(J^T)^-1 tau`, ground reaction on the foot, f_z > 0 loaded); the touchdown rule is in
//! [`touchdown`]; the plane fit in [`plane`].
//!
//! Frames: `*_body_*` = body frame (the hip frames are parallel to it), `*_world_*` = the
//! odometry frame of the estimator's previous body state. The touchdown score uses the world
//! vertical load when the body rotation is valid, else the body-frame z (a fallback good to
//! cos(tilt)).
//!
//! Support rows (p_st_end, SPEC 2.2): a foot's row is refreshed with the contact point
//! `p_body + R p_foot_body(q) - r_foot z`
//! only when it is scheduled stance with phase inside `plane.refresh_window`, in contact, NOT
//! late (contact confirmed by force: on stair gaits contact follows the schedule, so a foot
//! still in the air would otherwise enter the plane), its force map valid, and the body state
//! valid. Otherwise the row keeps its last value (the lift-off position in swing). The fit and
//! its low-pass run every tick once any row exists; `fresh_feet` (rows refreshed this tick) is
//! the confidence. Consequence: on a stair gait at a four-leg stand (~20 N per foot, below the
//! seed's 40 N) the feet stay "late" and the plane keeps its previous estimate.
//!
//! A leg whose joints are invalid or whose Jacobian is near singular has `force_valid = false`,
//! P_f = P_dt = P_rise = 0, stance contact from the schedule, `late = false`, and no row refresh.
//!
//! Consumers: the estimator trusts a foot only while it is in contact AND scheduled stance (its
//! trust ramp is 0 outside stance), so the contact a flat-ground foot keeps after the scheduled
//! lift-off, or gets from a landing in late swing, does not enter its filter; the planner acts on
//! `early_touchdown` only past its own gate (1.0 = never on flat-ground gaits).

pub mod config;
pub mod momentum;
pub mod plane;
pub mod serve;
pub mod touchdown;

use nalgebra::{UnitQuaternion, Vector3};
use robot::{Leg, NUM_JOINTS, NUM_LEGS, RobotParams, joint_index};

/// Standard gravity (m/s^2), for the legs' weight in the momentum observer.
const GRAVITY_M_S2: f64 = 9.81;

pub use config::{
    ContactTerrainConfigError, ContactTerrainParams, ForceEstimateParams, ForceMethod, GaitFamily,
    PlaneParams, TouchdownParams,
};
pub use plane::PlaneCoeffs;
pub use touchdown::{LegSchedule, TouchdownState, erf_probability};

/// Inputs of one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactInput {
    /// Joint angles, index `3 * leg + {abad, hip, knee}`.
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    /// Measured joint torques.
    pub tau_nm: [f64; NUM_JOINTS],
    /// Per-joint validity from the driver (stale or faulted joints are false).
    pub joint_valid: [bool; NUM_JOINTS],
    /// Per-leg scheduled state from the gait planner (previous tick).
    pub schedule: [LegSchedule; NUM_LEGS],
    pub gait_family: GaitFamily,
    /// Previous body state from the estimator (odometry frame).
    pub body_position_world_m: [f64; 3],
    /// Body orientation, world <- body, (w, x, y, z).
    pub body_quat_wxyz: [f64; 4],
    pub body_valid: bool,
    /// Desired yaw used to turn the plane normal into desired roll / pitch.
    pub desired_yaw_rad: f64,
}

/// Per-leg result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegContactOutput {
    /// P_f: probability that the foot carries more than ~mu_f.
    pub force_probability: f64,
    /// P_dt: probability that the load rises faster than ~mu_dt (0 without a previous sample).
    pub rate_probability: f64,
    /// P_rise: probability that the leg is being loaded, from the rise of f_z over its window
    /// (0 outside a window or with the rise test off; see [`touchdown`]).
    pub rise_probability: f64,
    /// `max(k_dt * P_dt + P_f, P_rise)` (level part 0 in swing without the swing level test),
    /// compared with 0.5; published as the contact probability.
    pub touchdown_score: f64,
    /// Physical contact estimate. Ordinary gaits: on from a fired score (also in late swing),
    /// off when the load drops (also after the scheduled lift-off); stair gaits: the schedule
    /// in stance, the latch in swing.
    pub in_contact: bool,
    /// Touchdown detected during the scheduled swing past the gate (latched until stance
    /// begins). The planner decides with its own gate whether it ends the swing.
    pub early_touchdown: bool,
    /// Scheduled stance but no touchdown confirmed by force yet.
    pub late: bool,
    /// Ground reaction force on the foot, body frame.
    pub force_body_n: [f64; 3],
    /// Same force in the world frame (equals the body one if the body rotation is invalid).
    pub force_world_n: [f64; 3],
    /// False: joints invalid or the leg near a singular pose; the probabilities are then 0.
    pub force_valid: bool,
    /// p_st_end: last refreshed stance foot position (world).
    pub support_foot_world_m: [f64; 3],
    /// p_st_end holds a measurement.
    pub support_foot_valid: bool,
}

/// Support-plane result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlaneOutput {
    /// Filtered z = a + b x + c y, world frame.
    pub a_m: f64,
    pub b: f64,
    pub c: f64,
    /// Upward unit normal, world.
    pub normal_world: [f64; 3],
    /// Attitude that aligns the body z axis with the normal at the desired yaw (ZYX).
    pub desired_roll_rad: f64,
    pub desired_pitch_rad: f64,
    /// Angle of the plane to the horizontal.
    pub slope_rad: f64,
    /// Stance feet whose row was refreshed this tick (0..4): the confidence.
    pub fresh_feet: u8,
    /// Rows (p_st_end) that went into the fit this tick.
    pub feet_used: u8,
    /// At least one fit has happened.
    pub valid: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactOutput {
    pub legs: [LegContactOutput; NUM_LEGS],
    pub plane: PlaneOutput,
}

/// `ContactTerrain::new` refused its parameters.
#[derive(Debug, thiserror::Error)]
pub enum ContactTerrainNewError {
    #[error(transparent)]
    Config(#[from] ContactTerrainConfigError),
    #[error(transparent)]
    Robot(#[from] robot::RobotParamsLoadError),
}

/// The contact and terrain estimator.
#[derive(Debug, Clone)]
pub struct ContactTerrain {
    params: ContactTerrainParams,
    robot: RobotParams,
    leg_models: [robot::LegMassModel; NUM_LEGS],
    observers: [momentum::MomentumObserver; NUM_LEGS],
    detectors: [TouchdownState; NUM_LEGS],
    support_world_m: [[f64; 3]; NUM_LEGS],
    support_valid: [bool; NUM_LEGS],
    plane_hat: PlaneCoeffs,
    plane_init: bool,
    output: ContactOutput,
}

fn leg_vec(v: &[f64; NUM_JOINTS], leg: Leg) -> Vector3<f64> {
    Vector3::new(
        v[joint_index(leg, 0)],
        v[joint_index(leg, 1)],
        v[joint_index(leg, 2)],
    )
}

fn body_rotation(input: &ContactInput) -> Option<UnitQuaternion<f64>> {
    let [w, x, y, z] = input.body_quat_wxyz;
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let finite = input.body_quat_wxyz.iter().all(|v| v.is_finite());
    if !input.body_valid || !finite || (q.norm() - 1.0).abs() > 0.1 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

impl ContactTerrain {
    pub fn new(
        params: ContactTerrainParams,
        robot: RobotParams,
    ) -> Result<Self, ContactTerrainNewError> {
        params.validate()?;
        robot.validate()?;
        Ok(Self {
            params,
            leg_models: robot::LegMassModel::all(&robot),
            observers: [momentum::MomentumObserver::default(); NUM_LEGS],
            robot,
            detectors: [TouchdownState::default(); NUM_LEGS],
            support_world_m: [[0.0; 3]; NUM_LEGS],
            support_valid: [false; NUM_LEGS],
            plane_hat: [0.0; 3],
            plane_init: false,
            output: ContactOutput::default(),
        })
    }

    pub fn params(&self) -> &ContactTerrainParams {
        &self.params
    }

    /// Latest output.
    pub fn output(&self) -> &ContactOutput {
        &self.output
    }

    /// One tick: forces, touchdown flags, p_st_end refresh, plane fit and filter.
    pub fn step(&mut self, input: &ContactInput) -> &ContactOutput {
        let rot = body_rotation(input);
        let body_p = Vector3::from(input.body_position_world_m);
        let body_ok = rot.is_some() && body_p.iter().all(|v| v.is_finite());
        let td = *self.params.touchdown(input.gait_family);
        let [win_lo, win_hi] = self.params.plane.refresh_window;
        let mut fresh = 0u8;
        // Gravity in body axes from the estimated attitude (upright if unknown).
        let g_world = Vector3::new(0.0, 0.0, -GRAVITY_M_S2);
        let gravity_body = rot.map_or(g_world, |r| r.inverse() * g_world);
        let friction = momentum::JointFriction {
            viscous_nm_s_rad: self.robot.actuator.damping_nm_s_rad,
            dry_nm: self.robot.actuator.dry_friction_nm,
            band_rad_s: self.params.force_estimate.friction_band_rad_s,
        };

        for leg in Leg::ALL {
            let i = leg.index();
            let joints_ok = (0..3).all(|j| {
                let k = joint_index(leg, j);
                input.joint_valid[k]
                    && input.q_rad[k].is_finite()
                    && input.dq_rad_s[k].is_finite()
                    && input.tau_nm[k].is_finite()
            });
            let q = leg_vec(&input.q_rad, leg);
            let force_body = if joints_ok {
                let jac = robot::leg_jacobian(&self.robot.geometry, leg, &q);
                let tau = leg_vec(&input.tau_nm, leg);
                let fe = &self.params.force_estimate;
                // The force map takes motor torques (f = -(J^T)^-1 tau); the observer's residual
                // is the ground's torque on the leg, hence its sign.
                let tau_for_map = match fe.method {
                    ForceMethod::JointTorque => tau,
                    ForceMethod::MomentumObserver => -self.observers[i].update(
                        &self.leg_models[i],
                        &q,
                        &leg_vec(&input.dq_rad_s, leg),
                        &tau,
                        &gravity_body,
                        &friction,
                        fe.observer_gain_1_s,
                        self.params.dt_s,
                    ),
                };
                robot::foot_force_from_torque(&jac, &tau_for_map).ok()
            } else {
                self.observers[i].reset();
                None
            };
            let force_world = match (force_body, rot) {
                (Some(f), Some(r)) => Some(r * f),
                (f, _) => f,
            };
            let fz = force_world.map(|f| f.z);
            let d = self.detectors[i].update(input.schedule[i], fz, &td, self.params.dt_s);

            // p_st_end: refresh only for a force-confirmed contact (not late, force valid)
            // inside the stance window, so a foot still in the air never enters the plane.
            if let LegSchedule::Stance { phase } = input.schedule[i]
                && d.contact
                && !d.late
                && force_body.is_some()
                && body_ok
                && (win_lo..=win_hi).contains(&phase)
                && let Some(r) = rot
            {
                // Contact point = sphere centre minus one radius (vertical: the slope error
                // r (1 / cos - 1) is 0.3 mm at 10 degrees), so the plane is the ground itself.
                let foot = body_p + r * robot::foot_position_body_m(&self.robot, leg, &q)
                    - Vector3::new(0.0, 0.0, self.robot.geometry.foot_radius_m);
                if foot.iter().all(|v| v.is_finite()) {
                    self.support_world_m[i] = foot.into();
                    self.support_valid[i] = true;
                    fresh += 1;
                }
            }
            let out = &mut self.output.legs[i];
            out.force_probability = d.force_probability;
            out.rate_probability = d.rate_probability;
            out.rise_probability = d.rise_probability;
            out.touchdown_score = d.score;
            out.in_contact = d.contact;
            out.early_touchdown = d.early_touchdown;
            out.late = d.late;
            out.force_valid = force_body.is_some();
            out.force_body_n = force_body.map_or([0.0; 3], Into::into);
            out.force_world_n = force_world.map_or([0.0; 3], Into::into);
            out.support_foot_world_m = self.support_world_m[i];
            out.support_foot_valid = self.support_valid[i];
        }
        self.update_plane(fresh, input.desired_yaw_rad);
        &self.output
    }

    fn update_plane(&mut self, fresh: u8, desired_yaw_rad: f64) {
        let mut pts = [[0.0; 3]; NUM_LEGS];
        let mut n = 0;
        for i in 0..NUM_LEGS {
            if self.support_valid[i] {
                pts[n] = self.support_world_m[i];
                n += 1;
            }
        }
        let prev_slope = [self.plane_hat[1], self.plane_hat[2]];
        // Filter every tick once rows exist (seed); `fresh` only reports the confidence.
        if let Some(fit) = plane::fit_plane(&pts[..n], prev_slope, self.params.plane.min_spread_m) {
            if self.plane_init {
                let eta = self.params.plane.eta;
                for (hat, new) in self.plane_hat.iter_mut().zip(fit) {
                    *hat = eta * new + (1.0 - eta) * *hat;
                }
            } else {
                self.plane_hat = fit;
                self.plane_init = true;
            }
        }
        let normal = plane::plane_normal(self.plane_hat);
        let yaw = if desired_yaw_rad.is_finite() {
            desired_yaw_rad
        } else {
            0.0
        };
        let (roll, pitch) = plane::desired_roll_pitch(normal, yaw);
        self.output.plane = PlaneOutput {
            a_m: self.plane_hat[0],
            b: self.plane_hat[1],
            c: self.plane_hat[2],
            normal_world: normal,
            desired_roll_rad: roll,
            desired_pitch_rad: pitch,
            slope_rad: plane::slope_rad(self.plane_hat),
            fresh_feet: fresh,
            feet_used: n as u8,
            valid: self.plane_init,
        };
    }
}
