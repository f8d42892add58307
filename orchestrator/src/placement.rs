//! Which CPUs the service processes run on.
//!
//! - **Lockstep** (`run.lockstep_one_cpu`): the whole stack on one CPU. A lockstep tick is a
//!   chain of hand-offs (simulator -> driver -> contact_terrain -> estimator -> planner ->
//!   driver -> simulator, the MPC beside it), only one process runs at a time, and every
//!   hand-off is a wake-up: across CPUs that is an inter-processor interrupt (14-30 us on this
//!   VM, NOTES.md), on the same CPU a local switch (~4 us). Measured (docs/profile/README.md,
//!   2026-12-24 (night)): the same 24 s flat trot 5.7-6.7 s of wall time spread over two CPUs,
//!   3.0-4.7 s on one (median 3.2 s), with identical truth logs. Parallel runs (bench-stairs jobs, tests) each
//!   claim a different CPU: a lock file per CPU in the temp directory, held (flock) for the
//!   run's lifetime and released by the kernel when the orchestrator exits, however it exits.
//!   With every CPU claimed a run is not pinned at all (the old behaviour, slower, same results).
//! - **Any clock**: a service's `cpus` in the deployment file (on the robot: the chain on one
//!   core, the MPC on another). Lockstep pinning, when on, overrides it. The single-process
//!   pipeline pins each service thread the same way.
//!
//! A child inherits the set from the thread that forks it, so every thread it starts has it.

use anyhow::{Context, Result, bail};
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::unistd::Pid;
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};

use crate::deploy::{Deployment, ServiceSpec};
use sd_runtime::ClockMode;

/// The CPUs this process may run on (its affinity: taskset, systemd's CPUAffinity, cgroups).
pub fn allowed_cpus() -> Result<Vec<usize>> {
    let set = sched_getaffinity(Pid::from_raw(0)).context("sched_getaffinity")?;
    Ok((0..CpuSet::count())
        .filter(|&c| set.is_set(c).unwrap_or(false))
        .collect())
}

/// One CPU held for one lockstep run; released when dropped (or when the process dies).
#[derive(Debug)]
pub struct CpuClaim {
    pub cpu: usize,
    _lock: File,
}

/// The lock file of `cpu` in `dir`.
fn lock_path(dir: &Path, cpu: usize) -> PathBuf {
    dir.join(format!("stairdog-lockstep-cpu{cpu}.lock"))
}

/// Claims the first CPU of `allowed` that no other run holds; None when every one is held
/// (or no lock file can be opened).
pub fn claim_cpu(dir: &Path, allowed: &[usize]) -> Option<CpuClaim> {
    allowed.iter().find_map(|&cpu| {
        let path = lock_path(dir, cpu);
        // Another user's file (0644) opens read-only; flock needs no write access.
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .or_else(|_| File::open(&path))
            .ok()?;
        file.try_lock().ok()?;
        Some(CpuClaim { cpu, _lock: file })
    })
}

/// A service's `cpus` must be CPUs this process may use: a typo or a file written for another
/// computer is refused at start, not left to the scheduler.
pub fn check_cpus(service: &str, cpus: &[usize], allowed: &[usize]) -> Result<()> {
    if let Some(c) = cpus.iter().find(|c| !allowed.contains(c)) {
        bail!(
            "service {service:?}: cpus = {cpus:?}: CPU {c} is not one this process may use \
             (allowed: {allowed:?}; see taskset, systemd's CPUAffinity)"
        );
    }
    Ok(())
}

/// A service's own `cpus` (its realtime placement), checked against `allowed`.
pub fn service_cpus(s: &ServiceSpec, allowed: &[usize]) -> Result<Option<Vec<usize>>> {
    if let Some(cpus) = &s.cpus {
        check_cpus(&s.name, cpus, allowed)?;
    }
    Ok(s.cpus.clone())
}

/// The calling thread runs on `cpus` from now on (a service that is a thread: `stairdog profile
/// --single-process`).
pub fn pin_current_thread(cpus: &[usize]) -> Result<()> {
    sched_setaffinity(Pid::from_raw(0), &cpu_set(cpus)?)
        .with_context(|| format!("sched_setaffinity({cpus:?})"))
}

