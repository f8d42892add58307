use nalgebra::Vector3;
use robot::Leg;

use super::*;
use crate::params::PlannerParams;

fn params() -> EdgeParams {
    PlannerParams::load(&PlannerParams::default_config_path())
        .unwrap()
        .stairs
        .edges
}

const RADIUS_M: f64 = 0.019;
const GAP_M: f64 = 0.04;
const TOL_M: f64 = 0.045;

/// Risers at x = 0.30 + k 0.26, 0.12 m each (the ground before the first at z = 0).
fn tread_z(x: f64) -> f64 {
    (((x - 0.30) / 0.26).floor() + 1.0).max(0.0) * 0.12
}

/// A trot's footfalls from x = `x0`, 0.045 m apart on average (left and right feet staggered),
/// each at the height of the tread under it (`z_of`).
fn walk(x0: f64, n: usize, z_of: impl Fn(f64) -> f64) -> FootfallMemory {
    let mut m = FootfallMemory::new();
    let mut x = x0;
    for k in 0..n {
        let leg = Leg::ALL[k % 4];
        let y = if leg.index().is_multiple_of(2) {
            -0.1
        } else {
            0.1
        };
        let xf = x + if k % 2 == 0 { 0.0 } else { 0.023 };
        m.record(leg, Vector3::new(xf, y, z_of(xf)), GAP_M);
        x += 0.045;
    }
    m
}

#[test]
fn edges_going_up_are_found_between_the_treads_the_feet_stood_on() {
    let p = params();
    let m = walk(0.1, 24, tread_z);
    let e = StairEdges::fit(&p, &m, [1.0, 0.0], GAP_M, RADIUS_M);
    let measured: Vec<Edge> = e.edges().filter(|e| e.measured).collect();
    assert!(measured.len() >= 3, "{measured:?}");
    for edge in &measured {
        assert!(edge.upper_ahead);
        let k = ((edge.s_m - 0.30) / 0.26).round();
        let truth = 0.30 + 0.26 * k;
        // Footfalls 0.022-0.068 m apart bound an edge to within half that, plus a foot radius.
        assert!((edge.s_m - truth).abs() < TOL_M, "{edge:?} vs {truth}");
        assert!((edge.z_ahead_m - edge.z_behind_m - 0.12).abs() < 1e-9);
    }
    let run = e.run_m.expect("a run from three edges");
    assert!((run - 0.26).abs() < 0.03, "{run}");
    // The next edge ahead is predicted from the last one measured and the run.
    let last = measured.last().unwrap();
    let next = e.edges().find(|e| !e.measured).expect("a predicted edge");
    assert!((next.s_m - last.s_m - run).abs() < 1e-9);
    let truth = 0.30 + 0.26 * ((next.s_m - 0.30) / 0.26).round();
    assert!((next.s_m - truth).abs() < 0.07, "{next:?}");
    // Heights are known where the feet stood, not beyond.
    assert_eq!(e.level_z_m(0.45), Some(0.12));
    assert_eq!(e.level_z_m(0.70), Some(0.24));
    assert_eq!(e.level_z_m(3.0), None);
}

#[test]
fn going_down_the_upper_tread_is_behind_each_edge() {
    let p = params();
    // The same flight walked the other way: from the top, heading -x.
    let mut m = FootfallMemory::new();
    let mut x = 1.35;
    for k in 0..24 {
        let leg = Leg::ALL[k % 4];
        let xf = x - if k % 2 == 0 { 0.0 } else { 0.023 };
        m.record(leg, Vector3::new(xf, 0.0, tread_z(xf)), GAP_M);
        x -= 0.045;
    }
    let e = StairEdges::fit(&p, &m, [-1.0, 0.0], GAP_M, RADIUS_M);
    let measured: Vec<Edge> = e.edges().filter(|e| e.measured).collect();
    assert!(measured.len() >= 3, "{measured:?}");
    for edge in &measured {
        assert!(!edge.upper_ahead, "{edge:?}");
        // s is along -x.
        let x = -edge.s_m;
        let truth = 0.30 + 0.26 * ((x - 0.30) / 0.26).round();
        assert!((x - truth).abs() < TOL_M, "{edge:?} vs {truth}");
    }
}

#[test]
fn flat_ground_and_a_slope_have_no_edges() {
    let p = params();
    for z_of in [|_: f64| 0.0, |x: f64| x * 15f64.to_radians().tan()] {
        let m = walk(0.0, 24, z_of);
        let e = StairEdges::fit(&p, &m, [1.0, 0.0], GAP_M, RADIUS_M);
        assert_eq!(e.edges().count(), 0, "{:?}", e.edges().collect::<Vec<_>>());
    }
}

#[test]
fn landings_near_a_riser_going_up_move_onto_the_upper_tread() {
    let p = params();
    let e = StairEdges::fit(&p, &walk(0.1, 24, tread_z), [1.0, 0.0], GAP_M, RADIUS_M);
    let edge = e.edges().find(|e| e.measured).expect("an edge");
    // At the riser's foot (0.03 before) and on the nose (0.02 past): to 0.05 past the edge.
    // Heading +x: s is x, and the landing moves along x only.
    for s in [edge.s_m - 0.03, edge.s_m + 0.02] {
        let ([x, y], z) = e.clear_up([s, 0.2], 0.04, 0.05).expect("moved");
        assert!((x - (edge.s_m + 0.05)).abs() < 1e-12 && x > s);
        assert_eq!(y, 0.2);
        assert_eq!(z, edge.z_ahead_m);
    }
    // Mid-tread, or with the band off: where it was.
    assert_eq!(e.clear_up([edge.s_m + 0.12, 0.0], 0.04, 0.05), None);
    assert_eq!(e.clear_up([edge.s_m - 0.01, 0.0], 0.0, 0.0), None);
    // Going down nothing moves (the nose is behind the edge there).
    let mut m = FootfallMemory::new();
    let mut x = 1.35;
    for k in 0..24 {
        let xf = x - if k % 2 == 0 { 0.0 } else { 0.023 };
        m.record(Leg::ALL[k % 4], Vector3::new(xf, 0.0, tread_z(xf)), GAP_M);
        x -= 0.045;
    }
    let down = StairEdges::fit(&p, &m, [-1.0, 0.0], GAP_M, RADIUS_M);
    for edge in down.edges() {
        // s along -x is -x.
        assert_eq!(down.clear_up([-(edge.s_m - 0.01), 0.0], 0.04, 0.05), None);
    }
}
