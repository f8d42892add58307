//! Rigid-body model of one leg with the trunk held still: link and rotor masses, the joint-space
//! inertia M(q) (with the rotors' reflected inertia), the gravity hold torque, and the
//! `C(q, dq)^T dq` term of the generalised-momentum dynamics. Used by the planner (leg-weight
//! compensation, swing feed-forward, the whole-body CoM) and by contact_terrain (the momentum
//! observer that removes the leg's own dynamics from the measured torques).
//!
//! Chain (the MJCF's, MIT's joint convention): abad hinge about +x at the hip; the thigh frame
//! `side * abad_link` along the abad-rotated y, hinge about -y; the shank frame at `-thigh`
//! along the thigh z, hinge about -y; links stored for the left legs, mirrored in y for the
//! right ones. Rotors (`robot.rotor`): the hip rotor on the abad body and the knee rotor on the
//! thigh, both on the hip axis out along the abad link; the abad rotor is part of the trunk.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::{Leg, NUM_LEGS, RobotParams};

/// Mass points and frames of one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegMassModel {
    hip_body_m: Vector3<f64>,
    side: f64,
    abad_link_m: f64,
    thigh_m: f64,
    /// (mass, CoM in the own link frame) of the abad body incl. the hip rotor.
    abad: [(f64, Vector3<f64>); 2],
    /// Thigh incl. the knee rotor.
    thigh: [(f64, Vector3<f64>); 2],
    shank: (f64, Vector3<f64>),
    /// Rotational inertia about their CoMs, own link frames: abad, thigh, shank.
    link_inertia_kg_m2: [Matrix3<f64>; 3],
    /// Reflected rotor inertia on every joint.
    armature_kg_m2: f64,
}

impl LegMassModel {
    /// The leg's mass model from the robot description.
    pub fn new(robot: &RobotParams, leg: Leg) -> Self {
        let side = leg.side_sign();
        let [abad, thigh, shank] = robot.leg_links(leg);
        let l1 = robot.geometry.abad_link_m;
        let rotor = robot.rotor.mass_kg;
        Self {
            hip_body_m: robot.hip_position_body_m(leg),
            side,
            abad_link_m: l1,
            thigh_m: robot.geometry.thigh_m,
            abad: [
                (abad.mass_kg, Vector3::from(abad.com_m)),
                (
                    rotor,
                    Vector3::new(0.0, side * robot.rotor.hip_rotor_out_m, 0.0),
                ),
            ],
            thigh: [
                (thigh.mass_kg, Vector3::from(thigh.com_m)),
                (
                    rotor,
                    Vector3::new(0.0, side * (robot.rotor.knee_rotor_out_m - l1), 0.0),
                ),
            ],
            shank: (shank.mass_kg, Vector3::from(shank.com_m)),
            link_inertia_kg_m2: [
                abad.inertia_matrix_kg_m2(),
                thigh.inertia_matrix_kg_m2(),
                shank.inertia_matrix_kg_m2(),
            ],
            armature_kg_m2: robot.rotor.reflected_inertia_kg_m2(),
        }
    }

    /// All four legs.
    pub fn all(robot: &RobotParams) -> [Self; NUM_LEGS] {
        Leg::ALL.map(|leg| Self::new(robot, leg))
    }

    /// Frames of the chain at `q`: rotations of the abad, thigh and shank links and the origins
    /// of the thigh and shank frames, body axes.
    fn frames(&self, q_rad: &Vector3<f64>) -> [(Rotation3<f64>, Vector3<f64>); 3] {
        let r1 = Rotation3::from_axis_angle(&Vector3::x_axis(), q_rad[0]);
        let r2 = r1 * Rotation3::from_axis_angle(&Vector3::y_axis(), -q_rad[1]);
        let r3 = r2 * Rotation3::from_axis_angle(&Vector3::y_axis(), -q_rad[2]);
        let o0 = self.hip_body_m;
        let o1 = o0 + r1 * Vector3::new(0.0, self.side * self.abad_link_m, 0.0);
        let o2 = o1 + r2 * Vector3::new(0.0, 0.0, -self.thigh_m);
        [(r1, o0), (r2, o1), (r3, o2)]
    }

    /// Mass of the leg's links and rotors (the abad rotor excluded: it is on the trunk) and
    /// their first mass moment (sum of m p) in the body frame at `q`.
    pub fn mass_moment_body(&self, q_rad: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let [(r1, o0), (r2, o1), (r3, o2)] = self.frames(q_rad);
        let mut m_sum = self.shank.0;
        let mut moment = self.shank.0 * (o2 + r3 * self.shank.1);
        for (m, c) in self.abad {
            m_sum += m;
            moment += m * (o0 + r1 * c);
        }
        for (m, c) in self.thigh {
            m_sum += m;
            moment += m * (o1 + r2 * c);
        }
        (m_sum, moment)
    }

