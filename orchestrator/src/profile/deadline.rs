//! The run's latency figures, tick by tick: per-stage distributions, deadline misses with the
//! stage that caused each (per-stage counters), a rolling miss rate and the worst ticks. Fed by
//! the observer with [`TickFigures`]; allocation-free per tick once built (the timeline is
//! reserved up front and stops growing at its capacity).

use super::ticks::{CHAIN_STAGES, Cause, STAGES, TickFigures};
use sd_runtime::percentile::Percentiles;

/// Ticks of the rolling miss-rate window (1 s).
pub const WINDOW_TICKS: usize = 500;
/// Worst ticks kept.
pub const WORST_TICKS: usize = 10;

/// One tick of the timeline picture: stage latencies (us, 0 = not seen) and the verdict.
#[derive(Debug, Clone, Copy)]
pub struct TimelinePoint {
    pub tick: u64,
    pub stage_us: [f32; 5],
    pub e2e_us: f32,
    pub missed: bool,
}

/// A missed tick with its numbers.
#[derive(Debug, Clone, Copy)]
pub struct WorstTick {
    pub figures: TickFigures,
    pub cause: Option<Cause>,
}

/// Deadline and latency figures of a run.
#[derive(Debug)]
pub struct DeadlineStats {
    pub stages: [Percentiles; 5],
    pub e2e: Percentiles,
    /// Per-tick step compute of driver, contact_terrain, estimator, gait_planner (ns).
    pub compute: [Percentiles; CHAIN_STAGES],
    pub ticks: u64,
    pub misses: u64,
    /// Misses per stage that caused them, chain order; `missing` counts the broken chains.
    pub late_by_stage: [u64; CHAIN_STAGES],
    pub missing_by_stage: [u64; CHAIN_STAGES],
    /// Misses whose chain has a message the observer lost: no stage blamed.
    pub unobserved_by_stage: [u64; CHAIN_STAGES],
    window: [bool; WINDOW_TICKS],
    window_misses: u32,
    /// Largest miss count in any window of `WINDOW_TICKS` ticks.
    pub max_window_misses: u32,
    /// The missed ticks with the longest end-to-end (or broken chain), worst first.
    pub worst: Vec<WorstTick>,
    pub timeline: Vec<TimelinePoint>,
}

impl DeadlineStats {
    /// Empty figures with room for `timeline_ticks` timeline points.
    pub fn new(timeline_ticks: usize) -> Self {
        DeadlineStats {
            stages: Default::default(),
            e2e: Percentiles::new(),
            compute: Default::default(),
            ticks: 0,
            misses: 0,
            late_by_stage: [0; CHAIN_STAGES],
            missing_by_stage: [0; CHAIN_STAGES],
            unobserved_by_stage: [0; CHAIN_STAGES],
            window: [false; WINDOW_TICKS],
            window_misses: 0,
            max_window_misses: 0,
            worst: Vec::with_capacity(WORST_TICKS + 1),
            timeline: Vec::with_capacity(timeline_ticks),
        }
    }

    /// The stages' medians so far (what a late stage is compared with).
    fn usual_ns(&self) -> [u64; CHAIN_STAGES] {
        std::array::from_fn(|i| self.stages[i].quantile(0.5).unwrap_or(0))
    }

    /// Adds one tick.
    pub fn add(&mut self, f: &TickFigures) {
        let slot = (self.ticks % WINDOW_TICKS as u64) as usize;
        self.ticks += 1;
        // The cause is judged against the medians before this tick.
        let cause = f.missed.then(|| f.cause(&self.usual_ns())).flatten();
        for (i, ns) in f.stage_ns.iter().enumerate() {
            if let Some(ns) = ns {
                self.stages[i].record(*ns);
            }
        }
        if let Some(ns) = f.e2e_ns {
            self.e2e.record(ns);
        }
        for (i, ns) in f.compute_ns.iter().enumerate() {
            if let Some(ns) = ns {
                self.compute[i].record(*ns);
            }
        }
        self.window_misses -= u32::from(self.window[slot]);
        self.window[slot] = f.missed;
        self.window_misses += u32::from(f.missed);
        self.max_window_misses = self.max_window_misses.max(self.window_misses);
        if f.missed {
            self.misses += 1;
            match cause {
                Some(Cause::Late(s)) => self.late_by_stage[s as usize] += 1,
                Some(Cause::Missing(s)) => self.missing_by_stage[s as usize] += 1,
                Some(Cause::Unobserved(s)) => self.unobserved_by_stage[s as usize] += 1,
                None => {}
            }
            self.keep_if_worst(WorstTick { figures: *f, cause });
        }
        if self.timeline.len() < self.timeline.capacity() {
            let us = |ns: Option<u64>| ns.map_or(0.0, |v| v as f32 / 1e3);
            self.timeline.push(TimelinePoint {
                tick: f.tick,
                stage_us: f.stage_ns.map(us),
                e2e_us: us(f.e2e_ns),
                missed: f.missed,
            });
        }
    }

