//! Fault injection of the simulated hardware (CAN frames dropped and corrupted, a motor's
//! fault bit, a frozen IMU) and poisoned messages on the stack's topics: each must be
//! rejected or noticed, counted, and never commanded to a motor. The hardware faults are
//! injected by the simulator itself to the tick and run in lockstep, so each run is the same
//! run (detection figures are exact, not load-dependent).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::faults::{lockstep_standing_with, one_stack, run_with, standing_with, u};

#[test]
fn a_poisoned_operator_command_is_rejected_and_counted_and_the_robot_stands_on() {
    let _one = one_stack();
    let (v, f, stderr) = standing_with("nan:operator_command@4", "7", "fnan");
    assert_eq!(
        (f["kind"].as_str(), f["target"].as_str()),
        (Some("nan"), Some("operator_command"))
    );
    assert!(
        stderr.contains("fault: a poisoned operator_command published"),
        "{stderr}"
    );
    // Exactly the one poisoned message is refused (the good ones re-published every 100 ms
    // are taken); the planner's heartbeat (10 Hz) tells within ~50 ticks.
    assert_eq!(f["rejections"].as_u64(), Some(1), "{f}");
    let detected = u(&f, "detected_after_ticks");
    assert!(detected <= 75, "detected after {detected} ticks: {f}");
    assert_eq!(v["rejected_operator_commands"].as_u64(), Some(1), "{v}");
    // Nothing else happened: no restart, no damping until the refusal was seen, no fall.
    // (Not `safety_stops == 0`: on a loaded host realtime jitter alone makes the driver hold
    // and damp now and then, measured 1 + 1 entries with 118 missed commands in 3500 ticks.)
    assert_eq!(v["restarts"].as_u64(), Some(0), "{v}");
    assert_eq!(f["damped_after_ticks"], Value::Null, "{f}");
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    // The refused message changed nothing: the robot is still standing at its height.
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "final height {h} m: {v}");
}

/// The figures every hardware fault must show: the sim injected it at its tick, the counter
/// that must notice it did, and nothing bad reached a motor.
fn counted(f: &Value) -> u64 {
    u(f, "counted")
}

#[test]
fn a_frozen_imu_is_detected_by_the_estimator_and_the_robot_stays_safe() {
    let _one = one_stack();
    let (v, f, stderr) = run_with(
        "lockstep",
        &["--mode", "walk", "--vx", "0.2"],
        "imu_freeze@4+1",
        "8",
        "fif",
    );
    assert_eq!(
        (
            f["kind"].as_str(),
            f["target"].as_str(),
            f["counter"].as_str()
        ),
        (Some("imu_freeze"), Some("imu"), Some("imu_frozen_entries")),
        "{f}"
    );
    // One frozen episode. The sample of the injection tick (2000) is the first repeat; the
    // estimator judges it frozen at the 5th (imu_frozen_after_ticks): tick 2004. Measured 4
    // in every lockstep run (the entry is dated by the estimator's own gauge).
    assert_eq!(counted(&f), 1, "{f}\n{stderr}");
    let detected = u(&f, "detected_after_ticks");
    assert!(
        (4..=5).contains(&detected),
        "detected after {detected} ticks: {f}"
    );
    // The estimator takes the IMU back at the first new sample: the window's end, 1 s (500
    // ticks) after the injection; measured 1000.0 ms (one tick of slack).
    let back = f["recovered_after_ms"].as_f64().expect("thawed");
    assert!(
        (1000.0..=1002.0).contains(&back),
        "IMU usable again after {back} ms: {f}"
    );
    // Every frozen tick is an invalid-IMU tick and an invalid BodyState: ticks 2004..2499,
    // 496 (measured 496; before the fix the heartbeat counter was the consecutive count and
    // read 0 after the thaw). The planner refuses the same ticks' input (measured 497: the
    // frozen ticks plus one more; a margin of 4 either way).
    let c = &v["counters"];
    let frozen_ticks = c["estimator"]["invalid_imu_ticks"].as_u64().unwrap();
    assert_eq!(frozen_ticks, 496, "{c}");
    assert_eq!(
        c["estimator"]["invalid_output_ticks"].as_u64(),
        Some(frozen_ticks),
        "{c}"
    );
    let refused = c["gait_planner"]["invalid_input_ticks"].as_u64().unwrap();
    assert!((492..=500).contains(&refused), "{c}");
    // Without attitude the walking planner degrades to damping: the robot sits down (the sim
    // calls it a fall, measured at 4.56 s), softly (measured 0.49 m/s), and walks on after
    // the thaw at its height (measured 0.259 m at the end).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 0.8, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "not up again: {h} m: {v}");
    // It never needed the driver's safety layer: the planner's damping did it.
    assert_eq!(v["safety_stops"].as_u64(), Some(0), "{v}");
}

