//! Unit tests of the validation math on synthetic data with known answers.
use super::touchdown::*;
use super::*;

/// Signed latencies of the matched true touchdowns and the number missed, over whole series;
/// the foot touches exactly while it is loaded (no light-load dips in these series).
fn touchdown_latencies(truth_loaded: &[bool], est_contact: &[bool]) -> (Vec<i64>, usize) {
    let s = score_touchdowns(
        truth_loaded,
        truth_loaded,
        est_contact,
        0..truth_loaded.len(),
    );
    let missed = s.missed();
    (s.latencies_ticks, missed)
}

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
    let fz = truth.map(|l| if l { 30.0 } else { 0.0 });
    let early = [false, false, true, false, true, true, false, false];
    let never = [false; 8];
    assert_eq!(false_early_events(&fz, &never, &early, 0..8), 1);
}

// ---------------------------------------------------------------- touchdown events

#[test]
fn touchdown_latency_percentiles_are_of_the_absolute_latency() {
    // 90 matches 2 ticks late, 2 matches 4 late, 8 matches 8 ticks early. Signed, the early
    // ones sort first and the p99 reads 4; as absolute latencies the p99 is 8.
    let mut lat = vec![2i64; 90];
    lat.extend([4, 4]);
    lat.extend([-8; 8]);
    let s = RunScore {
        latencies_ticks: lat,
        ..Default::default()
    }
    .stats();
    assert_eq!(s["touchdown_latency_p50_ticks"], json!(2));
    assert_eq!(s["touchdown_latency_p99_ticks"], json!(8));
    assert_eq!(s["touchdown_latency_min_ticks"], json!(-8));
    assert_eq!(s["touchdown_latency_max_ticks"], json!(4));
    assert_eq!(s["touchdown_early_p99_ticks"], json!(8));
    assert_eq!(s["touchdown_late_p50_ticks"], json!(2));
    assert_eq!(s["touchdown_late_p99_ticks"], json!(4));
    assert_eq!(
        (s["touchdowns_early"].clone(), s["touchdowns_late"].clone()),
        (json!(8), json!(92))
    );
    // No early match: the early p99 is null, not 0.
    let late_only = RunScore {
        latencies_ticks: vec![0, 1, 3],
        ..Default::default()
    }
    .stats();
    assert_eq!(late_only["touchdown_early_p99_ticks"], Value::Null);
    assert_eq!(late_only["touchdowns_early"], json!(0));
}

#[test]
fn an_estimated_touchdown_matches_one_true_touchdown_only() {
    // True touchdowns at 100 and 115 (a 12-tick lift between them: a new step), one flag edge
    // at 108: it matches the nearer one (115, 7 ticks early); 100 is missed.
    let truth: Vec<bool> = (0..200)
        .map(|t| (100..103).contains(&t) || t >= 115)
        .collect();
    let est: Vec<bool> = (0..200).map(|t| t >= 108).collect();
    assert_eq!(true_touchdowns(&truth, &truth), vec![100, 115]);
    assert_eq!(touchdown_latencies(&truth, &est), (vec![-7], 1));
    // Nearest first across legs of the matching: the estimate at 20 goes to truth 18 (2 away),
    // so truth 30 takes the estimate at 45 (15 away) instead of the one at 20 (10 away).
    assert_eq!(match_events(&[18, 30], &[20, 45]), vec![(0, 0), (1, 1)]);
    assert_eq!(match_events(&[18, 100], &[20, 45]), vec![(0, 0)]);
}