    /// Rolling miss rate: misses in the last `WINDOW_TICKS` ticks over the window (the same
    /// measure as the maximum, `max_window_misses / WINDOW_TICKS`).
    pub fn rolling_miss_rate(&self) -> f64 {
        f64::from(self.window_misses) / WINDOW_TICKS as f64
    }

    /// A broken chain is worse than any late one; late ones rank by end-to-end.
    fn keep_if_worst(&mut self, w: WorstTick) {
        let rank = |w: &WorstTick| match w.cause {
            Some(Cause::Missing(_)) => u64::MAX,
            _ => w.figures.e2e_ns.unwrap_or(u64::MAX),
        };
        let at = self.worst.partition_point(|x| rank(x) >= rank(&w));
        if at < WORST_TICKS {
            self.worst.insert(at, w);
            self.worst.truncate(WORST_TICKS);
        }
    }

    /// Misses caused by each chain stage: (name, late, missing, unobserved).
    pub fn misses_by_stage(&self) -> impl Iterator<Item = (&'static str, u64, u64, u64)> + '_ {
        (0..CHAIN_STAGES).map(|i| {
            (
                STAGES[i].name(),
                self.late_by_stage[i],
                self.missing_by_stage[i],
                self.unobserved_by_stage[i],
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::ticks::Stage;

    fn tick(t: u64, stage_us: [u64; 5], missed: bool) -> TickFigures {
        TickFigures {
            tick: t,
            stage_ns: stage_us.map(|u| Some(u * 1000)),
            e2e_ns: Some(stage_us.iter().sum::<u64>() * 1000),
            compute_ns: [Some(10_000); 4],
            missed,
            present: [true; 4],
            unseen: [false; 4],
        }
    }

    #[test]
    fn misses_are_counted_per_stage_with_a_rolling_rate_and_the_worst_kept() {
        let mut d = DeadlineStats::new(4);
        for t in 0..1000 {
            d.add(&tick(t, [50, 40, 40, 40, 20], false));
        }
        assert_eq!((d.misses, d.rolling_miss_rate()), (0, 0.0));
        // Two planner-late ticks, one estimator-late one, one broken at contact_terrain.
        d.add(&tick(1000, [50, 40, 40, 1700, 20], true));
        d.add(&tick(1001, [50, 40, 900, 900, 20], true));
        d.add(&tick(1002, [50, 40, 40, 1600, 20], true));
        let mut broken = tick(1003, [50, 40, 40, 40, 20], true);
        broken.stage_ns[1] = None;
        broken.present[1] = false;
        d.add(&broken);
        assert_eq!(d.misses, 4);
        let s = |st: Stage| st as usize;
        assert_eq!(d.late_by_stage[s(Stage::GaitPlanner)], 2);
        assert_eq!(d.late_by_stage[s(Stage::Estimator)], 1);
        assert_eq!(d.missing_by_stage[s(Stage::ContactTerrain)], 1);
        assert_eq!(d.rolling_miss_rate(), 4.0 / 500.0);
        assert_eq!(d.max_window_misses, 4);
        // Worst first: the broken chain, then by end-to-end (1910, 1850, 1750 us).
        let order: Vec<u64> = d.worst.iter().map(|w| w.figures.tick).collect();
        assert_eq!(order, [1003, 1001, 1000, 1002]);
        // 500 more good ticks roll the misses out of the window; the maximum stays.
        for t in 1004..1504 {
            d.add(&tick(t, [50, 40, 40, 40, 20], false));
        }
        assert_eq!(d.rolling_miss_rate(), 0.0);
        assert_eq!(d.max_window_misses, 4);
        // The timeline stopped at its capacity; the distributions took every tick.
        assert_eq!(d.timeline.len(), 4);
        assert_eq!(d.stages[0].count(), 1504);
        // 40 us (above 2048 ns: within the histogram's 0.1 %).
        let p50 = d.stages[3].quantile(0.5).unwrap_or(0);
        assert!((40_000..=40_040).contains(&p50), "{p50}");
    }

    #[test]
    fn only_the_ten_worst_are_kept() {
        let mut d = DeadlineStats::new(0);
        for t in 0..30 {
            d.add(&tick(t, [50, 40, 40, 1000 + t, 20], true));
        }
        assert_eq!(d.worst.len(), WORST_TICKS);
        assert_eq!(d.worst[0].figures.tick, 29);
        assert_eq!(d.worst[9].figures.tick, 20);
    }
}
