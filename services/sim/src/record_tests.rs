//! The run summary on synthetic ground truth with known answers.
use super::*;

/// A robot over ground at `ground_z_m`, trunk `height_m` above it, `roll_rad` about x.
fn tick(k: u64, ground_z_m: f64, height_m: f64, roll_rad: f64) -> SimTickOutput {
    let mut o = SimTickOutput {
        tick: k,
        sim_time_s: k as f64 * 0.002,
        ..SimTickOutput::default()
    };
    o.truth.base_pos_world_m = [0.0, 0.0, ground_z_m + height_m];
    o.truth.ground_under_trunk_z_m = ground_z_m;
    o.truth.base_quat_wxyz = [(0.5 * roll_rad).cos(), (0.5 * roll_rad).sin(), 0.0, 0.0];
    o
}

fn recorder(metrics_after_s: f64) -> Recorder {
    Recorder::new("test", 1, "lockstep", metrics_after_s, None).unwrap()
}

/// 1 s standing at 0.25 m above a 0.52 m plateau, then `rest` ticks of `then`.
fn stand_then(rec: &mut Recorder, then: impl Fn(u64) -> SimTickOutput, rest: u64) {
    for k in 0..500 {
        rec.record(&tick(k, 0.52, 0.25, 0.0)).unwrap();
    }
    for k in 500..500 + rest {
        rec.record(&then(k)).unwrap();
    }
}

#[test]
fn standing_on_a_plateau_is_standing() {
    let mut rec = recorder(0.5);
    stand_then(&mut rec, |k| tick(k, 0.52, 0.25, 0.0), 100);
    let s = rec.finish().unwrap();
    assert_eq!(
        s.stand_time_s,
        Some(0.0),
        "0.25 m above the plateau, 0.77 m world z"
    );
    assert!(!s.fell);
    assert!((s.final_height_above_ground_m - 0.25).abs() < 1e-12);
    assert!((s.final_height_m - 0.77).abs() < 1e-12);
}

#[test]
fn lying_on_a_plateau_is_a_fall() {
    // 8 cm above the plateau is 0.60 m world z: the old absolute-height rule saw no fall.
    let mut rec = recorder(4.0);
    stand_then(&mut rec, |k| tick(k, 0.52, 0.08, 0.0), 10);
    let s = rec.finish().unwrap();
    assert!(s.fell);
    assert_eq!(s.fell_at_s, Some(1.0));
}

#[test]
fn a_fall_before_the_metrics_window_counts() {
    // Tipped over at 1 s, long before metrics_after_s (4 s).
    let mut rec = recorder(4.0);
    stand_then(&mut rec, |k| tick(k, 0.0, 0.25, 1.3), 10);
    let s = rec.finish().unwrap();
    assert!(s.fell);
    assert!(s.max_abs_roll_rad.unwrap() > 1.29);
}

#[test]
fn trunk_contact_is_a_fall_and_contacts_count_as_events() {
    let mut rec = recorder(4.0);
    stand_then(
        &mut rec,
        |k| {
            let mut o = tick(k, 0.0, 0.25, 0.0);
            // Shin of leg 0 touches for ticks 500..510, then again from 520; the trunk at 530.
            o.truth.shin_contact[0] = (500..510).contains(&k) || k >= 520;
            o.truth.trunk_contact = k >= 530;
            o
        },
        40,
    );
    let s = rec.finish().unwrap();
    assert_eq!(s.shin_contacts, Some(2));
    // Counted until the fall's tick (530) and with it: 10 + 10 + 1 shin ticks, 1 trunk tick.
    assert_eq!(s.shin_contact_ticks, Some(21));
    assert_eq!(s.trunk_contacts, Some(1));
    assert_eq!(s.trunk_contact_ticks, Some(1));
    assert!(s.fell, "the belly on the world");
    assert_eq!(s.fell_at_s, Some(530.0 * 0.002));
}

#[test]
fn tilt_and_contacts_after_the_first_fall_are_not_counted() {
    // Tipped over at 1 s (1.2 rad), then lying on the floor rolled to 2.5 rad with the shins
    // and the trunk on it: the run's figures are those of its walk up to the fall.
    let mut rec = recorder(4.0);
    stand_then(
        &mut rec,
        |k| {
            let mut o = tick(k, 0.0, 0.25, if k < 510 { 1.2 } else { 2.5 });
            o.truth.shin_contact = [k >= 510; 4];
            o.truth.trunk_contact = k >= 520;
            o
        },
        100,
    );
    let s = rec.finish().unwrap();
    assert!(s.fell);
    assert_eq!(s.fell_at_s, Some(1.0));
    assert!(
        (s.max_abs_roll_rad.unwrap() - 1.2).abs() < 1e-9,
        "{:?}",
        s.max_abs_roll_rad
    );
    assert_eq!(s.max_abs_roll_at_s, Some(1.0));
    assert_eq!(s.shin_contacts, Some(0));
    assert_eq!(s.trunk_contacts, Some(0));
    assert_eq!(s.trunk_contact_ticks, Some(0));
}

#[test]
fn lying_before_the_stand_up_is_neither_a_fall_nor_a_contact() {
    let mut rec = recorder(4.0);
    for k in 0..300 {
        let mut o = tick(k, 0.0, 0.07, 0.0);
        o.truth.trunk_contact = true;
        rec.record(&o).unwrap();
    }
    let s = rec.finish().unwrap();
    assert_eq!(s.stand_time_s, None);
    assert!(!s.fell);
    assert_eq!(s.trunk_contacts, None, "no stand-up: no data, not 0");
    assert_eq!(s.max_abs_roll_rad, None);
}

