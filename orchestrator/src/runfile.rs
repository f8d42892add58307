//! The run registry: `stairdog up` writes `/tmp/stairdog/runs/<prefix>.<pid>.txt` so that
//! `stairdog status` can find live runs and their domains.
//!
//! The orchestrator's pid is in the name so that removing a dead run's file can never remove
//! the file of a new run with the same prefix: with one name per prefix, a reader that had just
//! judged a crashed run's file stale could delete the file the next run wrote in its place, and
//! that run would be invisible to `stairdog status` (seen once as a 60 s start-up wait in CI).

use anyhow::{Context, Result};
use std::path::PathBuf;

/// Directory of run files.
pub fn runs_dir() -> PathBuf {
    std::env::var_os("STAIRDOG_RUN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/stairdog/runs"))
}

/// The run file's name for the orchestrator `pid` of the run `prefix`.
fn file_name(prefix: &str, pid: i32) -> String {
    format!("{prefix}.{pid}.txt")
}

/// One registered run.
#[derive(Debug, Clone)]
pub struct RunFile {
    pub path: PathBuf,
    pub prefix: String,
    pub orchestrator_pid: i32,
    pub services: Vec<String>,
    /// The planner config of the run (`stairdog command` checks commands against its limits).
    pub planner_config: Option<PathBuf>,
    /// The service whose loss holds the robot down (`recover = "stay_down"`) until an
    /// operator command; `stairdog status` shows it.
    pub held_down: Option<String>,
}

impl RunFile {
    /// Registers a run of this process.
    pub fn write(
        prefix: &str,
        services: &[String],
        planner_config: Option<PathBuf>,
    ) -> Result<RunFile> {
        let dir = runs_dir();
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let pid = std::process::id() as i32;
        let path = dir.join(file_name(prefix, pid));
        let run = RunFile {
            path,
            prefix: prefix.into(),
            orchestrator_pid: pid,
            services: services.to_vec(),
            planner_config,
            held_down: None,
        };
        run.save()?;
        Ok(run)
    }

    fn save(&self) -> Result<()> {
        let mut text = format!(
            "prefix={}\npid={}\nservices={}\n",
            self.prefix,
            self.orchestrator_pid,
            self.services.join(",")
        );
        if let Some(p) = &self.planner_config {
            text.push_str(&format!("planner_config={}\n", p.display()));
        }
        if let Some(s) = &self.held_down {
            text.push_str(&format!("held_down={s}\n"));
        }
        // Written whole and renamed: a reader never sees half a file.
        let tmp = self.path.with_extension("tmp");
        std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &self.path)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Records which service holds the robot down (`None`: released).
    pub fn set_held_down(&mut self, service: Option<&str>) -> Result<()> {
        self.held_down = service.map(str::to_string);
        self.save()
    }

    /// Removes the registration.
    pub fn remove(self) {
        let _ = std::fs::remove_file(&self.path);
    }

    /// The run file at `path` as written (`None`: unreadable or not a run file).
    fn read(path: PathBuf) -> Option<RunFile> {
        let text = std::fs::read_to_string(&path).ok()?;
        let field = |k: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(&format!("{k}=")))
                .map(str::to_string)
        };
        Some(RunFile {
            prefix: field("prefix")?,
            orchestrator_pid: field("pid")?.parse::<i32>().ok()?,
            services: field("services")
                .map(|s| s.split(',').map(str::to_string).collect())
                .unwrap_or_default(),
            planner_config: field("planner_config").map(PathBuf::from),
            held_down: field("held_down"),
            path,
        })
    }

    /// This run's file as it is now (the supervisor rewrites it when it holds the robot down);
    /// `None` once the run has ended.
    pub fn reload(&self) -> Option<RunFile> {
        RunFile::read(self.path.clone())
    }

    /// Live runs (whose orchestrator is alive); stale files are removed.
    pub fn list_live() -> Vec<RunFile> {
        RunFile::list_live_in(&runs_dir())
    }

    fn list_live_in(dir: &std::path::Path) -> Vec<RunFile> {
        let Ok(dir) = std::fs::read_dir(dir) else {
            return Vec::new();
        };
        let mut runs = Vec::new();
        for e in dir.flatten() {
            let path = e.path();
            // `<prefix>.<pid>.tmp` is a run file being rewritten.
            if path.extension().is_none_or(|x| x != "txt") {
                continue;
            }
            let Some(run) = RunFile::read(path.clone()) else {
                continue;
            };
            if nix::sys::signal::kill(nix::unistd::Pid::from_raw(run.orchestrator_pid), None)
                .is_ok()
            {
                runs.push(run);
            } else {
                let _ = std::fs::remove_file(&path);
            }
        }
        runs.sort_by(|a, b| a.prefix.cmp(&b.prefix));
        runs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A crashed run's file and the file of the next run with the same prefix live side by
    /// side: listing removes the dead one and keeps the live one.
    #[test]
    fn a_dead_runs_file_is_removed_without_touching_the_next_run_of_its_prefix() {
        let dir =
            std::env::temp_dir().join(format!("stairdog-runfile-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = child.id() as i32;
        child.wait().unwrap();
        let live_pid = std::process::id() as i32;
        for pid in [dead_pid, live_pid] {
            let text = format!("prefix=same\npid={pid}\nservices=sim,can_driver\n");
            std::fs::write(dir.join(file_name("same", pid)), text).unwrap();
        }
        let live = RunFile::list_live_in(&dir);
        assert_eq!(live.len(), 1);
        assert_eq!(live[0].orchestrator_pid, live_pid);
        assert_eq!(live[0].services, ["sim", "can_driver"]);
        assert!(!dir.join(file_name("same", dead_pid)).exists());
        assert!(dir.join(file_name("same", live_pid)).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
