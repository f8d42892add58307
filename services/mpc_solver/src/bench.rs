//! Benchmark (not a test): a synthetic closed-loop trot with gait changes, a stair-like pitch
//! reference, a turning segment and pushes, solved by clarabel and by the quadprog reference on
//! identical requests. Timing is wall time per `solve` call (including QP assembly). clarabel
//! runs the closed loop first, alone; the reference then solves the recorded requests, so
//! neither solver's timing includes the other evicting its data from the caches.

use crate::params::MpcParams;
use crate::problem::MpcOutput;
use crate::reference::ReferenceSolver;
use crate::scenario::TrotScenario;
use crate::solver::{MpcSetupError, MpcSolver};
use serde::Serialize;
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// Horizon steps (1..=MAX_HORIZON).
    pub horizon: usize,
    /// Solves per solver.
    pub solves: usize,
    /// MPC step.
    pub dt_s: f64,
    /// Seed of the push generator.
    pub seed: u64,
    /// Solver parameters (formulation selects the clarabel form).
    pub params: MpcParams,
}

impl BenchConfig {
    /// CyberDog 2 defaults, 30 ms steps.
    pub fn new(horizon: usize, solves: usize) -> Self {
        Self {
            horizon,
            solves,
            dt_s: 0.03,
            seed: 7,
            params: MpcParams::cyberdog2_defaults(),
        }
    }
}

/// Timing and outcome of one solver.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SolverStats {
    /// Median solve time.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Worst.
    pub max_us: f64,
    /// Mean iterations.
    pub mean_iterations: f64,
    /// Solves whose status was not usable.
    pub failures: usize,
    /// Solves attempted.
    pub solves: usize,
}

/// Result of `run_benchmark`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BenchReport {
    /// Horizon.
    pub horizon: usize,
    /// Solves.
    pub solves: usize,
    /// clarabel form used ("sparse" / "condensed").
    pub formulation: String,
    /// clarabel, every solve.
    pub clarabel: SolverStats,
    /// clarabel, only the solves that updated a cached solver in place (the steady state).
    pub clarabel_steady: SolverStats,
    /// clarabel, only the solves that first built a solver for their sparsity pattern (the
    /// first sight of each pattern, all in the scenario's first cycle; allocates).
    pub clarabel_builds: SolverStats,
    /// quadprog on the condensed form.
    pub reference: SolverStats,
    /// clarabel p50 / reference p50.
    pub ratio_p50: f64,
    /// clarabel p99 / reference p99.
    pub ratio_p99: f64,
    /// Largest |f_clarabel - f_reference| over first-step force components (N).
    pub max_force_diff_n: f64,
    /// 99th percentile of the per-solve largest first-step force difference (N).
    pub p99_force_diff_n: f64,
    /// Mean over solves of sum(f_z) / (m g), first step, clarabel.
    pub mean_sum_fz_over_mg: f64,
    /// Largest friction-pyramid violation max(|f_xy| - mu f_z) seen in clarabel outputs (N).
    pub max_friction_violation_n: f64,
    /// clarabel solves served by update-in-place.
    pub cache_hits: u64,
    /// clarabel solvers built.
    pub cache_misses: u64,
    /// Setup error, if the bench could not run.
    pub error: Option<String>,
}

/// The `q` quantile (0..=1, nearest rank) of ascending `sorted`; 0 when empty.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let idx = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[idx.min(sorted.len() - 1)]
}

/// Per-solve times, iterations and failures of one solver (or one subset of its solves).
#[derive(Default)]
struct Tally {
    times_us: Vec<f64>,
    iterations: u64,
    failures: usize,
}

impl Tally {
    fn with_capacity(n: usize) -> Self {
        Self {
            times_us: Vec::with_capacity(n),
            ..Self::default()
        }
    }

    fn add(&mut self, us: f64, iterations: u32, usable: bool) {
        self.times_us.push(us);
        self.iterations += u64::from(iterations);
        self.failures += usize::from(!usable);
    }

    fn stats(mut self) -> SolverStats {
        self.times_us.sort_by(f64::total_cmp);
        let (t, n) = (&self.times_us, self.times_us.len());
        SolverStats {
            p50_us: percentile(t, 0.5),
            p99_us: percentile(t, 0.99),
            max_us: t.last().copied().unwrap_or(0.0),
            mean_iterations: if n > 0 {
                self.iterations as f64 / n as f64
            } else {
                0.0
            },
            failures: self.failures,
            solves: n,
        }
    }
}

