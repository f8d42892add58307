use super::*;
use crate::params::PlannerParams;

fn params() -> StairsParams {
    PlannerParams::load(&PlannerParams::default_config_path())
        .unwrap()
        .stairs
}

const NO_CAP: f64 = f64::INFINITY;
const STILL: Vector3<f64> = Vector3::new(0.0, 0.0, 0.0);

/// A 0.24 s stair swing with the shipped parameters (0.05 m ordinary step height).
fn plan(
    s: &StairsState,
    p: &StairsParams,
    family: GaitFamily,
    leg: Leg,
    lift: Vector3<f64>,
    land: Vector3<f64>,
    cap_z_m: f64,
) -> SwingShape {
    let ordinary = SwingTrajectory {
        start_world_m: lift,
        landing_world_m: land,
        height_m: 0.05,
        depth_m: 0.0,
        descent_fraction: 0.4,
        duration_s: 0.24,
    };
    s.plan_swing(p, family, leg, &ordinary, cap_z_m)
}

fn landed(s: &mut StairsState, p: &StairsParams, feet: [[f64; 3]; 4], leg: Leg) {
    s.on_landing(p, leg, Vector3::from(feet[leg.index()]), [1.0, 0.0], 0.019);
}

#[test]
fn the_up_swing_clears_the_expected_rise_and_a_hind_foot_lands_on_the_tread_found_ahead() {
    let p = params();
    let mut s = StairsState::new();
    let mut feet = [
        [0.2, -0.1, 0.0],
        [0.2, 0.1, 0.0],
        [-0.2, -0.1, 0.0],
        [-0.2, 0.1, 0.0],
    ];
    for l in Leg::ALL {
        landed(&mut s, &p, feet, l);
    }
    // FR lands on a tread 0.12 m up at x = 0.45.
    feet[0] = [0.45, -0.1, 0.12];
    landed(&mut s, &p, feet, Leg::FR);
    assert_eq!(s.decision.family(), GaitFamily::Up);
    // FL, still below: its apex clears the measured rise, and it aims at its own tread.
    let lift = Vector3::new(0.2, 0.1, 0.0);
    let SwingShape::T(t) = plan(
        &s,
        &p,
        GaitFamily::Up,
        Leg::FL,
        lift,
        Vector3::new(0.4, 0.1, 0.0),
        NO_CAP,
    ) else {
        panic!("the up set flies the T swing");
    };
    assert!(
        (t.apex_z_m - (0.12 + p.up.clearance_m)).abs() < 1e-12,
        "{t:?}"
    );
    assert_eq!(t.landing_world_m.z, 0.0);
    // RR about to land where FR found the tread: it plans that height.
    let SwingShape::T(t) = plan(
        &s,
        &p,
        GaitFamily::Up,
        Leg::RR,
        Vector3::new(-0.2, -0.1, 0.0),
        Vector3::new(0.46, -0.1, 0.0),
        NO_CAP,
    ) else {
        panic!()
    };
    assert!((t.landing_world_m.z - 0.12).abs() < 1e-12);
    // It lands where FR stood (0.45), not at its own foothold 1 cm beyond: a proven place.
    assert_eq!(
        [t.landing_world_m.x, t.landing_world_m.y],
        [0.45, -0.1],
        "{t:?}"
    );
    // FL's footfalls are the other side's: RL does not follow them across.
    let SwingShape::T(t) = plan(
        &s,
        &p,
        GaitFamily::Up,
        Leg::RL,
        Vector3::new(-0.2, 0.1, 0.0),
        Vector3::new(0.44, -0.05, 0.0),
        NO_CAP,
    ) else {
        panic!()
    };
    assert_eq!([t.landing_world_m.x, t.landing_world_m.y], [0.44, -0.05]);
    // The apex never comes nearer the hip than the cap.
    let SwingShape::T(t) = plan(
        &s,
        &p,
        GaitFamily::Up,
        Leg::FL,
        lift,
        Vector3::new(0.4, 0.1, 0.0),
        0.1,
    ) else {
        panic!()
    };
    assert_eq!(t.apex_z_m, 0.1);
}

