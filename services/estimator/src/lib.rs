//! estimator core: orientation from the IMU, position/velocity from an MIT-style linear Kalman
//! filter over leg kinematics, and the relative height above the support plane.
//!
//! Pure: `Estimator::new(params, robot)`, then `step(&input) -> &output` every tick; no clocks,
//! no I/O, no allocation. World = odometry frame: origin under the body at start-up, yaw 0 at
//! start-up, z chosen so the ground under the start-up feet is at z = 0 (a four-leg-stand reset;
//! the kinematic feet are sphere centres, one foot radius above the ground).
//!
//! Relative height = `z_body - (a + b x_body + c y_body)`: the VERTICAL distance to the support
//! plane under the trunk (what a world-z height reference for the MPC wants). Without a valid
//! plane (the ground contact plane) it falls back to `z_body - (mean(z of the stance foot
//! centres) - foot radius)`.

pub mod config;
pub mod kf;
pub mod orientation;

use nalgebra::{UnitQuaternion, Vector3};
use robot::{Leg, NUM_JOINTS, NUM_LEGS, RobotParams, joint_index};

pub use config::{EstimatorConfigError, EstimatorParams, KalmanParams, OrientationParams};
pub use kf::contact_trust;
use kf::{LegMeasurement, LinearKf};
use orientation::OrientationFilter;

/// Contact information of one leg (from contact_terrain and the gait schedule).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegContactInput {
    pub in_contact: bool,
    /// Progress of the scheduled stance in [0, 1] (drives the trust ramp; 0.5 = permanent stance).
    pub stance_phase: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorInput {
    /// IMU attitude, world <- body, (w, x, y, z).
    pub imu_quat_wxyz: [f64; 4],
    pub imu_gyro_body_rad_s: [f64; 3],
    /// Specific force (reads +g upwards at rest), body frame.
    pub imu_accel_body_m_s2: [f64; 3],
    pub imu_valid: bool,
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    pub joint_valid: [bool; NUM_JOINTS],
    pub legs: [LegContactInput; NUM_LEGS],
    /// Support plane z = a + b x + c y (world), from contact_terrain.
    pub plane_abc: [f64; 3],
    pub plane_valid: bool,
}

/// Validity of the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStatus {
    /// Attitude and angular rate of this tick come from a valid IMU sample.
    pub orientation_valid: bool,
    /// Position and velocity are initialised, finite and within the covariance limit.
    pub position_valid: bool,
    pub relative_height_valid: bool,
    /// Legs with usable kinematics this tick.
    pub valid_legs: u8,
    /// Legs that were measured as stance (in contact, trust > 0).
    pub stance_legs: u8,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimatorOutput {
    pub position_world_m: [f64; 3],
    pub velocity_world_m_s: [f64; 3],
    pub velocity_body_m_s: [f64; 3],
    /// ZYX roll, pitch, yaw (yaw relative to start-up).
    pub rpy_rad: [f64; 3],
    /// World <- body, (w, x, y, z).
    pub quat_wxyz: [f64; 4],
    pub omega_body_rad_s: [f64; 3],
    pub gyro_bias_rad_s: [f64; 3],
    pub relative_height_m: f64,
    pub foot_world_m: [[f64; 3]; NUM_LEGS],
    pub position_cov_trace_m2: f64,
    pub velocity_cov_trace_m2_s2: f64,
    /// Consecutive ticks with an unusable IMU sample.
    pub invalid_imu_ticks: u32,
    /// Ticks whose KF result was not finite and was rolled back.
    pub rejected_updates: u32,
    pub status: EstimatorStatus,
}

