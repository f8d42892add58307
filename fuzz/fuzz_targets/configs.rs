//! The config parsers (serde + TOML + `validate()`) of every service on arbitrary text: the first
//! byte picks the parser, the rest is the document (invalid UTF-8 is skipped).
//!
//! Invariants: no panic; a config that loads validates again (and the driver's builds its
//! codecs and its core).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    match which % 8 {
        0 => {
            if let Ok(c) = can_driver::DriverConfig::from_toml_str(text, "fuzz.toml") {
                assert!(c.validate().is_ok());
                let _ = c.codecs();
                assert!(can_driver::DriverCore::new(c).is_ok());
            }
        }
        1 => {
            let _ = robot::RobotParams::from_toml_str(text);
        }
        2 => {
            let _ = estimator::EstimatorParams::from_toml_str(text);
        }
        3 => {
            let _ = contact_terrain::ContactTerrainParams::from_toml_str(text);
        }
        4 => {
            let _ = gait_planner::PlannerParams::from_toml_str(text);
        }
        5 => {
            let _ = mpc_solver::MpcParams::from_toml_str(text);
        }
        6 => {
            let _ = sim::SimModelParams::from_toml_str(text, "fuzz.toml");
        }
        _ => {
            let _ = sim::Scenario::from_toml_str(text, "fuzz.toml");
        }
    }
});
