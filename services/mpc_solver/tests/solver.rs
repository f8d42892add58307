//! Solver behaviour: hand-sized QPs with known answers, input rejection, status mapping, cache.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use mpc_solver::model::{GRAVITY_M_S2, RigidBody, Stage, discretise};
use mpc_solver::{
    Formulation, MpcInputError, MpcOutput, MpcParams, MpcProblemInput, MpcSolver, MpcStatus,
    ReferenceSolver,
};

const M: f64 = 8.3644;

/// One step, one foot under the CoM, only v_x / v_z weighted.
fn one_foot_problem(wx: f64, wz: f64, vx_ref: f64, f_max: f64) -> (MpcParams, MpcProblemInput) {
    let mut p = MpcParams::cyberdog2_defaults();
    p.weights = [0.0; 12];
    p.weights[9] = wx;
    p.weights[11] = wz;
    p.f_max_n = f_max;
    p.tol_gap_abs = 1e-9;
    p.tol_feas = 1e-9;
    let mut inp = MpcProblemInput::standing(1, 0.03, 0.4, [0.0; 12]);
    inp.x_ref[0] = [0.0; 12];
    inp.x_ref[0][9] = vx_ref;
    inp.contact[0] = [1, 0, 0, 0];
    inp.r_foot_world_m[0] = [0.0, 0.0, -0.25];
    (p, inp)
}

fn all_solvers(p: &MpcParams, inp: &MpcProblemInput) -> Vec<(String, MpcStatus, MpcOutput)> {
    let mut res = Vec::new();
    for form in [Formulation::Sparse, Formulation::Condensed] {
        let mut pp = p.clone();
        pp.formulation = form;
        let mut s = MpcSolver::new(pp).unwrap();
        let mut out = MpcOutput::default();
        let st = s.solve(inp, &mut out);
        res.push((format!("{form:?}"), st, out));
    }
    let mut r = ReferenceSolver::new(p.clone()).unwrap();
    let mut out = MpcOutput::default();
    let st = r.solve(inp, &mut out);
    res.push(("quadprog".into(), st, out));
    res
}

#[test]
fn unconstrained_vertical_force_has_closed_form() {
    let (p, inp) = one_foot_problem(0.0, 1.0, 0.0, 150.0);
    // min w (a fz - g dt)^2 + alpha fz^2, a = dt/m.
    let (dt, a, al) = (0.03, 0.03 / M, p.alpha_force);
    let fz = a * GRAVITY_M_S2 * dt / (a * a + al);
    for (name, st, out) in all_solvers(&p, &inp) {
        assert_eq!(st, MpcStatus::Solved, "{name}");
        let f = out.forces_world_n[0][0];
        assert!((f[2] - fz).abs() < 1e-3, "{name}: {} vs {fz}", f[2]);
        assert!(f[0].abs() < 1e-4 && f[1].abs() < 1e-4, "{name}: {f:?}");
        assert!((out.predicted_x[0][11] - (a * fz - GRAVITY_M_S2 * dt)).abs() < 1e-6);
    }
}

#[test]
fn normal_force_bound_and_friction_are_active_when_expected() {
    // f_max below the unconstrained optimum: fz = f_max.
    let (p, inp) = one_foot_problem(0.0, 1.0, 0.0, 10.0);
    for (name, st, out) in all_solvers(&p, &inp) {
        assert_eq!(st, MpcStatus::Solved, "{name}");
        assert!((out.forces_world_n[0][0][2] - 10.0).abs() < 1e-3, "{name}");
    }
    // A large forward speed demand saturates the pyramid: fx = mu fz, with
    // fz = (wz a g dt + wx a mu v) / (wz a^2 + wx a^2 mu^2 + alpha (1 + mu^2)).
    let (p, inp) = one_foot_problem(1.0, 1.0, 2.0, 150.0);
    let (dt, a, al, mu) = (0.03, 0.03 / M, p.alpha_force, 0.4);
    let fz =
        (a * GRAVITY_M_S2 * dt + a * mu * 2.0) / (a * a + a * a * mu * mu + al * (1.0 + mu * mu));
    for (name, st, out) in all_solvers(&p, &inp) {
        assert_eq!(st, MpcStatus::Solved, "{name}");
        let f = out.forces_world_n[0][0];
        assert!((f[2] - fz).abs() < 1e-3, "{name}: fz {} vs {fz}", f[2]);
        assert!(
            (f[0] - mu * fz).abs() < 1e-3,
            "{name}: fx {} vs {}",
            f[0],
            mu * fz
        );
    }
}

