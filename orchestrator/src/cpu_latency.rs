//! The kernel's CPU wake-up latency limit, held for a realtime run (`[run] cpu_latency_limit_us`).
//!
//! A CPU with nothing to run enters an idle state, and leaving it is part of every wake-up that
//! finds it idle: the driver's 2 ms timer, each hand-off of the chain, the MPC's request. On
//! this host (a VM whose idle state is a halt) a halted vCPU costs a wake-up tens of
//! microseconds and the woken process the CPU time of the exit (docs/profile/README.md,
//! "2026-12-24 (late night)"). The kernel's PM QoS takes a limit on that exit latency from
//! whoever holds `/dev/cpu_dma_latency` open with a value written to it (0: no idle state
//! deeper than polling), for as long as the file stays open; the kernel drops the request when
//! the holder exits, however it exits. cyclictest holds 0 the same way for its whole run.
//!
//! Held for realtime runs only: a lockstep stack waits on itself, not on a clock, and the limit
//! would keep idle CPUs polling for nothing (measured: no change in lockstep wall time).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// The PM QoS device of the CPU latency limit (Documentation/power/pm_qos_interface.rst).
pub const DEVICE: &str = "/dev/cpu_dma_latency";

/// The largest limit a deployment may ask for (the device takes an s32; beyond a second the
/// limit means nothing to a 2 ms loop).
pub const MAX_LIMIT_US: u32 = 1_000_000;

#[derive(Debug, thiserror::Error)]
pub enum CpuLatencyHoldError {
    #[error("opening {path} (it needs root, or a group allowed by a udev rule: deploy/udev/)")]
    Open {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("writing the limit to {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// An open request: the limit holds while this value lives.
#[derive(Debug)]
pub struct CpuLatencyHold {
    _file: File,
    limit_us: u32,
    effective_us: Option<i32>,
}

impl CpuLatencyHold {
    /// Asks the kernel for `limit_us` on [`DEVICE`].
    pub fn hold(limit_us: u32) -> Result<Self, CpuLatencyHoldError> {
        Self::hold_at(Path::new(DEVICE), limit_us)
    }

    /// The same on `path` (tests use a plain file).
    pub fn hold_at(path: &Path, limit_us: u32) -> Result<Self, CpuLatencyHoldError> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|source| CpuLatencyHoldError::Open {
                path: path.to_owned(),
                source,
            })?;
        // The device takes a native-endian s32 (MAX_LIMIT_US keeps it positive).
        let value = i32::try_from(limit_us.min(MAX_LIMIT_US)).unwrap_or(i32::MAX);
        file.write_all(&value.to_ne_bytes())
            .map_err(|source| CpuLatencyHoldError::Write {
                path: path.to_owned(),
                source,
            })?;
        // Reading the device gives the limit in force, the smallest of every holder's (another
        // process may hold a lower one). A plain file has nothing more to read.
        let mut buf = [0u8; 4];
        let effective_us = match file.read(&mut buf) {
            Ok(4) => Some(i32::from_ne_bytes(buf)),
            _ => None,
        };
        Ok(CpuLatencyHold {
            _file: file,
            limit_us,
            effective_us,
        })
    }

    /// The limit asked for.
    pub fn limit_us(&self) -> u32 {
        self.limit_us
    }

    /// The limit in force right after asking, as the kernel reported it (None: not readable).
    pub fn effective_us(&self) -> Option<i32> {
        self.effective_us
    }
}

/// The words every summary and log line uses for what a run did about the limit, from the
/// figures a summary carries: the limit held (`held_us`) or a configured one refused (None:
/// not asked).
pub fn describe(held_us: Option<u64>, refused: bool) -> Option<String> {
    match (held_us, refused) {
        (Some(us), _) => Some(format!("idle CPUs held to {us} us wake-up latency")),
        (None, true) => Some("the CPU wake-up latency limit NOT held".to_owned()),
        (None, false) => None,
    }
}

/// What a run did about the limit.
#[derive(Debug)]
pub enum CpuLatency {
    /// Not configured, or not a realtime run.
    NotAsked,
    Held(CpuLatencyHold),
    /// Configured and refused by the system; the run goes on without it.
    Refused {
        why: String,
    },
}

impl CpuLatency {
    /// Holds `limit_us` if it is configured and the run is realtime; a refusal is reported
    /// (unless `quiet`) and the run goes on: a realtime run without the limit is slower to
    /// wake, not unsafe, and its summary says so.
    pub fn for_run(limit_us: Option<u32>, realtime: bool, quiet: bool) -> Self {
        let Some(limit_us) = limit_us.filter(|_| realtime) else {
            return CpuLatency::NotAsked;
        };
        match CpuLatencyHold::hold(limit_us) {
            Ok(h) => CpuLatency::Held(h),
            Err(e) => {
                let why = format!("{:#}", anyhow::Error::new(e));
                if !quiet {
                    eprintln!(
                        "[stairdog] the CPU wake-up latency limit of {limit_us} us is not held: {why}; \
                         idle CPUs may sleep and every wake-up from them is slower"
                    );
                }
                CpuLatency::Refused { why }
            }
        }
    }

