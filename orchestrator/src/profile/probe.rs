//! The machine's floor in the same run: a thread that sleeps to absolute 2 ms ticks like the
//! robot driver's clock (`sd_runtime::clock::Ticker`, clock_nanosleep TIMER_ABSTIME) and records
//! how late each wake-up is, as cyclictest does. Every latency of the profile is read against it.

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
}

/// Starts the probe; it runs until `stop` is set.
pub fn spawn(stop: Arc<AtomicBool>) -> JoinHandle<Floor> {
    std::thread::spawn(move || {
        let mut ticker = Ticker::new(Duration::from_nanos(shm_types::TICK_NS));
        // The histogram grows (allocates) only when a value beyond its range comes: a few
        // times at most over a run.
        let mut late = Percentiles::new();
        while !stop.load(Ordering::SeqCst) {
            let deadline = ticker.next_deadline_ns();
            ticker.wait();
            late.record(now_ns().saturating_sub(deadline));
        }
        Floor {
            late,
            missed_ticks: ticker.missed_ticks,
        }
    })
}
