//! What the massless-leg force map `tau = -J^T f` leaves out: the legs' own weight and the
//! joints' dry friction. Both act between the ground and the trunk without the MPC knowing:
//! with `-J^T f` alone a stance foot pushes the ground with f plus the part of the leg's weight
//! it carries (about 1.2 N per CyberDog 2 leg), and a stance joint that turns loses its dry
//! friction (0.246 N m) against the motion, which drags the body and unloads the feet. Measured
//! in the MuJoCo sim at a 0.5 m/s trot: the feet carried about 10 N more than the MPC asked
//! for (the trunk then settles ~15 mm high), and the MPC held ~3-4 N against the motion.
//!
//! The same mass model gives the whole robot's centre of mass for the MPC's single rigid body:
//! at the stand pose it is 9 mm ahead of the trunk origin, not at the trunk's own CoM (27 mm,
//! `robot.mpc.com_offset_x_m`); balancing moments 18 mm too far forward pitched the trotting
//! robot 4 deg nose-up and made it drift backwards at 3 cm/s.
//!
//! Chain (the MJCF's, MIT's joint convention): abad hinge about +x at the hip; the thigh frame
//! `side * abad_link` along the abad-rotated y, hinge about -y; the shank frame at `-thigh`
//! along the thigh z, hinge about -y; links stored for the left legs, mirrored in y for the
//! right ones. Rotors: the hip rotor sits on the abad body at the thigh origin, the knee rotor
//! on the thigh at its origin (the abad rotor is part of the trunk).

use nalgebra::{Matrix3, Rotation3, Vector3};
use robot::{Leg, NUM_LEGS, RobotParams};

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
                (rotor, Vector3::new(0.0, side * l1, 0.0)),
            ],
            thigh: [
                (thigh.mass_kg, Vector3::from(thigh.com_m)),
                (rotor, Vector3::zeros()),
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
}

/// Centre of mass of the whole robot (trunk, abad rotors on the trunk, four legs) in the body
/// frame with the joints at `q_rad` (order 3 * leg + joint).
pub fn whole_body_com_body_m(
    robot: &RobotParams,
    legs: &[LegMassModel; NUM_LEGS],
    q_rad: &[f64; 3 * NUM_LEGS],
) -> Vector3<f64> {
    let mut mass = robot.trunk.mass_kg;
    let mut moment = robot.trunk.mass_kg * Vector3::from(robot.trunk.com_m);
    for (i, m) in legs.iter().enumerate() {
        let q = Vector3::new(q_rad[3 * i], q_rad[3 * i + 1], q_rad[3 * i + 2]);
        let (ml, sl) = m.mass_moment_body(&q);
        mass += ml + robot.rotor.mass_kg;
        moment += sl + robot.rotor.mass_kg * m.hip_body_m;
    }
    moment / mass
}

/// `Jdot dq`: the foot acceleration (hip frame) of joints turning at a constant rate, by a
/// central difference of the Jacobian along `dq` (error ~1e-8 of it).
pub fn jacobian_rate_times_dq(
    geometry: &robot::Geometry,
    leg: Leg,
    q_rad: &Vector3<f64>,
    dq_rad_s: &Vector3<f64>,
) -> Vector3<f64> {
    const EPS_S: f64 = 1e-4;
    let jp = robot::leg_jacobian(geometry, leg, &(q_rad + EPS_S * dq_rad_s));
    let jm = robot::leg_jacobian(geometry, leg, &(q_rad - EPS_S * dq_rad_s));
    (jp - jm) * dq_rad_s / (2.0 * EPS_S)
}

/// Feed-forward against a joint's dry friction: `fraction * friction` in the direction of the
/// joint velocity, ramped linearly over `band_rad_s` so a joint at rest gets none (no chatter).
pub fn friction_compensation_nm(
    dq_rad_s: &Vector3<f64>,
    dry_friction_nm: f64,
    fraction: f64,
    band_rad_s: f64,
) -> Vector3<f64> {
    dq_rad_s.map(|w| fraction * dry_friction_nm * (w / band_rad_s).clamp(-1.0, 1.0))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use robot::{foot_position_hip_m, leg_jacobian};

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
    fn whole_body_com_at_the_stand_pose() {
        let r = robot();
        let models = LegMassModel::all(&r);
        let mut q = [0.0; 12];
        for leg in 0..4 {
            q[3 * leg + 1] = -0.75;
            q[3 * leg + 2] = 1.5;
        }
        // Mass check: the model carries every body of the description.
        let mass: f64 = r.trunk.mass_kg
            + models
                .iter()
                .map(|m| m.mass_moment_body(&Vector3::new(0.0, -0.75, 1.5)).0 + r.rotor.mass_kg)
                .sum::<f64>();
        assert!((mass - r.total_mass_kg()).abs() < 1e-12);
        let c = whole_body_com_body_m(&r, &models, &q);
        // Trunk CoM 27 mm ahead of the origin, legs slightly behind their hips: ~9 mm overall.
        assert!(c.x > 0.005 && c.x < 0.013, "{c}");
        assert!(c.y.abs() < 1e-3, "{c}");
        assert!(c.z < 0.0 && c.z > -0.02, "{c}");
        // Straight legs move the leg CoMs under the hips, so the CoM goes forward and down.
        let c_straight = whole_body_com_body_m(&r, &models, &[0.0; 12]);
        assert!(c_straight.x > c.x && c_straight.z < c.z);
    }

    #[test]
    fn jacobian_rate_is_the_foot_acceleration_at_constant_joint_rates() {
        let r = robot();
        let leg = Leg::RR;
        let q = Vector3::new(0.1, -0.9, 1.7);
        let dq = Vector3::new(1.5, 8.0, -10.0);
        let h = 1e-4;
        let p = |t: f64| foot_position_hip_m(&r.geometry, leg, &(q + t * dq));
        let acc = (p(h) - 2.0 * p(0.0) + p(-h)) / (h * h);
        let got = jacobian_rate_times_dq(&r.geometry, leg, &q, &dq);
        assert!((got - acc).norm() < 1e-4 * acc.norm(), "{got} vs {acc}");
    }

    #[test]
    fn friction_feed_forward_follows_the_velocity_and_fades_at_rest() {
        let t = friction_compensation_nm(&Vector3::new(2.0, -0.05, 0.0), 0.246, 1.0, 0.1);
        assert!((t.x - 0.246).abs() < 1e-12);
        assert!((t.y + 0.123).abs() < 1e-12);
        assert_eq!(t.z, 0.0);
    }
}