    /// The limit held for the run (None: none).
    pub fn held_us(&self) -> Option<u32> {
        match self {
            CpuLatency::Held(h) => Some(h.limit_us()),
            _ => None,
        }
    }

    /// The limit in force when it was taken, the smallest of every holder's (None: not held,
    /// or not readable).
    pub fn in_force_us(&self) -> Option<i32> {
        match self {
            CpuLatency::Held(h) => h.effective_us(),
            _ => None,
        }
    }

    /// What the run did about the limit, in [`describe`]'s words (None: not asked).
    pub fn describe(&self) -> Option<String> {
        describe(self.held_us().map(u64::from), self.refused().is_some())
    }

    /// Why a configured limit is not held (None: held or not asked).
    pub fn refused(&self) -> Option<&str> {
        match self {
            CpuLatency::Refused { why } => Some(why),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("sd_cpulat_{}_{name}", std::process::id()))
    }

    #[test]
    fn the_limit_is_written_as_a_native_s32_and_kept_open() {
        let path = temp("file");
        std::fs::write(&path, b"").expect("file");
        let hold = CpuLatencyHold::hold_at(&path, 25).expect("hold");
        assert_eq!(hold.limit_us(), 25);
        assert_eq!(
            hold.effective_us(),
            None,
            "a plain file reports no limit in force"
        );
        assert_eq!(std::fs::read(&path).expect("read"), 25i32.to_ne_bytes());
        drop(hold);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_missing_device_is_an_error_naming_it() {
        let path = temp("missing");
        let e = CpuLatencyHold::hold_at(&path, 0).expect_err("missing");
        assert!(matches!(e, CpuLatencyHoldError::Open { .. }));
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
    }

    #[test]
    fn only_a_configured_realtime_run_asks() {
        assert!(matches!(
            CpuLatency::for_run(None, true, true),
            CpuLatency::NotAsked
        ));
        assert!(matches!(
            CpuLatency::for_run(Some(0), false, true),
            CpuLatency::NotAsked
        ));
        assert_eq!(CpuLatency::NotAsked.describe(), None);
        // Realtime and configured: held or refused, and the refusal says why.
        let asked = CpuLatency::for_run(Some(0), true, true);
        match &asked {
            CpuLatency::Held(h) => {
                assert_eq!(h.limit_us(), 0);
                // The device reports the limit in force: ours or a lower one (there is none
                // lower than 0).
                assert_eq!(h.effective_us(), Some(0));
                assert_eq!(asked.held_us(), Some(0));
                let words = asked.describe().expect("described");
                assert!(words.contains("held to 0 us"), "{words}");
            }
            CpuLatency::Refused { why } => {
                assert!(why.contains(DEVICE), "{why}");
                assert_eq!(asked.held_us(), None);
                let words = asked.describe().expect("described");
                assert!(words.contains("NOT held"), "{words}");
            }
            CpuLatency::NotAsked => panic!("asked"),
        }
    }
}