#[test]
fn corrupted_replies_are_rejected_and_counted_and_the_robot_stands_on() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("can_corrupt:FL@4+1:0.3", "7", "fcc");
    assert_eq!(
        (f["target"].as_str(), f["counter"].as_str()),
        (Some("bus FL"), Some("rejected_frames")),
        "{f}"
    );
    // 3 replies x 500 ticks x 0.3 = ~450 corrupted (measured 456), of which the wrong ids
    // and lengths (two kinds of three) are rejectable: ~300 expected, measured 210 (a flipped
    // id bit can land on another valid motor id of the bus and then decodes, wrongly; the
    // same run gives the same figures every time). Bounds: 150-300.
    let rejected = counted(&f);
    assert!(
        (150..=300).contains(&rejected),
        "{rejected} rejected: {f}\n{stderr}"
    );
    let corrupted = v["frames_corrupted"].as_u64().expect("sim count");
    assert!(
        corrupted >= rejected && (350..=550).contains(&corrupted),
        "{corrupted} corrupted, {rejected} rejected"
    );
    // The first corrupted reply comes in the injection tick and is rejected in it: dated by
    // the driver's episode gauge, measured 0 (was 70-213, the next 10 Hz heartbeat's sim tick,
    // different every run). A tick of slack.
    assert!(u(&f, "detected_after_ticks") <= 1, "{f}");
    // A flipped data bit can set a reply's fault bits: the driver damps every joint for the
    // tick(s) the bit is set (measured 23 motor-fault entries, the first 18 ticks in), and the
    // robot stands on (measured trunk down speed 0.0005 m/s, final 0.238 m).
    let c = &v["counters"]["can_driver"];
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= 100, "{f}");
    assert!(c["motor_fault_entries"].as_u64().unwrap() > 0, "{c}");
    assert_eq!(
        v["restarts"].as_u64(),
        Some(0),
        "the driver did not crash: {stderr}"
    );
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "final height {h} m: {v}");
}

#[test]
fn dropped_frames_make_a_leg_unhealthy_and_the_robot_survives() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("can_drop:RR@4+1:0.6", "7", "fcd");
    assert_eq!(f["counter"].as_str(), Some("unhealthy_leg_ticks"), "{f}");
    // Five lost replies in a row (0.6^5 = 8 % per joint and tick) make a joint stale: the
    // first stale joint is at the injection tick + 4 (the 5th lost reply), measured 4 (dated
    // by the driver's episode gauge; was 49-249, the next heartbeat's sim tick). The leg is
    // then unhealthy on most ticks of the window (measured 385 of 500; bounds 300-500).
    let detected = u(&f, "detected_after_ticks");
    assert!((4..=10).contains(&detected), "{f}\n{stderr}");
    let unhealthy = counted(&f);
    assert!((300..=500).contains(&unhealthy), "{f}");
    // Frames lost both ways: 3 requests + 3 replies x 500 ticks x 0.6 = 1800 at most (a
    // request lost means no reply to lose): measured 1259.
    let dropped = v["frames_dropped"].as_u64().unwrap();
    assert!((1000..=1500).contains(&dropped), "{v}");
    // The driver damps the unhealthy leg (measured 33 entries, the first with the detection).
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= detected + 1, "{f}");
    assert_eq!(v["restarts"].as_u64(), Some(0), "{stderr}");
    // The robot sags on the damped leg (the sim calls it a fall, measured at 4.65 s), softly
    // (measured 0.42 m/s), and stands up again after the window (measured 0.238 m).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 0.8, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!((0.22..0.28).contains(&h), "not up again: {h} m: {v}");
}

#[test]
fn a_motor_fault_bit_damps_the_robot_down_softly_within_a_tick_or_two() {
    let _one = one_stack();
    let (v, f, stderr) = lockstep_standing_with("motor_fault:FL_knee@4", "7", "fmf");
    assert_eq!(
        (f["target"].as_str(), f["counter"].as_str()),
        (Some("FL_knee"), Some("motor_fault_entries")),
        "{f}"
    );
    assert_eq!(counted(&f), 1, "one fault episode: {f}\n{stderr}");
    // The reply of the tick after the fault carries the bit; the driver damps in that tick.
    let detected = u(&f, "detected_after_ticks");
    assert!(detected <= 2, "detected after {detected} ticks: {f}");
    let damped = u(&f, "damped_after_ticks");
    assert!(damped <= detected + 1, "damped after {damped} ticks: {f}");
    let c = &v["counters"]["can_driver"];
    assert_eq!(c["motor_fault_entries"].as_u64(), Some(1), "{c}");
    // It lies down damped: softly, and stays down (the fault lasts).
    let impact = v["max_trunk_down_speed_low_m_s"].as_f64().unwrap_or(0.0);
    assert!(impact < 1.0, "hard landing at {impact} m/s: {v}");
    let h = v["final_height_above_ground_m"].as_f64().expect("height");
    assert!(h < 0.2, "still standing at {h} m on a limp knee: {v}");
}

#[test]
fn poisoned_chain_messages_are_refused_by_their_consumers() {
    let _one = one_stack();
    for (fault, tag) in [("nan:joint_command@4", "fnj"), ("nan:body_state@4", "fnb")] {
        let (v, f, stderr) = standing_with(fault, "7", tag);
        assert!(stderr.contains("fault: a poisoned"), "{fault}: {stderr}");
        assert_eq!(f["counter"].as_str(), Some("rejected_inputs"), "{f}");
        // At least the poison (a realtime run may refuse nothing else; a stale or restarted
        // port nothing either: no restart happened).
        let n = u(&f, "rejections");
        assert!((1..=3).contains(&n), "{fault}: {n} rejections: {f}");
        assert!(u(&f, "detected_after_ticks") <= 75, "{fault}: {f}");
        assert_eq!(v["restarts"].as_u64(), Some(0), "{fault}: {v}");
        assert_eq!(f["damped_after_ticks"], Value::Null, "{fault}: {f}");
        assert_eq!(v["fell"], Value::Bool(false), "{fault}: {v}");
    }
}
