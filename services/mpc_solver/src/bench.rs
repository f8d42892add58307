//! Benchmark (not a test): a synthetic closed-loop trot with gait changes, a stair-like pitch
//! reference, a turning segment and pushes, solved by clarabel and by the quadprog reference on
//! identical requests. Timing is wall time per `solve` call (including QP assembly). The run
//! alternates in blocks of `BLOCK_SOLVES` requests: clarabel runs a block of the closed loop
//! alone, then the reference solves that block's recorded requests. Within a block neither
//! solver's timing includes the other evicting its data from the caches (only a block's first
//! solve follows the other solver), and both solvers see the same phases of a shared host,
//! whose speed varies by tens of percent over seconds (README.md, "Benchmark").

use crate::params::MpcParams;
use crate::problem::MpcOutput;
use crate::reference::ReferenceSolver;
use crate::scenario::TrotScenario;
use crate::solver::{MpcSetupError, MpcSolver};
use sd_runtime::percentile::Percentiles;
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

/// Requests per block (see the module doc): 0.2 % of the solves follow the other solver.
pub const BLOCK_SOLVES: usize = 500;

/// A block's reference median within this factor of the fastest block's counts as a quiet
/// host phase for `clarabel_quiet_host`.
pub const QUIET_HOST_FACTOR: f64 = 1.1;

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

/// One block of the run (see `BenchReport::blocks`).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct BlockStats {
    /// Requests in the block.
    pub solves: usize,
    /// clarabel median.
    pub clarabel_p50_us: f64,
    /// clarabel 99th percentile.
    pub clarabel_p99_us: f64,
    /// Reference median.
    pub reference_p50_us: f64,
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
    /// clarabel's updates in place (as `clarabel_steady`) in the blocks in which the
    /// reference's median was within `QUIET_HOST_FACTOR` of its fastest block's: the steady
    /// state with the host's slow phases left out, chosen by the other solver's timing, never
    /// by clarabel's. Reported beside `clarabel`, not instead of it.
    pub clarabel_quiet_host: SolverStats,
    /// Per block of `BLOCK_SOLVES` requests, in run order: both solvers' medians and clarabel's
    /// 99th percentile (us). The reference's median tracks the host's speed.
    pub blocks: Vec<BlockStats>,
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

