//! MIT-style 18-state linear Kalman filter: x = [p (3), v (3), p_foot_0..3 (12)], all world.
//!
//! Process: p += v dt, v += a_world dt, feet constant (random walk, noisier when untrusted).
//! Measurements per valid leg: p_foot - p = R p_rel_body (3), v = -R (omega x p_rel + J dq) (3),
//! and for stance feet the foot height from the support plane a + b x_f + c y_f (1) instead of
//! MIT's flat-ground z = 0. The foot states are the foot SPHERE CENTRES: a sphere rolling on the
//! ground moves its centre at `omega_shank x r n` (about 0.035 m/s at a 0.5 m/s trot), so a
//! stance foot is "at rest" only at its contact point; the rolling velocity is a known input of
//! both the process (foot += v_roll dt) and the body-velocity row (v = v_roll - R v_rel). R is diagonal, so the update is done one scalar row at a time, which
//! is exactly the batch update, needs no matrix inverse and allocates nothing.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::config::KalmanParams;

pub const N_STATE: usize = 18;
pub type StateVec = SVector<f64, N_STATE>;
pub type StateCov = SMatrix<f64, N_STATE, N_STATE>;

const P: usize = 0;
const V: usize = 3;
const fn foot(leg: usize) -> usize {
    6 + 3 * leg
}

/// What one leg contributes this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegMeasurement {
    /// Kinematics usable (joints valid, finite).
    pub valid: bool,
    /// 0 (swing / untrusted) .. 1 (mid-stance).
    pub trust: f64,
    /// R * p_rel_body: foot minus body position, world.
    pub foot_rel_world_m: Vector3<f64>,
    /// R * (omega x p_rel + J dq): foot velocity relative to the body, world.
    pub foot_rel_vel_world_m_s: Vector3<f64>,
    /// Velocity of the foot centre of a sphere rolling without slip on the ground (world):
    /// `omega_shank x r n`; the body velocity from this leg is `roll - foot_rel_vel`.
    pub foot_roll_vel_world_m_s: Vector3<f64>,
    /// Support-plane height under the foot, for stance feet (None: no height row).
    pub plane: Option<[f64; 3]>,
}

#[derive(Debug, Clone)]
pub struct LinearKf {
    params: KalmanParams,
    pub x: StateVec,
    pub p: StateCov,
}

impl LinearKf {
    pub fn new(params: KalmanParams) -> Self {
        Self {
            params,
            x: StateVec::zeros(),
            p: StateCov::identity(),
        }
    }

    /// Sets the state and the initial covariance.
    pub fn reset(&mut self, p_m: Vector3<f64>, v_m_s: Vector3<f64>, feet_m: &[Vector3<f64>; 4]) {
        self.x.fixed_rows_mut::<3>(P).copy_from(&p_m);
        self.x.fixed_rows_mut::<3>(V).copy_from(&v_m_s);
        for (leg, f) in feet_m.iter().enumerate() {
            self.x.fixed_rows_mut::<3>(foot(leg)).copy_from(f);
        }
        let k = &self.params;
        self.p = StateCov::zeros();
        for i in 0..3 {
            self.p[(P + i, P + i)] = k.initial_position_std_m.powi(2);
            self.p[(V + i, V + i)] = k.initial_velocity_std_m_s.powi(2);
        }
        for i in 6..N_STATE {
            self.p[(i, i)] = k.initial_foot_std_m.powi(2);
        }
    }

    fn suspect(&self, trust: f64) -> f64 {
        1.0 + (1.0 - trust.clamp(0.0, 1.0)) * self.params.swing_suspect_factor
    }

    /// Foot process-noise scale: 1 in full stance, `swing_foot_process_factor` in swing,
    /// log-linear in between so the ramp anchors the foot progressively.
    fn foot_process_scale(&self, trust: f64) -> f64 {
        self.params
            .swing_foot_process_factor
            .powf(1.0 - trust.clamp(0.0, 1.0))
    }

