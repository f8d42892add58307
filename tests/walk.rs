//! Process-level closed-loop walking tests (lockstep, whole stack against MuJoCo): stand-up ->
//! force control -> trot. Metrics come from the simulator's ground truth (`truth.csv`), over the
//! steady part of the run, so the stand-up and the gait start do not count.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{sim_json, unique_prefix};
use std::path::Path;

/// Runs `stairdog sim ARGS --out DIR --json`; returns the summary and the truth rows.
fn sim(tag: &str, args: &[&str]) -> (Value, Vec<TruthRow>) {
    let dir = std::env::temp_dir().join(unique_prefix(tag));
    let out_dir = dir.to_str().expect("utf-8 temp dir");
    let (v, _) = sim_json(&[args, &["--out", out_dir]].concat());
    let rows = read_truth(&dir.join("truth.csv"));
    let _ = std::fs::remove_dir_all(&dir);
    (v, rows)
}

/// The columns of `truth.csv` this test needs.
struct TruthRow {
    t_s: f64,
    x_m: f64,
    y_m: f64,
    z_m: f64,
    yaw_rad: f64,
}

fn read_truth(path: &Path) -> Vec<TruthRow> {
    let text = std::fs::read_to_string(path).expect("truth.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name} missing in {header:?}"))
    };
    let (t, x, y, z, yaw) = (
        col("t_s"),
        col("x_m"),
        col("y_m"),
        col("z_m"),
        col("yaw_rad"),
    );
    lines
        .map(|l| {
            let f: Vec<f64> = l
                .split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect();
            TruthRow {
                t_s: f[t],
                x_m: f[x],
                y_m: f[y],
                z_m: f[z],
                yaw_rad: f[yaw],
            }
        })
        .collect()
}

/// Mean forward speed (along the start heading), heading change and mean height over [t0, t1].
fn window(rows: &[TruthRow], t0: f64, t1: f64) -> (f64, f64, f64) {
    let w: Vec<&TruthRow> = rows.iter().filter(|r| r.t_s >= t0 && r.t_s <= t1).collect();
    assert!(w.len() > 100, "window [{t0}, {t1}] s has {} rows", w.len());
    let (a, b) = (w[0], w[w.len() - 1]);
    let (c, s) = (a.yaw_rad.cos(), a.yaw_rad.sin());
    let forward = c * (b.x_m - a.x_m) + s * (b.y_m - a.y_m);
    let vx = forward / (b.t_s - a.t_s);
    let dyaw = (b.yaw_rad - a.yaw_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    let z = w.iter().map(|r| r.z_m).sum::<f64>() / w.len() as f64;
    (vx, dyaw.to_degrees(), z)
}

#[test]
fn stand_then_trot_on_flat_ground_tracks_the_speed() {
    // Stand-up 1.5 s + settle 0.5 s + blend 0.3 s: the trot starts at about 2.3 s.
    let (v, rows) = sim(
        "walkflat",
        &[
            "--world",
            "flat",
            "--duration",
            "6",
            "--mode",
            "walk",
            "--vx",
            "0.3",
        ],
    );
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    assert!(
        v["mpc_solves"].as_u64().unwrap_or(0) > 100,
        "MPC never ran: {v}"
    );
    let (vx, dyaw_deg, z) = window(&rows, 4.0, 6.0);
    assert!((vx - 0.3).abs() <= 0.08, "mean vx {vx} m/s (cmd 0.3): {v}");
    assert!(dyaw_deg.abs() <= 5.0, "heading drift {dyaw_deg} deg");
    assert!((z - 0.25).abs() <= 0.03, "mean trunk height {z} m");
}

#[test]
fn trot_up_a_ten_degree_slope_crosses_it_standing() {
    // The default slope world: a 3 m ramp from x = 0.8 m to 0.8 + 3 cos 10 deg = 3.75 m, then a
    // plateau. At ~0.48 m/s from ~2.3 s the trunk passes the ramp's end after ~10 s.
    let (v, rows) = sim(
        "walkslope",
        &[
            "--world",
            "slope",
            "--slope-deg",
            "10",
            "--duration",
            "12",
            "--mode",
            "walk",
            "--vx",
            "0.5",
        ],
    );
    // `fell` is judged on the height above the terrain, tilt and trunk contact, from the stand-up.
    assert_eq!(v["fell"], Value::Bool(false), "{v}");
    assert_eq!(v["trunk_contacts"].as_u64(), Some(0), "{v}");
    let ramp_end_x_m = 0.8 + 3.0 * 10f64.to_radians().cos();
    let last = rows.last().expect("truth rows");
    assert!(
        last.x_m > ramp_end_x_m + 0.25,
        "trunk at x = {} m, the ramp ends at {ramp_end_x_m} m (the hind legs need to be off it too): {v}",
        last.x_m
    );
    // Standing on the plateau, not lying on it: height above the ground under the trunk.
    let h = v["final_height_above_ground_m"]
        .as_f64()
        .unwrap_or(f64::NAN);
    assert!(
        (h - 0.25).abs() <= 0.03,
        "final height above the plateau {h} m: {v}"
    );
    let z_plateau = 3.0 * 10f64.to_radians().sin();
    assert!(
        (last.z_m - z_plateau - 0.25).abs() <= 0.03,
        "world z {} m",
        last.z_m
    );
}
