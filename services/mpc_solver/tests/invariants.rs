//! Property tests: friction cone, normal-force bounds and swing feet over random requests;
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
//! agreement with the independent quadprog solution; closed-loop trot physics.

use mpc_solver::TrotScenario;
use mpc_solver::{
    BLOCK_SOLVES, BenchConfig, Formulation, MAX_HORIZON, MpcOutput, MpcParams, MpcProblemInput,
    MpcSolver, ReferenceSolver, run_benchmark,
};
use proptest::prelude::*;

prop_compose! {
    fn request()(
        horizon in 1usize..=MAX_HORIZON,
        dt in 0.01f64..0.05,
        mu in 0.2f64..1.0,
        dx in proptest::array::uniform12(-0.3f64..0.3),
        yaw in -3.0f64..3.0,
        vx_ref in -1.0f64..1.0,
        z_ref in 0.18f64..0.3,
        masks in proptest::array::uniform16(0u8..16),
        first in 1u8..16,
        dr in proptest::array::uniform4(-0.05f64..0.05),
    ) -> MpcProblemInput {
        let mut x0 = [0.0; 12];
        x0[5] = 0.25;
        for i in 0..12 { x0[i] += dx[i]; }
        x0[2] = yaw;
        let mut inp = MpcProblemInput::standing(horizon, dt, mu, x0);
        for k in 0..MAX_HORIZON {
            let m = if k == 0 { first } else { masks[k] };
            for leg in 0..4 { inp.contact[k][leg] = (m >> leg) & 1; }
            let r = &mut inp.x_ref[k];
            *r = [0.0; 12];
            r[2] = yaw;
            r[3] = x0[3] + vx_ref * dt * (k + 1) as f64;
            r[5] = z_ref;
            r[9] = vx_ref;
        }
        for (leg, r) in inp.r_foot_world_m.iter_mut().enumerate() {
            r[0] += dr[leg];
            r[1] -= dr[(leg + 1) % 4];
        }
        inp
    }
}

