//! `stairdog bench-mpc`: the MPC benchmark, in process (clarabel vs the reference solver on the
//! same requests) or `--live` against the real `mpc_solver` process over iceoryx2 at a fixed
//! request rate (the "never behind at 100 Hz" check).

use crate::deploy::find_binary;
use crate::supervisor::new_prefix;
use anyhow::{Context, Result, bail};
use clap::Args;
use mpc_solver::wire::request_from_input;
use mpc_solver::{MpcParams, TrotScenario};
use sd_runtime::clock::{Ticker, now_ns};
use sd_runtime::percentile::Percentiles;
use sd_runtime::{LatestPublisher, LatestSubscriber, Received, doorbell};
use serde_json::json;
use shm_types::{MpcRequestV1, MpcSolutionV1, MpcStatusCode, topics};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Options of `stairdog bench-mpc`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Horizon steps (1..=16).
    #[arg(long, default_value_t = 10)]
    pub horizon: usize,
    /// Solves per solver (in process) or requests sent (--live).
    #[arg(long, default_value_t = 10_000)]
    pub solves: usize,
    /// Seed of the push generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// MPC parameter file.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../services/mpc_solver/config/mpc.toml"))]
    pub config: PathBuf,
    /// Drive the mpc_solver process over shared memory, one request every --period-ms, and
    /// report round-trip latency and how often the answer was not back before the next request.
    #[arg(long)]
    pub live: bool,
    /// Request period for --live (10 ms = MPC every 5 ticks of 2 ms).
    #[arg(long, default_value_t = 10.0)]
    pub period_ms: f64,
    /// --live: run the solver process (and this loop) under SCHED_FIFO at this priority, as on
    /// the robot (needs CAP_SYS_NICE).
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs the benchmark the arguments ask for and prints its report.
pub fn run(a: &BenchArgs, shutdown: &Arc<AtomicBool>) -> Result<()> {
    if a.horizon == 0 || a.horizon > mpc_solver::MAX_HORIZON {
        bail!(
            "--horizon {}: must be in 1..={}",
            a.horizon,
            mpc_solver::MAX_HORIZON
        );
    }
    if a.solves == 0 {
        bail!("--solves must be > 0");
    }
    if !(a.period_ms.is_finite() && (1.0..=1000.0).contains(&a.period_ms)) {
        bail!("--period-ms {}: must be in 1..=1000", a.period_ms);
    }
    let params =
        MpcParams::load(&a.config).with_context(|| format!("loading {}", a.config.display()))?;
    let v = if a.live {
        if !a.json {
            eprintln!(
                "bench-mpc --live: horizon {}, {} requests to the mpc_solver process, one every {} ms...",
                a.horizon, a.solves, a.period_ms
            );
        }
        live(a, &params, shutdown)?
    } else {
        if !a.json {
            eprintln!(
                "bench-mpc: horizon {}, {} solves per solver (clarabel, then the reference, in blocks of {})...",
                a.horizon,
                a.solves,
                mpc_solver::bench::BLOCK_SOLVES
            );
        }
        let report = mpc_solver::run_benchmark(&mpc_solver::BenchConfig {
            horizon: a.horizon,
            solves: a.solves,
            dt_s: 0.03,
            seed: a.seed,
            params,
        });
        if !a.json {
            print!("{}", report.summary());
            if let Some(e) = &report.error {
                bail!("benchmark did not run: {e}");
            }
            return Ok(());
        }
        serde_json::to_value(report)?
    };
    if a.json {
        println!("{v}");
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

/// Kills the solver process when the benchmark ends, however it ends.
struct SolverProcess(Child);

/// Removes the bench's iceoryx2 domain when dropped (a refused `--rt-priority` or a solver that
/// never answered left its `node.0_10_0.global_mgmt` file in /dev/shm).
struct DomainFiles(String);

impl Drop for DomainFiles {
    fn drop(&mut self) {
        let _ = sd_runtime::cleanup_domain(&self.0);
        let _ = sd_runtime::remove_domain_files(&self.0);
    }
}

impl Drop for SolverProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn percentiles_us(v: Vec<f64>) -> serde_json::Value {
    const NS_PER_US: f64 = 1e3;
    let p = Percentiles::of_f64(v, NS_PER_US);
    json!({
        "p50_us": p.quantile_f64(0.5, NS_PER_US),
        "p99_us": p.quantile_f64(0.99, NS_PER_US),
        "max_us": p.quantile_f64(1.0, NS_PER_US),
    })
}

/// The closed loop of the benchmark scenario with the solver process in it: request i is sent
/// at its period boundary (absolute time), the plant advances with the answer if it was
/// published before the next boundary, else with the previous forces (counted as `behind`; an
/// answer published later is a stale one even when this loop, whose wait can return past the
/// deadline, takes it in the same period). Beside it, the machine's floor in the same run:
/// `wake_late` (this loop's wake-up lateness after each boundary), the time each unanswered
/// request had (`behind_budget_us`: less than the period when this loop woke late) and the
/// solver's own solve time of each late answer (one that took longer than the period was
/// stalled, not slow: the solve is pure computation).
/// `answers_tick_mismatch`: answers (matched by `request_seq`) whose header tick is not the tick
/// of the request they answer; the solver echoes it, so it is 0.
fn live(
    a: &BenchArgs,
    params: &MpcParams,
    shutdown: &Arc<AtomicBool>,
) -> Result<serde_json::Value> {
    let prefix = new_prefix();
    // Declared before the node and the solver: dropped after them, on every way out.
    let _domain = DomainFiles(prefix.clone());
    let node = sd_runtime::open_node(&prefix, "bench_mpc")?;
    let mut requests = LatestPublisher::<MpcRequestV1>::new(&node, &topics::MPC_REQUEST)?;
    let mut solutions = LatestSubscriber::<MpcSolutionV1>::new(&node, &topics::MPC_SOLUTION)?;
    let bell = doorbell(&node, &topics::MPC_SOLUTION)?;
    let bell_fds = sd_runtime::wait::FileDescriptorSet::new();
    let _bell_fd = bell_fds
        .add(&bell)
        .map_err(|e| anyhow::anyhow!("waiting for solutions: {e:?}"))?;
    let bin = find_binary("mpc_solver")?;
    let mut cmd = Command::new(&bin);
    if let Some(p) = a.rt_priority {
        sd_runtime::realtime::make_current_thread_realtime(p)?;
        cmd.arg("--rt-priority").arg(p.to_string());
    }
    let child = cmd
        .arg("--prefix")
        .arg(&prefix)
        .arg("--clock")
        .arg("realtime")
        .arg("--config")
        .arg(&a.config)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start {}", bin.display()))?;
    let mut solver = SolverProcess(child);
    let mut scenario = TrotScenario::new(params, a.horizon, 0.03, a.seed);
    // Warm-up: repeat request 0 until the process answers (it may still be starting).
    let mut warm = request_from_input(&scenario.request(0));
    warm.header.t_sensor_ns = now_ns();
    let t_start = now_ns();
    'warm: loop {
        if shutdown.load(Ordering::SeqCst) {
            bail!("interrupted");
        }
        if let Ok(Some(status)) = solver.0.try_wait() {
            bail!("mpc_solver exited during start-up ({status}); its error is above");
        }
        if now_ns() - t_start > 10_000_000_000 {
            bail!("mpc_solver did not answer within 10 s");
        }
        requests.publish(warm)?;
        for _ in 0..100 {
            if let Received::New(_) = solutions.receive() {
                break 'warm;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let period = Duration::from_secs_f64(a.period_ms / 1e3);
    let mut ticker = Ticker::new(period);
    let mut round_trip_us = Vec::with_capacity(a.solves);
    let mut solve_us = Vec::with_capacity(a.solves);
    // The machine's floor in the same run: how late this loop woke after each period boundary
    // (as cyclictest measures), and the solver's own solve time of every answer that came late.
    let mut wake_late_us = Vec::with_capacity(a.solves);
    let mut late_answer_solve_us = Vec::new();
    // Per request behind: the time its answer had (next boundary minus the send time); a loop
    // that woke late left its answer less than the period.
    let mut behind_budget_us = Vec::new();
    let (mut behind, mut unusable, mut wrong_answer) = (0usize, 0usize, 0usize);
    // Answers (matched by request_seq) whose header tick is not the tick of their request.
    let mut tick_mismatch = 0usize;
    let mut forces = [[0.0; 3]; 4];
    for i in 0..a.solves {
        if shutdown.load(Ordering::SeqCst) {
            bail!("interrupted after {i} requests");
        }
        if let Ok(Some(status)) = solver.0.try_wait() {
            bail!("mpc_solver exited after {i} requests ({status})");
        }
        let boundary = ticker.next_deadline_ns();
        ticker.wait();
        wake_late_us.push(now_ns().saturating_sub(boundary) as f64 / 1e3);
        let deadline = ticker.next_deadline_ns();
        let mut req = request_from_input(&scenario.request(i));
        req.header.tick = i as u64 + 1;
        req.header.t_sensor_ns = now_ns();
        let t0 = now_ns();
        requests.publish(req)?;
        let seq = requests.seq();
        let mut answered = false;
        let until = Instant::now() + Duration::from_nanos(deadline.saturating_sub(now_ns()));
        while now_ns() < deadline {
            // To the boundary exactly (`Listener::timed_wait` overshoots by up to a jiffy).
            sd_runtime::wait::until(&bell_fds, &bell, until);
            match solutions.receive() {
                Received::New(s) if s.request_seq == seq => {
                    if s.header.tick != req.header.tick {
                        tick_mismatch += 1;
                    }
                    // Published after the boundary: late, even though this loop only took it
                    // now (its wait can return past the deadline); counted as behind.
                    if s.header.t_publish_ns > deadline {
                        wrong_answer += 1;
                        late_answer_solve_us.push(s.solve_time_us);
                        break;
                    }
                    round_trip_us.push(now_ns().saturating_sub(t0) as f64 / 1e3);
                    solve_us.push(s.solve_time_us);
                    answered = true;
                    let usable = s.status == MpcStatusCode::Solved.as_u8()
                        || s.status == MpcStatusCode::AlmostSolved.as_u8();
                    if usable {
                        forces = s.forces_world_n[0];
                    } else {
                        unusable += 1;
                    }
                    break;
                }
                Received::New(s) => {
                    wrong_answer += 1;
                    late_answer_solve_us.push(s.solve_time_us);
                }
                _ => {}
            }
        }
        if !answered {
            behind += 1;
            behind_budget_us.push(deadline.saturating_sub(t0) as f64 / 1e3);
        }
        scenario.advance(i, &forces);
        if !a.json && (i + 1) % 1000 == 0 {
            eprintln!("  {} / {} requests, {behind} behind", i + 1, a.solves);
        }
    }
    Ok(json!({
        "mode": "live",
        "horizon": a.horizon,
        "period_ms": a.period_ms,
        "rt_priority": a.rt_priority,
        "requests": a.solves,
        "answered": round_trip_us.len(),
        "behind": behind,
        "unusable": unusable,
        "stale_answers": wrong_answer,
        "answers_tick_mismatch": tick_mismatch,
        "round_trip": percentiles_us(round_trip_us),
        "solver_reported_solve": percentiles_us(solve_us),
        "wake_late": percentiles_us(wake_late_us),
        "late_answers_solve_us": late_answer_solve_us,
        "behind_budget_us": behind_budget_us,
        "final_height_m": scenario.state()[5],
    }))
}
