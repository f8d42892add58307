//! Helpers for the process-level tests in `tests/`: locate the built binaries, make unique run
//! prefixes, start `stairdog` runs and make sure nothing outlives a test.

pub mod faults;

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Repository root (the root package's manifest dir).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shipped simulation deployment (`orchestrator/config/sim.toml`) with its paths, relative
/// to that file, made absolute: the text of a copy a test may edit and write anywhere.
pub fn shipped_sim_deployment() -> Result<String> {
    let path = repo_root().join("orchestrator/config/sim.toml");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}", path.display()))?;
    Ok(text.replace("../../", &format!("{}/", repo_root().display())))
}

/// A binary of the workspace, built into the same target profile directory as this test.
pub fn target_bin(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("current_exe")?;
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .context("unexpected test binary location")?;
    let p = dir.join(name);
    if !p.is_file() {
        bail!(
            "{} not built: run `cargo build --workspace --bins` first (scripts/test.sh does)",
            p.display()
        );
    }
    Ok(p)
}

/// A run prefix unique to this test process and tag.
pub fn unique_prefix(tag: &str) -> String {
    format!("sdt{}{}_", tag, std::process::id() % 1_000_000)
}

/// A `stairdog` child that is killed (with its whole run) if the test panics.
pub struct Run {
    pub child: Option<Child>,
    pub prefix: String,
}

impl Run {
    /// Starts `stairdog up --config FILE --prefix P` with stderr captured to a file.
    pub fn up(config: &str, prefix: &str) -> Result<Run> {
        Self::up_with_env(config, prefix, &[])
    }

    /// [`Run::up`] with extra environment variables (e.g. systemd's `NOTIFY_SOCKET`).
    pub fn up_with_env(config: &str, prefix: &str, env: &[(&str, &str)]) -> Result<Run> {
        let log = std::env::temp_dir().join(format!("{prefix}up.log"));
        let child = Command::new(target_bin("stairdog")?)
            .args(["up", "--config"])
            .arg(repo_root().join(config))
            .args(["--prefix", prefix])
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log)?)
            .spawn()
            .context("spawning stairdog up")?;
        Ok(Run {
            child: Some(child),
            prefix: prefix.into(),
        })
    }

    /// The captured stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(std::env::temp_dir().join(format!("{}up.log", self.prefix)))
            .unwrap_or_default()
    }

    /// Sends a signal to the orchestrator.
    pub fn signal(&self, sig: i32) {
        if let Some(c) = &self.child {
            let _ = Command::new("kill")
                .arg(format!("-{sig}"))
                .arg(c.id().to_string())
                .status();
        }
    }

    /// Waits for the orchestrator to exit; `None` on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            if let Some(Ok(Some(st))) = self.child.as_mut().map(|c| c.try_wait()) {
                self.child = None;
                return Some(st);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(c.id().to_string())
                .status();
            std::thread::sleep(Duration::from_millis(2500));
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Runs `stairdog status --prefix P --once` and returns stdout.
pub fn status_once(prefix: &str) -> Result<String> {
    let out = Command::new(target_bin("stairdog")?)
        .args(["status", "--once", "--prefix", prefix])
        .output()?;
    if !out.status.success() {
        bail!("status failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Pids of live processes whose command line contains `needle`.
pub fn pids_with_arg(needle: &str) -> Vec<u32> {
    let mut v = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return v;
    };
    for e in dir.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == std::process::id() {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(needle) {
                v.push(pid);
            }
        }
    }
    v
}

/// The six services of a run, in start order.
pub const SERVICES: [&str; 6] = [
    "mpc_solver",
    "gait_planner",
    "estimator",
    "contact_terrain",
    "can_driver",
    "sim",
];

/// Counter `name` of `service` in a `stairdog status --once` text (its `service name=value ...`
/// counter lines); `None` if the service or the counter is not there.
pub fn status_counter(status: &str, service: &str, name: &str) -> Option<u64> {
    let key = format!("{name}=");
    status
        .lines()
        .filter(|l| l.split_whitespace().next() == Some(service))
        .flat_map(|l| l.split_whitespace().skip(1))
        .find_map(|item| item.strip_prefix(key.as_str())?.parse().ok())
}

/// Waits until the simulator's clock (its `sim_time_ms` counter) reaches
/// `sim_time_ms`: a wait in simulated time, which a loaded machine cannot shorten.
pub fn wait_sim_time(prefix: &str, sim_time_ms: u64, timeout: Duration) -> String {
    wait_status(prefix, timeout, Duration::from_millis(100), |s| {
        status_counter(s, "sim", "sim_time_ms").is_some_and(|t| t >= sim_time_ms)
    })
    .unwrap_or_else(|last| {
        panic!("sim time below {sim_time_ms} ms after {timeout:?}; last status:\n{last}")
    })
}

/// Polls `stairdog status --once` every `every` until `ready` holds for its text (returned) or
/// `timeout` passes (the last text seen is the error).
fn wait_status(
    prefix: &str,
    timeout: Duration,
    every: Duration,
    ready: impl Fn(&str) -> bool,
) -> Result<String, String> {
    let t0 = Instant::now();
    let mut last = String::new();
    while t0.elapsed() < timeout {
        match status_once(prefix) {
            Ok(s) if ready(&s) => return Ok(s),
            Ok(s) => last = s,
            // Kept: a status that never answers shows why instead of an empty text.
            Err(e) => last = format!("(stairdog status failed: {e:#})"),
        }
        std::thread::sleep(every);
    }
    Err(last)
}

/// Waits until `stairdog status` lists every service as running with a non-zero rate.
pub fn wait_all_running(prefix: &str, timeout: Duration) -> String {
    let all_running = |s: &str| {
        SERVICES.iter().all(|name| {
            s.lines().any(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                // The MPC runs only when the planner asks (force control); the rest tick at 500 Hz.
                let min_rate = if *name == "mpc_solver" { 0.0 } else { 100.0 };
                f.len() >= 4
                    && f[0] == *name
                    && f[2] == "running"
                    && f[3].parse::<f64>().is_ok_and(|r| r >= min_rate)
            })
        })
    };
    wait_status(prefix, timeout, Duration::from_millis(200), all_running).unwrap_or_else(|last| {
        panic!("not all services running after {timeout:?}; last status:\n{last}")
    })
}

