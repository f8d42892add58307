//! Generalised-momentum observer per leg: the external joint torque from the measured torques
//! and the leg's own rigid-body dynamics, without joint accelerations.
//!
//! Why: the measured motor torque is mostly the command, so `-(J^T)^-1 tau` reads the command as
//! load. A stance command on a foot that has not landed yet (a ramp, a stair) reads as +12..25 N
//! and raised the contact flag 1-10 ticks before any physical contact. The observer asks instead
//! whether the leg moved as the torque says it should: with `p = M(q) dq`,
//! `dp/dt = tau + tau_ext - tau_hold(q) + C(q, dq)^T dq`, so
//! `r = K (p - p(0) - integral(tau - tau_hold + C^T dq + r) dt)` follows `tau_ext` as a first-order
//! lag with time constant 1 / K (De Luca's residual). `f = (J^T)^-1 r` is then the force the
//! ground exerts on the foot.
//!
//! The joints' friction (viscous and dry, `robot.actuator`) is part of the leg's own dynamics:
//! left out, it read as a foot force against the motion (+5.6 N mean, +9 N p95 on a foot moving
//! down in swing, -4.5 N moving up, measured on the validate-estimation trot). Still left out
//! (errors of a few N): the trunk's own acceleration and rotation (the leg model holds the
//! trunk still; gravity is taken in body axes from the estimated attitude).

use nalgebra::Vector3;
use robot::LegMassModel;

/// Joint friction the observer subtracts: viscous plus dry, the dry part ramped linearly over
/// `band_rad_s` around zero speed (a joint at rest has none to explain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFriction {
    pub viscous_nm_s_rad: f64,
    pub dry_nm: f64,
    pub band_rad_s: f64,
}

impl JointFriction {
    /// Friction torque on the joints (opposing `dq`).
    pub fn torque_nm(&self, dq_rad_s: &Vector3<f64>) -> Vector3<f64> {
        dq_rad_s.map(|w| {
            -self.viscous_nm_s_rad * w - self.dry_nm * (w / self.band_rad_s).clamp(-1.0, 1.0)
        })
    }
}

/// Observer memory of one leg.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MomentumObserver {
    /// `p(0) + integral(...)`: the momentum the torques explain so far.
    explained_kg_m2_s: Vector3<f64>,
    /// The residual: estimated external joint torque.
    residual_nm: Vector3<f64>,
    running: bool,
}