#[test]
fn steady_stand_carries_the_weight() {
    // Closed loop on the exact discrete model: the first-step forces of one open-loop plan are
    // front-loaded (no terminal weight), but in steady state they must carry m g exactly.
    let p = MpcParams::cyberdog2_defaults();
    let body = RigidBody::new(p.mass_kg, p.inertia_body_kg_m2);
    let mut s = MpcSolver::new(p).unwrap();
    let mut x = [0.0; 12];
    x[5] = 0.25;
    let mut reference = x;
    reference[5] = 0.25;
    let mut out = MpcOutput::default();
    let mut plant = Stage::default();
    for _ in 0..150 {
        let mut inp = MpcProblemInput::standing(10, 0.03, 0.4, x);
        inp.x_ref = [reference; 16];
        assert_eq!(s.solve(&inp, &mut out), MpcStatus::Solved);
        discretise(&body, x[2], &inp.r_foot_world_m, 0.03, &mut plant);
        let u: Vec<f64> = out.forces_world_n[0].iter().flatten().copied().collect();
        let mut next = [0.0; 12];
        for (r, n) in next.iter_mut().enumerate() {
            *n = plant.c[r]
                + (0..12)
                    .map(|j| plant.a[r][j] * x[j] + plant.b[r][j] * u[j])
                    .sum::<f64>();
        }
        x = next;
    }
    let sum_fz: f64 = out.forces_world_n[0].iter().map(|f| f[2]).sum();
    assert!(
        (sum_fz / (M * GRAVITY_M_S2) - 1.0).abs() < 0.005,
        "sum fz {sum_fz}"
    );
    // Symmetric footprint, symmetric answer; the body settles near the reference height.
    for f in &out.forces_world_n[0] {
        assert!((f[2] - sum_fz / 4.0).abs() < 0.5, "{f:?}");
        assert!(f[0].abs() < 0.1 && f[1].abs() < 0.1, "{f:?}");
    }
    assert!((x[5] - 0.25).abs() < 0.02, "z {}", x[5]);
    assert!(x[9..12].iter().all(|v| v.abs() < 1e-3), "{x:?}");
}