/// Run the benchmark; never panics (a setup error is reported in `error`).
pub fn run_benchmark(cfg: &BenchConfig) -> BenchReport {
    match run(cfg) {
        Ok(r) => r,
        Err(e) => BenchReport {
            horizon: cfg.horizon,
            error: Some(e.to_string()),
            ..BenchReport::default()
        },
    }
}

fn run(cfg: &BenchConfig) -> Result<BenchReport, MpcSetupError> {
    let p = &cfg.params;
    let mut solver = MpcSolver::new(p.clone())?;
    let mut reference = ReferenceSolver::new(p.clone())?;
    let mg = p.mass_kg * crate::model::GRAVITY_M_S2;
    let mut scenario = TrotScenario::new(p, cfg.horizon, cfg.dt_s, cfg.seed);
    let (mut out_c, mut out_r) = (MpcOutput::default(), MpcOutput::default());
    let (mut all_c, mut steady_c) = (
        Tally::with_capacity(cfg.solves),
        Tally::with_capacity(cfg.solves),
    );
    let (mut builds_c, mut tally_r) = (Tally::default(), Tally::with_capacity(cfg.solves));
    let (mut sum_ratio, mut n_ratio, mut max_viol) = (0.0, 0usize, 0.0f64);
    // Pass 1: clarabel alone in the closed loop (as in its own process: no other solver
    // between two solves to evict its data from the caches). Requests and answers are kept.
    let mut requests = Vec::with_capacity(cfg.solves);
    let mut answers = Vec::with_capacity(cfg.solves);
    for i in 0..cfg.solves {
        let inp = scenario.request(i);
        let builds_before = solver.counters().cache_misses;
        let t0 = Instant::now();
        let st_c = solver.solve(&inp, &mut out_c);
        let us = t0.elapsed().as_secs_f64() * 1e6;
        let built = solver.counters().cache_misses > builds_before;
        all_c.add(us, out_c.iterations, st_c.is_usable());
        let subset = if built { &mut builds_c } else { &mut steady_c };
        subset.add(us, out_c.iterations, st_c.is_usable());
        if st_c.is_usable() {
            sum_ratio += out_c.forces_world_n[0].iter().map(|f| f[2]).sum::<f64>() / mg;
            n_ratio += 1;
            for f in &out_c.forces_world_n[0] {
                max_viol = max_viol.max(f[0].abs().max(f[1].abs()) - inp.mu * f[2]);
            }
            scenario.advance(i, &out_c.forces_world_n[0]);
        } else {
            // Keep the loop going on the reference's answer (untimed here).
            reference.solve(&inp, &mut out_r);
            scenario.advance(i, &out_r.forces_world_n[0]);
        }
        answers.push(st_c.is_usable().then_some(out_c.forces_world_n[0]));
        requests.push(inp);
    }
    // Pass 2: the reference on the same requests, timed the same way.
    let mut diffs = Vec::with_capacity(cfg.solves);
    for (inp, answer) in requests.iter().zip(&answers) {
        let t1 = Instant::now();
        let st_r = reference.solve(inp, &mut out_r);
        tally_r.add(
            t1.elapsed().as_secs_f64() * 1e6,
            out_r.iterations,
            st_r.is_usable(),
        );
        if let (Some(f_c), true) = (answer, st_r.is_usable()) {
            let d = f_c
                .iter()
                .flatten()
                .zip(out_r.forces_world_n[0].iter().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            diffs.push(d);
        }
    }
    let clarabel = all_c.stats();
    let reference_stats = tally_r.stats();
    let mut diffs_sorted = diffs.clone();
    diffs_sorted.sort_by(f64::total_cmp);
    let counters = solver.counters();
    Ok(BenchReport {
        horizon: cfg.horizon,
        solves: cfg.solves,
        formulation: format!("{:?}", p.formulation).to_lowercase(),
        ratio_p50: clarabel.p50_us / reference_stats.p50_us.max(1e-9),
        ratio_p99: clarabel.p99_us / reference_stats.p99_us.max(1e-9),
        clarabel,
        clarabel_steady: steady_c.stats(),
        clarabel_builds: builds_c.stats(),
        reference: reference_stats,
        max_force_diff_n: diffs_sorted.last().copied().unwrap_or(0.0),
        p99_force_diff_n: percentile(&diffs_sorted, 0.99),
        mean_sum_fz_over_mg: if n_ratio > 0 {
            sum_ratio / n_ratio as f64
        } else {
            0.0
        },
        max_friction_violation_n: max_viol,
        cache_hits: counters.cache_hits,
        cache_misses: counters.cache_misses,
        error: None,
    })
}