#[derive(Debug, thiserror::Error)]
pub enum EstimatorNewError {
    #[error(transparent)]
    Config(#[from] EstimatorConfigError),
    #[error(transparent)]
    Robot(#[from] robot::RobotParamsLoadError),
}

#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    robot: RobotParams,
    orientation: OrientationFilter,
    kf: LinearKf,
    initialized: bool,
    output: EstimatorOutput,
}

fn leg_vec(v: &[f64; NUM_JOINTS], leg: Leg) -> Vector3<f64> {
    Vector3::new(
        v[joint_index(leg, 0)],
        v[joint_index(leg, 1)],
        v[joint_index(leg, 2)],
    )
}

/// Leg kinematics in the body frame: (p_rel, omega x p_rel + J dq), None if unusable.
fn leg_kinematics(
    robot: &RobotParams,
    input: &EstimatorInput,
    leg: Leg,
    omega: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let ok = (0..3).all(|j| {
        let k = joint_index(leg, j);
        input.joint_valid[k] && input.q_rad[k].is_finite() && input.dq_rad_s[k].is_finite()
    });
    if !ok {
        return None;
    }
    let q = leg_vec(&input.q_rad, leg);
    let p_rel = robot::foot_position_body_m(robot, leg, &q);
    let jac = robot::leg_jacobian(&robot.geometry, leg, &q);
    let v_rel = omega.cross(&p_rel) + jac * leg_vec(&input.dq_rad_s, leg);
    Some((p_rel, v_rel))
}

impl Estimator {
    pub fn new(params: EstimatorParams, robot: RobotParams) -> Result<Self, EstimatorNewError> {
        params.validate()?;
        robot.validate()?;
        Ok(Self {
            orientation: OrientationFilter::new(params.orientation, params.dt_s),
            kf: LinearKf::new(params.kf),
            params,
            robot,
            initialized: false,
            output: EstimatorOutput::default(),
        })
    }

    pub fn output(&self) -> &EstimatorOutput {
        &self.output
    }

    pub fn step(&mut self, input: &EstimatorInput) -> &EstimatorOutput {
        let accel_ok = input.imu_accel_body_m_s2.iter().all(|v| v.is_finite());
        let sample = if input.imu_valid && accel_ok {
            self.orientation
                .update(input.imu_quat_wxyz, input.imu_gyro_body_rad_s)
        } else {
            self.orientation.mark_gap();
            None
        };
        let Some(sample) = sample else {
            // Hold the state untouched; only the flags and the counter change.
            self.output.invalid_imu_ticks = self.output.invalid_imu_ticks.saturating_add(1);
            self.output.status.orientation_valid = false;
            self.output.status.position_valid = false;
            self.output.status.relative_height_valid = false;
            return &self.output;
        };
        self.output.invalid_imu_ticks = 0;
        let rot = sample.q_world_body;
        let omega = sample.omega_body_rad_s;

        let mut meas = [LegMeasurement {
            valid: false,
            trust: 0.0,
            foot_rel_world_m: Vector3::zeros(),
            foot_rel_vel_world_m_s: Vector3::zeros(),
            plane: None,
        }; NUM_LEGS];
        let mut trust = [0.0; NUM_LEGS];
        let plane_ok = input.plane_valid && input.plane_abc.iter().all(|v| v.is_finite());
        let foot_r = self.robot.geometry.foot_radius_m;
        let (mut valid_legs, mut stance_legs) = (0u8, 0u8);
        for leg in Leg::ALL {
            let i = leg.index();
            let c = input.legs[i];
            if let Some((p_rel, v_rel)) = leg_kinematics(&self.robot, input, leg, &omega) {
                let t = contact_trust(c.in_contact, c.stance_phase, self.params.kf.trust_window);
                trust[i] = t;
                valid_legs += 1;
                if t > 0.0 {
                    stance_legs += 1;
                }
                meas[i] = LegMeasurement {
                    valid: true,
                    trust: t,
                    foot_rel_world_m: rot * p_rel,
                    foot_rel_vel_world_m_s: rot * v_rel,
                    // The plane is the ground; the KF feet are sphere centres, one radius up.
                    plane: (plane_ok && t > 0.0).then_some([
                        input.plane_abc[0] + foot_r,
                        input.plane_abc[1],
                        input.plane_abc[2],
                    ]),
                };
            }
        }

        if !self.initialized {
            self.initialize(&meas, &input.legs, &rot);
        } else {
            let backup = (self.kf.x, self.kf.p);
            let f_body = Vector3::from(input.imu_accel_body_m_s2);
            let a_world = rot * f_body - Vector3::new(0.0, 0.0, self.params.gravity_m_s2);
            self.kf.predict(&a_world, self.params.dt_s, &trust);
            self.kf.update(&meas);
            if !self.kf.is_finite() {
                (self.kf.x, self.kf.p) = backup;
                self.output.rejected_updates = self.output.rejected_updates.saturating_add(1);
            }
        }
        self.write_output(
            &rot,
            &omega,
            input,
            &meas,
            valid_legs,
            stance_legs,
            plane_ok,
        );
        &self.output
    }

