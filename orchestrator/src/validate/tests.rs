//! Unit tests of the validation math on synthetic data with known answers.
use super::*;

#[test]
fn rms_and_percentile_of_known_values() {
    assert!((rms(&[3.0, -4.0]).unwrap_or(0.0) - (12.5f64).sqrt()).abs() < 1e-12);
    assert_eq!(rms(&[]), None);
    let v: Vec<i64> = (1..=100).rev().collect();
    assert_eq!(percentile(&v, 50.0), Some(50));
    assert_eq!(percentile(&v, 99.0), Some(99));
    assert_eq!(percentile(&v, 100.0), Some(100));
    assert_eq!(percentile(&[7], 1.0), Some(7));
}

#[test]
fn plane_fit_recovers_a_known_plane_and_its_slope() {
    let abc = [0.02, 10f64.to_radians().tan(), -0.05];
    let pts: Vec<[f64; 3]> = [[0.3, 0.15], [0.3, -0.15], [-0.2, 0.14], [-0.2, -0.13]]
        .iter()
        .map(|&[x, y]| [x, y, abc[0] + abc[1] * x + abc[2] * y])
        .collect();
    let fit = fit_plane(&pts).unwrap_or([f64::NAN; 3]);
    for k in 0..3 {
        assert!((fit[k] - abc[k]).abs() < 1e-12, "{fit:?}");
    }
    let expected = abc[1].hypot(abc[2]).atan();
    assert!((plane_slope_rad(fit) - expected).abs() < 1e-12);
    // Collinear feet define no plane.
    assert_eq!(
        fit_plane(&[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 2.0, 1.0]]),
        None
    );
}

#[test]
fn support_plane_is_the_ground_under_the_last_loaded_feet() {
    // Ground z = 0.03 + 0.2 x (11.3 deg); spheres of r = 0.019 touch it, centres along the normal.
    let (r, b): (f64, f64) = (0.019, 0.2);
    let n = [-b / (1.0 + b * b).sqrt(), 0.0, 1.0 / (1.0 + b * b).sqrt()];
    let centre = |x: f64, y: f64| [x + r * n[0], y, 0.03 + b * x + r * n[2]];
    let feet = [
        centre(0.2, -0.1),
        centre(0.2, 0.1),
        centre(-0.2, -0.1),
        centre(-0.2, 0.1),
    ];
    let mut p = TrueSupportPlane::new(r);
    assert_eq!(
        p.update(&[5.0, 20.0, 20.0, 20.0], &feet),
        None,
        "a foot never loaded"
    );
    assert!(p.update(&[20.0; 4], &feet).is_some());
    // Two swing feet lifted 5 cm: unloaded, so the plane keeps their touchdown points.
    let mut lifted = feet;
    lifted[0][2] += 0.05;
    lifted[3][2] += 0.05;
    let abc = p
        .update(&[0.0, 40.0, 40.0, 0.0], &lifted)
        .unwrap_or([f64::NAN; 3]);
    for (got, want) in abc.iter().zip([0.03, b, 0.0]) {
        assert!((got - want).abs() < 1e-12, "{abc:?}");
    }
}

#[test]
fn latency_of_a_known_shifted_signal() {
    // Truth: 30 ticks swing / 30 ticks stance; estimate: same, shifted by 3 ticks.
    let truth: Vec<bool> = (0..600).map(|t| (t / 30) % 2 == 1).collect();
    let est: Vec<bool> = (0..600).map(|t| t >= 3 && truth[t - 3]).collect();
    let (lat, missed) = touchdown_latencies(&truth, &est);
    assert_eq!(missed, 0);
    assert_eq!(lat.len(), 10);
    assert!(lat.iter().all(|&l| l == 3), "{lat:?}");
    // An estimate that leads by 2 ticks gives negative latencies.
    let early: Vec<bool> = (0..600).map(|t| t + 2 < 600 && truth[t + 2]).collect();
    assert!(
        touchdown_latencies(&truth, &early)
            .0
            .iter()
            .all(|&l| l == -2)
    );
    // A flag that never rises misses every touchdown.
    assert_eq!(touchdown_latencies(&truth, &[false; 600]), (vec![], 10));
}

#[test]
fn impact_bounce_is_not_a_new_touchdown() {
    let mut truth = vec![false; 50];
    truth.extend([true, true, false, false, true]);
    truth.extend(vec![true; 45]);
    let mut est = vec![false; 51];
    est.extend(vec![true; 49]);
    let (lat, missed) = touchdown_latencies(&truth, &est);
    assert_eq!((lat, missed), (vec![1], 0));
}