#[test]
fn bad_inputs_are_rejected_without_a_solve() {
    let mut s = MpcSolver::new(MpcParams::cyberdog2_defaults()).unwrap();
    let mut x0 = [0.0; 12];
    x0[5] = 0.25;
    let good = MpcProblemInput::standing(10, 0.03, 0.4, x0);
    type Mutation = Box<dyn Fn(&mut MpcProblemInput)>;
    let cases: Vec<(Mutation, MpcInputError)> = vec![
        (
            Box::new(|i| i.horizon = 0),
            MpcInputError::HorizonOutOfRange { horizon: 0 },
        ),
        (
            Box::new(|i| i.horizon = 17),
            MpcInputError::HorizonOutOfRange { horizon: 17 },
        ),
        (Box::new(|i| i.dt_s = 0.0), MpcInputError::DtNotPositive),
        (Box::new(|i| i.dt_s = -0.03), MpcInputError::DtNotPositive),
        (Box::new(|i| i.mu = 0.0), MpcInputError::MuNotPositive),
        (
            Box::new(|i| i.mu = f64::NAN),
            MpcInputError::NonFinite { field: "mu" },
        ),
        (
            Box::new(|i| i.x0[4] = f64::INFINITY),
            MpcInputError::NonFinite { field: "x0" },
        ),
        (
            Box::new(|i| i.x_ref[9][0] = f64::NAN),
            MpcInputError::NonFinite { field: "x_ref" },
        ),
        (
            Box::new(|i| i.r_foot_world_m[2][1] = f64::NAN),
            MpcInputError::NonFinite {
                field: "r_foot_world_m",
            },
        ),
        (
            Box::new(|i| i.contact[0] = [0; 4]),
            MpcInputError::NoStanceInFirstStep,
        ),
        (
            Box::new(|i| i.contact[3][2] = 2),
            MpcInputError::BadContactFlag {
                step: 3,
                leg: 2,
                value: 2,
            },
        ),
    ];
    for (mutate, want) in cases {
        let mut inp = good.clone();
        mutate(&mut inp);
        let mut out = MpcOutput::default();
        let st = s.solve(&inp, &mut out);
        assert_eq!(st, MpcStatus::RejectedInput(want));
        assert_eq!(st.code(), 16 + want.code());
        assert_eq!(out.iterations, 0);
    }
    // Garbage beyond the horizon is ignored, and an all-swing later step is a valid flight phase.
    let mut inp = good.clone();
    inp.horizon = 5;
    inp.x_ref[8][0] = f64::NAN;
    inp.contact[9] = [7; 4];
    inp.contact[3] = [0; 4];
    let mut out = MpcOutput::default();
    assert_eq!(s.solve(&inp, &mut out), MpcStatus::Solved);
    assert_eq!(s.counters().cache_misses, 1);
}

#[test]
fn iteration_cap_is_a_status_with_zeroed_forces() {
    let mut p = MpcParams::cyberdog2_defaults();
    p.max_iterations = 1;
    let mut s = MpcSolver::new(p).unwrap();
    let mut x0 = [0.0; 12];
    x0[5] = 0.25;
    let inp = MpcProblemInput::standing(10, 0.03, 0.4, x0);
    let mut out = MpcOutput::default();
    let st = s.solve(&inp, &mut out);
    assert_eq!(st, MpcStatus::MaxIterations);
    assert_eq!(st.code(), 2);
    assert!(
        out.forces_world_n
            .iter()
            .flatten()
            .flatten()
            .all(|&v| v == 0.0)
    );
}

#[test]
fn update_in_place_matches_a_fresh_solver() {
    let mut x0 = [0.0; 12];
    x0[5] = 0.25;
    let a = MpcProblemInput::standing(10, 0.03, 0.4, x0);
    let mut b = a.clone();
    b.x0 = [
        0.05, -0.03, 0.3, 0.1, 0.0, 0.22, 0.4, -0.2, 0.1, 0.3, -0.1, -0.2,
    ];
    for (k, r) in b.x_ref.iter_mut().enumerate() {
        r[3] = 0.1 + 0.015 * k as f64;
        r[9] = 0.5;
        r[2] = 0.3;
    }
    b.mu = 0.6;
    for form in [Formulation::Sparse, Formulation::Condensed] {
        let mut p = MpcParams::cyberdog2_defaults();
        p.formulation = form;
        let mut warm = MpcSolver::new(p.clone()).unwrap();
        let mut fresh = MpcSolver::new(p).unwrap();
        let (mut o1, mut o2) = (MpcOutput::default(), MpcOutput::default());
        assert_eq!(warm.solve(&a, &mut o1), MpcStatus::Solved);
        assert_eq!(warm.solve(&b, &mut o1), MpcStatus::Solved);
        assert_eq!(warm.counters().cache_hits, 1);
        assert_eq!(fresh.solve(&b, &mut o2), MpcStatus::Solved);
        assert_forces_within(&o1, &o2, 0.2, &format!("{form:?}"));
    }
}