#[test]
fn a_load_dip_while_the_foot_still_touches_is_no_new_touchdown() {
    // Loaded from 50; at 100-129 the load dips below the loaded line but the foot still touches
    // (a light stance foot); 150-179 it is in the air; loaded again from 180.
    let loaded: Vec<bool> = (0..250)
        .map(|t| t >= 50 && !(100..130).contains(&t) && !(150..180).contains(&t))
        .collect();
    let touching: Vec<bool> = (0..250)
        .map(|t| t >= 50 && !(150..180).contains(&t))
        .collect();
    assert_eq!(true_touchdowns(&loaded, &touching), vec![50, 180]);
    // Read from the load alone, the dip would be a step.
    assert_eq!(true_touchdowns(&loaded, &loaded), vec![50, 130, 180]);
    // A foot that grazes something mid-swing (touching, not loaded) after 10 ticks in the air
    // has swung: its landing is a touchdown.
    let touching: Vec<bool> = (0..250)
        .map(|t| t >= 50 && !(150..165).contains(&t) && !(100..130).contains(&t))
        .collect();
    let loaded: Vec<bool> = (0..250)
        .map(|t| t >= 50 && !(100..130).contains(&t) && !(150..180).contains(&t))
        .collect();
    assert_eq!(true_touchdowns(&loaded, &touching), vec![50, 130, 180]);
    // An estimate that flickers in that dip is spurious; one edge at the landing is matched.
    let touching: Vec<bool> = (0..250)
        .map(|t| t >= 50 && !(150..180).contains(&t))
        .collect();
    let est: Vec<bool> = (0..250)
        .map(|t| t >= 52 && !(110..113).contains(&t) && !(150..181).contains(&t))
        .collect();
    let s = score_touchdowns(&loaded, &touching, &est, 60..250);
    assert_eq!(
        (s.true_touchdowns, s.est_touchdowns, s.est_matched),
        (1, 2, 1)
    );
    assert_eq!(s.latencies_ticks, vec![1]);
}

#[test]
fn events_are_counted_inside_the_scored_range_with_the_history_around_it() {
    // Truth: loaded until 80, lifted 80..98, down at 98 (before the range), lifted 160..205,
    // down at 205. Estimate: rises at 101 (3 late for 98) and at 203 (2 early for 205).
    let truth: Vec<bool> = (0..300)
        .map(|t| t < 80 || (98..160).contains(&t) || t >= 205)
        .collect();
    let est: Vec<bool> = (0..300)
        .map(|t| t < 80 || (101..160).contains(&t) || t >= 203)
        .collect();
    let s = score_touchdowns(&truth, &truth, &est, 100..300);
    // The edge at 101 matches the touchdown at 98 outside the range: not spurious, and the
    // touchdown at 98 is not scored.
    assert_eq!(
        s,
        LegTouchdowns {
            latencies_ticks: vec![-2],
            true_touchdowns: 1,
            est_touchdowns: 2,
            est_matched: 2,
        }
    );
    // A flag already high when the range begins is no estimated touchdown; a swing that began
    // before the range still makes the load rise at 105 a true touchdown (15 unloaded ticks).
    let truth: Vec<bool> = (0..300).map(|t| !(90..105).contains(&t)).collect();
    let s = score_touchdowns(&truth, &truth, &[true; 300], 100..300);
    assert_eq!((s.true_touchdowns, s.est_touchdowns, s.missed()), (1, 0, 1));
}

#[test]
fn a_contact_flag_raised_before_physical_contact_is_a_false_early_touchdown() {
    let mut fz = [0.0f64; 50];
    fz[3] = 0.5; // touching nothing yet (<= 1 N)
    fz[10] = 5.0; // touching, not loaded yet
    fz[30] = 5.0;
    fz[40] = 30.0;
    let on = |ranges: &[std::ops::Range<usize>]| -> Vec<bool> {
        (0..50)
            .map(|t| ranges.iter().any(|r| r.contains(&t)))
            .collect()
    };
    let contact = on(&[3..8, 10..15, 20..45]);
    let early = on(&[20..22, 30..32, 40..42]);
    // 3: flag at 0.5 N (no early flag): false. 10: flag at 5 N: a real contact, fine.
    // 20: flag and early flag at 0 N: one false early touchdown, not two.
    // 30: early flag while unloaded: false. 40: early flag at 30 N: fine.
    assert_eq!(false_early_events(&fz, &contact, &early, 0..50), 3);
    assert_eq!(false_early_events(&fz, &contact, &early, 5..50), 2);
}

// ---------------------------------------------------------------- synthetic runs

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
        fallen: false,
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