fn cpu_set(cpus: &[usize]) -> Result<CpuSet> {
    let mut set = CpuSet::new();
    for &c in cpus {
        set.set(c).with_context(|| format!("CPU {c}"))?;
    }
    Ok(set)
}

/// The CPU placement of one run's services (in deployment order).
#[derive(Debug)]
pub struct Placement {
    sets: Vec<Option<CpuSet>>,
    claim: Option<CpuClaim>,
}

impl Placement {
    /// Lockstep with `run.lockstep_one_cpu`: claims a CPU for the whole stack. Otherwise each
    /// service's `cpus`, checked against the CPUs this process may use.
    /// `quiet`: no notice when a lockstep run finds no free CPU (bench-stairs' table).
    pub fn new(d: &Deployment, quiet: bool) -> Result<Self> {
        Self::with_lock_dir(d, &std::env::temp_dir(), quiet)
    }

    /// [`Placement::new`] with the CPU lock files in `lock_dir`.
    fn with_lock_dir(d: &Deployment, lock_dir: &Path, quiet: bool) -> Result<Self> {
        let allowed = allowed_cpus()?;
        let one_cpu = d.run.clock == ClockMode::Lockstep && d.run.lockstep_one_cpu;
        let claim = one_cpu.then(|| claim_cpu(lock_dir, &allowed)).flatten();
        if one_cpu && claim.is_none() && !quiet {
            eprintln!(
                "[stairdog] every CPU ({allowed:?}) is held by another lockstep run: this one \
                 is not pinned (slower, same results)"
            );
        }
        let mut sets = Vec::with_capacity(d.services.len());
        for s in &d.services {
            // A pinned lockstep run: its one CPU, or nothing when none was free (the services'
            // realtime placement would crowd the run that holds those CPUs).
            let cpus = if one_cpu {
                claim.as_ref().map(|c| vec![c.cpu])
            } else {
                service_cpus(s, &allowed)?
            };
            sets.push(cpus.as_deref().map(cpu_set).transpose()?);
        }
        Ok(Self { sets, claim })
    }

    /// The CPU the whole lockstep stack runs on, if it is pinned.
    pub fn lockstep_cpu(&self) -> Option<usize> {
        self.claim.as_ref().map(|c| c.cpu)
    }

