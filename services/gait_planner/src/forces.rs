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

    const M: f64 = 8.0;
    const G: f64 = 9.81;
    /// Small enough that a feasible wrench is reproduced to well under 1e-3 N / N m.
    const EXACT_DAMPING: f64 = 1e-6;

    fn assert_in_cone(case: &str, support: &[bool; 4], f: &FootForcesWorld) {
        for leg in 0..4 {
            let fi = f[leg];
            if !support[leg] {
                assert_eq!(
                    fi,
                    Vector3::zeros(),
                    "{case}: swing leg {leg} carries {fi:?}"
                );
                continue;
            }
            assert!(
                fi.z >= 0.0 && fi.z <= LIMITS.max_normal_force_n,
                "{case}: leg {leg} normal {} outside [0, {}]",
                fi.z,
                LIMITS.max_normal_force_n
            );
            assert!(
                fi.xy().norm() <= LIMITS.mu * fi.z + 1e-9,
                "{case}: leg {leg} tangential {} > mu * normal {}",
                fi.xy().norm(),
                LIMITS.mu * fi.z
            );
        }
    }

    /// Total force = correction + m g; moment about the CoM = correction torque + the moment
    /// of the equal weight split (which the attitude PD is there to correct).
    fn assert_reproduces(case: &str, support: &[bool; 4], w: &WrenchWorld, f: &FootForcesWorld) {
        let r = arms();
        let n = support.iter().filter(|s| **s).count() as f64;
        let split = Vector3::new(0.0, 0.0, M * G / n);
        let total: Vector3<f64> = f.iter().sum();
        let moment: Vector3<f64> = (0..4).map(|i| r[i].cross(&f[i])).sum();
        let moment_split: Vector3<f64> = (0..4)
            .filter(|i| support[*i])
            .map(|i| r[i].cross(&split))
            .sum();
        let force_err = (total - w.force_n - Vector3::new(0.0, 0.0, M * G)).norm();
        let moment_err = (moment - moment_split - w.torque_nm).norm();
        assert!(
            force_err < 1e-3,
            "{case}: total force {total:?}, error {force_err}"
        );
        assert!(
            moment_err < 1e-3,
            "{case}: moment {moment:?}, error {moment_err}"
        );
    }

    /// The largest |f_xy| / (mu f_z) over the support feet: how much of the cone is used.
    fn cone_use(support: &[bool; 4], f: &FootForcesWorld) -> f64 {
        (0..4)
            .filter(|i| support[*i])
            .map(|i| f[i].xy().norm() / (LIMITS.mu * f[i].z))
            .fold(0.0, f64::max)
    }

    /// Feasible wrenches (the least-squares forces lie inside the cone) on four, three and two
    /// diagonal feet: reproduced exactly, inside the cone, nothing on the swing feet.
    #[test]
    fn feasible_wrenches_are_reproduced_inside_the_cone() {
        let r = arms();
        // Two diagonal feet cannot make a moment about their own line beyond that of the
        // force through it: the torque is (midpoint x F) plus a part normal to the line.
        let diagonal = |a: usize, b: usize, force: Vector3<f64>, t: Vector3<f64>| {
            let d = (r[b] - r[a]).normalize();
            let mid = (r[a] + r[b]) / 2.0;
            WrenchWorld {
                force_n: force,
                torque_nm: mid.cross(&force) + (t - d * t.dot(&d)),
            }
        };
        let wrench = |f: [f64; 3], t: [f64; 3]| WrenchWorld {
            force_n: Vector3::from(f),
            torque_nm: Vector3::from(t),
        };
        let cases = [
            (
                "4 feet, forward push",
                [true; 4],
                wrench([12.0, 0.0, 0.0], [0.0; 3]),
            ),
            (
                "4 feet, lateral push with lift and torque",
                [true; 4],
                wrench([0.0, -15.0, 8.0], [0.4, -0.6, 0.5]),
            ),
            (
                "3 feet (RL swing), forward-lateral push",
                [true, true, true, false],
                wrench([10.0, 6.0, 0.0], [0.3, 0.2, 0.1]),
            ),
            (
                "diagonal FR + RL, forward-lateral push",
                [true, false, false, true],
                diagonal(
                    0,
                    3,
                    Vector3::new(12.0, -8.0, 0.0),
                    Vector3::new(0.3, 0.2, 0.1),
                ),
            ),
            (
                "diagonal FL + RR, backward push",
                [false, true, true, false],
                diagonal(
                    1,
                    2,
                    Vector3::new(-12.0, 5.0, 3.0),
                    Vector3::new(-0.2, 0.3, 0.2),
                ),
            ),
        ];
        let mut most = 0.0_f64;
        for (case, support, w) in &cases {
            let f = distribute_forces(M, G, support, &r, w, EXACT_DAMPING, &LIMITS);
            assert_reproduces(case, support, w, &f);
            assert_in_cone(case, support, &f);
            most = most.max(cone_use(support, &f));
        }
        // The cases use the cone, not just its axis: a clamp tighter than mu would show.
        assert!(most > 0.6, "largest cone use {most}");
    }

    /// The minimum-norm forces that reproduce `w` exactly with no limits (the weight split
    /// equally plus the pseudo-inverse of the wrench map applied to `w`), computed here by SVD.
    fn exact_least_squares(support: &[bool; 4], w: &WrenchWorld) -> FootForcesWorld {
        let r = arms();
        let n = support.iter().filter(|s| **s).count() as f64;
        let mut a = SMatrix::<f64, 6, 12>::zeros();
        for leg in (0..4).filter(|i| support[*i]) {
            for k in 0..3 {
                let e = Vector3::ith(k, 1.0);
                let m = r[leg].cross(&e);
                a[(k, 3 * leg + k)] = 1.0;
                for row in 0..3 {
                    a[(3 + row, 3 * leg + k)] = m[row];
                }
            }
        }
        let wv = Vector6::new(
            w.force_n.x,
            w.force_n.y,
            w.force_n.z,
            w.torque_nm.x,
            w.torque_nm.y,
            w.torque_nm.z,
        );
        let x = a.pseudo_inverse(1e-9).unwrap() * wv;
        let mut f = [Vector3::zeros(); 4];
        for leg in (0..4).filter(|i| support[*i]) {
            f[leg] = Vector3::new(x[3 * leg], x[3 * leg + 1], x[3 * leg + 2] + M * G / n);
        }
        f
    }

    /// Beyond the cone there is no exact answer. What is expected is the least-squares
    /// compromise: the exact least-squares forces (those without limits) with each foot cut
    /// back into its cone: the normal force clamped to [0, f_max] and the tangential part
    /// scaled, in its own direction, to at most mu times that normal (a foot the exact answer
    /// would pull with lets go).
    #[test]
    fn infeasible_wrench_is_the_least_squares_force_cut_to_the_cone() {
        let r = arms();
        let wrench = |f: [f64; 3], t: [f64; 3]| WrenchWorld {
            force_n: Vector3::from(f),
            torque_nm: Vector3::from(t),
        };
        let cases = [
            // 60 N sideways on 78.5 N of weight needs mu >= 0.76 (LIMITS: 0.4), and its moment
            // about x unloads the feet on one side.
            (
                "lateral 60 N",
                [true; 4],
                wrench([0.0, 60.0, 0.0], [0.0; 3]),
            ),
            (
                "3 feet, forward 30 N and yaw",
                [false, true, true, true],
                wrench([30.0, 0.0, 0.0], [0.0, 0.0, 2.0]),
            ),
            // 194.6 N asked of each foot, f_max = 150 N.
            ("700 N up", [true; 4], wrench([0.0, 0.0, 700.0], [0.0; 3])),
        ];
        for (case, support, w) in &cases {
            let exact = exact_least_squares(support, w);
            assert_reproduces(case, support, w, &exact);
            let f = distribute_forces(M, G, support, &r, w, EXACT_DAMPING, &LIMITS);
            assert_in_cone(case, support, &f);
            let mut cut = 0;
            for leg in (0..4).filter(|i| support[*i]) {
                let e = exact[leg];
                let fz = e.z.clamp(0.0, LIMITS.max_normal_force_n);
                let t = e.xy().norm();
                let scale = if t > LIMITS.mu * fz {
                    LIMITS.mu * fz / t
                } else {
                    1.0
                };
                let expected = Vector3::new(e.x * scale, e.y * scale, fz);
                assert!(
                    (f[leg] - expected).norm() < 1e-3,
                    "{case}: leg {leg} {:?}, expected {expected:?} (exact {e:?})",
                    f[leg]
                );
                if (expected - e).norm() > 1e-6 {
                    cut += 1;
                }
            }
            assert!(cut > 0, "{case}: feasible after all: {exact:?}");
        }
    }
}