/// Every planned force of `a` and `b` within `tol_n`.
fn assert_forces_within(a: &MpcOutput, b: &MpcOutput, tol_n: f64, what: &str) {
    let fa = a.forces_world_n.iter().flatten().flatten();
    for (x, y) in fa.zip(b.forces_world_n.iter().flatten().flatten()) {
        assert!((x - y).abs() < tol_n, "{what}: {x} vs {y}");
    }
}

#[test]
fn shipped_config_is_the_cyberdog2_default_and_schema_is_strict() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/mpc.toml");
    let p = MpcParams::load(&path).unwrap();
    assert_eq!(p, MpcParams::cyberdog2_defaults());
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(MpcParams::from_toml_str(&format!("{text}\nextra = 1\n")).is_err());
    let bad = text.replace("alpha_force = 4e-5", "alpha_force = 0.0");
    let err = MpcParams::from_toml_str(&bad).unwrap_err().to_string();
    assert!(err.contains("alpha_force"), "{err}");
    let bad = text.replace("force_scale_n = 30.0", "force_scale_n = 0.0");
    let err = MpcParams::from_toml_str(&bad).unwrap_err().to_string();
    assert!(err.contains("force_scale_n"), "{err}");
    let missing = text.replace("f_max_n = 150.0\n", "");
    assert!(MpcParams::from_toml_str(&missing).is_err());
}

#[test]
fn windows_with_equal_stance_counts_share_a_solver_and_match_a_fresh_one() {
    // Trot pair A (FR+HL) then pair B (FL+HR), alternating: same stance count per step, so the
    // second request must be an update of the first request's solver, with the answer of a
    // freshly built solver (the legs differ only in values).
    let mut x0 = [0.0; 12];
    x0[5] = 0.25;
    x0[9] = 0.4;
    let mut a = MpcProblemInput::standing(10, 0.03, 0.4, x0);
    for (k, r) in a.x_ref.iter_mut().enumerate() {
        r[3] = 0.012 * (k + 1) as f64;
        r[9] = 0.4;
    }
    for (k, c) in a.contact.iter_mut().enumerate().take(10) {
        *c = if (k / 5) % 2 == 0 {
            [1, 0, 0, 1]
        } else {
            [0, 1, 1, 0]
        };
    }
    let mut b = a.clone();
    for (k, c) in b.contact.iter_mut().enumerate().take(10) {
        *c = if (k / 5) % 2 == 0 {
            [0, 1, 1, 0]
        } else {
            [1, 0, 0, 1]
        };
    }
    b.x0[0] = 0.02;
    let mut warm = MpcSolver::new(MpcParams::cyberdog2_defaults()).unwrap();
    let mut fresh = MpcSolver::new(MpcParams::cyberdog2_defaults()).unwrap();
    let (mut o1, mut o2) = (MpcOutput::default(), MpcOutput::default());
    assert_eq!(warm.solve(&a, &mut o1), MpcStatus::Solved);
    assert_eq!(warm.solve(&b, &mut o1), MpcStatus::Solved);
    assert_eq!(warm.counters().cache_hits, 1);
    assert_eq!(warm.counters().cache_misses, 1);
    assert_eq!(fresh.solve(&b, &mut o2), MpcStatus::Solved);
    // Swing legs of b's first step carry no force in either answer.
    for leg in [0, 3] {
        assert_eq!(o1.forces_world_n[0][leg], [0.0; 3]);
    }
    let fz: f64 = o1.forces_world_n[0].iter().map(|f| f[2]).sum();
    assert!(fz > 40.0, "stance legs carry the body: {fz} N");
    assert_forces_within(&o1, &o2, 0.2, "other leg pair");
}