    /// Starts service `i`'s process on its CPUs: a forked child inherits the affinity of the
    /// thread that forks it, so the calling thread takes the service's set for the spawn and
    /// gets its own back after (no code between fork and exec; the orchestrator itself stays
    /// where it was).
    pub fn spawn(&self, i: usize, cmd: &mut Command) -> Result<Child> {
        let Some(set) = self.sets.get(i).copied().flatten() else {
            return Ok(cmd.spawn()?);
        };
        let me = Pid::from_raw(0);
        let own = sched_getaffinity(me).context("sched_getaffinity")?;
        sched_setaffinity(me, &set).context("sched_setaffinity")?;
        let child = cmd.spawn();
        // A started child is returned whatever happens here: an error would leave it running
        // unsupervised. Failing to restore only leaves the orchestrator on the service's CPUs.
        if let Err(e) = sched_setaffinity(me, &own) {
            eprintln!("[stairdog] could not restore the orchestrator's CPU affinity: {e}");
        }
        Ok(child?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sdcpu_{tag}_{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("dir");
        d
    }

    #[test]
    fn parallel_runs_claim_different_cpus_until_none_is_left() {
        let dir = temp_dir("claim");
        let a = claim_cpu(&dir, &[0, 1]).expect("first");
        let b = claim_cpu(&dir, &[0, 1]).expect("second");
        assert_eq!((a.cpu, b.cpu), (0, 1));
        assert!(claim_cpu(&dir, &[0, 1]).is_none(), "both held");
        // A run that ends gives its CPU back.
        drop(a);
        assert_eq!(claim_cpu(&dir, &[0, 1]).map(|c| c.cpu), Some(0));
        drop(b);
        std::fs::remove_dir_all(&dir).expect("cleanup");
    }

    fn sim_deployment(clock: ClockMode) -> Deployment {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut d = Deployment::load(&root.join("orchestrator/config/sim.toml")).expect("sim");
        d.run.clock = clock;
        d
    }

    #[test]
    fn a_lockstep_run_puts_every_service_on_its_cpu_or_none_when_all_are_held() {
        let dir = temp_dir("placement");
        let allowed = allowed_cpus().expect("affinity");
        let d = sim_deployment(ClockMode::Lockstep);
        let p = Placement::with_lock_dir(&d, &dir, true).expect("placement");
        let cpu = p.lockstep_cpu().expect("a free CPU");
        let one = cpu_set(&[cpu]).expect("set");
        assert!(p.sets.iter().all(|s| *s == Some(one)), "{:?}", p.sets);
        // Every CPU held (this run's and the others'): not pinned, and no service's realtime
        // `cpus` either.
        let others: Vec<_> = allowed
            .iter()
            .filter_map(|_| claim_cpu(&dir, &allowed))
            .collect();
        assert_eq!(others.len() + 1, allowed.len());
        let crowded = Placement::with_lock_dir(&d, &dir, true).expect("placement");
        assert_eq!(crowded.lockstep_cpu(), None);
        assert!(crowded.sets.iter().all(Option::is_none));
        // Realtime: the deployment's `cpus` (sim.toml names CPUs 0 and 1).
        if allowed.contains(&0) && allowed.contains(&1) {
            let rt = Placement::with_lock_dir(&sim_deployment(ClockMode::Realtime), &dir, true)
                .expect("placement");
            assert_eq!(rt.lockstep_cpu(), None);
            assert!(rt.sets.iter().all(Option::is_some));
        }
        drop((p, others, crowded));
        std::fs::remove_dir_all(&dir).expect("cleanup");
    }

    #[test]
    fn a_pinned_thread_runs_on_its_cpu_alone() {
        let cpu = *allowed_cpus().expect("affinity").last().expect("a CPU");
        let list = std::thread::spawn(move || {
            pin_current_thread(&[cpu]).expect("pin");
            let status = std::fs::read_to_string("/proc/thread-self/status").expect("status");
            status
                .lines()
                .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
                .map(|v| v.trim().to_owned())
        })
        .join()
        .expect("thread");
        assert_eq!(list, Some(cpu.to_string()));
    }

    #[test]
    fn a_service_cpu_outside_the_allowed_set_is_refused_by_name() {
        assert!(check_cpus("mpc_solver", &[1], &[0, 1]).is_ok());
        let e = check_cpus("mpc_solver", &[0, 3], &[0, 1]).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("mpc_solver") && msg.contains("CPU 3"), "{msg}");
    }

    #[test]
    fn a_service_starts_on_its_cpus_and_the_orchestrator_keeps_its_own() {
        let allowed = allowed_cpus().expect("affinity");
        let cpu = *allowed.last().expect("a CPU");
        let own_before = allowed_cpus().expect("affinity");
        let p = Placement {
            sets: vec![Some(cpu_set(&[cpu]).expect("set")), None],
            claim: None,
        };
        let list = |i: usize| {
            let mut cmd = Command::new("grep");
            cmd.args(["Cpus_allowed_list", "/proc/self/status"])
                .stdout(std::process::Stdio::piped());
            let out = p.spawn(i, &mut cmd).expect("spawn").wait_with_output();
            let text = String::from_utf8(out.expect("output").stdout).expect("utf8");
            text.split(':').nth(1).map(str::trim).map(str::to_owned)
        };
        assert_eq!(list(0), Some(cpu.to_string()));
        // A service without a set inherits the orchestrator's, which the spawn left unchanged.
        assert_eq!(allowed_cpus().expect("affinity"), own_before);
        let inherited = list(1).expect("a list");
        if own_before.len() > 1 {
            assert_ne!(inherited, cpu.to_string(), "the pinned set leaked");
        }
    }
}
