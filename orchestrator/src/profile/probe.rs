//! The machine's floor in the same run: a thread that sleeps to absolute 2 ms ticks like the
//! robot driver's clock (`sd_runtime::clock::Ticker`, clock_nanosleep TIMER_ABSTIME) and records
//! how late each wake-up is, as cyclictest does. Every latency of the profile is read against it.
//! It also counts its own CPU time: what one empty timer wake-up costs on this host at that
//! moment, the floor under every process's CPU per tick (each wakes at least once a tick).

use sd_runtime::clock::{Ticker, now_ns};
use sd_runtime::percentile::Percentiles;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// The probe's figures.
#[derive(Debug)]
pub struct Floor {
    /// Wake-up lateness (ns).
    pub late: Percentiles,
    /// Periods skipped entirely (woke more than a period late).
    pub missed_ticks: u64,
    /// Wake-ups later than the driver's command deadline after their tick
    /// ([`super::observer::COMMAND_DEADLINE_NS`]): where a stack doing nothing would have missed.
    pub late_past_deadline: u64,
    /// The probe thread's CPU time per wake-up (ns; None: the thread's CPU clock unreadable).
    pub cpu_per_wakeup_ns: Option<f64>,
}

/// This thread's CPU time (ns).
fn thread_cpu_ns() -> Option<u64> {
    let t = nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID).ok()?;
    u64::try_from(t.tv_sec())
        .ok()?
        .checked_mul(1_000_000_000)?
        .checked_add(u64::try_from(t.tv_nsec()).ok()?)
}

/// Starts the probe; it runs until `stop` is set.
pub fn spawn(stop: Arc<AtomicBool>) -> JoinHandle<Floor> {
    std::thread::spawn(move || {
        let mut ticker = Ticker::new(Duration::from_nanos(shm_types::TICK_NS));
        // The histogram grows (allocates) only when a value beyond its range comes: a few
        // times at most over a run.
        let mut late = Percentiles::new();
        let cpu0 = thread_cpu_ns();
        let mut late_past_deadline = 0;
        while !stop.load(Ordering::SeqCst) {
            let deadline = ticker.next_deadline_ns();
            ticker.wait();
            let l = now_ns().saturating_sub(deadline);
            late.record(l);
            late_past_deadline += u64::from(l > super::observer::COMMAND_DEADLINE_NS);
        }
        let cpu_per_wakeup_ns = match (cpu0, thread_cpu_ns()) {
            (Some(a), Some(b)) if late.count() > 0 => {
                Some(b.saturating_sub(a) as f64 / late.count() as f64)
            }
            _ => None,
        };
        Floor {
            late,
            missed_ticks: ticker.missed_ticks,
            late_past_deadline,
            cpu_per_wakeup_ns,
        }
    })
}
