use super::*;
use serde_json::json;

/// A 1 s synthetic walk over a two-step flight: the FR foot touches down at ticks 100 and 300,
/// FL at 200; the estimator flags FR early at tick 290 and FL late from tick 180 to 205.
fn synthetic() -> (Table, Value, Table) {
    let mut truth = String::from(
        "tick,t_s,x_m,z_m,roll_rad,pitch_rad,height_above_ground_m,ground_z_m,contacts",
    );
    for leg in LEGS {
        for axis in ["x", "y", "z"] {
            truth.push_str(&format!(",foot_{axis}_{leg}_m"));
        }
    }
    truth.push('\n');
    let mut est = String::from(
        "tick,body_ok,terrain_ok,contact_ok,roll_rad,pitch_rad,yaw_rad,rel_height_m,plane_b,plane_c",
    );
    for f in ["early", "late"] {
        for leg in LEGS {
            est.push_str(&format!(",{f}_{leg}"));
        }
    }
    est.push('\n');
    for k in 0..500u32 {
        let t = f64::from(k) * 0.002;
        let x = 0.5 + t;
        let fr = (100..150).contains(&k) || k >= 300;
        let fl = k >= 200;
        let mask = u8::from(fr) | (u8::from(fl) << 1);
        truth.push_str(&format!(
            "{k},{t:.3},{x:.4},0.25,0.01,-0.02,0.25,0.0,{mask}"
        ));
        for leg in 0..4 {
            truth.push_str(&format!(",{:.4},0.0,{:.4}", x + 0.1 * leg as f64, 0.02));
        }
        truth.push('\n');
        let early_fr = u8::from((290..300).contains(&k));
        let late_fl = u8::from((180..205).contains(&k));
        est.push_str(&format!(
            "{k},1,1,1,0.0,-0.01,0.0,0.24,0.1,0.0,{early_fr},0,0,0,0,{late_fl},0,0\n"
        ));
    }
    let summary = json!({
        "scenario": "stairs",
        "seed": 4,
        "world": {
            "up_edge_x_m": [0.8, 1.1],
            "up_tread_z_m": [0.1, 0.2],
            "down_edge_x_m": [],
            "down_tread_z_m": [],
        },
    });
    (
        Table::parse(&truth).expect("truth"),
        summary,
        Table::parse(&est).expect("estimates"),
    )
}

#[test]
fn touchdowns_early_and_late_ones_come_from_their_flags() {
    let (truth, summary, est) = synthetic();
    let run = RunData::from_tables(&truth, &summary, Some(&est)).expect("run");
    let legs: Vec<usize> = run.touchdowns.iter().map(|t| t.leg).collect();
    assert_eq!(legs, vec![0, 1, 0], "FR at 100, FL at 200, FR at 300");
    let x_fr_100 = 0.5 + 100.0 * 0.002;
    assert!((run.touchdowns[0].x_m - x_fr_100).abs() < 1e-9);
    let e = run.estimates.as_ref().expect("estimates");
    assert_eq!(e.early.len(), 1);
    assert_eq!(e.early[0].leg, 0);
    assert_eq!(e.late.len(), 1, "the late flag falls once");
    assert_eq!(e.late[0].leg, 1);
    // The plane rises along +x with slope 0.1 and the robot faces +x: nose up, negative pitch.
    let p = e.plane_pitch_rad[0].expect("plane pitch");
    assert!((p + 0.1f64.atan()).abs() < 1e-12, "{p}");
    assert_eq!(e.plane_roll_rad[0], Some(0.0));
    let corners = run.stairs_profile.as_ref().expect("stairs");
    assert_eq!(
        &corners[1..5],
        &[(0.8, 0.0), (0.8, 0.1), (1.1, 0.1), (1.1, 0.2)]
    );
}

#[test]
fn the_pictures_are_well_formed_svg_with_every_marker() {
    let (truth, summary, est) = synthetic();
    let run = RunData::from_tables(&truth, &summary, Some(&est)).expect("run");
    let dir = std::env::temp_dir().join(format!("sd-report-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let side = dir.join(SIDE_VIEW);
    let att = dir.join(ATTITUDE);
    side_view::draw(&run, &side).expect("side view");
    attitude::draw(&run, &att).expect("attitude");
    let text = std::fs::read_to_string(&side).expect("read");
    let doc = roxmltree::Document::parse(&text).expect("side view is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let count = |name: &str| {
        doc.descendants()
            .filter(|n| n.tag_name().name() == name)
            .count()
    };
    // Three truth touchdowns plus the legend's sample circle.
    assert_eq!(count("circle"), 3 + 1);
    assert!(text.contains("early touchdowns, estimated (1)"), "legend");
    assert!(text.contains("late touchdowns, estimated (1)"), "legend");
    let text = std::fs::read_to_string(&att).expect("read");
    let doc = roxmltree::Document::parse(&text).expect("attitude is XML");
    let lines = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "polyline")
        .count();
    // 3 + 3 + 2 series, each with its legend sample, plus the axes.
    assert!(lines >= 16, "{lines} polylines");
    for label in ["roll (rad)", "pitch (rad)", "height (m)", "support plane"] {
        assert!(text.contains(label), "{label} missing");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