impl MomentumObserver {
    /// Forgets everything (invalid joints): the next update starts from the measured momentum.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// One tick with this tick's measured joint state and torque; returns the external torque.
    /// `gain_1_s * dt_s` must be in (0, 1] (first-order discrete lag, no overshoot).
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        model: &LegMassModel,
        q_rad: &Vector3<f64>,
        dq_rad_s: &Vector3<f64>,
        tau_nm: &Vector3<f64>,
        gravity_body_m_s2: &Vector3<f64>,
        friction: &JointFriction,
        gain_1_s: f64,
        dt_s: f64,
    ) -> Vector3<f64> {
        let p = model.mass_matrix_kg_m2(q_rad) * dq_rad_s;
        if !self.running {
            self.explained_kg_m2_s = p;
            self.residual_nm = Vector3::zeros();
            self.running = true;
            return self.residual_nm;
        }
        let beta = model.gravity_hold_torque_nm(q_rad, gravity_body_m_s2)
            - model.kinetic_energy_gradient(q_rad, dq_rad_s)
            - friction.torque_nm(dq_rad_s);
        self.explained_kg_m2_s += (tau_nm - beta + self.residual_nm) * dt_s;
        self.residual_nm = gain_1_s * (p - self.explained_kg_m2_s);
        self.residual_nm
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use robot::{Leg, RobotParams};

    const DT: f64 = 0.002;
    const K: f64 = 250.0;
    const NO_FRICTION: JointFriction = JointFriction {
        viscous_nm_s_rad: 0.0,
        dry_nm: 0.0,
        band_rad_s: 0.1,
    };

    /// Integrates the leg's fixed-base dynamics M qdd = tau + tau_ext - tau_hold + dT/dq - C dq
    /// (C dq from dM/dt dq - dT/dq) with small explicit steps; returns the state after `dt`.
    fn simulate(
        m: &LegMassModel,
        q: &mut Vector3<f64>,
        dq: &mut Vector3<f64>,
        tau: &Vector3<f64>,
        tau_ext: &Vector3<f64>,
        g: &Vector3<f64>,
    ) {
        let n = 200;
        let h = DT / n as f64;
        for _ in 0..n {
            let mm = m.mass_matrix_kg_m2(q);
            let eps = 1e-6;
            let mdot = (m.mass_matrix_kg_m2(&(*q + eps * *dq))
                - m.mass_matrix_kg_m2(&(*q - eps * *dq)))
                / (2.0 * eps);
            // d(M dq)/dt = M qdd + Mdot dq = tau + tau_ext - tau_hold + dT/dq.
            let rhs = tau + tau_ext - m.gravity_hold_torque_nm(q, g)
                + m.kinetic_energy_gradient(q, dq)
                - mdot * *dq;
            let qdd = mm.try_inverse().unwrap() * rhs;
            *dq += h * qdd;
            *q += h * *dq;
        }
    }

    #[test]
    fn a_swinging_leg_has_no_external_torque_and_a_pushed_one_shows_the_push() {
        let r = RobotParams::cyberdog2().unwrap();
        let m = LegMassModel::new(&r, Leg::FL);
        let g = Vector3::new(0.0, 0.0, -9.81);
        let (mut q, mut dq) = (Vector3::new(0.05, -0.8, 1.5), Vector3::zeros());
        let mut obs = MomentumObserver::default();
        let mut worst_free: f64 = 0.0;
        for k in 0..150 {
            // A fast swing command (the kind that read as tens of N through -(J^T)^-1 tau).
            let t = k as f64 * DT;
            let tau = Vector3::new(
                0.3 * (20.0 * t).sin(),
                2.0 * (15.0 * t).cos(),
                -1.5 * (18.0 * t).sin(),
            );
            simulate(&m, &mut q, &mut dq, &tau, &Vector3::zeros(), &g);
            let r_hat = obs.update(&m, &q, &dq, &tau, &g, &NO_FRICTION, K, DT);
            if k > 5 {
                worst_free = worst_free.max(r_hat.norm());
            }
        }
        assert!(
            worst_free < 0.05,
            "free swing read as {worst_free} N m external"
        );
        assert!(dq.norm() > 1.0, "the test leg really moved: {dq}");
        // Now the ground pushes: the residual follows the external torque within a few ticks.
        let ext = Vector3::new(0.4, -3.0, 2.0);
        let mut after = Vec::new();
        for _ in 0..10 {
            let tau = Vector3::zeros();
            simulate(&m, &mut q, &mut dq, &tau, &ext, &g);
            after.push(obs.update(&m, &q, &dq, &tau, &g, &NO_FRICTION, K, DT));
        }
        // First-order lag with K dt = 0.5: 50 %, 75 %, 87.5 % ... of the step.
        assert!(
            (after[0] - 0.5 * ext).norm() < 0.05 * ext.norm(),
            "{}",
            after[0]
        );
        assert!((after[4] - ext).norm() < 0.05 * ext.norm(), "{}", after[4]);
    }

    #[test]
    fn reset_starts_again_from_the_measured_momentum() {
        let r = RobotParams::cyberdog2().unwrap();
        let m = LegMassModel::new(&r, Leg::RR);
        let mut obs = MomentumObserver::default();
        let q = Vector3::new(0.0, -0.8, 1.5);
        let g = Vector3::new(0.0, 0.0, -9.81);
        let hold = m.gravity_hold_torque_nm(&q, &g);
        // A leg at rest held by exactly its hold torque: nothing external.
        for _ in 0..20 {
            let r_hat = obs.update(&m, &q, &Vector3::zeros(), &hold, &g, &NO_FRICTION, K, DT);
            assert!(r_hat.norm() < 1e-9);
        }
        obs.reset();
        let first = obs.update(
            &m,
            &q,
            &Vector3::new(0.0, 5.0, 0.0),
            &hold,
            &g,
            &NO_FRICTION,
            K,
            DT,
        );
        assert_eq!(
            first,
            Vector3::zeros(),
            "no history: no residual on the first tick"
        );
    }

    #[test]
    fn friction_is_the_legs_own_not_the_grounds() {
        // A leg turning at a steady rate against its joint friction, the motors supplying
        // exactly that torque (plus gravity): nothing external once friction is modelled, and a
        // torque against the motion when it is not.
        let r = RobotParams::cyberdog2().unwrap();
        let m = LegMassModel::new(&r, Leg::FR);
        let g = Vector3::zeros();
        let fr = JointFriction {
            viscous_nm_s_rad: 0.01,
            dry_nm: 0.246,
            band_rad_s: 0.1,
        };
        let q = Vector3::new(0.0, -0.8, 1.5);
        let w = Vector3::new(0.0, 2.0, -3.0);
        // Constant joint rates: the motors supply exactly friction plus the velocity-product
        // terms, so the momentum changes only through M(q).
        let (mut obs_with, mut obs_without) =
            (MomentumObserver::default(), MomentumObserver::default());
        let (mut qk, mut last_with, mut last_without) = (q, Vector3::zeros(), Vector3::zeros());
        for _ in 0..50 {
            qk += w * DT;
            let tau = -fr.torque_nm(&w) - m.kinetic_energy_gradient(&qk, &w)
                + (m.mass_matrix_kg_m2(&(qk + 1e-6 * w)) - m.mass_matrix_kg_m2(&(qk - 1e-6 * w)))
                    / 2e-6
                    * w;
            last_with = obs_with.update(&m, &qk, &w, &tau, &g, &fr, K, DT);
            last_without = obs_without.update(&m, &qk, &w, &tau, &g, &NO_FRICTION, K, DT);
        }
        assert!(last_with.norm() < 0.02, "{last_with}");
        assert!(
            (last_without - fr.torque_nm(&w)).norm() < 0.02,
            "{last_without}"
        );
    }
}