/// A trot at 0.25 m towards 0.5 m/s after a push (pitch rate, roll rate), with a four-foot
/// step every fourth step (transition windows) and the pairs alternating in between.
fn pushed_trot(horizon: usize) -> MpcProblemInput {
    let mut x0 = [0.0; 12];
    x0[5] = 0.24;
    x0[6] = 0.2;
    x0[7] = -0.3;
    x0[9] = 0.3;
    let mut inp = MpcProblemInput::standing(horizon, 0.03, 0.4, x0);
    for (k, r) in inp.x_ref.iter_mut().enumerate().take(horizon) {
        r[3] = 0.015 * (k + 1) as f64;
        r[5] = 0.25;
        r[9] = 0.5;
    }
    for (k, c) in inp.contact.iter_mut().enumerate().take(horizon) {
        *c = match k % 4 {
            0 => [1, 1, 1, 1],
            1 | 2 => [1, 0, 0, 1],
            _ => [0, 1, 1, 0],
        };
    }
    inp
}

#[test]
fn qp_scaling_changes_iterations_not_the_answer() {
    // The same trot request with unit scaling and with the shipped scaling, solved to tight
    // tolerances: same forces and same predicted trajectory (force_n is undone on the way out).
    let inp = pushed_trot(10);
    for form in [Formulation::Sparse, Formulation::Condensed] {
        let mut shipped = MpcParams::cyberdog2_defaults();
        shipped.formulation = form;
        shipped.tol_gap_abs = 1e-9;
        shipped.tol_feas = 1e-9;
        assert!(shipped.force_scale_n != 1.0 && shipped.friction_row_scale != 1.0);
        let mut unit = shipped.clone();
        unit.force_scale_n = 1.0;
        unit.friction_row_scale = 1.0;
        let (mut a, mut b) = (MpcOutput::default(), MpcOutput::default());
        assert_eq!(
            MpcSolver::new(shipped).unwrap().solve(&inp, &mut a),
            MpcStatus::Solved
        );
        assert_eq!(
            MpcSolver::new(unit).unwrap().solve(&inp, &mut b),
            MpcStatus::Solved
        );
        assert_forces_within(&a, &b, 1e-2, &format!("{form:?}"));
        // In newtons, not in force units (30 N): the push recovery asks 0.5-2 m g, not 1/30.
        let fz: f64 = a.forces_world_n[0].iter().map(|f| f[2]).sum();
        let ratio = fz / (M * GRAVITY_M_S2);
        assert!((0.5..2.0).contains(&ratio), "{form:?}: sum fz {fz}");
        for (pa, pb) in a.predicted_x.iter().zip(&b.predicted_x).take(10) {
            for (x, y) in pa.iter().zip(pb) {
                assert!((x - y).abs() < 1e-4, "{form:?}: predicted {x} vs {y}");
            }
        }
    }
}

#[test]
fn condensing_the_head_changes_the_kkt_not_the_answer() {
    // A trot request with a push, solved with 0..=4 leading steps condensed, at horizons 10, 3
    // and 2 (at 2, m >= horizon condenses every state: no dynamics rows at all).
    for horizon in [10, 3, 2] {
        let inp = pushed_trot(horizon);
        let mut outs = Vec::new();
        for m in 0..=4 {
            // Tight tolerances: the comparison tests the substitution, not clarabel's stopping.
            let mut p = MpcParams::cyberdog2_defaults();
            p.condensed_head_steps = m;
            p.tol_gap_abs = 1e-9;
            p.tol_feas = 1e-9;
            let mut out = MpcOutput::default();
            assert_eq!(
                MpcSolver::new(p).unwrap().solve(&inp, &mut out),
                MpcStatus::Solved
            );
            outs.push(out);
        }
        for (m, o) in outs.iter().enumerate().skip(1) {
            let what = format!("horizon {horizon}, head {m}");
            assert_forces_within(&outs[0], o, 1e-3, &what);
            for k in 0..horizon {
                for i in 0..12 {
                    let (a, b) = (outs[0].predicted_x[k][i], o.predicted_x[k][i]);
                    assert!((a - b).abs() < 1e-5, "{what}: x[{k}][{i}] {a} vs {b}");
                }
            }
        }
    }
}
