//! Process-level tests of what a run leaves behind besides its summary: the pictures of the run
//! folder, the MCAP recording (`--record`) and the candump log (`--candump`), from one short
//! lockstep run on a stairs world.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use serde_json::Value;
use stairdog::{sim_json, unique_prefix};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// Rising edges of the four foot-contact bits of truth.csv (the touchdowns the side view marks).
fn truth_touchdowns(truth: &str) -> usize {
    let mut lines = truth.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = header
        .iter()
        .position(|c| *c == "contacts")
        .expect("contacts");
    let masks: Vec<u32> = lines
        .map(|l| l.split(',').nth(col).expect("cell").parse().expect("mask"))
        .collect();
    masks
        .windows(2)
        .map(|w| (w[1] & !w[0]).count_ones() as usize)
        .sum()
}

fn check_pictures(dir: &Path, j: &Value) {
    let pics: Vec<&str> = j["pictures"]
        .as_array()
        .expect("pictures")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(pics.len(), 2, "{pics:?}");
    let side = std::fs::read_to_string(dir.join("side_view.svg")).expect("side view");
    let doc = roxmltree::Document::parse(&side).expect("side view is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let circles = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "circle")
        .count();
    let truth = std::fs::read_to_string(dir.join("truth.csv")).expect("truth");
    let n = truth_touchdowns(&truth);
    assert!(n > 0, "the robot lands on its feet");
    assert_eq!(circles, n + 1, "every touchdown and the legend's sample");
    assert!(side.contains("stairs as built"), "the flight is drawn");
    assert!(
        side.contains("early touchdowns, estimated ("),
        "estimates used"
    );
    let att = std::fs::read_to_string(dir.join("attitude.svg")).expect("attitude");
    let doc = roxmltree::Document::parse(&att).expect("attitude is XML");
    assert!(
        doc.descendants()
            .filter(|n| n.tag_name().name() == "polyline")
            .count()
            >= 8,
        "every series"
    );
    assert!(att.contains("support plane"));
}

/// Every channel of the file with its message count and the size of its messages.
fn read_mcap(path: &Path) -> BTreeMap<String, (u64, usize)> {
    let bytes = std::fs::read(path).expect("mcap");
    let mut seen: BTreeMap<String, (u64, usize)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap stream") {
        let m = m.expect("message");
        let e = seen
            .entry(m.channel.topic.clone())
            .or_insert((0, m.data.len()));
        assert_eq!(
            e.1,
            m.data.len(),
            "fixed-size messages on {}",
            m.channel.topic
        );
        e.0 += 1;
        let schema = m.channel.schema.as_ref().expect("schema");
        let text = String::from_utf8_lossy(&schema.data);
        assert!(
            text.contains(&format!("size_bytes: {}\n", m.data.len())),
            "{}: {text}",
            m.channel.topic
        );
    }
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("summary");
    let channels: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    for c in channels {
        seen.entry(c).or_insert((0, 0));
    }
    seen
}