    /// Joint-space inertia of the leg (trunk held still): links, rotor masses and the rotors'
    /// reflected inertia on the diagonal (2.9e-3 kg m^2 on CyberDog 2, as large as the links').
    pub fn mass_matrix_kg_m2(&self, q_rad: &Vector3<f64>) -> Matrix3<f64> {
        let [(r1, o0), (r2, o1), (r3, o2)] = self.frames(q_rad);
        let axes = [Vector3::x(), r1 * -Vector3::y(), r1 * -Vector3::y()];
        let origins = [o0, o1, o2];
        let mut m = Matrix3::from_diagonal_element(self.armature_kg_m2);
        // One body: mass at `c`, inertia `i_world` about it, moved by joints 0..=link.
        let mut add = |mass: f64, c: Vector3<f64>, i_world: Matrix3<f64>, link: usize| {
            let mut jv = Matrix3::zeros();
            let mut jw = Matrix3::zeros();
            for j in 0..=link {
                jv.set_column(j, &axes[j].cross(&(c - origins[j])));
                jw.set_column(j, &axes[j]);
            }
            m += mass * jv.transpose() * jv + jw.transpose() * i_world * jw;
        };
        let rot = [r1, r2, r3];
        let world_inertia =
            |k: usize| rot[k].matrix() * self.link_inertia_kg_m2[k] * rot[k].matrix().transpose();
        add(
            self.abad[0].0,
            o0 + r1 * self.abad[0].1,
            world_inertia(0),
            0,
        );
        add(
            self.abad[1].0,
            o0 + r1 * self.abad[1].1,
            Matrix3::zeros(),
            0,
        );
        add(
            self.thigh[0].0,
            o1 + r2 * self.thigh[0].1,
            world_inertia(1),
            1,
        );
        add(
            self.thigh[1].0,
            o1 + r2 * self.thigh[1].1,
            Matrix3::zeros(),
            1,
        );
        add(self.shank.0, o2 + r3 * self.shank.1, world_inertia(2), 2);
        m
    }

    /// Joint torques that hold the leg's links against gravity (`-dV/dq`'s negative: the motor
    /// share of a static leg). `gravity_body_m_s2` is the gravity vector in body axes.
    pub fn gravity_hold_torque_nm(
        &self,
        q_rad: &Vector3<f64>,
        gravity_body_m_s2: &Vector3<f64>,
    ) -> Vector3<f64> {
        let [(r1, o0), (r2, o1), (r3, o2)] = self.frames(q_rad);
        let a0 = Vector3::x();
        // Hip and knee axes: -y of the abad-rotated frame (the same line direction for both).
        let a12 = r1 * -Vector3::y();
        // Generalised gravity force Q_j = sum m g . (a_j x (p - o_j)) over the links beyond j.
        let mut q_gen = Vector3::zeros();
        // `link`: 0 abad, 1 thigh, 2 shank; joint j moves the links j and beyond.
        let mut add = |m: f64, p: Vector3<f64>, link: usize| {
            let w = m * gravity_body_m_s2;
            q_gen[0] += w.dot(&a0.cross(&(p - o0)));
            if link >= 1 {
                q_gen[1] += w.dot(&a12.cross(&(p - o1)));
            }
            if link >= 2 {
                q_gen[2] += w.dot(&a12.cross(&(p - o2)));
            }
        };
        for (m, c) in self.abad {
            add(m, o0 + r1 * c, 0);
        }
        for (m, c) in self.thigh {
            add(m, o1 + r2 * c, 1);
        }
        add(self.shank.0, o2 + r3 * self.shank.1, 2);
        -q_gen
    }

    /// The hip (abad axis) position in the body frame.
    pub fn hip_body_m(&self) -> Vector3<f64> {
        self.hip_body_m
    }

