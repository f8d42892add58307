//! Time: CLOCK_MONOTONIC nanoseconds (comparable across processes of one machine) and an
//! absolute-time periodic ticker (`clock_nanosleep(TIMER_ABSTIME)`), so a late cycle does not
//! shift every following one.

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};
use std::time::Duration;

/// CLOCK_MONOTONIC now, in nanoseconds.
pub fn now_ns() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64,
        // CLOCK_MONOTONIC cannot fail on Linux; 0 marks "unknown" rather than panicking in a loop.
        Err(_) => 0,
    }
}

/// A periodic absolute-time ticker.
#[derive(Debug)]
pub struct Ticker {
    period_ns: u64,
    next_ns: u64,
    /// Periods skipped entirely because a cycle overran.
    pub missed_ticks: u64,
}

impl Ticker {
    /// Starts a ticker whose first deadline is one period from now.
    pub fn new(period: Duration) -> Self {
        let period_ns = period.as_nanos() as u64;
        Ticker {
            period_ns,
            next_ns: now_ns() + period_ns,
            missed_ticks: 0,
        }
    }

    /// Sleeps until the next deadline. If the deadline already passed by more than a period,
    /// the skipped periods are counted and the schedule jumps forward (no burst of catch-up cycles).
    pub fn wait(&mut self) {
        let now = now_ns();
        if now > self.next_ns + self.period_ns {
            let behind = (now - self.next_ns) / self.period_ns;
            self.missed_ticks += behind;
            self.next_ns += behind * self.period_ns;
        }
        let ts = TimeSpec::new(
            (self.next_ns / 1_000_000_000) as i64,
            (self.next_ns % 1_000_000_000) as i64,
        );
        // EINTR: return early; the caller's loop checks for shutdown and calls wait again.
        let _ = clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        );
        self.next_ns += self.period_ns;
    }

    /// The deadline the next `wait` sleeps to.
    pub fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }
}