/// A 2000-tick trot from tick 0 whose estimates meet every target: legs 0 and 3 step every
/// 100 ticks (touchdowns at 100, 200, ...), legs 1 and 2 stand; the trot window is 250..2000.
fn good_trot() -> (Vec<TruthRow>, Vec<EstRow>) {
    (0..2000u64)
        .map(|k| {
            let (t, mut e) = row(k, (k / 50) % 2 == 0, 0.5 * k as f64 * TICK_S);
            if let Some(b) = &mut e.body {
                b.v_world_m_s = t.v_world_m_s;
            }
            (t, e)
        })
        .unzip()
}

/// Judges one score as a flat and a slope scenario (both needed for every target to have data).
fn judge(s: &RunScore, summary: &Value) -> Value {
    metrics(&[
        Scenario {
            name: "flat",
            on_slope: false,
            on_stairs: false,
            summary,
            score: s,
        },
        Scenario {
            name: "slope",
            on_slope: true,
            on_stairs: false,
            summary,
            score: s,
        },
    ])
}

fn not_fallen() -> Value {
    json!({ "fell": false })
}

fn reasons(m: &Value) -> Vec<String> {
    m["fail_reasons"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|r| r.as_str().map(str::to_owned))
        .collect()
}

#[test]
fn a_good_trot_passes_everything() {
    let (truth, est) = good_trot();
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.trot_ticks, 1750);
    assert_eq!(s.trot_end, TrotEnd::DataEnd);
    // 17 touchdowns in the window on each stepping leg; the standing legs' flags were high
    // before the window, so they have no estimated touchdowns.
    assert_eq!((s.true_touchdowns, s.est_touchdowns), (34, 34));
    let m = judge(&s, &not_fallen());
    assert_eq!(reasons(&m), Vec::<String>::new());
    assert_eq!(m["all_pass"], json!(true));
    for (name, _, _) in TARGETS {
        assert_eq!(m["pass"][name], json!(true), "{name}");
    }
    for sc in m["scenarios"].as_array().into_iter().flatten() {
        assert_eq!(sc["fell"], json!(false));
        assert_eq!(sc["trot_complete"], json!(true));
        assert_eq!(sc["missing_estimate_fraction"], json!(0.0));
        assert_eq!(sc["all_pass"], json!(true));
    }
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
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.trot_ticks, 2000 - 300 - 250);
    assert!((rms(&s.vel_err_m_s).unwrap_or(0.0) - 0.05).abs() < 1e-9);
    // Foot centres at 0.019 m (r = 0.019): true height above the ground 0.25 m; estimate 0.255 m.
    assert!((rms(&s.rel_height_err_m).unwrap_or(0.0) - 0.005).abs() < 1e-9);
    assert!(s.latencies_ticks.iter().all(|&l| l == 0) && !s.latencies_ticks.is_empty());
    assert_eq!(
        (
            s.confusion.1,
            s.confusion.2,
            s.missed_touchdowns,
            s.spurious_touchdowns
        ),
        (0, 0, 0, 0)
    );
    let summary = not_fallen();
    let m = metrics(&[Scenario {
        name: "flat",
        on_slope: false,
        on_stairs: false,
        summary: &summary,
        score: &s,
    }]);
    assert_eq!(m["pass"]["velocity_rms_m_s"], json!(true));
    assert_eq!(m["pass"]["contact_precision"], json!(true));
    assert_eq!(m["pass"]["slope_error_deg"], json!(true));
    assert_eq!(
        m["pass"]["rel_height_rms_slope_m"],
        json!(false),
        "no slope data is a fail"
    );
    assert_eq!(m["all_pass"], json!(false));
    assert!(
        reasons(&m)
            .iter()
            .any(|r| r.starts_with("rel_height_rms_slope_m = n/a")),
        "{:?}",
        reasons(&m)
    );
}

