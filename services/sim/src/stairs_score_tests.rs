//! Step crossing and the stairs verdict on synthetic truth with known answers.
use super::*;
use crate::Terrain;

/// 3 steps of 0.1 m / 0.3 m from x = 0.8, then a 1 m landing and 3 down (edges 2.7, 3.0, 3.3).
fn flight(down: bool) -> StairsScore {
    let t = Terrain::Stairs {
        start_x_m: 0.8,
        rise_m: 0.1,
        run_m: 0.3,
        steps: 3,
        width_m: 1.5,
        landing_m: 1.0,
        down,
        rise_jitter_m: 0.0,
    };
    StairsScore::new(t.stair_geometry(1).unwrap())
}

/// Truth with the trunk at `trunk_x` and the four feet at the given x, all in contact.
fn at(trunk_x: f64, feet_x: [f64; 4]) -> GroundTruth {
    let mut g = GroundTruth {
        base_pos_world_m: [trunk_x, 0.0, 0.3],
        foot_contact: [true; 4],
        ..GroundTruth::default()
    };
    for (p, x) in g.foot_pos_world_m.iter_mut().zip(feet_x) {
        *p = [x, 0.0, 0.0];
    }
    g
}

/// Feet around the trunk like a standing robot (front 0.19 m ahead, hind 0.19 m behind).
fn standing(trunk_x: f64) -> GroundTruth {
    let (f, h) = (trunk_x + 0.19, trunk_x - 0.19);
    at(trunk_x, [f, f, h, h])
}

#[test]
fn a_step_counts_once_every_foot_stood_beyond_it() {
    let mut s = flight(false);
    // Front feet on the first tread, hind feet still before it: not crossed yet.
    s.record(1.0, &standing(0.7));
    assert_eq!(s.steps_up(), 0);
    // A hind foot in the air beyond the riser does not count.
    let mut g = standing(1.05);
    g.foot_contact = [true, true, false, false];
    s.record(1.1, &g);
    assert_eq!(s.steps_up(), 0);
    // One hind foot down beyond the riser, the other not yet: still 0.
    let mut g = standing(1.05);
    g.foot_contact = [true, true, true, false];
    s.record(1.2, &g);
    assert_eq!(s.steps_up(), 0);
    s.record(1.3, &standing(1.05));
    assert_eq!(s.steps_up(), 1, "all four feet have stood past x = 0.8");
    // Walking on: the top landing (edge 1.4) and beyond.
    for (k, x) in [1.3, 1.6, 1.8].iter().enumerate() {
        s.record(2.0 + k as f64, &standing(*x));
    }
    assert_eq!(s.steps_up(), 3);
    assert!(s.all_steps_crossed());
    assert_eq!(s.reached_exit_at_s(), Some(4.0), "trunk 1.8 > 1.4 + 0.3");
    // From the first foot past the first riser (t 1.0, trunk 0.7) to the exit (t 4.0, 1.8).
    let v = s.mean_speed_flight_m_s().unwrap();
    assert!((v - 1.1 / 3.0).abs() < 1e-12, "{v}");
}

#[test]
fn going_down_a_foot_on_the_upper_nose_does_not_count() {
    let mut s = flight(true);
    s.record(1.0, &standing(2.0));
    s.record(2.0, &standing(2.6));
    assert_eq!((s.steps_up(), s.steps_down()), (3, 0));
    // All feet 1 cm past the first drop (2.7): on the nose of the landing, not below it.
    s.record(3.0, &at(2.7, [2.71; 4]));
    assert_eq!(s.steps_down(), 0);
    s.record(4.0, &at(2.75, [2.74; 4]));
    assert_eq!(s.steps_down(), 1);
    assert!(!s.all_steps_crossed());
    assert_eq!(s.reached_exit_at_s(), None);
    assert_eq!(s.mean_speed_flight_m_s(), None, "no exit: no flight speed");
    s.record(5.0, &standing(3.7));
    assert_eq!(s.steps_down(), 3);
    assert!(s.all_steps_crossed());
    assert_eq!(s.reached_exit_at_s(), Some(5.0), "3.7 > 3.3 + 0.3");
}

#[test]
fn stuck_at_the_first_riser_crosses_nothing() {
    let mut s = flight(false);
    for k in 0..100 {
        // Front feet against the riser face (centre 2 cm before it), trunk behind.
        s.record(k as f64 * 0.01, &at(0.59, [0.78, 0.78, 0.4, 0.4]));
    }
    assert_eq!(s.steps_up(), 0);
    assert_eq!(s.reached_exit_at_s(), None);
}