    /// Start-up: feet from kinematics, body z so their mean is at 0, velocity from stance legs.
    fn initialize(
        &mut self,
        meas: &[LegMeasurement; NUM_LEGS],
        contacts: &[LegContactInput; NUM_LEGS],
        rot: &UnitQuaternion<f64>,
    ) {
        let valid: Vec3Sum = meas
            .iter()
            .filter(|m| m.valid)
            .fold(Vec3Sum::default(), |s, m| s.add(m.foot_rel_world_m));
        // Ground (not the foot centres) at z = 0: the centres are one foot radius above it.
        let z0 = if valid.n > 0 {
            self.robot.geometry.foot_radius_m - valid.sum.z / valid.n as f64
        } else {
            self.params.kf.nominal_height_m
        };
        let p = Vector3::new(0.0, 0.0, z0);
        // Any foot in contact (trust may still be 0 at a phase edge) is at rest.
        let vel: Vec3Sum = meas
            .iter()
            .zip(contacts)
            .filter(|(m, c)| m.valid && c.in_contact)
            .map(|(m, _)| m)
            .fold(Vec3Sum::default(), |s, m| s.add(-m.foot_rel_vel_world_m_s));
        let v = if vel.n > 0 {
            vel.sum / vel.n as f64
        } else {
            Vector3::zeros()
        };
        let mut feet = [Vector3::zeros(); NUM_LEGS];
        for leg in Leg::ALL {
            let i = leg.index();
            feet[i] = if meas[i].valid {
                p + meas[i].foot_rel_world_m
            } else {
                let below = self.robot.hip_position_body_m(leg)
                    - Vector3::new(0.0, 0.0, self.params.kf.nominal_height_m);
                p + rot * below
            };
        }
        self.kf.reset(p, v, &feet);
        self.initialized = true;
    }

    #[allow(clippy::too_many_arguments)]
    fn write_output(
        &mut self,
        rot: &UnitQuaternion<f64>,
        omega: &Vector3<f64>,
        input: &EstimatorInput,
        meas: &[LegMeasurement; NUM_LEGS],
        valid_legs: u8,
        stance_legs: u8,
        plane_ok: bool,
    ) {
        let p = self.kf.position();
        let v = self.kf.velocity();
        let o = &mut self.output;
        o.position_world_m = p.into();
        o.velocity_world_m_s = v.into();
        o.velocity_body_m_s = (rot.inverse() * v).into();
        let (r, pi, y) = rot.euler_angles();
        o.rpy_rad = [r, pi, y];
        o.quat_wxyz = [rot.w, rot.i, rot.j, rot.k];
        o.omega_body_rad_s = (*omega).into();
        o.gyro_bias_rad_s = self.orientation.gyro_bias_rad_s().into();
        for i in 0..NUM_LEGS {
            o.foot_world_m[i] = self.kf.foot_position(i).into();
        }
        o.position_cov_trace_m2 = self.kf.position_cov_trace_m2();
        o.velocity_cov_trace_m2_s2 = self.kf.velocity_cov_trace_m2_s2();
        let v_std = (o.velocity_cov_trace_m2_s2 / 3.0).sqrt();

        let (height, height_ok) = if plane_ok {
            let [a, b, c] = input.plane_abc;
            (p.z - (a + b * p.x + c * p.y), true)
        } else {
            let (mut sum, mut n) = (0.0, 0usize);
            for (i, m) in meas.iter().enumerate() {
                if m.valid && m.trust > 0.0 {
                    sum += self.kf.foot_position(i).z;
                    n += 1;
                }
            }
            if n > 0 {
                (
                    p.z - (sum / n as f64 - self.robot.geometry.foot_radius_m),
                    true,
                )
            } else {
                (o.relative_height_m, false)
            }
        };
        o.relative_height_m = height;
        let finite = self.kf.is_finite();
        o.status = EstimatorStatus {
            orientation_valid: true,
            position_valid: finite && v_std <= self.params.kf.max_velocity_std_m_s,
            relative_height_valid: finite && height_ok && height.is_finite(),
            valid_legs,
            stance_legs,
        };
    }
}

/// Allocation-free sum helper for the start-up averages.
#[derive(Debug, Clone, Copy, Default)]
struct Vec3Sum {
    sum: Vector3<f64>,
    n: usize,
}

impl Vec3Sum {
    fn add(self, v: Vector3<f64>) -> Self {
        Self {
            sum: self.sum + v,
            n: self.n + 1,
        }
    }
}