/// Solve times are recorded at ns resolution (us values x 1000).
const NS_PER_US: f64 = 1e3;
/// Force differences are recorded at nN resolution.
const NN_PER_N: f64 = 1e9;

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

    fn extend(&mut self, other: &Tally) {
        self.times_us.extend_from_slice(&other.times_us);
        self.iterations += other.iterations;
        self.failures += other.failures;
    }

    fn stats(&self) -> SolverStats {
        let t = Percentiles::of_f64(self.times_us.iter().copied(), NS_PER_US);
        let n = self.times_us.len();
        SolverStats {
            p50_us: t.quantile_f64(0.5, NS_PER_US),
            p99_us: t.quantile_f64(0.99, NS_PER_US),
            max_us: t.quantile_f64(1.0, NS_PER_US),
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
    let mut builds_c = Tally::default();
    let (mut sum_ratio, mut n_ratio, mut max_viol) = (0.0, 0usize, 0.0f64);
    let mut requests = Vec::with_capacity(BLOCK_SOLVES);
    let mut answers = Vec::with_capacity(BLOCK_SOLVES);
    let mut diffs = Vec::with_capacity(cfg.solves);
    // (clarabel, clarabel's updates in place, reference) per block, in run order.
    let mut blocks: Vec<[Tally; 3]> = Vec::with_capacity(cfg.solves / BLOCK_SOLVES + 1);
    for start in (0..cfg.solves).step_by(BLOCK_SOLVES) {
        let end = (start + BLOCK_SOLVES).min(cfg.solves);
        let [mut block_c, mut steady_c, mut block_r] =
            [(); 3].map(|_| Tally::with_capacity(end - start));
        requests.clear();
        answers.clear();
        // clarabel alone in the closed loop (as in its own process); requests and answers kept.
        for i in start..end {
            let inp = scenario.request(i);
            let builds_before = solver.counters().cache_misses;
            let t0 = Instant::now();
            let st_c = solver.solve(&inp, &mut out_c);
            let us = t0.elapsed().as_secs_f64() * 1e6;
            let built = solver.counters().cache_misses > builds_before;
            block_c.add(us, out_c.iterations, st_c.is_usable());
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
        // The reference on the same requests, timed the same way.
        for (inp, answer) in requests.iter().zip(&answers) {
            let t1 = Instant::now();
            let st_r = reference.solve(inp, &mut out_r);
            let us = t1.elapsed().as_secs_f64() * 1e6;
            block_r.add(us, out_r.iterations, st_r.is_usable());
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
        blocks.push([block_c, steady_c, block_r]);
    }
    let [mut all_c, mut steady_c, mut all_r, mut quiet_c] = [(); 4].map(|_| Tally::default());
    let block_stats: Vec<BlockStats> = blocks
        .iter()
        .map(|[c, _, r]| {
            let (c, r) = (c.stats(), r.stats());
            BlockStats {
                solves: c.solves,
                clarabel_p50_us: c.p50_us,
                clarabel_p99_us: c.p99_us,
                reference_p50_us: r.p50_us,
            }
        })
        .collect();
    let fastest = block_stats
        .iter()
        .map(|b| b.reference_p50_us)
        .fold(f64::INFINITY, f64::min);
    for ([c, steady, r], b) in blocks.iter().zip(&block_stats) {
        all_c.extend(c);
        steady_c.extend(steady);
        all_r.extend(r);
        if b.reference_p50_us <= QUIET_HOST_FACTOR * fastest {
            quiet_c.extend(steady);
        }
    }
    let clarabel = all_c.stats();
    let reference_stats = all_r.stats();
    let diff_dist = Percentiles::of_f64(diffs.iter().copied(), NN_PER_N);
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
        clarabel_quiet_host: quiet_c.stats(),
        blocks: block_stats,
        max_force_diff_n: diffs.iter().copied().fold(0.0, f64::max),
        p99_force_diff_n: diff_dist.quantile_f64(0.99, NN_PER_N),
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

impl BenchReport {
    /// A readable table of the report (what `stairdog bench-mpc` prints without `--json`).
    pub fn summary(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        if let Some(e) = &self.error {
            let _ = writeln!(s, "bench-mpc could not run: {e}");
            return s;
        }
        let _ = writeln!(
            s,
            "horizon {}, {} solves, {} form, blocks of {BLOCK_SOLVES}",
            self.horizon, self.solves, self.formulation
        );
        let _ = writeln!(
            s,
            "{:<22} {:>9} {:>9} {:>9} {:>10} {:>8} {:>7}",
            "", "p50 us", "p99 us", "max us", "iterations", "failures", "solves"
        );
        let rows = [
            ("clarabel", &self.clarabel),
            ("  updated in place", &self.clarabel_steady),
            ("    quiet-host blocks", &self.clarabel_quiet_host),
            ("  solver builds", &self.clarabel_builds),
            ("reference (quadprog)", &self.reference),
        ];
        for (name, st) in rows {
            let _ = writeln!(
                s,
                "{name:<22} {:>9.0} {:>9.0} {:>9.0} {:>10.2} {:>8} {:>7}",
                st.p50_us, st.p99_us, st.max_us, st.mean_iterations, st.failures, st.solves
            );
        }
        let _ = writeln!(
            s,
            "clarabel / reference: p50 {:.2}, p99 {:.2}",
            self.ratio_p50, self.ratio_p99
        );
        let _ = writeln!(
            s,
            "first-step forces vs reference: max {:.3} N, p99 {:.3} N; mean sum f_z / m g {:.3}; \
             largest friction violation {:.2e} N",
            self.max_force_diff_n,
            self.p99_force_diff_n,
            self.mean_sum_fz_over_mg,
            self.max_friction_violation_n
        );
        let _ = writeln!(
            s,
            "solver cache: {} updates in place, {} builds",
            self.cache_hits, self.cache_misses
        );
        let _ = write!(s, "blocks (reference p50 -> clarabel p50 / p99, us):");
        for (i, b) in self.blocks.iter().enumerate() {
            if i % 5 == 0 {
                let _ = write!(s, "\n ");
            }
            let _ = write!(
                s,
                " {:>4.0} -> {:>4.0} / {:>5.0} |",
                b.reference_p50_us, b.clarabel_p50_us, b.clarabel_p99_us
            );
        }
        s.push('\n');
        s
    }
}