#[test]
fn flags_raised_before_the_foot_touches_are_judged_false_early_touchdowns() {
    // Leg 0's flag rises 3 ticks before the load, at 0 N, without the early flag.
    let (truth, mut est) = good_trot();
    for (k, e) in est.iter_mut().enumerate() {
        if let Some(c) = &mut e.contact {
            c.contact[0] = truth[(k + 3).min(truth.len() - 1)].fz_n[0] > LOADED_N;
        }
    }
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.false_early, 17);
    let st = s.stats();
    assert_eq!(st["touchdowns_early"], json!(17));
    assert_eq!(st["touchdown_early_p99_ticks"], json!(3));
    assert_eq!(st["touchdown_latency_p99_ticks"], json!(3));
    let m = judge(&s, &not_fallen());
    assert_eq!(
        m["targets"]["false_early_touchdowns_per_min"],
        json!({ "max": 1.0 })
    );
    assert_eq!(m["pass"]["false_early_touchdowns_per_min"], json!(false));
    assert_eq!(
        m["false_early_touchdowns"],
        json!(34),
        "pooled over both scenarios"
    );
    assert_eq!(m["all_pass"], json!(false));
}

#[test]
fn spurious_and_missed_touchdowns_lower_event_precision_and_recall() {
    let (truth, mut est) = good_trot();
    for (k, e) in est.iter_mut().enumerate() {
        if let Some(c) = &mut e.contact {
            // Leg 0's flag drops for 2 ticks mid-stance: a second, spurious touchdown at 322.
            if k == 320 || k == 321 {
                c.contact[0] = false;
            }
            // Leg 3's flag misses the stance of 500..550 entirely.
            if (500..550).contains(&k) {
                c.contact[3] = false;
            }
        }
    }
    let s = score_run(&truth, &est, 0.019);
    assert_eq!((s.spurious_touchdowns, s.missed_touchdowns), (1, 1));
    let st = s.stats();
    assert_eq!(st["touchdowns_spurious"], json!(1));
    assert_eq!(st["touchdowns_missed"], json!(1));
    assert_eq!(st["touchdowns_matched"], json!(33));
    assert_eq!(st["touchdown_event_precision"], json!(33.0 / 34.0));
    assert_eq!(st["touchdown_event_recall"], json!(33.0 / 34.0));
    let m = judge(&s, &not_fallen());
    assert_eq!(m["pass"]["touchdown_event_precision"], json!(false));
    assert_eq!(m["pass"]["touchdown_event_recall"], json!(false));
    // The per-tick figures hardly see it (52 of 5200 loaded ticks missed).
    assert_eq!(m["pass"]["contact_precision"], json!(true));
    assert_eq!(m["pass"]["contact_recall"], json!(true));
    assert_eq!(m["all_pass"], json!(false));
}

// ---------------------------------------------------------------- falls, gaps, short trots

#[test]
fn a_fallen_tick_ends_the_trot_window_and_fails_the_run() {
    // On a plateau: the trunk is 0.85 m above the world's origin, so an absolute-height test
    // would never see the fall; the truth log's `fallen` does.
    let (mut truth, est) = good_trot();
    for t in &mut truth {
        t.p_m[2] += 0.6;
        for f in &mut t.foot_world_m {
            f[2] += 0.6;
        }
        t.fallen = t.tick >= 1500;
    }
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.trot_end, TrotEnd::Fall(1500));
    assert_eq!(s.first_fallen_tick, Some(1500));
    assert_eq!(s.trot_ticks, 1500 - 250);
    let m = judge(&s, &not_fallen());
    assert_eq!(m["all_pass"], json!(false));
    let sc = &m["scenarios"][0];
    assert_eq!(sc["fell"], json!(true));
    assert_eq!(sc["trot_complete"], json!(false));
    assert_eq!(sc["pass"]["no_fall"], json!(false));
    assert_eq!(sc["all_pass"], json!(false));
    let r = reasons(&m);
    assert!(
        r.contains(&"flat: truth.csv says fallen from tick 1500".to_owned()),
        "{r:?}"
    );
    assert!(
        r.contains(&"flat: trot cut by a fall at tick 1500".to_owned()),
        "{r:?}"
    );
}

#[test]
fn a_fall_in_the_simulator_summary_fails_all_pass() {
    let (truth, est) = good_trot();
    let s = score_run(&truth, &est, 0.019);
    let m = judge(&s, &json!({ "fell": true }));
    assert_eq!(m["all_pass"], json!(false));
    assert_eq!(m["scenarios"][1]["fell"], json!(true));
    assert!(reasons(&m).contains(&"slope: the simulator's summary says it fell".to_owned()));
    // A summary that does not say is no evidence of no fall.
    assert_eq!(judge(&s, &json!({}))["all_pass"], json!(false));
}