#[test]
fn the_down_swing_moves_across_above_its_tread_then_descends_past_the_expected_one() {
    let p = params();
    let s = StairsState::new();
    let lift = Vector3::new(0.2, -0.1, 0.3);
    let SwingShape::T(t) = plan(
        &s,
        &p,
        GaitFamily::Down,
        Leg::FR,
        lift,
        Vector3::new(0.38, -0.1, 0.3),
        NO_CAP,
    ) else {
        panic!("the down set flies across, then down");
    };
    let end = t.sample(1.0).p_world_m.z;
    assert!((end - (0.3 - p.default_rise_m - p.down.depth_m)).abs() < 1e-12);
    // While the foot moves across it stays above the tread it leaves (no forward motion below
    // it: a foot that stays on its tread meets it moving down, not forward).
    for k in 0..=100 {
        let ph = f64::from(k) / 100.0;
        let a = t.sample(ph);
        if a.v_world_m_s.x.abs() > 1e-9 {
            assert!(a.p_world_m.z >= lift.z - 1e-9, "phase {ph}: {a:?}");
        }
    }
}

fn sample_at(z: f64) -> SwingSample {
    SwingSample {
        p_world_m: Vector3::new(0.30, -0.1, z),
        v_world_m_s: Vector3::zeros(),
        a_world_m_s2: Vector3::zeros(),
    }
}

#[test]
fn a_frontal_force_early_in_the_swing_fires_the_reflex_which_lifts_over_the_riser() {
    let p = params();
    let mut s = StairsState::new();
    let lift = Vector3::new(0.2, -0.1, 0.0);
    let land = Vector3::new(0.4, -0.1, 0.0);
    let foot = Vector3::new(0.27, -0.1, 0.03);
    let plan = SwingShape::Bezier(SwingTrajectory {
        start_world_m: lift,
        landing_world_m: land,
        height_m: 0.05,
        depth_m: 0.0,
        descent_fraction: 0.4,
        duration_s: 0.15,
    });
    // 5 N against the swing: nothing.
    let weak = Some(Vector3::new(-5.0, 0.0, 0.0));
    assert!(!s.check_blocked(
        &p,
        Leg::FR,
        0.3,
        0.15,
        &sample_at(0.04),
        &foot,
        &STILL,
        weak,
        &lift,
        &land,
        NO_CAP
    ));
    // 30 N against it: blocked, once; the rest of the swing rises over the highest rise.
    let hit = Some(Vector3::new(-30.0, 0.0, 5.0));
    assert!(s.check_blocked(
        &p,
        Leg::FR,
        0.3,
        0.15,
        &sample_at(0.04),
        &foot,
        &STILL,
        hit,
        &lift,
        &land,
        NO_CAP
    ));
    assert_eq!(
        s.decision.family(),
        GaitFamily::Up,
        "a riser on flat ground"
    );
    let apex = (0..=100)
        .map(|k| {
            s.sample(Leg::FR, &plan, 0.3 + 0.7 * f64::from(k) / 100.0)
                .p_world_m
                .z
        })
        .fold(f64::MIN, f64::max);
    assert!(
        (apex - (p.max_rise_m + p.up.clearance_m)).abs() < 1e-9,
        "{apex}"
    );
    // It starts a little behind the stopped foot and ends on the planned landing.
    let first = s.sample(Leg::FR, &plan, 0.3).p_world_m;
    assert!((first.x - (foot.x - p.blocked.backoff_m)).abs() < 1e-12);
    assert!((s.sample(Leg::FR, &plan, 1.0).p_world_m - land).norm() < 1e-12);
    // Late in the swing (landing), a frontal force is not a riser.
    let mut late = StairsState::new();
    assert!(!late.check_blocked(
        &p,
        Leg::FR,
        0.7,
        0.15,
        &sample_at(0.0),
        &foot,
        &STILL,
        hit,
        &lift,
        &land,
        NO_CAP
    ));
    // A foot far behind its target along the swing fires when it has stopped (no force
    // estimate needed), not while it still advances.
    let far_ahead = SwingSample {
        p_world_m: foot + Vector3::new(p.blocked.tracking_error_m + 0.01, 0.0, 0.0),
        ..sample_at(0.0)
    };
    let moving = Vector3::new(2.0 * p.blocked.stalled_speed_m_s, 0.0, 0.0);
    let mut lag = StairsState::new();
    assert!(!lag.check_blocked(
        &p,
        Leg::FR,
        0.3,
        0.15,
        &far_ahead,
        &foot,
        &moving,
        None,
        &lift,
        &land,
        NO_CAP
    ));
    assert!(lag.check_blocked(
        &p,
        Leg::FR,
        0.3,
        0.15,
        &far_ahead,
        &foot,
        &STILL,
        None,
        &lift,
        &land,
        NO_CAP
    ));
}