/// Runs `stairdog sim ARGS --json` to its end; returns the summary and stderr. A failed run or
/// bad JSON panics with stderr, since every caller is a test.
pub fn sim_json(args: &[&str]) -> (serde_json::Value, String) {
    command_json("sim", args)
}

/// Runs `stairdog COMMAND ARGS --json` to its end (e.g. `bench-stairs`); as [`sim_json`].
pub fn command_json(command: &str, args: &[&str]) -> (serde_json::Value, String) {
    let out = Command::new(target_bin("stairdog").unwrap_or_else(|e| panic!("{e:#}")))
        .arg(command)
        .args(args)
        .arg("--json")
        .output()
        .unwrap_or_else(|e| panic!("run stairdog {command}: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "stairdog {command} failed: {stderr}");
    let v =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("bad JSON ({e}): {stderr}"));
    (v, stderr)
}

#[cfg(test)]
mod tests {
    use super::status_counter;

    #[test]
    fn status_counters_are_read_by_service_and_name() {
        let s = "service               pid state\n\
                 sim                 19243 running  493.2\n\
                 counters:\n\
                 mpc_solver       solves=0 unusable=0\n\
                 sim              lockstep_timeouts=0 frames_in=812 frames_out=811\n\
                 sim              sim_time_ms=1620 bus_over_budget_ticks=0\n";
        assert_eq!(status_counter(s, "sim", "sim_time_ms"), Some(1620));
        assert_eq!(status_counter(s, "sim", "frames_in"), Some(812));
        assert_eq!(status_counter(s, "mpc_solver", "solves"), Some(0));
        assert_eq!(status_counter(s, "sim", "time_ms"), None);
        assert_eq!(status_counter(s, "estimator", "solves"), None);
    }
}