#[test]
fn a_recorded_run_has_pictures_an_mcap_file_and_a_candump_log() {
    let dir = std::env::temp_dir().join(unique_prefix("rec"));
    let mcap_path = dir.join("run.mcap");
    let log_path = dir.join("run.log");
    let (j, err) = sim_json(&[
        "--world",
        "stairs",
        "--steps",
        "2",
        "--mode",
        "stand",
        "--duration",
        "2",
        "--record-estimates",
        "--out",
        dir.to_str().unwrap(),
        "--record",
        mcap_path.to_str().unwrap(),
        "--candump",
        log_path.to_str().unwrap(),
    ]);
    let ticks = j["ticks"].as_u64().expect("ticks");
    assert_eq!(ticks, 1000, "{err}");
    check_pictures(&dir, &j);

    // MCAP: every topic a channel, the counts as the recorder counted them, nothing lost.
    let file = read_mcap(&mcap_path);
    let report = j["recording"]["channels"].as_array().expect("channels");
    assert_eq!(file.len(), report.len(), "{file:?}");
    assert_eq!(report.len(), 14 + 7, "data topics and heartbeats");
    for c in report {
        let topic = c["topic"].as_str().expect("topic");
        assert_eq!(c["lost"].as_u64(), Some(0), "{c}");
        assert_eq!(file[topic].0, c["messages"].as_u64().unwrap(), "{topic}");
    }
    // The sim publishes its replies and truth once per tick; the chain answers every tick.
    for t in ["stairdog/sim/can_rx", "stairdog/sim/ground_truth"] {
        assert_eq!(file[t].0, ticks, "{t}");
    }
    for t in [
        "stairdog/sim/can_tx",
        "stairdog/sensor_frame",
        "stairdog/body_state",
    ] {
        assert!(file[t].0 >= ticks - 1, "{t}: {}", file[t].0);
    }
    assert!(file["stairdog/heartbeat/sim"].0 > 0);

    // candump: every line parses, one per frame, and can-utils' log2asc converts it.
    let text = std::fs::read_to_string(&log_path).expect("candump log");
    let frames = j["recording"]["can_frames"].as_u64().expect("frames");
    assert_eq!(text.lines().count() as u64, frames);
    assert!(
        frames >= 2 * 12 * (ticks - 1),
        "12 motors, both ways: {frames}"
    );
    for line in text.lines() {
        let f = candump_line(line);
        assert!(f.starts_with("can"), "{line}");
    }
    let out = Command::new("log2asc")
        .args(["-I", log_path.to_str().unwrap(), "-O"])
        .arg(dir.join("run.asc"))
        .args(["can0", "can1", "can2", "can3"])
        .output()
        .expect("log2asc (can-utils; .ci/run installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let asc = std::fs::read_to_string(dir.join("run.asc")).expect("asc");
    // log2asc writes one line per frame after its header lines.
    let asc_frames = asc.lines().filter(|l| l.contains(" Rx ")).count() as u64;
    assert_eq!(asc_frames, frames, "log2asc converted every frame");

    // Replay: the estimator's core fed from the recording gives its recorded outputs, byte for
    // byte; with another parameter (a changed core) it does not.
    let replay = |extra: &[&str]| {
        Command::new(stairdog::target_bin("stairdog").unwrap())
            .args([
                "replay",
                mcap_path.to_str().unwrap(),
                "--service",
                "estimator",
                "--json",
            ])
            .args(extra)
            .output()
            .expect("stairdog replay")
    };
    let out = replay(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).expect("replay JSON");
    assert_eq!(r["identical"], r["outputs"], "{r}");
    assert!(r["outputs"].as_u64().unwrap() >= ticks - 1, "{r}");
    let shipped = stairdog::repo_root().join("services/estimator/config/estimator.toml");
    let changed = std::fs::read_to_string(shipped)
        .unwrap()
        .replace("foot_height_std_m = 0.03 ", "foot_height_std_m = 0.05 ");
    let changed_path = dir.join("estimator_changed.toml");
    std::fs::write(&changed_path, changed).unwrap();
    let out = replay(&["--config", changed_path.to_str().unwrap()]);
    assert!(
        !out.status.success(),
        "a changed core must not replay identically"
    );
    let r: Value = serde_json::from_slice(&out.stdout).expect("replay JSON");
    assert!(r["first_difference_tick"].as_u64().is_some(), "{r}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The interface of a candump line, after checking its shape `(s.us) iface ID#DATA`.
fn candump_line(line: &str) -> String {
    let parts: Vec<&str> = line.split(' ').collect();
    assert_eq!(parts.len(), 3, "{line}");
    let (s, us) = parts[0]
        .trim_start_matches('(')
        .trim_end_matches(')')
        .split_once('.')
        .expect("time");
    assert!(s.parse::<u64>().is_ok() && us.len() == 6, "{line}");
    let (id, data) = parts[2].split_once('#').expect("#");
    assert!(id.len() == 3 || id.len() == 8, "{line}");
    assert!(data.len() % 2 == 0 && data.len() <= 16, "{line}");
    assert!(u32::from_str_radix(id, 16).is_ok(), "{line}");
    parts[1].to_owned()
}