#[test]
fn missing_estimates_above_half_a_percent_fail_all_pass() {
    let with_gaps = |n: u64, body: bool| {
        let (truth, mut est) = good_trot();
        for e in &mut est[1000..1000 + n as usize] {
            if body {
                e.body = None;
            } else {
                e.slope_rad = None;
            }
        }
        score_run(&truth, &est, 0.019)
    };
    // 7 of 1750 trot ticks (0.4 %): fine; 10 (0.57 %): a fail, whichever estimate is missing.
    let s = with_gaps(7, true);
    assert_eq!(s.missing_estimate_ticks, 7);
    assert_eq!(judge(&s, &not_fallen())["all_pass"], json!(true));
    for body in [true, false] {
        let s = with_gaps(10, body);
        assert_eq!(s.missing_estimate_ticks, 10);
        let m = judge(&s, &not_fallen());
        assert_eq!(m["all_pass"], json!(false));
        assert_eq!(
            m["scenarios"][0]["missing_estimate_fraction"],
            json!(10.0 / 1750.0)
        );
        assert_eq!(m["scenarios"][0]["pass"]["missing_estimates"], json!(false));
        assert!(reasons(&m)[0].starts_with("flat: 10 of 1750 trot ticks (0.57 %)"));
    }
}

#[test]
fn a_trot_cut_short_or_absent_fails_all_pass() {
    let gait_from = |from: usize, gait: shm_types::GaitId| {
        let (truth, mut est) = good_trot();
        for e in &mut est[from..] {
            e.gait = Some(gait as u8);
        }
        score_run(&truth, &est, 0.019)
    };
    let cut = gait_from(1800, shm_types::GaitId::Stand);
    assert_eq!(cut.trot_end, TrotEnd::GaitLeftTrot(1800));
    assert_eq!(cut.trot_ticks, 1550);
    let m = judge(&cut, &not_fallen());
    assert_eq!(m["all_pass"], json!(false));
    assert_eq!(m["scenarios"][0]["trot_complete"], json!(false));
    assert!(reasons(&m)[0].starts_with("flat: trot cut at tick 1800"));
    let none = gait_from(0, shm_types::GaitId::Stand);
    assert_eq!((none.trot_end, none.trot_ticks), (TrotEnd::NoTrot, 0));
    assert_eq!(judge(&none, &not_fallen())["all_pass"], json!(false));
    // A trot that begins 100 ticks before the data ends never gets past the settle time.
    let (truth, mut est) = good_trot();
    for e in &mut est[..1900] {
        e.gait = Some(shm_types::GaitId::Stand as u8);
    }
    let late = score_run(&truth, &est, 0.019);
    assert_eq!((late.trot_end, late.trot_ticks), (TrotEnd::DataEnd, 0));
    assert!(!late.trot_complete());
    assert_eq!(judge(&late, &not_fallen())["all_pass"], json!(false));
}

// ---------------------------------------------------------------- slope

/// All feet loaded, trunk from x = 0.6 at 0.5 m/s, feet on a 10 deg ramp that starts at
/// x = 0.8: the front feet are on it from the start, the rear ones from tick 400 (x - 0.2 = 0.8).
/// The estimated slope is `est_deg(true feet plane slope in deg)`.
fn ramp_run(est_deg: impl Fn(f64) -> f64) -> RunScore {
    let tan = 10f64.to_radians().tan();
    let ramp_z = |x: f64| (x - 0.8).max(0.0) * tan;
    let (mut truth, mut est) = (Vec::new(), Vec::new());
    for k in 0..2000u64 {
        let x = 0.6 + 0.5 * k as f64 * TICK_S;
        let (mut t, mut e) = row(k, true, x);
        for f in &mut t.foot_world_m {
            f[2] = ramp_z(f[0]);
        }
        let plane_deg =
            plane_slope_rad(fit_plane(&t.foot_world_m).unwrap_or([0.0; 3])).to_degrees();
        e.slope_rad = Some(est_deg(plane_deg).to_radians());
        truth.push(t);
        est.push(e);
    }
    score_run(&truth, &est, 0.0)
}

