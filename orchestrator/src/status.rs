//! `stairdog status`: live table of every service of a run, from heartbeats only.

use crate::profile::observer::{self, LiveDeadline, ObserverConfig};
use crate::runfile::RunFile;
use anyhow::{Result, bail};
use sd_runtime::{LatestSubscriber, Received, open_node};
use shm_types::{HeartbeatV2, ServiceId, ServiceState, topics};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long `status --once` waits for the first deadline figures at most.
const OBSERVER_WAIT: Duration = Duration::from_millis(1500);

/// The header observer of `stairdog profile`, run for as long as the status is shown: the
/// deadline figures since the status started. Stopped and joined when dropped.
struct LiveObserver {
    live: Arc<Mutex<LiveDeadline>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Result<observer::Observed>>>,
}

impl LiveObserver {
    fn start(prefix: &str) -> Self {
        let live = Arc::new(Mutex::new(LiveDeadline::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let cfg = ObserverConfig {
            prefix: prefix.to_owned(),
            warmup_ticks: 0,
            timeline_ticks: 0,
            pids: Vec::new(),
            live: Some(live.clone()),
        };
        let thread = Some(observer::spawn::<sd_runtime::Ipc>(cfg, stop.clone()));
        LiveObserver { live, stop, thread }
    }

    fn snapshot(&self) -> LiveDeadline {
        self.live.lock().map(|l| l.clone()).unwrap_or_default()
    }
}

impl Drop for LiveObserver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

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
    let deadline = LiveObserver::start(&run.prefix);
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
        // --once: give the observer up to `OBSERVER_WAIT` for its first judged ticks (it opens
        // seven ports first), so a single print has deadline figures.
        let observer_ready =
            !once || deadline.snapshot().ticks > 0 || t0.elapsed() >= OBSERVER_WAIT;
        if Instant::now() >= next_print && observer_ready {
            print_table(&run, &ids, &last, &rate);
            print_deadline(&deadline.snapshot());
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
    // Read again: the supervisor rewrites the run file when it holds the robot down.
    let held = run.reload().and_then(|r| r.held_down);
    if let Some(service) = held {
        println!(
            "robot held down after {service}'s loss (recover = \"stay_down\"): `stairdog command --mode stand` stands it up"
        );
    }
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
    println!("counters:");
    for (i, id) in ids.iter().enumerate() {
        if let Some((hb, _)) = &last[i] {
            for line in counter_lines(*id, &hb.counters, 100) {
                println!("{:<16} {line}", id.binary_name());
            }
        }
    }
    println!();
}

/// The deadline figures since the status started (issue 14's deadline supervision).
fn print_deadline(d: &LiveDeadline) {
    if d.ticks == 0 {
        println!("deadline: no tick seen yet (the figures need the simulator's CAN link)");
        println!();
        return;
    }
    let opt = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{x:.0}"));
    println!(
        "deadline since the status started: {} ticks, {} missed (rolling 1 s {:.2} %, max {:.2} %), e2e p50 {} us p99 {} us, samples not seen {}",
        d.ticks,
        d.misses,
        100.0 * d.rolling_miss_rate,
        100.0 * d.max_rolling_miss_rate,
        opt(d.e2e_p50_us),
        opt(d.e2e_p99_us),
        d.lost_samples
    );
    let by: Vec<String> = d
        .by_stage
        .iter()
        .map(|(s, late, missing, unobserved)| {
            format!("{s} {late} late {missing} missing {unobserved} not observed")
        })
        .collect();
    println!("  misses caused by: {}", by.join(", "));
    for (tick, e2e, cause) in &d.worst {
        println!("  worst: tick {tick}, e2e {} us, {cause}", opt(*e2e));
    }
    println!();
}

/// A service's counters as `name=value` pairs, wrapped into lines of at most `width` characters.
pub fn counter_lines(
    id: ServiceId,
    counters: &[u64; shm_types::HEARTBEAT_COUNTERS],
    width: usize,
) -> Vec<String> {
    let mut lines = vec![String::new()];
    for (name, v) in shm_types::counters::named(id, counters) {
        let item = format!("{name}={v}");
        let line = lines.last_mut().map_or(0, |l| l.len());
        if line > 0 && line + 1 + item.len() > width {
            lines.push(String::new());
        }
        if let Some(l) = lines.last_mut() {
            if !l.is_empty() {
                l.push(' ');
            }
            l.push_str(&item);
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_are_printed_by_name_and_wrapped() {
        let mut c = [0u64; shm_types::HEARTBEAT_COUNTERS];
        c[shm_types::counters::driver::MISSED_COMMANDS] = 4;
        let lines = counter_lines(ServiceId::CanDriver, &c, 60);
        let all = lines.join(" ");
        assert!(
            all.starts_with("missed_commands=4 rejected_frames=0"),
            "{all}"
        );
        assert!(all.contains("safety_damp_entry_tick=0"), "{all}");
        assert!(
            lines.len() > 1 && lines.iter().all(|l| l.len() <= 60),
            "{lines:?}"
        );
    }
}