#[test]
fn precision_recall_and_false_early_of_known_sequences() {
    let truth = [true, true, true, false, false, true, false, false];
    let est = [true, true, false, true, false, true, false, true];
    assert_eq!(confusion(&truth, &est), (3, 2, 1));
    // Early flags: rises at 2 (loaded: fine), 4 (unloaded: false), a held flag counts once.
    let early = [false, false, true, false, true, true, false, false];
    assert_eq!(false_early_events(&truth, &early), 1);
}

fn row(tick: u64, loaded: bool, x: f64) -> (TruthRow, EstRow) {
    let fz = if loaded { 30.0 } else { 0.0 };
    let foot = [
        [x + 0.2, -0.1, 0.019],
        [x + 0.2, 0.1, 0.019],
        [x - 0.2, -0.1, 0.019],
        [x - 0.2, 0.1, 0.019],
    ];
    let t = TruthRow {
        tick,
        p_m: [x, 0.0, 0.25],
        rpy_rad: [0.0; 3],
        v_world_m_s: [0.5, 0.0, 0.0],
        fz_n: [fz, 30.0, 30.0, fz],
        foot_world_m: foot,
    };
    let e = EstRow {
        tick,
        body: Some(EstBody {
            v_world_m_s: [0.53, 0.04, 0.0],
            yaw_rad: 0.0,
            rel_height_m: 0.255,
        }),
        contact: Some(EstContact {
            contact: [loaded, true, true, loaded],
            early: [false; 4],
        }),
        slope_rad: Some(0.0),
        gait: Some(shm_types::GaitId::Trot as u8),
    };
    (t, e)
}

#[test]
fn score_run_on_synthetic_trot_gives_the_built_in_errors() {
    let (mut truth, mut est) = (Vec::new(), Vec::new());
    for k in 0..2000u64 {
        let (t, mut e) = row(k, (k / 50) % 2 == 0, 0.5 * k as f64 * TICK_S);
        if k < 300 {
            e.gait = Some(shm_types::GaitId::Stand as u8);
        }
        truth.push(t);
        est.push(e);
    }
    let s = score_run(&truth, &est, None, 0.019);
    assert_eq!(s.trot_ticks, 2000 - 300 - 250);
    assert!((rms(&s.vel_err_m_s).unwrap_or(0.0) - 0.05).abs() < 1e-9);
    // Foot centres at 0.019 m (r = 0.019): true height above the ground 0.25 m; estimate 0.255 m.
    assert!((rms(&s.rel_height_err_m).unwrap_or(0.0) - 0.005).abs() < 1e-9);
    assert!(s.latencies_ticks.iter().all(|&l| l == 0) && !s.latencies_ticks.is_empty());
    assert_eq!(
        (s.confusion.1, s.confusion.2, s.missed_touchdowns),
        (0, 0, 0)
    );
    let m = metrics(&s, &[&RunScore::default()]);
    assert_eq!(m["pass"]["velocity_rms_m_s"], json!(true));
    assert_eq!(m["pass"]["contact_precision"], json!(true));
    assert_eq!(
        m["pass"]["slope_error_deg"],
        json!(false),
        "no slope data is a fail"
    );
    assert_eq!(m["all_pass"], json!(false));
}

#[test]
fn slope_error_is_scored_only_after_a_second_with_all_feet_on_the_ramp() {
    let tan = 10f64.to_radians().tan();
    let ramp_z = |x: f64| (x - RAMP_START_X_M).max(0.0) * tan;
    let (mut truth, mut est) = (Vec::new(), Vec::new());
    for k in 0..2000u64 {
        // Trunk from x = 0.6 at 0.5 m/s: the rear feet reach the ramp later than the front ones.
        let x = 0.6 + 0.5 * k as f64 * TICK_S;
        let (mut t, mut e) = row(k, true, x);
        for f in &mut t.foot_world_m {
            f[2] = ramp_z(f[0]);
        }
        e.slope_rad = Some(10.5f64.to_radians());
        e.gait = Some(shm_types::GaitId::Trot as u8);
        truth.push(t);
        est.push(e);
    }
    let s = score_run(&truth, &est, Some(10.0), 0.0);
    // x = 0.6 + 0.001 k: all feet on the ramp once x - 0.2 > 0.83 (tick 431, inside the trot
    // window that starts at 250); scored from 500 ticks later to the end.
    assert_eq!(s.slope_err_deg.len(), 2000 - 931);
    assert!(s.slope_err_deg.iter().all(|e| (e - 0.5).abs() < 1e-9));
    assert!(
        s.truth_plane_slope_deg
            .iter()
            .all(|d| (d - 10.0).abs() < 1e-9)
    );
    let m = metrics(&RunScore::default(), &[&s]);
    assert!((m["slope_error_deg"].as_f64().unwrap_or(0.0) - 0.5).abs() < 1e-9);
    assert_eq!(m["pass"]["slope_error_deg"], json!(true));
}
