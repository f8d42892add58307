//! CPU time and resident memory of a process from /proc (no per-tick work: sampled a few times
//! a second by the profile's observer).

use std::path::Path;

/// One reading of a process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcSample {
    /// utime + stime (s).
    pub cpu_s: f64,
    /// Resident set (MB).
    pub rss_mb: f64,
}

/// utime + stime in clock ticks from the text of /proc/PID/stat. The command name (field 2)
/// is in parentheses and may hold spaces: fields are counted after its closing parenthesis.
pub fn parse_cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    // After ')': state(3) ppid(4) ... utime(14) stime(15), i.e. indexes 11 and 12 here.
    let mut f = rest.split_whitespace().skip(11);
    let utime: u64 = f.next()?.parse().ok()?;
    let stime: u64 = f.next()?.parse().ok()?;
    Some(utime + stime)
}

/// VmRSS (kB) from the text of /proc/PID/status.
pub fn parse_rss_kb(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The unit of /proc's process times: USER_HZ, 100 on every Linux architecture (the kernel
/// converts to it whatever its own tick rate).
const USER_HZ: f64 = 100.0;

/// Reads a process's CPU time and RSS; `None` once it is gone.
pub fn sample(pid: u32) -> Option<ProcSample> {
    let dir = Path::new("/proc").join(pid.to_string());
    let ticks = parse_cpu_ticks(&std::fs::read_to_string(dir.join("stat")).ok()?)?;
    let kb = parse_rss_kb(&std::fs::read_to_string(dir.join("status")).ok()?)?;
    Some(ProcSample {
        cpu_s: ticks as f64 / USER_HZ,
        rss_mb: kb as f64 / 1024.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_are_utime_plus_stime_even_with_spaces_in_the_name() {
        let stat = "1234 (gait planner) S 1 1234 1234 0 -1 4194560 100 0 0 0 \
                    250 31 0 0 20 0 3 0 100 1000000 500 18446744073709551615";
        assert_eq!(parse_cpu_ticks(stat), Some(281));
        assert_eq!(parse_cpu_ticks("garbage"), None);
        assert_eq!(
            parse_rss_kb("Name:\tx\nVmPeak:\t  9000 kB\nVmRSS:\t    5120 kB\n"),
            Some(5120)
        );
    }

    #[test]
    fn this_process_can_be_read() {
        let s = sample(std::process::id());
        assert!(s.is_some_and(|s| s.rss_mb > 0.0 && s.cpu_s >= 0.0), "{s:?}");
    }
}