#[test]
fn a_run_shorter_than_the_metrics_window_has_no_walking_figures() {
    let mut rec = recorder(4.0);
    stand_then(&mut rec, |k| tick(k, 0.0, 0.25, 0.0), 10);
    let s = rec.finish().unwrap();
    assert_eq!(s.mean_vx_m_s, None);
    assert_eq!(s.heading_drift_deg, None);
    assert_eq!(s.distance_m, None);
    let j = serde_json::to_value(&s).unwrap();
    assert!(j["mean_vx_m_s"].is_null() && j["distance_m"].is_null());
}

/// A run over two 0.1 m steps from x 0.8 (seed 4): 1 s standing, then walking to x 1.6 over
/// 2 s with the feet 0.19 m around the trunk, the trunk down at 0.05 m on the ticks of `fall`.
fn two_steps(fall: std::ops::Range<u64>) -> RunSummary {
    let terrain = sim::Terrain::Stairs {
        start_x_m: 0.8,
        rise_m: 0.1,
        run_m: 0.3,
        steps: 2,
        width_m: 1.5,
        landing_m: 1.0,
        down: false,
        rise_jitter_m: 0.01,
    };
    let geom = terrain.stair_geometry(4).unwrap();
    let world = WorldReport {
        friction: 0.7,
        ..WorldReport::default()
    };
    let mut rec = recorder(4.0).with_world(world, Some(StairsScore::new(geom)));
    stand_then(
        &mut rec,
        |k| {
            let x = (k - 500) as f64 * 0.0016;
            let height = if fall.contains(&k) { 0.05 } else { 0.25 };
            let mut o = tick(k, 0.0, height, 0.0);
            o.truth.base_pos_world_m[0] = x;
            o.truth.foot_contact = [true; 4];
            for (leg, p) in o.truth.foot_pos_world_m.iter_mut().enumerate() {
                p[0] = if leg < 2 { x + 0.19 } else { x - 0.19 };
            }
            o
        },
        1001,
    );
    rec.finish().unwrap()
}

#[test]
fn a_stairs_run_reports_its_world_and_verdict() {
    let s = two_steps(0..0);
    assert_eq!((s.steps_up, s.steps_down), (Some(2), Some(0)));
    assert_eq!(s.reached_exit, Some(true));
    assert_eq!(s.success_from_truth, Some(true));
    assert_eq!(s.stairs_failure, None);
    let v = s.mean_speed_flight_m_s.unwrap();
    assert!((v - 0.8).abs() < 0.01, "0.0016 m per 2 ms tick: {v}");
    let rises = s.world.rise_up_m.clone().unwrap();
    assert_eq!(rises.len(), 2);
    assert!(rises.iter().all(|r| (r - 0.1).abs() <= 0.01 + 1e-12));
    let j = serde_json::to_value(&s).unwrap();
    assert_eq!(j["world"]["friction"], serde_json::json!(0.7));
    // A flat world has no stairs figures: null, not 0.
    let mut flat = recorder(4.0);
    stand_then(&mut flat, |k| tick(k, 0.0, 0.25, 0.0), 10);
    let j = serde_json::to_value(flat.finish().unwrap()).unwrap();
    assert!(j["steps_up"].is_null() && j["success_from_truth"].is_null());
}

#[test]
fn steps_crossed_after_a_fall_do_not_count() {
    // Down for 0.1 s at x 0.16-0.24 (before the first riser), then up and over both steps.
    let s = two_steps(600..650);
    assert!(s.fell);
    assert_eq!((s.steps_up, s.steps_down), (Some(0), Some(0)));
    assert_eq!(s.reached_exit, Some(false));
    assert_eq!(s.success_from_truth, Some(false));
    // Why, and when: down before the first riser is a fall on the climb, by the height rule.
    assert_eq!(s.stairs_failure, Some(StairsFailure::FellOnClimb));
    assert_eq!(s.fall_cause, Some(FallCause::LowOverGround));
    assert!(
        (s.fell_at_s.unwrap() - 1.2).abs() < 1e-9,
        "{:?}",
        s.fell_at_s
    );
    let j = serde_json::to_value(&s).unwrap();
    assert_eq!(j["stairs_failure"], "fell_on_climb");
    assert_eq!(j["fall_cause"], "low_over_ground");
}

#[test]
fn the_largest_tilt_is_reported_with_its_time_place_and_direction() {
    let mut rec = recorder(4.0);
    // Standing from tick 0 (1 s), then pitched nose-up by 0.3 rad at tick 700 only.
    stand_then(
        &mut rec,
        |k| {
            let mut o = tick(k, 0.0, 0.25, 0.0);
            o.truth.base_pos_world_m[0] = 0.001 * k as f64;
            if k == 700 {
                let h = -0.15_f64; // half of -0.3 rad about y
                o.truth.base_quat_wxyz = [h.cos(), 0.0, h.sin(), 0.0];
            }
            o
        },
        1000,
    );
    let s = rec.finish().unwrap();
    assert!((s.max_abs_pitch_rad.unwrap() - 0.3).abs() < 1e-9);
    assert!((s.max_abs_pitch_at_s.unwrap() - 1.4).abs() < 1e-9);
    assert!((s.max_abs_pitch_x_m.unwrap() - 0.7).abs() < 1e-9);
    assert_eq!(s.max_abs_pitch_nose_up, Some(true));
    assert!(!s.fell && s.fall_cause.is_none());
}