#[test]
fn a_stance_without_contact_waits_the_grace_then_reaches_down_until_it_finds_ground() {
    let p = params();
    let mut s = StairsState::new();
    let foot = Vector3::new(0.3, -0.1, 0.2);
    s.start_reach(&p, Leg::RL, foot, 100);
    let g = u64::from(p.reach.grace_ticks);
    for t in 100..100 + g {
        assert_eq!(s.reach_now(&p, Leg::RL, t, 0.002, false), ReachNow::Waiting);
    }
    let ReachNow::Began(target, v) = s.reach_now(&p, Leg::RL, 100 + g, 0.002, false) else {
        panic!("the reach begins after the grace");
    };
    assert_eq!(target, foot);
    assert!(v.z < 0.0);
    let ReachNow::Reaching(target, _) = s.reach_now(&p, Leg::RL, 110 + g, 0.002, false) else {
        panic!()
    };
    assert!((foot.z - target.z - 10.0 * 0.002 * p.reach.speed_m_s).abs() < 1e-12);
    assert_eq!(
        s.reach_now(&p, Leg::RL, 111 + g, 0.002, true),
        ReachNow::Ended { landed: true }
    );
    assert_eq!(
        s.reach_now(&p, Leg::RL, 112 + g, 0.002, false),
        ReachNow::No
    );
    // Nothing under the foot: the reach ends at its depth limit, not a landing.
    s.start_reach(&p, Leg::RL, foot, 0);
    let limit = (p.reach.max_depth_m / (p.reach.speed_m_s * 0.002)).ceil() as u64 + g + 1;
    assert_eq!(
        s.reach_now(&p, Leg::RL, limit, 0.002, false),
        ReachNow::Ended { landed: false }
    );
}

