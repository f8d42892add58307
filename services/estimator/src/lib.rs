//! estimator core: orientation from the IMU, position/velocity from an MIT-style linear Kalman
//! filter over leg kinematics, and the relative height above the support plane.
//!
//! Pure: `Estimator::new(params, robot)`, then `step(&input) -> &output` every tick; no clocks,
//! no I/O, no allocation. World = odometry frame: origin under the body at start-up, yaw 0 at
//! start-up, z chosen so the ground under the start-up feet is at z = 0 (a four-leg-stand reset;
//! the kinematic feet are sphere centres, one foot radius above the ground).
//!
//! Stance feet are spheres that roll: the KF is told the velocity of each stance foot's centre,
//! `(R omega_shank) x (r n)` with n the support-plane normal (see `kf`). Without it the body
//! velocity reads short by r times the shank's pitch/roll rate (7 % at a 0.5 m/s trot, 6 %
//! walking sideways at 0.2 m/s; measured in the MuJoCo sim, whose feet are rolling spheres).
//!
//! Relative height = `z_body - (a + b x_body + c y_body)`: the VERTICAL distance to the support
//! plane under the trunk (what a world-z height reference for the MPC wants). Without a valid
//! plane (the ground contact plane) it falls back to `z_body - (mean(z of the stance foot
//! centres) - foot radius)`.

pub mod config;
pub mod frozen_imu;
pub mod kf;
pub mod orientation;
pub mod serve;
pub mod wire;

use nalgebra::{UnitQuaternion, Vector3};
use robot::{Leg, NUM_JOINTS, NUM_LEGS, RobotParams, joint_index};

pub use config::{EstimatorConfigError, EstimatorParams, KalmanParams, OrientationParams};
use frozen_imu::FrozenImuDetector;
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
    /// The IMU's own sample counter (0: the IMU has none).
    pub imu_sample_seq: u32,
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
    /// Consecutive ticks with an unusable IMU sample (0 again once a usable one comes).
    pub invalid_imu_ticks: u32,
    /// Every tick with an unusable IMU sample since start-up (invalid, non-finite or frozen):
    /// the cumulative count the heartbeat's `invalid_imu_ticks` reports.
    pub invalid_imu_ticks_total: u64,
    /// Ticks whose KF result was not finite and was rolled back.
    pub rejected_updates: u32,
    /// The IMU repeats its sample (`frozen_imu`): its samples are treated as invalid.
    pub imu_frozen: bool,
    /// Times the IMU was judged frozen.
    pub imu_frozen_entries: u32,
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
    frozen_imu: FrozenImuDetector,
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

/// Angular velocity of the shank relative to the trunk, body frame: abad about +x, then hip
/// and knee about the abad-rotated -y axis (the MJCF chain; MIT's convention).
pub fn shank_angular_velocity_rel_body_rad_s(
    q_rad: &Vector3<f64>,
    dq_rad_s: &Vector3<f64>,
) -> Vector3<f64> {
    let (s1, c1) = q_rad[0].sin_cos();
    let pitch_rate = -(dq_rad_s[1] + dq_rad_s[2]);
    Vector3::new(dq_rad_s[0], c1 * pitch_rate, s1 * pitch_rate)
}

/// Velocity of the centre of a foot sphere of radius `radius_m` rolling without slip on a
/// ground of unit normal `normal_world`: the contact point is at rest, so v = omega x (r n).
pub fn rolling_foot_velocity_world_m_s(
    omega_shank_world_rad_s: &Vector3<f64>,
    normal_world: &Vector3<f64>,
    radius_m: f64,
) -> Vector3<f64> {
    omega_shank_world_rad_s.cross(&(radius_m * normal_world))
}

/// Unit upward normal of the plane z = a + b x + c y.
fn plane_normal(plane_abc: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(-plane_abc[1], -plane_abc[2], 1.0).normalize()
}

/// One leg's kinematics in the body frame.
struct LegKin {
    p_rel: Vector3<f64>,
    /// omega x p_rel + J dq.
    v_rel: Vector3<f64>,
    /// Shank angular velocity (trunk's included), body frame.
    omega_shank: Vector3<f64>,
}

/// Leg kinematics in the body frame, None if unusable.
fn leg_kinematics(
    robot: &RobotParams,
    input: &EstimatorInput,
    leg: Leg,
    omega: &Vector3<f64>,
) -> Option<LegKin> {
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
    let dq = leg_vec(&input.dq_rad_s, leg);
    let v_rel = omega.cross(&p_rel) + jac * dq;
    let omega_shank = omega + shank_angular_velocity_rel_body_rad_s(&q, &dq);
    Some(LegKin {
        p_rel,
        v_rel,
        omega_shank,
    })
}

