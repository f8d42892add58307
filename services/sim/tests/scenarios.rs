//! Shipped scenarios and parameter files load, validate and build a world.
#![allow(clippy::expect_used, clippy::unwrap_used)] // tests may panic on setup failure

mod common;

use sim::{Scenario, SimCore, SimModelParams, SimTickOutput, Terrain};

#[test]
fn shipped_scenarios_load_and_build() {
    for name in ["flat", "stairs", "slope"] {
        let cfg = common::config(name);
        assert_eq!(cfg.scenario.name, name);
        let mut core = SimCore::new(cfg).expect("core");
        let mut out = SimTickOutput::default();
        core.step([&[], &[], &[], &[]], &mut out);
        assert!(out.truth.base_pos_world_m[2] > 0.03 && out.truth.base_pos_world_m[2] < 0.2);
        match name {
            "stairs" => {
                assert!(core.mjcf().contains("stair_up_3") && core.mjcf().contains("stair_down_0"))
            }
            "slope" => assert!(core.mjcf().contains("ramp")),
            _ => assert!(!core.mjcf().contains("stair")),
        }
    }
}

#[test]
fn stairs_rise_jitter_is_seeded() {
    let a = common::config("stairs");
    let mut b = a.clone();
    let ca = SimCore::new(a.clone()).expect("a");
    let ca2 = SimCore::new(a).expect("a2");
    assert_eq!(ca.mjcf(), ca2.mjcf());
    b.scenario.seed += 1;
    let cb = SimCore::new(b).expect("b");
    assert_ne!(ca.mjcf(), cb.mjcf());
}

#[test]
fn bad_scenarios_are_rejected_with_the_field_named() {
    let good =
        std::fs::read_to_string(common::crate_dir().join("scenarios/stairs.toml")).expect("read");
    let bad = good.replace("rise_m = 0.10", "rise_m = 0.9");
    let err = Scenario::from_toml_str(&bad, "bad").expect_err("rise too high");
    assert!(err.to_string().contains("terrain.rise_m"), "{err}");
    let unknown = good.replace("steps = 4", "steps = 4\nstep = 3");
    assert!(Scenario::from_toml_str(&unknown, "unknown").is_err());
    let s = Scenario::from_toml_str(&good, "good").expect("good");
    assert!(matches!(
        s.terrain,
        Terrain::Stairs {
            steps: 4,
            down: true,
            ..
        }
    ));
    let params =
        std::fs::read_to_string(common::crate_dir().join("config/sim.toml")).expect("read");
    let bad = params.replace("drop_rate = 0.0", "drop_rate = 1.5");
    let err = SimModelParams::from_toml_str(&bad, "bad").expect_err("rate");
    assert!(err.to_string().contains("bus.drop_rate"), "{err}");
    let unknown = params.replace("substeps = 4", "substeps = 4\nsubstep = 1");
    assert!(SimModelParams::from_toml_str(&unknown, "unknown").is_err());
}