fn ok_run() -> TruthVerdictInput {
    TruthVerdictInput {
        all_steps_crossed: true,
        climbed_all_up: true,
        reached_exit: true,
        fell: false,
        trunk_contacts: Some(0),
        max_abs_roll_rad: Some(0.2),
        max_abs_pitch_rad: Some(0.59),
    }
}

#[test]
fn success_needs_every_condition() {
    assert!(truth_success(&ok_run()));
    let fails = [
        TruthVerdictInput {
            all_steps_crossed: false,
            ..ok_run()
        },
        TruthVerdictInput {
            reached_exit: false,
            ..ok_run()
        },
        TruthVerdictInput {
            fell: true,
            ..ok_run()
        },
        TruthVerdictInput {
            trunk_contacts: Some(1),
            ..ok_run()
        },
        TruthVerdictInput {
            trunk_contacts: None,
            ..ok_run()
        },
        TruthVerdictInput {
            max_abs_pitch_rad: Some(0.61),
            ..ok_run()
        },
        TruthVerdictInput {
            max_abs_roll_rad: None,
            ..ok_run()
        },
    ];
    for f in &fails {
        assert!(!truth_success(f), "{f:?}");
    }
}

#[test]
fn a_failure_is_named_by_the_first_rule_it_breaks() {
    use StairsFailure::*;
    let v = |f: fn(&mut TruthVerdictInput)| {
        let mut r = ok_run();
        f(&mut r);
        stairs_failure(&r)
    };
    assert_eq!(stairs_failure(&ok_run()), None);
    assert_eq!(v(|r| r.trunk_contacts = None), Some(NeverStood));
    // A fall before the top: on the climb, whatever else went wrong with it.
    let climb_fall = |r: &mut TruthVerdictInput| {
        r.fell = true;
        r.climbed_all_up = false;
        r.all_steps_crossed = false;
        r.reached_exit = false;
        r.max_abs_pitch_rad = Some(1.4);
        r.trunk_contacts = Some(2);
    };
    assert_eq!(v(climb_fall), Some(FellOnClimb));
    assert_eq!(
        v(|r| {
            r.fell = true;
            r.all_steps_crossed = false;
        }),
        Some(FellAfterClimb)
    );
    assert_eq!(v(|r| r.trunk_contacts = Some(1)), Some(TrunkContact));
    assert_eq!(
        v(|r| {
            r.max_abs_roll_rad = Some(0.61);
            r.reached_exit = false;
        }),
        Some(TiltOverLimit)
    );
    assert_eq!(v(|r| r.reached_exit = false), Some(NotAcross));
    assert_eq!(v(|r| r.all_steps_crossed = false), Some(NotAcross));
}

#[test]
fn the_climb_is_done_once_every_edge_up_is_crossed() {
    let mut s = flight(true);
    assert!(!s.climbed_all_up());
    // Standing on the top landing (edges up at 0.8, 1.1, 1.4).
    s.record(1.0, &standing(1.8));
    assert!(s.climbed_all_up());
    assert!(!s.all_steps_crossed(), "the descent is still ahead");
}

#[test]
fn feet_and_a_trunk_beside_the_flight_count_nothing() {
    let mut s = flight(true);
    // Walking past the flight's side (|y| 0.9 m > 0.75 m): no step, no exit.
    let beside = |trunk_x: f64| {
        let mut g = standing(trunk_x);
        g.base_pos_world_m[1] = 0.9;
        for p in &mut g.foot_pos_world_m {
            p[1] = 0.9;
        }
        g
    };
    for (k, x) in [0.5, 1.5, 2.5, 3.5, 4.5].iter().enumerate() {
        s.record(k as f64, &beside(*x));
    }
    assert_eq!((s.steps_up(), s.steps_down()), (0, 0));
    assert_eq!(s.reached_exit_at_s(), None);
    // The same walk on the flight counts every step and the exit.
    for (k, x) in [0.5, 1.5, 2.5, 3.5, 4.5].iter().enumerate() {
        s.record(10.0 + k as f64, &standing(*x));
    }
    assert_eq!((s.steps_up(), s.steps_down()), (3, 3));
    assert_eq!(s.reached_exit_at_s(), Some(14.0));
}

#[test]
fn every_reason_is_listed_once_in_rule_order() {
    for (i, f) in StairsFailure::ALL.iter().enumerate() {
        assert_eq!(f.rule_index(), i, "{f:?}");
    }
}