    /// `dT/dq` at fixed `dq`, with `T = dq' M(q) dq / 2`: the `C(q, dq)^T dq` of the momentum
    /// dynamics `d(M dq)/dt = tau + tau_ext - tau_hold + C^T dq`, by central differences of M
    /// (no acceleration needed, which is why a momentum observer uses it).
    pub fn kinetic_energy_gradient(
        &self,
        q_rad: &Vector3<f64>,
        dq_rad_s: &Vector3<f64>,
    ) -> Vector3<f64> {
        const EPS_RAD: f64 = 1e-5;
        let mut grad = Vector3::zeros();
        for i in 0..3 {
            let mut qp = *q_rad;
            let mut qm = *q_rad;
            qp[i] += EPS_RAD;
            qm[i] -= EPS_RAD;
            let dm = self.mass_matrix_kg_m2(&qp) - self.mass_matrix_kg_m2(&qm);
            grad[i] = 0.5 * (dq_rad_s.transpose() * dm * dq_rad_s)[0] / (2.0 * EPS_RAD);
        }
        grad
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{foot_position_hip_m, leg_jacobian};

    const G: f64 = 9.81;

    fn robot() -> RobotParams {
        RobotParams::cyberdog2().unwrap()
    }

    /// Potential energy of the leg's mass points, by an independent forward chain (MIT's foot
    /// formula pattern applied to every CoM).
    /// The leg's mass points by an independent forward chain (MIT's foot formula pattern).
    fn point_positions(m: &LegMassModel, q: &Vector3<f64>) -> [(f64, Vector3<f64>); 5] {
        let (s1, c1) = q[0].sin_cos();
        let rx = |v: Vector3<f64>| Vector3::new(v.x, c1 * v.y - s1 * v.z, s1 * v.y + c1 * v.z);
        let ry = |a: f64, v: Vector3<f64>| {
            let (s, c) = (-a).sin_cos();
            Vector3::new(c * v.x + s * v.z, v.y, -s * v.x + c * v.z)
        };
        let t0 = Vector3::new(0.0, m.side * m.abad_link_m, 0.0);
        let s0 = ry(
            q[1],
            Vector3::new(0.0, 0.0, -m.thigh_m) + ry(q[2], m.shank.1),
        );
        let at = |p: Vector3<f64>| m.hip_body_m + p;
        [
            (m.abad[0].0, at(rx(m.abad[0].1))),
            (m.abad[1].0, at(rx(m.abad[1].1))),
            (m.thigh[0].0, at(rx(t0 + ry(q[1], m.thigh[0].1)))),
            (m.thigh[1].0, at(rx(t0 + ry(q[1], m.thigh[1].1)))),
            (m.shank.0, at(rx(t0 + s0))),
        ]
    }

    /// Potential energy of the leg's mass points.
    fn potential_j(m: &LegMassModel, q: &Vector3<f64>, g_body: &Vector3<f64>) -> f64 {
        point_positions(m, q)
            .iter()
            .map(|(mass, p)| -mass * g_body.dot(p))
            .sum()
    }

    #[test]
    fn hold_torque_is_the_gradient_of_the_potential_energy() {
        let r = robot();
        let g_body =
            Rotation3::from_euler_angles(0.1, -0.2, 0.3).inverse() * Vector3::new(0.0, 0.0, -G);
        for leg in Leg::ALL {
            let m = LegMassModel::new(&r, leg);
            let q = Vector3::new(0.15 * leg.side_sign(), -0.8, 1.4);
            let tau = m.gravity_hold_torque_nm(&q, &g_body);
            for j in 0..3 {
                let h = 1e-6;
                let mut qp = q;
                let mut qm = q;
                qp[j] += h;
                qm[j] -= h;
                let dv =
                    (potential_j(&m, &qp, &g_body) - potential_j(&m, &qm, &g_body)) / (2.0 * h);
                // Holding the leg takes the torque that balances -dV/dq: tau_hold = dV/dq.
                assert!(
                    (tau[j] - dv).abs() < 1e-6,
                    "{leg:?} joint {j}: {} vs {dv}",
                    tau[j]
                );
            }
        }
    }

    #[test]
    fn shank_mass_at_the_foot_needs_j_transpose_of_its_weight() {
        // A leg whose only mass is a point at the foot centre: the hold torque is the J^T map of
        // its weight, the same as a foot force m g pulling down.
        let r = robot();
        let leg = Leg::RL;
        let mut m = LegMassModel::new(&r, leg);
        m.abad = [(0.0, Vector3::zeros()); 2];
        m.thigh = [(0.0, Vector3::zeros()); 2];
        m.shank = (0.5, Vector3::new(0.0, 0.0, -r.geometry.shank_m));
        let q = Vector3::new(0.05, -0.9, 1.5);
        let g_body = Vector3::new(0.0, 0.0, -G);
        let tau = m.gravity_hold_torque_nm(&q, &g_body);
        let j = leg_jacobian(&r.geometry, leg, &q);
        // Holding a weight w at the foot = pushing it up with -w: tau = J^T (-w).
        let expected = j.transpose() * (-0.5 * g_body);
        assert!((tau - expected).norm() < 1e-12, "{tau} vs {expected}");
        assert!(foot_position_hip_m(&r.geometry, leg, &q).z < 0.0);
    }

    #[test]
    fn cyberdog_leg_weight_carried_by_a_stance_foot_is_about_a_newton() {
        // The vertical foot force the uncompensated leg weight adds at the stand pose.
        let r = robot();
        let g_body = Vector3::new(0.0, 0.0, -G);
        for leg in Leg::ALL {
            let q = Vector3::new(0.0, -0.75, 1.5);
            let tau = LegMassModel::new(&r, leg).gravity_hold_torque_nm(&q, &g_body);
            let j = leg_jacobian(&r.geometry, leg, &q);
            // Uncompensated, J^T F_ground = J^T f + tau_hold: the foot pushes harder by this.
            let f_extra = j.transpose().try_inverse().unwrap() * tau;
            assert!(f_extra.z > 0.8 && f_extra.z < 2.0, "{leg:?}: {f_extra}");
        }
    }

    #[test]
    fn mass_matrix_of_a_point_foot_is_m_jt_j_plus_the_armature() {
        let r = robot();
        let leg = Leg::FR;
        let mut m = LegMassModel::new(&r, leg);
        m.abad = [(0.0, Vector3::zeros()); 2];
        m.thigh = [(0.0, Vector3::zeros()); 2];
        m.shank = (0.3, Vector3::new(0.0, 0.0, -r.geometry.shank_m));
        m.link_inertia_kg_m2 = [Matrix3::zeros(); 3];
        let q = Vector3::new(-0.1, -0.7, 1.3);
        let j = leg_jacobian(&r.geometry, leg, &q);
        let expected = 0.3 * j.transpose() * j
            + Matrix3::from_diagonal_element(r.rotor.reflected_inertia_kg_m2());
        assert!((m.mass_matrix_kg_m2(&q) - expected).abs().max() < 1e-12);
    }

    #[test]
    fn mass_matrix_gives_the_kinetic_energy_of_the_mass_points() {
        // Point masses only (no link inertia, no armature): 1/2 dq' M dq equals the kinetic
        // energy from finite-difference velocities of the independent forward chain.
        let r = robot();
        for leg in Leg::ALL {
            let mut m = LegMassModel::new(&r, leg);
            m.link_inertia_kg_m2 = [Matrix3::zeros(); 3];
            m.armature_kg_m2 = 0.0;
            let q = Vector3::new(0.2 * leg.side_sign(), -0.9, 1.6);
            let dq = Vector3::new(0.7, -2.0, 3.0);
            let h = 1e-6;
            let pts = |q: &Vector3<f64>| point_positions(&m, q);
            let (p1, p0) = (pts(&(q + h * dq)), pts(&(q - h * dq)));
            let ke: f64 = (0..5)
                .map(|k| 0.5 * p1[k].0 * ((p1[k].1 - p0[k].1) / (2.0 * h)).norm_squared())
                .sum();
            let ke_m = 0.5 * (dq.transpose() * m.mass_matrix_kg_m2(&q) * dq)[0];
            assert!(
                (ke - ke_m).abs() < 1e-6 * ke.max(1.0),
                "{leg:?}: {ke} vs {ke_m}"
            );
        }
    }

    #[test]
    fn kinetic_energy_gradient_gives_the_energy_rate_of_a_moving_leg() {
        // Along q(t) = q + t dq at constant dq: dT/dt = dq . dT/dq = dq' (dM/dt) dq / 2.
        let r = robot();
        for leg in Leg::ALL {
            let m = LegMassModel::new(&r, leg);
            let q = Vector3::new(0.1 * leg.side_sign(), -0.8, 1.4);
            let dq = Vector3::new(-1.0, 6.0, -9.0);
            let h = 1e-6;
            let dm = (m.mass_matrix_kg_m2(&(q + h * dq)) - m.mass_matrix_kg_m2(&(q - h * dq)))
                / (2.0 * h);
            let want = 0.5 * (dq.transpose() * dm * dq)[0];
            let got = dq.dot(&m.kinetic_energy_gradient(&q, &dq));
            assert!(
                (got - want).abs() < 1e-5 * want.abs().max(1e-3),
                "{leg:?}: {got} vs {want}"
            );
        }
        // A leg at rest gains no momentum from its configuration.
        let m = LegMassModel::new(&r, Leg::FR);
        assert_eq!(
            m.kinetic_energy_gradient(&Vector3::new(0.0, -0.8, 1.4), &Vector3::zeros()),
            Vector3::zeros()
        );
    }
}
