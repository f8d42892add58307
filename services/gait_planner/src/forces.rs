//! Static force distribution: the fallback when the MPC solution is stale or missing. m g is
//! split equally over the support feet (exact, so the robot never sags), and a corrective
//! wrench (height/attitude/velocity PD) is distributed by damped least squares, which stays
//! well posed with two diagonal feet (the uncontrollable moment about their line is dropped).

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};
use robot::NUM_LEGS;

/// Ground reaction forces on the feet, world frame.
pub type FootForcesWorld = [Vector3<f64>; NUM_LEGS];

/// A wrench about the CoM, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchWorld {
    pub force_n: Vector3<f64>,
    pub torque_nm: Vector3<f64>,
}

/// Limits applied to each foot's force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceLimits {
    pub mu: f64,
    pub max_normal_force_n: f64,
}

fn skew(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// Clamp one foot force into [0, f_max] normal and the friction pyramid (world z = normal).
fn clamp_to_cone(f: Vector3<f64>, limits: &ForceLimits) -> Vector3<f64> {
    let fz = f.z.clamp(0.0, limits.max_normal_force_n);
    let tangential = f.xy().norm();
    let max_t = limits.mu * fz;
    let scale = if tangential > max_t && tangential > 0.0 {
        max_t / tangential
    } else {
        1.0
    };
    Vector3::new(f.x * scale, f.y * scale, fz)
}

/// Equal split of `mass_kg * g` over the support feet plus the damped-least-squares
/// distribution of `correction`; `foot_rel_com_world_m` are the moment arms.
pub fn distribute_forces(
    mass_kg: f64,
    gravity_m_s2: f64,
    support: &[bool; NUM_LEGS],
    foot_rel_com_world_m: &[Vector3<f64>; NUM_LEGS],
    correction: &WrenchWorld,
    wrench_damping: f64,
    limits: &ForceLimits,
) -> FootForcesWorld {
    let mut forces = [Vector3::zeros(); NUM_LEGS];
    let n_support = support.iter().filter(|s| **s).count();
    if n_support == 0 {
        return forces;
    }
    let fz_each = mass_kg * gravity_m_s2 / n_support as f64;
    // A maps stacked foot forces to the wrench: [sum f; sum r x f].
    let mut a = SMatrix::<f64, 6, 12>::zeros();
    for leg in 0..NUM_LEGS {
        if support[leg] {
            a.fixed_view_mut::<3, 3>(0, 3 * leg)
                .copy_from(&Matrix3::identity());
            a.fixed_view_mut::<3, 3>(3, 3 * leg)
                .copy_from(&skew(&foot_rel_com_world_m[leg]));
        }
    }
    let w = Vector6::new(
        correction.force_n.x,
        correction.force_n.y,
        correction.force_n.z,
        correction.torque_nm.x,
        correction.torque_nm.y,
        correction.torque_nm.z,
    );
    let gram = a * a.transpose() + Matrix6::identity() * wrench_damping;
    let delta = match gram.cholesky() {
        Some(chol) => a.transpose() * chol.solve(&w),
        None => SMatrix::<f64, 12, 1>::zeros(),
    };
    for leg in 0..NUM_LEGS {
        if support[leg] {
            let f = Vector3::new(
                delta[3 * leg],
                delta[3 * leg + 1],
                delta[3 * leg + 2] + fz_each,
            );
            forces[leg] = clamp_to_cone(f, limits);
        }
    }
    forces
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: ForceLimits = ForceLimits {
        mu: 0.4,
        max_normal_force_n: 150.0,
    };

    fn arms() -> [Vector3<f64>; 4] {
        [
            Vector3::new(0.137, -0.136, -0.25),
            Vector3::new(0.137, 0.136, -0.25),
            Vector3::new(-0.191, -0.136, -0.25),
            Vector3::new(-0.191, 0.136, -0.25),
        ]
    }

    fn zero_wrench() -> WrenchWorld {
        WrenchWorld {
            force_n: Vector3::zeros(),
            torque_nm: Vector3::zeros(),
        }
    }

    #[test]
    fn static_split_sums_to_weight_for_any_support_set() {
        let m = 8.3644;
        let g = 9.81;
        for mask in 1u8..16 {
            let support = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0];
            let f = distribute_forces(m, g, &support, &arms(), &zero_wrench(), 1e-3, &LIMITS);
            let total: Vector3<f64> = f.iter().sum();
            assert!((total.z - m * g).abs() < 1e-9, "mask {mask}: {}", total.z);
            assert!(total.xy().norm() < 1e-9);
            for leg in 0..4 {
                if !support[leg] {
                    assert_eq!(f[leg], Vector3::zeros());
                }
            }
        }
        let none = distribute_forces(m, g, &[false; 4], &arms(), &zero_wrench(), 1e-3, &LIMITS);
        assert!(none.iter().all(|f| *f == Vector3::zeros()));
    }

    #[test]
    fn correction_wrench_is_reproduced_on_four_feet() {
        let w = WrenchWorld {
            force_n: Vector3::new(3.0, -2.0, 10.0),
            torque_nm: Vector3::new(0.5, -0.8, 0.3),
        };
        let f = distribute_forces(8.0, 9.81, &[true; 4], &arms(), &w, 1e-6, &LIMITS);
        let total: Vector3<f64> = f.iter().sum();
        let moment: Vector3<f64> = (0..4).map(|i| arms()[i].cross(&f[i])).sum();
        let moment_gravity: Vector3<f64> = (0..4)
            .map(|i| arms()[i].cross(&Vector3::new(0.0, 0.0, 8.0 * 9.81 / 4.0)))
            .sum();
        assert!((total - Vector3::new(3.0, -2.0, 10.0 + 8.0 * 9.81)).norm() < 1e-3);
        assert!((moment - moment_gravity - w.torque_nm).norm() < 1e-3);
    }

    #[test]
    fn forces_respect_the_cone() {
        let w = WrenchWorld {
            force_n: Vector3::new(500.0, 0.0, -900.0),
            torque_nm: Vector3::zeros(),
        };
        let f = distribute_forces(8.0, 9.81, &[true; 4], &arms(), &w, 1e-3, &LIMITS);
        for fi in f {
            assert!(fi.z >= 0.0 && fi.z <= 150.0);
            assert!(fi.xy().norm() <= 0.4 * fi.z + 1e-12);
        }
    }
}
