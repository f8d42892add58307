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
//! The leg's rigid-body model itself ([`LegMassModel`]) lives in the robot crate
//! (`robot::leg_dynamics`), shared with contact_terrain's momentum observer.

use nalgebra::Vector3;
pub use robot::LegMassModel;
use robot::{Leg, NUM_LEGS, RobotParams};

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
        // The abad rotor sits on the trunk, inboard of the hip along x.
        let hip = m.hip_body_m();
        let abad_rotor =
            hip - Vector3::new(hip.x.signum() * robot.rotor.abad_rotor_inboard_m, 0.0, 0.0);
        moment += sl + robot.rotor.mass_kg * abad_rotor;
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
    use robot::foot_position_hip_m;

    fn robot() -> RobotParams {
        RobotParams::cyberdog2().unwrap()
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