#[test]
fn slope_error_is_scored_through_the_ramp_transition_against_the_feet_plane() {
    // An estimate that reads the final 10.5 deg at once is 0.5 deg off on the ramp but far off
    // while the rear feet are still on the flat (the window opens at tick 250, x = 0.85).
    let s = ramp_run(|_| 10.5);
    assert_eq!(s.slope_err_deg.len(), 1750, "every trot tick is scored");
    let first_true = ((0.25 / 0.4) * 10f64.to_radians().tan())
        .atan()
        .to_degrees();
    assert!((s.truth_plane_slope_deg[0] - first_true).abs() < 1e-9);
    assert!((s.slope_err_deg[0] - (10.5 - first_true)).abs() < 1e-9);
    assert!(
        s.slope_err_deg[150..]
            .iter()
            .all(|e| (e - 0.5).abs() < 1e-9)
    );
    let m = judge(&s, &not_fallen());
    let max = m["slope_error_max_deg"].as_f64().unwrap_or(0.0);
    assert!((max - (10.5 - first_true)).abs() < 1e-9, "{max}");
    assert_eq!(m["pass"]["slope_error_max_deg"], json!(false));
    assert_eq!(m["all_pass"], json!(false));
    // An estimate that follows the feet plane within 0.5 deg passes, transition and all.
    let s = ramp_run(|true_deg| true_deg + 0.5);
    assert_eq!(s.slope_err_deg.len(), 1750);
    let m = judge(&s, &not_fallen());
    assert!((m["slope_error_deg"].as_f64().unwrap_or(0.0) - 0.5).abs() < 1e-9);
    assert!((m["slope_error_max_deg"].as_f64().unwrap_or(0.0) - 0.5).abs() < 1e-9);
    assert_eq!(m["pass"]["slope_error_deg"], json!(true));
    assert_eq!(m["pass"]["slope_error_max_deg"], json!(true));
}

#[test]
fn slope_error_is_scored_on_flat_ground_too() {
    let (truth, mut est) = good_trot();
    for e in &mut est {
        e.slope_rad = Some(0.5f64.to_radians());
    }
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.slope_err_deg.len(), 1750);
    assert!(s.slope_err_deg.iter().all(|e| (e - 0.5).abs() < 1e-9));
    assert!(s.truth_plane_slope_deg.iter().all(|d| d.abs() < 1e-9));
}

// ---------------------------------------------------------------- input and output

