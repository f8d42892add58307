//! Discretisation: closed form vs general expm (faer) vs nalgebra, analytic cases, patterns.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use faer::Mat;
use mpc_solver::head::Head;
use mpc_solver::model::{
    GRAVITY_M_S2, NX, RigidBody, Stage, continuous, discretise, discretise_expm, expm,
};
use mpc_solver::qp::{A_PATTERN, CostLimits, Layout, b_pattern};
use mpc_solver::{MpcParams, MpcProblemInput};
use proptest::prelude::*;

fn body() -> RigidBody {
    RigidBody::new(8.3644, [0.0764, 0.1784, 0.1976])
}

fn feet() -> [[f64; 3]; 4] {
    [
        [0.17, -0.13, -0.25],
        [0.16, 0.14, -0.24],
        [-0.18, -0.12, -0.26],
        [-0.15, 0.13, -0.25],
    ]
}

fn max_diff(a: &Stage, b: &Stage) -> f64 {
    let mut d: f64 = 0.0;
    for i in 0..NX {
        for j in 0..NX {
            d = d.max((a.a[i][j] - b.a[i][j]).abs());
            d = d.max((a.b[i][j] - b.b[i][j]).abs());
        }
        d = d.max((a.c[i] - b.c[i]).abs());
    }
    d
}

#[test]
fn expm_matches_nalgebra_on_a_general_matrix() {
    // A dense, non-nilpotent matrix large enough to need squaring.
    let n = 6;
    let m = Mat::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 5) as f64 * 0.8 - 1.3);
    let e = expm(&m);
    let na = nalgebra::DMatrix::from_fn(n, n, |i, j| m[(i, j)]).exp();
    for i in 0..n {
        for j in 0..n {
            let rel = (e[(i, j)] - na[(i, j)]).abs() / na.amax();
            assert!(rel < 1e-12, "({i},{j}) {} vs {}", e[(i, j)], na[(i, j)]);
        }
    }
}

#[test]
fn expm_of_rotation_generator_is_rotation() {
    // exp([[0, -w], [w, 0]] t) = [[cos, -sin], [sin, cos]].
    let wt = 2.7;
    let m = Mat::from_fn(2, 2, |i, j| match (i, j) {
        (0, 1) => -wt,
        (1, 0) => wt,
        _ => 0.0,
    });
    let e = expm(&m);
    assert!((e[(0, 0)] - wt.cos()).abs() < 1e-14);
    assert!((e[(1, 0)] - wt.sin()).abs() < 1e-14);
    assert!((e[(0, 1)] + wt.sin()).abs() < 1e-14);
}

#[test]
fn free_fall_and_constant_force_match_analytic_motion() {
    let b = body();
    let mut st = Stage::default();
    let dt = 0.03;
    discretise(&b, 0.4, &feet(), dt, &mut st);
    // State with angular and linear velocity, no force: p += v dt - g dt^2/2, v_z -= g dt,
    // Theta += Rz(yaw)^T omega dt (omega constant without torque).
    let x0 = [
        0.1, -0.05, 0.4, 1.0, 2.0, 0.3, 0.2, -0.1, 0.5, 0.5, -0.2, 0.1,
    ];
    let mut x1 = [0.0; 12];
    for i in 0..NX {
        x1[i] = st.c[i] + (0..NX).map(|j| st.a[i][j] * x0[j]).sum::<f64>();
    }
    let (s, c) = 0.4f64.sin_cos();
    assert!((x1[0] - (0.1 + (c * 0.2 + s * -0.1) * dt)).abs() < 1e-15);
    assert!((x1[1] - (-0.05 + (-s * 0.2 + c * -0.1) * dt)).abs() < 1e-15);
    assert!((x1[2] - (0.4 + 0.5 * dt)).abs() < 1e-15);
    assert!((x1[5] - (0.3 + 0.1 * dt - 0.5 * GRAVITY_M_S2 * dt * dt)).abs() < 1e-15);
    assert!((x1[11] - (0.1 - GRAVITY_M_S2 * dt)).abs() < 1e-15);
    assert!((x1[3] - (1.0 + 0.5 * dt)).abs() < 1e-15);
    // Four equal vertical forces summing to m g: exact hover in v, and no net torque for a
    // symmetric footprint.
    let sym = [
        [0.2, -0.1, -0.25],
        [0.2, 0.1, -0.25],
        [-0.2, -0.1, -0.25],
        [-0.2, 0.1, -0.25],
    ];
    discretise(&b, 0.0, &sym, dt, &mut st);
    let fz = b.mass_kg * GRAVITY_M_S2 / 4.0;
    let mut u = [0.0; 12];
    for f in 0..4 {
        u[3 * f + 2] = fz;
    }
    for i in 0..NX {
        let dx = st.c[i] + (0..NX).map(|j| st.b[i][j] * u[j]).sum::<f64>();
        assert!(dx.abs() < 1e-14, "row {i}: {dx}");
    }
}

