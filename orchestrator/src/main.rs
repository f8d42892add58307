//! `stairdog`: launch, supervise and inspect a stairdog run.

mod benchmpc;
mod benchstairs;
mod chain_watch;
mod command;
mod cpu_latency;
mod deploy;
mod fault_watch;
mod faults;
mod notify;
mod operator;
mod placement;
mod poison;
mod policy;
mod profile;
mod record;
mod replay;
mod report;
mod runfile;
mod simcmd;
mod status;
mod supervisor;
mod validate;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use supervisor::{SuperviseEnd, Supervisor, new_prefix};

/// stairdog: a blind stair-climbing quadruped runtime (CyberDog 2 class) on iceoryx2.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Start every process of a deployment file and supervise them until Ctrl-C / SIGTERM.
    Up {
        /// Deployment file. Without it: $STAIRDOG_CONFIG_DIR/stairdog.toml, then
        /// /etc/stairdog/stairdog.toml (scripts/install.sh), then the source tree's
        /// orchestrator/config/sim.toml (the simulated robot); the first that exists.
        #[arg(long)]
        config: Option<PathBuf>,
        /// iceoryx2 prefix for the run (default: a fresh unique one).
        #[arg(long)]
        prefix: Option<String>,
        /// Load and validate the deployment (and the files it names), print where it was
        /// found, start nothing.
        #[arg(long)]
        check: bool,
    },
    /// Show each service of a live run: pid, state, rate, cycle times (from heartbeats).
    Status {
        /// Prefix of the run (default: the newest live run).
        #[arg(long)]
        prefix: Option<String>,
        /// Print once and exit instead of refreshing.
        #[arg(long)]
        once: bool,
        /// Refresh period in milliseconds.
        #[arg(long, default_value_t = 1000)]
        interval_ms: u64,
    },
    /// Send a new operator command to a live run (mode, speeds, heights, gait; what is not
    /// given stays as it is). It is done when the supervisor publishes it; commands outside the
    /// robot's range are refused with the limits. Also stands up a robot held down after a
    /// loss (`recover = "stay_down"`).
    Command(command::CommandArgs),
    /// Run the whole stack against the MuJoCo robot for a while and print a summary.
    /// Exit code 0 when the run completed, whatever the robot did.
    Sim(Box<simcmd::SimArgs>),
    /// Run lockstep trot scenarios (flat, 10 deg slope) and score the estimators against ground
    /// truth: velocity, relative height, touchdown latency, contact precision/recall, slope.
    ValidateEstimation(validate::ValidateArgs),
    /// Benchmark the MPC solver (clarabel) against a reference QP solver on a synthetic trot
    /// sequence (0.5 m/s, gait changes, a stair-like pitch reference, pushes). Build with --release.
    /// With --live, drive the mpc_solver process at a fixed request rate instead.
    BenchMpc(benchmpc::BenchArgs),
    /// Run one stair flight (--rise, --run, --steps, --down) over seeds S..S+K-1, each world
    /// randomised by its seed, in parallel lockstep runs; print a table of the per-seed
    /// verdicts (success = every step crossed, exit reached, no fall, no trunk contact,
    /// |roll|, |pitch| <= 0.6 rad, no safety stop). The mode defaults to `stairs`, the blind
    /// stair gait; `--mode walk` measures the flat trot on the same flights as a baseline.
    BenchStairs(benchstairs::BenchStairsArgs),
    /// Profile a realtime run (the `sim` flags, --clock realtime): latency per stage of the
    /// 2 ms tick from the message headers, end to end, MPC request -> solution, each service's
    /// step compute and CPU time per tick, deadline misses with the stage that caused each,
    /// against the machine's floor (a 2 ms absolute-sleep probe) in the same run. Writes
    /// report.json and SVG pictures into --out.
    Profile(Box<profile::ProfileArgs>),
    /// Feed a recording (`sim --record FILE.mcap`) to one service's core offline and say whether
    /// its outputs are byte-identical to the recorded ones (exit code 1 when not).
    Replay(replay::ReplayArgs),
}

fn main() {
    if let Err(e) = real_main() {
        eprintln!("stairdog: error: {e:#}");
        std::process::exit(1);
    }
}

fn real_main() -> Result<()> {
    let cli = Cli::parse();
    let shutdown = Arc::new(AtomicBool::new(false));
    let flag = shutdown.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("cannot install the signal handler")?;
    match cli.command {
        Cmd::Up {
            config,
            prefix,
            check,
        } => {
            let config = sd_runtime::lookup::find_config(
                config.as_deref(),
                "stairdog.toml",
                &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml"),
            )?;
            if check {
                let d = deploy::Deployment::load(&config)?;
                d.check_operator_limits()?;
                println!(
                    "{}: valid, {} services: {}",
                    config.display(),
                    d.services.len(),
                    d.services
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                return Ok(());
            }
            up(&config, prefix, shutdown)
        }
        Cmd::Status {
            prefix,
            once,
            interval_ms,
        } => status::run(prefix, once, Duration::from_millis(interval_ms), &shutdown),
        Cmd::Command(a) => command::run(&a),
        Cmd::BenchMpc(a) => benchmpc::run(&a, &shutdown),
        Cmd::BenchStairs(a) => benchstairs::run(&a, shutdown),
        Cmd::ValidateEstimation(a) => validate::run(&a, shutdown),
        Cmd::Profile(a) => profile::run(&a, shutdown),
        Cmd::Replay(a) => replay::run(&a),
        Cmd::Sim(a) => {
            let j = simcmd::run(&a, shutdown)?;
            if a.json {
                println!("{j}");
            } else {
                simcmd::print_readable(&j);
                faults::print_readable(&j);
            }
            Ok(())
        }
    }
}

fn up(config: &std::path::Path, prefix: Option<String>, shutdown: Arc<AtomicBool>) -> Result<()> {
    let deployment = deploy::Deployment::load(config)?;
    deployment.check_operator_limits()?;
    let prefix = prefix.unwrap_or_else(new_prefix);
    sd_runtime::validate_prefix(&prefix)?;
    let mut sup = Supervisor::new(deployment, prefix.clone(), shutdown, false)?;
    sup.notify_systemd();
    if let Err(e) = sup.start_all() {
        // start_all stopped what it had started; the domain's files must go too.
        let _ = sup.finish();
        return Err(e);
    }
    eprintln!(
        "[stairdog] run {prefix} ({}): all {} services up{}; Ctrl-C stops",
        config.display(),
        sup.services.len(),
        sup.cpu_latency()
            .describe()
            .map_or_else(String::new, |w| format!(", {w}"))
    );
    let end = sup.supervise(None);
    sup.stop_all();
    let left = sup.finish();
    eprintln!("[stairdog] run {prefix} stopped ({end:?}); removed {left} leftover shm files");
    match end {
        SuperviseEnd::Failed(why) => anyhow::bail!("run failed: {why}"),
        _ => Ok(()),
    }
}