    /// Time update with the world acceleration (R f_imu + g) and the known velocities of the
    /// foot centres (rolling of stance feet; zero for feet without a contact).
    pub fn predict(
        &mut self,
        a_world_m_s2: &Vector3<f64>,
        foot_vel_world_m_s: &[Vector3<f64>; 4],
        dt_s: f64,
        trust: &[f64; 4],
    ) {
        for i in 0..3 {
            self.x[P + i] += self.x[V + i] * dt_s;
            self.x[V + i] += a_world_m_s2[i] * dt_s;
        }
        for (leg, v) in foot_vel_world_m_s.iter().enumerate() {
            for i in 0..3 {
                self.x[foot(leg) + i] += v[i] * dt_s;
            }
        }
        // P <- A P A^T with A = I + dt E(p <- v), written out to avoid an 18^3 product.
        // A P: rows p += dt * rows v.
        for i in 0..3 {
            for c in 0..N_STATE {
                let add = dt_s * self.p[(V + i, c)];
                self.p[(P + i, c)] += add;
            }
        }
        // (A P) A^T: columns p += dt * columns v.
        for i in 0..3 {
            for r in 0..N_STATE {
                let add = dt_s * self.p[(r, V + i)];
                self.p[(r, P + i)] += add;
            }
        }
        let k = &self.params;
        let qp = k.position_process_std_m_sqrt_s.powi(2) * dt_s;
        let qv = k.velocity_process_std_m_s_sqrt_s.powi(2) * dt_s;
        let qf = k.foot_process_std_m_sqrt_s.powi(2) * dt_s;
        for i in 0..3 {
            self.p[(P + i, P + i)] += qp;
            self.p[(V + i, V + i)] += qv;
        }
        for (leg, t) in trust.iter().enumerate() {
            let q = qf * self.foot_process_scale(*t);
            for i in 0..3 {
                self.p[(foot(leg) + i, foot(leg) + i)] += q;
            }
        }
    }

    /// Scalar update for the row h = e_plus - e_minus.
    fn scalar_update(&mut self, plus: usize, minus: Option<usize>, z: f64, r: f64) {
        let mut ph: StateVec = self.p.column(plus).into_owned();
        let mut hx = self.x[plus];
        if let Some(m) = minus {
            ph -= self.p.column(m);
            hx -= self.x[m];
        }
        let s = ph[plus] - minus.map_or(0.0, |m| ph[m]) + r;
        if !(s.is_finite() && s > 0.0) {
            return;
        }
        let k = ph / s;
        self.x += k * (z - hx);
        self.p -= k * ph.transpose();
    }

