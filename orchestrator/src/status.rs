//! `stairdog status`: live table of every service of a run, from heartbeats only.

use crate::runfile::RunFile;
use anyhow::{Result, bail};
use sd_runtime::{LatestSubscriber, Received, open_node};
use shm_types::{HeartbeatV2, ServiceId, ServiceState, topics};
use std::time::{Duration, Instant};

/// Prints the status of one run (or every live run) once or every `interval`.
pub fn run(
    prefix: Option<String>,
    once: bool,
    interval: Duration,
    shutdown: &std::sync::atomic::AtomicBool,
) -> Result<()> {
    let runs: Vec<RunFile> = RunFile::list_live();
    let run = match prefix {
        Some(p) => runs.into_iter().find(|r| r.prefix == p),
        None => runs.into_iter().next_back(),
    };
    let Some(run) = run else {
        bail!("no live stairdog run found (start one with `stairdog up --config FILE`)")
    };
    let node = open_node(&run.prefix, "status")?;
    let ids: Vec<ServiceId> = run
        .services
        .iter()
        .filter_map(|s| ServiceId::from_binary_name(s))
        .collect();
    let mut subs = Vec::new();
    for id in &ids {
        subs.push(LatestSubscriber::new(&node, &topics::heartbeat(*id))?);
    }
    let mut last: Vec<Option<(HeartbeatV2, Instant)>> = vec![None; ids.len()];
    let mut rate: Vec<f64> = vec![f64::NAN; ids.len()];
    // Two heartbeats are needed for a rate: sample for a little over two heartbeat periods first.
    let warmup = Duration::from_secs_f64(2.5 / topics::HEARTBEAT_HZ);
    let t0 = Instant::now();
    let mut next_print = t0 + warmup;
    loop {
        for (i, s) in subs.iter_mut().enumerate() {
            if let Received::New(hb) = s.receive() {
                let now = Instant::now();
                if let Some((p, at)) = last[i]
                    && p.pid == hb.pid
                    && hb.cycles >= p.cycles
                {
                    let dt = now.duration_since(at).as_secs_f64();
                    if dt > 0.0 {
                        rate[i] = (hb.cycles - p.cycles) as f64 / dt;
                    }
                }
                last[i] = Some((hb, now));
            }
        }
        if Instant::now() >= next_print {
            print_table(&run, &ids, &last, &rate);
            if once || shutdown.load(std::sync::atomic::Ordering::SeqCst) {
                return Ok(());
            }
            next_print += interval;
        }
        if shutdown.load(std::sync::atomic::Ordering::SeqCst) {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn print_table(
    run: &RunFile,
    ids: &[ServiceId],
    last: &[Option<(HeartbeatV2, Instant)>],
    rate: &[f64],
) {
    println!(
        "run {} (orchestrator pid {})",
        run.prefix, run.orchestrator_pid
    );
    println!(
        "{:<16} {:>8} {:<9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>9} {:>7}",
        "service",
        "pid",
        "state",
        "rate_hz",
        "last_us",
        "max_us",
        "overruns",
        "stale",
        "rejected",
        "age_s"
    );
    for (i, id) in ids.iter().enumerate() {
        match &last[i] {
            Some((hb, at)) => {
                let state = ServiceState::try_from(hb.state)
                    .map(|s| s.as_str().to_ascii_lowercase())
                    .unwrap_or("?".into());
                let age = at.elapsed().as_secs_f64();
                let state = if age > 1.0 {
                    "silent".to_string()
                } else {
                    state
                };
                println!(
                    "{:<16} {:>8} {:<9} {:>9.1} {:>10.1} {:>10.1} {:>9} {:>9} {:>9} {:>7.2}",
                    id.binary_name(),
                    hb.pid,
                    state,
                    rate[i],
                    hb.last_step_ns as f64 / 1e3,
                    hb.max_step_ns as f64 / 1e3,
                    hb.overruns,
                    hb.stale_inputs,
                    hb.rejected_inputs,
                    age
                );
            }
            None => println!("{:<16} {:>8} {:<9}", id.binary_name(), "-", "no-heartbeat"),
        }
    }
    println!("counters (service-specific, named in shm_types/src/counters.rs):");
    for (i, id) in ids.iter().enumerate() {
        if let Some((hb, _)) = &last[i] {
            println!("{:<16} {:?}", id.binary_name(), hb.counters);
        }
    }
    println!();
}
