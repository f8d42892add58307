//! When an episode of a cumulative counter began, to the tick: the heartbeat counters come at
//! 10 Hz of wall time (in lockstep 100-250 sim ticks apart, depending on the host), so a gauge
//! "tick of the newest entry" read at the first heartbeat after a fault is the newest of many
//! entries, not the first: a fault report dated by it is late by up to a heartbeat, and by a
//! different amount in every run. An episode is a run of growths of the counter less than
//! `quiet_ticks` apart; its start is the tick of its first growth. A fault on a quiet stack
//! starts an episode, so the start is the first time the fault was noticed.

/// The start of a counter's newest episode (plain data, no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeStart {
    quiet_ticks: u64,
    last_value: u64,
    last_growth_tick: Option<u64>,
    start_tick: u64,
}

impl EpisodeStart {
    /// Growths `quiet_ticks` or more after the previous one start a new episode.
    pub const fn new(quiet_ticks: u64) -> Self {
        Self {
            quiet_ticks,
            last_value: 0,
            last_growth_tick: None,
            start_tick: 0,
        }
    }

    /// The counter's `value` at `tick` (every tick, or at least every tick it grew). Returns
    /// the tick the newest episode began at, 0 = none yet.
    pub fn update(&mut self, tick: u64, value: u64) -> u64 {
        if value > self.last_value {
            let new_episode = self
                .last_growth_tick
                .is_none_or(|t| tick.saturating_sub(t) >= self.quiet_ticks);
            if new_episode {
                self.start_tick = tick;
            }
            self.last_growth_tick = Some(tick);
        }
        self.last_value = value;
        self.start_tick
    }

    /// The tick the newest episode began at, 0 = none yet.
    pub fn start_tick(&self) -> u64 {
        self.start_tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growths_closer_than_the_quiet_gap_stay_one_episode_dated_to_its_first_tick() {
        let mut e = EpisodeStart::new(100);
        assert_eq!(e.update(10, 0), 0, "no growth, no episode");
        assert_eq!(e.update(2000, 1), 2000);
        // Growing every few ticks (and standing still between): the start stays.
        for (tick, value) in [(2001, 1), (2003, 3), (2090, 4), (2189, 9)] {
            assert_eq!(e.update(tick, value), 2000, "tick {tick}");
        }
        // 100 ticks without growth: the next growth is a new episode.
        assert_eq!(e.update(2289, 10), 2289);
        assert_eq!(e.start_tick(), 2289);
    }

    #[test]
    fn the_newest_entry_tick_would_have_been_late_the_episode_start_is_not() {
        // Entries at 2000, 2040, ..., read once 213 ticks later (a heartbeat): the newest is
        // 2200, the episode began at 2000.
        let mut e = EpisodeStart::new(250);
        let mut newest = 0;
        for (n, tick) in (2000..2213).step_by(40).enumerate() {
            e.update(tick, n as u64 + 1);
            newest = tick;
        }
        assert_eq!((newest, e.start_tick()), (2200, 2000));
    }
}