#[test]
fn truth_without_a_fallen_column_is_an_error_naming_it() {
    let mut cols: Vec<String> = [
        "tick",
        "x_m",
        "y_m",
        "z_m",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
        "vx_m_s",
        "vy_m_s",
        "vz_m_s",
    ]
    .iter()
    .map(|c| (*c).to_owned())
    .collect();
    for leg in ["fr", "fl", "rr", "rl"] {
        cols.push(format!("fz_{leg}_n"));
        for axis in ["x", "y", "z"] {
            cols.push(format!("foot_{axis}_{leg}_m"));
        }
    }
    let values = |fallen: Option<&str>| {
        let mut v = vec!["7".to_owned()];
        v.extend((1..26).map(|i| format!("{}", i as f64 * 0.5)));
        v.extend(fallen.map(str::to_owned));
        v.join(",")
    };
    let path =
        std::env::temp_dir().join(format!("stairdog-validate-test-{}.csv", std::process::id()));
    let write = |header: &str, rows: &[String]| {
        std::fs::write(&path, format!("{header}\n{}\n", rows.join("\n"))).is_ok()
    };
    assert!(write(&cols.join(","), &[values(None)]));
    let err = read_truth(&path).map(|_| ()).unwrap_err().to_string();
    assert!(err.ends_with("no column fallen"), "{err}");
    let header = format!("{},fallen", cols.join(","));
    assert!(write(&header, &[values(Some("0")), values(Some("1"))]));
    let rows = read_truth(&path).unwrap_or_default();
    assert_eq!(
        rows.iter().map(|r| r.fallen).collect::<Vec<_>>(),
        [false, true]
    );
    assert_eq!(rows[0].tick, 7);
    assert!(write(&header, &[values(Some("yes"))]));
    assert!(
        read_truth(&path).is_err(),
        "a fall flag that is not 0/1 is not 'no fall'"
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn the_table_shows_every_judged_metric_and_the_fail_reasons() {
    let (truth, mut est) = good_trot();
    for e in &mut est[1800..] {
        e.gait = Some(shm_types::GaitId::Stand as u8);
    }
    let s = score_run(&truth, &est, 0.019);
    let mut m = judge(&s, &not_fallen());
    m["seed"] = json!(1);
    m["duration_s"] = json!(4.0);
    let text = table::table(&m);
    for name in TARGETS.iter().map(|t| t.0).chain(REPORTED) {
        assert!(text.contains(name), "{name} missing from\n{text}");
    }
    for r in reasons(&m) {
        assert!(text.contains(&r), "{r} missing from\n{text}");
    }
    assert!(text.contains("FAIL") && text.contains("PASS"), "{text}");
}

#[test]
fn the_truth_row_after_the_last_step_is_not_a_trot_cut() {
    // The simulator writes the state after its last step (one truth row more than estimates):
    // that is the end of the data, not the gait leaving trot.
    let (mut truth, est) = good_trot();
    let mut extra = *truth.last().unwrap();
    extra.tick += 1;
    truth.push(extra);
    let s = score_run(&truth, &est, 0.019);
    assert_eq!(s.trot_end, TrotEnd::DataEnd);
    assert!(s.trot_complete());
    assert_eq!(s.trot_ticks, 1750);
}

/// The stairs scenario is judged on its own targets (0.97, 5 ticks) and kept out of the
/// ground-level pool: a stairs run whose precision is 34/35 (0.971) passes its 0.97 target and
/// leaves the pooled figures those of the ground-level runs; a worse one fails `all_pass`.
#[test]
fn the_stairs_scenario_is_judged_on_its_own_targets_and_not_pooled() {
    let (truth, est) = good_trot();
    let good = score_run(&truth, &est, 0.019);
    let mut worse_est = est.clone();
    for (k, e) in worse_est.iter_mut().enumerate() {
        if let Some(c) = &mut e.contact
            && (k == 320 || k == 321)
        {
            c.contact[0] = false;
        }
    }
    let one_spurious = score_run(&truth, &worse_est, 0.019);
    let mut bad_est = worse_est.clone();
    for (k, e) in bad_est.iter_mut().enumerate() {
        if let Some(c) = &mut e.contact
            && [620, 621, 920, 921].contains(&k)
        {
            c.contact[0] = false;
        }
    }
    let three_spurious = score_run(&truth, &bad_est, 0.019);
    let summary = not_fallen();
    let with_stairs = |stairs: &RunScore| {
        metrics(&[
            Scenario {
                name: "flat",
                on_slope: false,
                on_stairs: false,
                summary: &summary,
                score: &good,
            },
            Scenario {
                name: "slope",
                on_slope: true,
                on_stairs: false,
                summary: &summary,
                score: &good,
            },
            Scenario {
                name: "stairs",
                on_slope: false,
                on_stairs: true,
                summary: &summary,
                score: stairs,
            },
        ])
    };
    let m = with_stairs(&one_spurious);
    assert_eq!(
        m["touchdown_event_precision"],
        json!(1.0),
        "pool without stairs"
    );
    assert_eq!(m["stairs"]["touchdown_event_precision"], json!(34.0 / 35.0));
    assert_eq!(
        m["stairs"]["pass"]["touchdown_event_precision"],
        json!(true)
    );
    assert_eq!(m["all_pass"], json!(true), "{}", m["fail_reasons"]);
    let m = with_stairs(&three_spurious);
    assert_eq!(
        m["stairs"]["pass"]["touchdown_event_precision"],
        json!(false)
    );
    assert_eq!(m["all_pass"], json!(false));
    assert!(
        reasons(&m)
            .iter()
            .any(|r| r.starts_with("stairs touchdown_event_precision"))
    );
    // Without a stairs scenario there is no stairs block.
    assert_eq!(judge(&good, &summary)["stairs"], Value::Null);
}