#[test]
fn angular_input_block_is_inverse_inertia_times_r_cross_f() {
    // Independent check of B: omega_dot = I_w^-1 (r x f) with I_w = Rz I Rz^T.
    let b = body();
    let yaw = 0.9f64;
    let r = feet();
    let (_, bc) = continuous(&b, yaw, &r);
    let f = [3.0, -2.0, 40.0];
    let rf = [
        r[1][1] * f[2] - r[1][2] * f[1],
        r[1][2] * f[0] - r[1][0] * f[2],
        r[1][0] * f[1] - r[1][1] * f[0],
    ];
    // To body frame, divide by principal inertia, back to world.
    let (s, c) = yaw.sin_cos();
    let tb = [c * rf[0] + s * rf[1], -s * rf[0] + c * rf[1], rf[2]];
    let ab = [tb[0] / 0.0764, tb[1] / 0.1784, tb[2] / 0.1976];
    let aw = [c * ab[0] - s * ab[1], s * ab[0] + c * ab[1], ab[2]];
    for i in 0..3 {
        let got: f64 = (0..3).map(|j| bc[6 + i][3 + j] * f[j]).sum();
        assert!(
            (got - aw[i]).abs() < 1e-12 * aw[i].abs().max(1.0),
            "{got} vs {}",
            aw[i]
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn closed_form_equals_general_expm(
        yaw in -3.2f64..3.2,
        dt in 0.005f64..0.08,
        dr in proptest::array::uniform3(-0.05f64..0.05),
    ) {
        let b = body();
        let mut r = feet();
        for f in &mut r { for i in 0..3 { f[i] += dr[i]; } }
        let mut st = Stage::default();
        discretise(&b, yaw, &r, dt, &mut st);
        let ex = discretise_expm(&b, yaw, &r, dt);
        prop_assert!(max_diff(&st, &ex) < 1e-13, "diff {}", max_diff(&st, &ex));
        // Nothing outside the fixed sparsity pattern used for update-in-place.
        for j in 0..NX {
            for i in 0..NX {
                if !A_PATTERN[j].contains(&i) && i != j {
                    prop_assert!(st.a[i][j] == 0.0 && ex.a[i][j].abs() < 1e-15);
                }
            }
        }
        for col in 0..12 {
            let pat = b_pattern(col % 3);
            for i in 0..NX {
                if !pat.contains(&i) {
                    prop_assert!(st.b[i][col] == 0.0 && ex.b[i][col].abs() < 1e-15);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// The head forces enter the dynamics rows of x_{m+1} through a_m gamma_m; those rows must
    /// stay inside `b_pattern`, or the fixed sparsity pattern (update in place) would be wrong.
    #[test]
    fn head_coupling_stays_inside_the_force_pattern(
        yaws in proptest::array::uniform5(-3.2f64..3.2),
        masks in proptest::array::uniform5(1u8..16),
        m in 1usize..=4,
    ) {
        let b = body();
        let r = feet();
        let mut inp = MpcProblemInput::standing(5, 0.03, 0.4, [0.0; 12]);
        for k in 0..5 {
            for leg in 0..4 {
                inp.contact[k][leg] = (masks[k] >> leg) & 1;
            }
        }
        let l = Layout::of(&inp);
        let mut stages = [Stage::default(); 5];
        for (st, &yaw) in stages.iter_mut().zip(&yaws) {
            discretise(&b, yaw, &r, 0.03, st);
        }
        let mut head = Head::default();
        let cost = CostLimits::from_params(&MpcParams::cyberdog2_defaults());
        head.build(m, &l, &stages, &inp, &cost);
        prop_assert_eq!(head.steps, m);
        prop_assert_eq!(head.cond.cols, l.force_offset[m]);
        for c in 0..head.cond.cols {
            let pat = b_pattern(c % 3);
            for i in 0..NX {
                if !pat.contains(&i) {
                    prop_assert!(head.coupling[i][c].abs() < 1e-15, "row {} col {}", i, c);
                }
            }
        }
    }
}
