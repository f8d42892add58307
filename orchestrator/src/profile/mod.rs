//! `stairdog profile`: one simulated run (the `stairdog sim` flags) with, beside it, an
//! observer of the message headers and a probe of the machine's floor; then the latency report:
//! per stage of the 2 ms tick, end to end, MPC request -> solution, each service's step compute
//! and CPU time per tick, deadline misses with the stage that caused each, a terminal table,
//! `report.json` and pictures in the run folder.

mod deadline;
pub mod observer;
mod plot;
mod probe;
mod procstat;
pub(crate) mod report;
#[cfg(feature = "single-process")]
mod single;
mod ticks;

use crate::simcmd::{RunHook, SimArgs};
use anyhow::{Context, Result, anyhow, bail};
use sd_runtime::ClockMode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// Flags of `stairdog profile`.
#[derive(Debug, Clone, clap::Args)]
pub struct ProfileArgs {
    #[command(flatten)]
    pub sim: SimArgs,
    /// Seconds of sim time at the start left out of the figures (start-up and stand-up).
    #[arg(long, default_value_t = 3.0)]
    pub warmup_s: f64,
    /// Then run the same pipeline again with every service a thread of this process (iceoryx2's
    /// in-process flavour; the same world and seed) and report both, and their e2e p50 ratio.
    #[arg(long)]
    pub single_process: bool,
}

/// The observer and the probe while the run lasts, and what they found.
struct Profiler {
    warmup_ticks: u64,
    timeline_ticks: usize,
    stop: Arc<AtomicBool>,
    observer: Option<JoinHandle<Result<observer::Observed>>>,
    probe: Option<JoinHandle<probe::Floor>>,
    observed: Option<Result<observer::Observed>>,
    floor: Option<probe::Floor>,
}

impl RunHook for Profiler {
    fn started(&mut self, prefix: &str, pids: &[(String, u32)]) -> Result<()> {
        let cfg = observer::ObserverConfig {
            prefix: prefix.to_owned(),
            warmup_ticks: self.warmup_ticks,
            timeline_ticks: self.timeline_ticks,
            // The orchestrator too: the observer and the probe are its threads.
            pids: pids
                .iter()
                .cloned()
                .chain([("stairdog".to_owned(), std::process::id())])
                .collect(),
            live: None,
        };
        self.observer = Some(observer::spawn::<sd_runtime::Ipc>(cfg, self.stop.clone()));
        self.probe = Some(probe::spawn(self.stop.clone()));
        Ok(())
    }

    fn ended(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.observer.take() {
            self.observed = Some(
                h.join()
                    .unwrap_or_else(|_| Err(anyhow!("the observer thread panicked"))),
            );
        }
        if let Some(h) = self.probe.take() {
            self.floor = h.join().ok();
        }
    }
}

/// The single-process pipeline's run of the same flags (`--single-process`).
#[cfg(feature = "single-process")]
fn single_process(
    sim: &SimArgs,
    ticks: usize,
    warmup_ticks: u64,
) -> Result<(observer::Observed, Option<u32>)> {
    let d = crate::simcmd::deployment(sim)?;
    single::run(sim, &d, warmup_ticks, ticks).context("the single-process pipeline")
}

#[cfg(not(feature = "single-process"))]
fn single_process(_: &SimArgs, _: usize, _: u64) -> Result<(observer::Observed, Option<u32>)> {
    bail!("this stairdog was built without the single-process pipeline (feature single-process)")
}

/// Runs the profile; prints the table (or the JSON with `--json`) and writes the run folder.
pub fn run(a: &ProfileArgs, shutdown: Arc<AtomicBool>) -> Result<()> {
    if a.sim.clock != ClockMode::Realtime {
        bail!("stairdog profile measures wall-clock latencies: give it --clock realtime");
    }
    if !(a.warmup_s.is_finite() && a.warmup_s >= 0.0 && a.warmup_s < a.sim.duration) {
        bail!(
            "--warmup-s {}: must be in [0, --duration {})",
            a.warmup_s,
            a.sim.duration
        );
    }
    #[cfg(feature = "single-process")]
    if a.single_process {
        single::scenario_of(&a.sim).context("the single-process pipeline")?;
    }
    let mut sim = a.sim.clone();
    let prefix = sim
        .prefix
        .clone()
        .unwrap_or_else(crate::supervisor::new_prefix);
    sim.prefix = Some(prefix.clone());
    let out = sim
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("stairdog-profile-{prefix}")));
    sim.out = Some(out.clone());
    let ticks = (sim.duration / shm_types::TICK_S).ceil() as usize;
    let mut p = Profiler {
        warmup_ticks: (a.warmup_s / shm_types::TICK_S).round() as u64,
        timeline_ticks: ticks,
        stop: Arc::new(AtomicBool::new(false)),
        observer: None,
        probe: None,
        observed: None,
        floor: None,
    };
    let summary = crate::simcmd::run_with(&sim, shutdown, Some(&mut p))?;
    let observed = p
        .observed
        .take()
        .context("the observer never started")?
        .context("observing the run")?;
    let floor = p.floor.take().context("the floor probe failed")?;
    let mut report = report::build(&observed, &floor, &summary, a.warmup_s);
    if a.single_process {
        let (single, cpu_latency_us) = single_process(&sim, ticks, p.warmup_ticks)?;
        report::add_single_process(&mut report, &single, cpu_latency_us);
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("report.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let pictures = plot::draw(&observed, &floor, &out)?;
    if a.sim.json {
        println!("{report}");
    } else {
        report::print_table(&report);
        for p in &pictures {
            println!("  picture: {}", p.display());
        }
        println!("  report: {}", path.display());
    }
    Ok(())
}
