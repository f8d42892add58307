//! `cargo run --release -p mpc_solver --example bench_mpc -- [horizon] [solves] [sparse|condensed]`
//! Prints the `BenchReport` as JSON.

use mpc_solver::{BenchConfig, Formulation, run_benchmark};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let horizon = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let solves = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let mut cfg = BenchConfig::new(horizon, solves);
    if args.get(3).map(String::as_str) == Some("condensed") {
        cfg.params.formulation = Formulation::Condensed;
    }
    let rep = run_benchmark(&cfg);
    match serde_json::to_string_pretty(&rep) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("serialise: {e}"),
    }
}