#[test]
fn a_foot_that_slips_off_a_nose_reaches_down_and_its_new_landing_is_no_step() {
    let mut p = params();
    p.lost_ground.lost_ticks = 3;
    p.lost_ground.drop_m = 0.02;
    let mut s = StairsState::new();
    // Climbing: FR found a tread 0.12 m up, so the decision says up.
    let feet = [
        [0.4, -0.1, 0.0],
        [0.4, 0.1, 0.0],
        [0.0, -0.1, 0.0],
        [0.0, 0.1, 0.0],
    ];
    for leg in Leg::ALL {
        landed(&mut s, &p, feet, leg);
    }
    s.on_landing(
        &p,
        Leg::FR,
        Vector3::new(0.66, -0.1, 0.12),
        [1.0, 0.0],
        0.019,
    );
    assert_eq!(s.decision.family(), GaitFamily::Up);
    // FL lands on the nose, 0.12 m up (a second step up).
    let nose = Vector3::new(0.64, 0.1, 0.12);
    s.on_landing(&p, Leg::FL, nose, [1.0, 0.0], 0.019);
    // It loses contact but stays put: no slip.
    for t in 0..10 {
        assert!(!s.watch_ground(&p, Leg::FL, Some(false), nose, t));
    }
    // ... and slides down: after the lost ticks with the drop it slipped, and reaches at once.
    let slid = Vector3::new(0.62, 0.1, 0.09);
    assert!(s.watch_ground(&p, Leg::FL, Some(false), slid, 10));
    assert!(s.reach_pending(Leg::FL));
    assert!(matches!(
        s.reach_now(&p, Leg::FL, 10, 0.002, false),
        ReachNow::Began(t, _) if t == slid
    ));
    assert!(!s.watch_ground(&p, Leg::FL, Some(false), slid, 11));
    // It lands on the tread below: a 0.12 m "step down" that is no step for the decision,
    // and the nose is no longer a footfall for the hind foot of its side to follow.
    let below = Vector3::new(0.61, 0.1, 0.0);
    assert_eq!(
        s.reach_now(&p, Leg::FL, 30, 0.002, true),
        ReachNow::Ended { landed: true }
    );
    s.on_landing(&p, Leg::FL, below, [1.0, 0.0], 0.019);
    assert_eq!(s.memory.footfall_near(Leg::FL, &nose, 0.01), None);
    assert_eq!(s.memory.latest(Leg::FL).unwrap().p_world_m, below);
    // FR slips the same way: two front "steps down" in a row would reverse the decision.
    let fr_slid = Vector3::new(0.64, -0.1, 0.09);
    for t in 40..42 {
        assert!(!s.watch_ground(&p, Leg::FR, Some(false), fr_slid, t));
    }
    assert!(s.watch_ground(&p, Leg::FR, Some(false), fr_slid, 42));
    s.on_landing(
        &p,
        Leg::FR,
        Vector3::new(0.63, -0.1, 0.0),
        [1.0, 0.0],
        0.019,
    );
    assert_eq!(s.decision.family(), GaitFamily::Up);
    // Their next landings up again are steps up from where they stood.
    s.on_landing(&p, Leg::FL, Vector3::new(0.9, 0.1, 0.12), [1.0, 0.0], 0.019);
    assert_eq!(s.memory.expected_step_m(0.1), 0.12);
    assert_eq!(s.decision.family(), GaitFamily::Up);
    // With lost_ticks = 0 nothing is watched.
    let mut q = p.clone();
    q.lost_ground.lost_ticks = 0;
    let mut s = StairsState::new();
    s.on_landing(&q, Leg::FL, nose, [1.0, 0.0], 0.019);
    for t in 0..20 {
        assert!(!s.watch_ground(&q, Leg::FL, Some(false), slid, t));
    }
}

#[test]
fn shipped_stairs_values_are_valid_and_bad_ones_name_the_field() {
    let p = params();
    assert!(p.validate().is_ok());
    let mut bad = p.clone();
    bad.max_rise_m = bad.default_rise_m / 2.0;
    assert_eq!(bad.validate().unwrap_err().field, "stairs.max_rise_m");
    let mut bad = p.clone();
    bad.up.across_to = bad.up.across_from;
    assert_eq!(bad.validate().unwrap_err().field, "stairs.up.across_from");
    for landing_m in [-0.1, f64::NAN] {
        let mut bad = p.clone();
        bad.landing_set_m = landing_m;
        assert_eq!(bad.validate().unwrap_err().field, "stairs.landing_set_m");
    }
    let mut bad = p;
    bad.blocked.until_phase = 1.0;
    assert_eq!(
        bad.validate().unwrap_err().field,
        "stairs.blocked.until_phase"
    );
}

#[test]
fn bad_edge_and_heading_settings_are_refused_naming_the_key() {
    let mut p = params();
    p.validate().expect("the shipped settings are valid");
    p.edges.min_run_m = 0.5;
    assert_eq!(p.validate().unwrap_err().field, "stairs.edges.min_run_m");
    let mut p = params();
    p.edges.predicted = 9;
    assert_eq!(p.validate().unwrap_err().field, "stairs.edges.predicted");
    let mut p = params();
    p.heading.gain_per_s = -1.0;
    assert_eq!(p.validate().unwrap_err().field, "stairs.heading.gain_per_s");
    let mut p = params();
    p.heading.min_span_m = f64::NAN;
    assert_eq!(p.validate().unwrap_err().field, "stairs.heading.min_span_m");
}
