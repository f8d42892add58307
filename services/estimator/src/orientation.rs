//! Orientation from the IMU's own quaternion (world <- body), yaw made relative to start-up.
//!
//! Why not a Mahony filter: the IMU already fuses gyro and accelerometer into a drift-corrected
//! roll/pitch; re-fusing it would only add lag. What it does not give is a bias-free rate, so the
//! gyro bias is the slow average of `gyro - omega_q`, where `omega_q = 2 log(q_{k-1}^* q_k) / dt`
//! is the body rate implied by consecutive quaternions. The average of a difference telescopes,
//! so quaternion noise barely enters the bias (std ~ sigma_q sqrt(2) / tau). If the quaternion is
//! itself integrated from the biased gyro, the estimate stays ~0 and the rate stays consistent
//! with the attitude, which is what the controller needs.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::config::OrientationParams;

/// Orientation state.
#[derive(Debug, Clone)]
pub struct OrientationFilter {
    params: OrientationParams,
    dt_s: f64,
    yaw0_inv: UnitQuaternion<f64>,
    initialized: bool,
    prev_q: UnitQuaternion<f64>,
    prev_valid: bool,
    bias_rad_s: Vector3<f64>,
}

/// Orientation of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationSample {
    /// World (yaw relative to start) <- body.
    pub q_world_body: UnitQuaternion<f64>,
    /// Gyro minus bias, body frame.
    pub omega_body_rad_s: Vector3<f64>,
}

/// Yaw of a ZYX rotation.
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

impl OrientationFilter {
    pub fn new(params: OrientationParams, dt_s: f64) -> Self {
        Self {
            params,
            dt_s,
            yaw0_inv: UnitQuaternion::identity(),
            initialized: false,
            prev_q: UnitQuaternion::identity(),
            prev_valid: false,
            bias_rad_s: Vector3::zeros(),
        }
    }

    pub fn gyro_bias_rad_s(&self) -> Vector3<f64> {
        self.bias_rad_s
    }

    /// Marks a gap: the next sample does not difference against a stale quaternion.
    pub fn mark_gap(&mut self) {
        self.prev_valid = false;
    }

    /// Validates one IMU sample and updates the bias; None when the sample is unusable
    /// (non-finite, quaternion norm off); the state is then untouched except the gap mark.
    pub fn update(
        &mut self,
        quat_wxyz: [f64; 4],
        gyro_body_rad_s: [f64; 3],
    ) -> Option<OrientationSample> {
        let finite = quat_wxyz
            .iter()
            .chain(gyro_body_rad_s.iter())
            .all(|v| v.is_finite());
        let raw = Quaternion::new(quat_wxyz[0], quat_wxyz[1], quat_wxyz[2], quat_wxyz[3]);
        if !finite || (raw.norm() - 1.0).abs() > self.params.quat_norm_tolerance {
            self.mark_gap();
            return None;
        }
        let q_imu = UnitQuaternion::from_quaternion(raw);
        if !self.initialized {
            self.yaw0_inv = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw_of(&q_imu));
            self.initialized = true;
        }
        let gyro = Vector3::from(gyro_body_rad_s);
        let tau = self.params.gyro_bias_time_constant_s;
        if self.prev_valid && tau > 0.0 {
            let omega_q = (self.prev_q.inverse() * q_imu).scaled_axis() / self.dt_s;
            let alpha = (self.dt_s / tau).min(1.0);
            let max = self.params.gyro_bias_max_rad_s;
            self.bias_rad_s += alpha * (gyro - omega_q - self.bias_rad_s);
            self.bias_rad_s = self.bias_rad_s.map(|b| b.clamp(-max, max));
        }
        self.prev_q = q_imu;
        self.prev_valid = true;
        Some(OrientationSample {
            q_world_body: self.yaw0_inv * q_imu,
            omega_body_rad_s: gyro - self.bias_rad_s,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn params() -> OrientationParams {
        OrientationParams {
            gyro_bias_time_constant_s: 2.0,
            gyro_bias_max_rad_s: 0.1,
            quat_norm_tolerance: 0.1,
            imu_frozen_after_ticks: 5,
        }
    }

    #[test]
    fn yaw_is_relative_to_start_and_roll_pitch_kept() {
        let mut f = OrientationFilter::new(params(), 0.002);
        let q0 = UnitQuaternion::from_euler_angles(0.1, -0.05, 1.2);
        let s = f.update([q0.w, q0.i, q0.j, q0.k], [0.0; 3]).unwrap();
        let (r, p, y) = s.q_world_body.euler_angles();
        assert!((r - 0.1).abs() < 1e-12 && (p + 0.05).abs() < 1e-12 && y.abs() < 1e-12);
        let q1 = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.5);
        let s = f.update([q1.w, q1.i, q1.j, q1.k], [0.0; 3]).unwrap();
        assert!((s.q_world_body.euler_angles().2 - 0.3).abs() < 1e-12);
    }

    #[test]
    fn gyro_bias_converges_while_turning() {
        let dt = 0.002;
        let mut f = OrientationFilter::new(params(), dt);
        let bias = Vector3::new(0.02, -0.015, 0.03);
        let omega = Vector3::new(0.3, -0.2, 0.5);
        let mut q = UnitQuaternion::identity();
        let mut last = None;
        for _ in 0..10_000 {
            q *= UnitQuaternion::from_scaled_axis(omega * dt);
            let g = omega + bias;
            last = f.update([q.w, q.i, q.j, q.k], [g.x, g.y, g.z]);
        }
        let s = last.unwrap();
        assert!(
            (f.gyro_bias_rad_s() - bias).norm() < 1e-4,
            "{}",
            f.gyro_bias_rad_s()
        );
        assert!((s.omega_body_rad_s - omega).norm() < 1e-4);
    }

    #[test]
    fn bad_samples_are_rejected() {
        let mut f = OrientationFilter::new(params(), 0.002);
        assert!(f.update([f64::NAN, 0.0, 0.0, 0.0], [0.0; 3]).is_none());
        assert!(
            f.update([1.0, 0.0, 0.0, 0.0], [0.0, f64::INFINITY, 0.0])
                .is_none()
        );
        assert!(f.update([0.5, 0.0, 0.0, 0.0], [0.0; 3]).is_none());
        assert!(f.update([1.0, 0.0, 0.0, 0.0], [0.0; 3]).is_some());
    }
}