impl Estimator {
    pub fn new(params: EstimatorParams, robot: RobotParams) -> Result<Self, EstimatorNewError> {
        params.validate()?;
        robot.validate()?;
        Ok(Self {
            orientation: OrientationFilter::new(params.orientation, params.dt_s),
            frozen_imu: FrozenImuDetector::new(params.orientation.imu_frozen_after_ticks),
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
        let frozen = self.frozen_imu.update(
            input.imu_valid && accel_ok,
            input.imu_sample_seq,
            input.imu_gyro_body_rad_s,
            input.imu_accel_body_m_s2,
        );
        self.output.imu_frozen = frozen;
        self.output.imu_frozen_entries = self.frozen_imu.entries;
        let sample = if input.imu_valid && accel_ok && !frozen {
            self.orientation
                .update(input.imu_quat_wxyz, input.imu_gyro_body_rad_s)
        } else {
            self.orientation.mark_gap();
            None
        };
        let Some(sample) = sample else {
            // Hold the state untouched; only the flags and the counter change.
            self.output.invalid_imu_ticks = self.output.invalid_imu_ticks.saturating_add(1);
            self.output.invalid_imu_ticks_total =
                self.output.invalid_imu_ticks_total.saturating_add(1);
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
            foot_roll_vel_world_m_s: Vector3::zeros(),
            plane: None,
        }; NUM_LEGS];
        let mut foot_vel = [Vector3::zeros(); NUM_LEGS];
        let mut trust = [0.0; NUM_LEGS];
        let plane_ok = input.plane_valid && input.plane_abc.iter().all(|v| v.is_finite());
        let foot_r = self.robot.geometry.foot_radius_m;
        let normal = if plane_ok {
            plane_normal(&input.plane_abc)
        } else {
            Vector3::z()
        };
        let (mut valid_legs, mut stance_legs) = (0u8, 0u8);
        for leg in Leg::ALL {
            let i = leg.index();
            let c = input.legs[i];
            if let Some(k) = leg_kinematics(&self.robot, input, leg, &omega) {
                let t = contact_trust(c.in_contact, c.stance_phase, self.params.kf.trust_window);
                trust[i] = t;
                valid_legs += 1;
                let roll = rolling_foot_velocity_world_m_s(&(rot * k.omega_shank), &normal, foot_r);
                if t > 0.0 {
                    stance_legs += 1;
                    foot_vel[i] = roll;
                }
                meas[i] = LegMeasurement {
                    valid: true,
                    trust: t,
                    foot_rel_world_m: rot * k.p_rel,
                    foot_rel_vel_world_m_s: rot * k.v_rel,
                    foot_roll_vel_world_m_s: roll,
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
            self.kf
                .predict(&a_world, &foot_vel, self.params.dt_s, &trust);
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
            .fold(Vec3Sum::default(), |s, m| {
                s.add(m.foot_roll_vel_world_m_s - m.foot_rel_vel_world_m_s)
            });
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// Shank orientation relative to the trunk (abad about +x, hip and knee about -y).
    fn shank_rotation(q: &Vector3<f64>) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::x_axis(), q[0])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -(q[1] + q[2]))
    }

    #[test]
    fn shank_angular_velocity_is_the_rate_of_the_shank_rotation() {
        let q = Vector3::new(0.2, -0.8, 1.4);
        let dq = Vector3::new(0.7, -3.0, 5.0);
        let h = 1e-6;
        let d = shank_rotation(&(q + h * dq)).matrix() - shank_rotation(&(q - h * dq)).matrix();
        // Omega^ = dR/dt R^T.
        let w = d / (2.0 * h) * shank_rotation(&q).matrix().transpose();
        let fd = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        let got = shank_angular_velocity_rel_body_rad_s(&q, &dq);
        assert!((got - fd).norm() < 1e-6, "{got} vs {fd}");
    }

    #[test]
    fn a_rolling_foot_centre_moves_with_r_times_the_shank_rate() {
        // Shank pitching forward (top ahead) at 2 rad/s over flat ground: the centre of a
        // 19 mm sphere rolls forward at 38 mm/s; a roll rate moves it sideways.
        let n = Vector3::z();
        let v = rolling_foot_velocity_world_m_s(&Vector3::new(0.0, 2.0, 0.0), &n, 0.019);
        assert!((v - Vector3::new(0.038, 0.0, 0.0)).norm() < 1e-12);
        let v = rolling_foot_velocity_world_m_s(&Vector3::new(-1.0, 0.0, 0.5), &n, 0.019);
        assert!((v - Vector3::new(0.0, 0.019, 0.0)).norm() < 1e-12, "{v}");
        // On a slope the centre moves along the ground, perpendicular to its normal.
        let n = plane_normal(&[0.0, 0.18, 0.0]);
        let v = rolling_foot_velocity_world_m_s(&Vector3::new(0.0, 2.0, 0.0), &n, 0.019);
        assert!(v.dot(&n).abs() < 1e-12 && (v.norm() - 0.038).abs() < 1e-12);
    }
}
