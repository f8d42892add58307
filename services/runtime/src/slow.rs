//! `slow:SERVICE@T+D:MS` fault injection, the service's side: `--fault-slow FROM..TO:US` makes
//! every step of ticks FROM..TO (end excluded) sleep US microseconds inside the measured step,
//! before anything of the step is published. So the delay is this service's compute as the
//! headers and heartbeats report it (`Header::compute_ns`, step times, overruns), a late
//! message in realtime and a chain over its budget in lockstep, and it lands on the same ticks
//! in every run (the window is in ticks, the clock every message carries). A restarted
//! instance gets the same flag and is slow only while the window lasts.

use std::fmt;
use std::str::FromStr;
use std::time::Duration;

/// Ticks `from_tick..to_tick` sleep `delay_us` per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlowStep {
    pub from_tick: u64,
    pub to_tick: u64,
    pub delay_us: u64,
}

/// Why a `--fault-slow` value was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{text:?}: expected FROM_TICK..TO_TICK:MICROSECONDS with FROM < TO, e.g. 2000..2500:3000")]
pub struct SlowStepParseError {
    text: String,
}

impl FromStr for SlowStep {
    type Err = SlowStepParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let err = || SlowStepParseError { text: text.into() };
        let (range, us) = text.split_once(':').ok_or_else(err)?;
        let (from, to) = range.split_once("..").ok_or_else(err)?;
        let n = |s: &str| s.parse::<u64>().map_err(|_| err());
        let s = SlowStep {
            from_tick: n(from)?,
            to_tick: n(to)?,
            delay_us: n(us)?,
        };
        if s.from_tick >= s.to_tick || s.delay_us == 0 || s.delay_us > 1_000_000 {
            return Err(err());
        }
        Ok(s)
    }
}

impl fmt::Display for SlowStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}:{}", self.from_tick, self.to_tick, self.delay_us)
    }
}

impl SlowStep {
    /// The delay of a step of `tick` (None: outside the window).
    pub fn delay(&self, tick: u64) -> Option<Duration> {
        (self.from_tick..self.to_tick)
            .contains(&tick)
            .then(|| Duration::from_micros(self.delay_us))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_parses_round_trips_and_covers_from_but_not_to() {
        let s: SlowStep = "2000..2500:3000".parse().expect("slow");
        assert_eq!(s.to_string(), "2000..2500:3000");
        assert_eq!(s.delay(1999), None);
        assert_eq!(s.delay(2000), Some(Duration::from_millis(3)));
        assert_eq!(s.delay(2499), Some(Duration::from_millis(3)));
        assert_eq!(s.delay(2500), None);
        for bad in [
            "2000..2000:5",
            "2000..2500:0",
            "2000-2500:5",
            "a..b:1",
            "1..2",
        ] {
            assert!(bad.parse::<SlowStep>().is_err(), "{bad}");
        }
    }
}