    /// Measurement update from the legs.
    pub fn update(&mut self, legs: &[LegMeasurement; 4]) {
        let k = self.params;
        let v_prior = Vector3::new(self.x[V], self.x[V + 1], self.x[V + 2]);
        for (leg, m) in legs.iter().enumerate() {
            if !m.valid {
                continue;
            }
            let trust = m.trust.clamp(0.0, 1.0);
            let sus = self.suspect(trust);
            // Kinematics are as good in swing as in stance: what is uncertain in swing is the
            // foot's world position, which the process noise frees. Scaling this noise too
            // (MIT) lets a lagging swing-foot state drag the body back (~2 % of speed).
            let r_pos = k.foot_position_std_m.powi(2);
            let r_vel = k.foot_velocity_std_m_s.powi(2) * sus;
            let r_h = k.foot_height_std_m.powi(2) * sus;
            for i in 0..3 {
                self.scalar_update(foot(leg) + i, Some(P + i), m.foot_rel_world_m[i], r_pos);
            }
            // Body velocity from a foot whose contact point is at rest (the centre rolls),
            // blended to the prior when untrusted (MIT).
            let v_leg = m.foot_roll_vel_world_m_s - m.foot_rel_vel_world_m_s;
            let v_meas = trust * v_leg + (1.0 - trust) * v_prior;
            for i in 0..3 {
                self.scalar_update(V + i, None, v_meas[i], r_vel);
            }
            if let Some([a, b, c]) = m.plane {
                let fz = foot(leg) + 2;
                let (xf, yf) = (self.x[foot(leg)], self.x[foot(leg) + 1]);
                let z_plane = a + b * xf + c * yf;
                let z_kin = self.x[P + 2] + m.foot_rel_world_m.z;
                let z = trust * z_plane + (1.0 - trust) * z_kin;
                self.scalar_update(fz, None, z, r_h);
            }
        }
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    pub fn position(&self) -> Vector3<f64> {
        Vector3::new(self.x[P], self.x[P + 1], self.x[P + 2])
    }

    pub fn velocity(&self) -> Vector3<f64> {
        Vector3::new(self.x[V], self.x[V + 1], self.x[V + 2])
    }

    pub fn foot_position(&self, leg: usize) -> Vector3<f64> {
        let i = foot(leg);
        Vector3::new(self.x[i], self.x[i + 1], self.x[i + 2])
    }

    pub fn position_cov_trace_m2(&self) -> f64 {
        (0..3).map(|i| self.p[(P + i, P + i)]).sum()
    }

    pub fn velocity_cov_trace_m2_s2(&self) -> f64 {
        (0..3).map(|i| self.p[(V + i, V + i)]).sum()
    }

    pub fn is_finite(&self) -> bool {
        self.x.iter().chain(self.p.iter()).all(|v| v.is_finite())
    }
}

/// Stance trust of MIT's filter: ramps 0 -> 1 over the first `window` of stance and back to 0
/// over the last `window`; 0 outside contact.
pub fn contact_trust(in_contact: bool, stance_phase: f64, window: f64) -> f64 {
    if !in_contact || !stance_phase.is_finite() {
        return 0.0;
    }
    let s = stance_phase.clamp(0.0, 1.0);
    (s / window).min((1.0 - s) / window).min(1.0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn params() -> KalmanParams {
        KalmanParams {
            position_process_std_m_sqrt_s: 0.03,
            velocity_process_std_m_s_sqrt_s: 0.3,
            foot_process_std_m_sqrt_s: 0.045,
            foot_position_std_m: 0.03,
            foot_velocity_std_m_s: 0.3,
            foot_height_std_m: 0.03,
            swing_suspect_factor: 100.0,
            swing_foot_process_factor: 1e4,
            trust_window: 0.2,
            initial_position_std_m: 0.1,
            initial_velocity_std_m_s: 0.5,
            initial_foot_std_m: 0.1,
            max_velocity_std_m_s: 0.5,
            nominal_height_m: 0.25,
        }
    }

    #[test]
    fn predict_matches_dense_a_p_at() {
        let mut kf = LinearKf::new(params());
        // A generic symmetric positive definite covariance.
        let m =
            SMatrix::<f64, N_STATE, N_STATE>::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 0.01);
        kf.p = m * m.transpose() + StateCov::identity();
        let p0 = kf.p;
        let dt = 0.002;
        let mut a = StateCov::identity();
        for i in 0..3 {
            a[(P + i, V + i)] = dt;
        }
        let trust = [1.0, 1.0, 0.0, 0.5];
        kf.predict(&Vector3::zeros(), &[Vector3::zeros(); 4], dt, &trust);
        let mut expected = a * p0 * a.transpose();
        let k = params();
        for i in 0..3 {
            expected[(P + i, P + i)] += k.position_process_std_m_sqrt_s.powi(2) * dt;
            expected[(V + i, V + i)] += k.velocity_process_std_m_s_sqrt_s.powi(2) * dt;
        }
        for (leg, t) in trust.iter().enumerate() {
            for i in 0..3 {
                expected[(foot(leg) + i, foot(leg) + i)] +=
                    k.foot_process_std_m_sqrt_s.powi(2) * dt * 1e4f64.powf(1.0 - t);
            }
        }
        assert!((kf.p - expected).abs().max() < 1e-14);
    }

    #[test]
    fn sequential_update_equals_batch_update() {
        let mut kf = LinearKf::new(params());
        let feet = [Vector3::new(0.2, -0.1, 0.0); 4];
        kf.reset(Vector3::new(0.0, 0.0, 0.25), Vector3::zeros(), &feet);
        let (x0, p0) = (kf.x, kf.p);
        let rel = Vector3::new(0.21, -0.12, -0.26);
        let vel = Vector3::new(-0.4, 0.05, 0.02);
        let m = LegMeasurement {
            valid: true,
            trust: 1.0,
            foot_rel_world_m: rel,
            foot_rel_vel_world_m_s: vel,
            foot_roll_vel_world_m_s: Vector3::zeros(),
            plane: None,
        };
        let off = LegMeasurement { valid: false, ..m };
        kf.update(&[m, off, off, off]);
        // Batch: 6 rows for leg 0.
        let mut h = SMatrix::<f64, 6, N_STATE>::zeros();
        let mut z = SVector::<f64, 6>::zeros();
        let mut r = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            h[(i, foot(0) + i)] = 1.0;
            h[(i, P + i)] = -1.0;
            z[i] = rel[i];
            r[(i, i)] = 0.03f64.powi(2);
            h[(3 + i, V + i)] = 1.0;
            z[3 + i] = -vel[i];
            r[(3 + i, 3 + i)] = 0.3f64.powi(2);
        }
        let s = h * p0 * h.transpose() + r;
        let gain = p0 * h.transpose() * s.try_inverse().unwrap();
        let x_b = x0 + gain * (z - h * x0);
        let p_b = (StateCov::identity() - gain * h) * p0;
        assert!((kf.x - x_b).abs().max() < 1e-12);
        assert!((kf.p - p_b).abs().max() < 1e-12);
    }

    #[test]
    fn trust_ramps_at_phase_edges() {
        assert_eq!(contact_trust(false, 0.5, 0.2), 0.0);
        assert!((contact_trust(true, 0.1, 0.2) - 0.5).abs() < 1e-12);
        assert_eq!(contact_trust(true, 0.5, 0.2), 1.0);
        assert!((contact_trust(true, 0.95, 0.2) - 0.25).abs() < 1e-12);
        assert_eq!(contact_trust(true, f64::NAN, 0.2), 0.0);
    }
}