fn check_invariants(inp: &MpcProblemInput, out: &MpcOutput, f_max: f64) -> Result<(), String> {
    const TOL_N: f64 = 1e-2;
    for k in 0..2.min(inp.horizon) {
        for leg in 0..4 {
            let f = out.forces_world_n[k][leg];
            if inp.contact[k][leg] == 0 {
                if f != [0.0; 3] {
                    return Err(format!("swing foot {leg} step {k} has force {f:?}"));
                }
                continue;
            }
            if f[0].abs() > inp.mu * f[2] + TOL_N || f[1].abs() > inp.mu * f[2] + TOL_N {
                return Err(format!(
                    "step {k} leg {leg} outside pyramid: {f:?} mu {}",
                    inp.mu
                ));
            }
            if f[2] < -TOL_N || f[2] > f_max + TOL_N {
                return Err(format!("step {k} leg {leg} fz out of [0, f_max]: {f:?}"));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    #[test]
    fn forces_respect_cone_bounds_and_swing(inp in request(), condensed in any::<bool>()) {
        let mut p = MpcParams::cyberdog2_defaults();
        p.formulation = if condensed { Formulation::Condensed } else { Formulation::Sparse };
        let f_max = p.f_max_n;
        let mut s = MpcSolver::new(p).unwrap();
        let mut out = MpcOutput::default();
        let st = s.solve(&inp, &mut out);
        prop_assert!(st.is_usable(), "status {st:?}");
        prop_assert_eq!(out.tick, inp.tick);
        if let Err(e) = check_invariants(&inp, &out, f_max) {
            prop_assert!(false, "{}", e);
        }
    }

    #[test]
    fn clarabel_agrees_with_quadprog(inp in request()) {
        let p = MpcParams::cyberdog2_defaults();
        let mut s = MpcSolver::new(p.clone()).unwrap();
        let mut r = ReferenceSolver::new(p).unwrap();
        let (mut oc, mut or) = (MpcOutput::default(), MpcOutput::default());
        prop_assert!(s.solve(&inp, &mut oc).is_usable());
        prop_assert!(r.solve(&inp, &mut or).is_usable());
        for k in 0..2.min(inp.horizon) {
            for leg in 0..4 {
                for c in 0..3 {
                    let (a, b) = (oc.forces_world_n[k][leg][c], or.forces_world_n[k][leg][c]);
                    prop_assert!((a - b).abs() < 1.0, "step {} leg {} comp {}: {} vs {}", k, leg, c, a, b);
                }
            }
        }
        for k in 0..inp.horizon {
            for i in 0..12 {
                // Force differences below 1 N move omega by up to ~0.05 rad/s per step.
                let tol = if (6..9).contains(&i) { 0.2 } else { 2e-2 };
                let (a, b) = (oc.predicted_x[k][i], or.predicted_x[k][i]);
                prop_assert!((a - b).abs() < tol, "x[{}][{}]: {} vs {}", k, i, a, b);
            }
        }
    }
}

#[test]
fn closed_loop_trot_carries_weight_and_matches_reference() {
    // 700 solves: two blocks (500 + 200); 150: one short block.
    for (horizon, solves) in [(10, 700), (16, 150)] {
        let rep = run_benchmark(&BenchConfig::new(horizon, solves));
        assert!(rep.error.is_none(), "{:?}", rep.error);
        assert_eq!(rep.clarabel.failures, 0, "{rep:?}");
        assert_eq!(rep.reference.failures, 0, "{rep:?}");
        assert!(rep.max_force_diff_n < 1.0, "{rep:?}");
        assert!((rep.mean_sum_fz_over_mg - 1.0).abs() < 0.03, "{rep:?}");
        assert!(rep.max_friction_violation_n < 1e-2, "{rep:?}");
        // The stance-pattern cache serves most solves by update-in-place.
        assert!(rep.cache_hits > rep.cache_misses, "{rep:?}");
        // The steady-state and build statistics split the same solves.
        assert_eq!(
            rep.clarabel_builds.solves as u64, rep.cache_misses,
            "{rep:?}"
        );
        assert_eq!(rep.clarabel_steady.solves as u64, rep.cache_hits, "{rep:?}");
        assert_eq!(
            rep.clarabel_steady.solves + rep.clarabel_builds.solves,
            solves
        );
        assert!(rep.clarabel_steady.max_us <= rep.clarabel.max_us);
        // Blocks cover the run in order; the quiet-host subset is the updates in place of
        // whole blocks, at least of the fastest one.
        let sizes: Vec<usize> = rep.blocks.iter().map(|b| b.solves).collect();
        assert_eq!(sizes.len(), solves.div_ceil(BLOCK_SOLVES), "{sizes:?}");
        assert_eq!(sizes.iter().sum::<usize>(), solves);
        assert!(sizes[..sizes.len() - 1].iter().all(|&n| n == BLOCK_SOLVES));
        let quiet = rep.clarabel_quiet_host.solves;
        let fewest = *sizes.iter().min().unwrap() as u64 - rep.cache_misses;
        assert!(
            quiet <= rep.clarabel_steady.solves && quiet as u64 >= fewest,
            "{quiet}"
        );
        assert!(
            rep.blocks
                .iter()
                .all(|b| b.reference_p50_us > 0.0 && b.clarabel_p50_us > 0.0)
        );
        assert!(rep.summary().contains("quiet-host blocks"));
    }
}

#[test]
fn scenario_switches_gait_and_keeps_a_stance_foot() {
    let scenario = TrotScenario::new(&MpcParams::cyberdog2_defaults(), 10, 0.03, 1);
    let (mut stand, mut trot) = (0, 0);
    for i in 0..480 {
        let inp = scenario.request(i);
        assert!(inp.validate().is_ok());
        if inp.contact[0] == [1; 4] {
            stand += 1
        } else {
            trot += 1
        }
    }
    assert!(stand > 80 && trot > 300, "{stand} {trot}");
}
