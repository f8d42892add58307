//! The one percentile implementation of every stairdog report (benchmarks, validation, the
//! latency profile): an HDR histogram (`hdrhistogram`, 3 significant digits) of integer values
//! plus the exact smallest and largest value.
//!
//! Quantiles are nearest-rank: `quantile(q)` is the smallest recorded value v such that at
//! least `ceil(q * n)` values are <= v (at least one). Values below 2048 are exact; larger ones
//! are reported as the upper end of their bucket, at most 0.1 % high. Record in the unit the
//! report needs resolved (ns for latencies, ticks for tick counts); `record` never allocates
//! once the histogram has grown to the largest value (auto-resize up to `u64::MAX`).

use hdrhistogram::Histogram;
use serde::Serialize;

/// Significant digits kept: 0.1 % relative resolution.
const SIGNIFICANT_DIGITS: u8 = 3;

/// A distribution of non-negative integer values.
#[derive(Debug, Clone)]
pub struct Percentiles {
    hist: Histogram<u64>,
    min: u64,
    max: u64,
}

/// The usual figures of a distribution, in the recorded unit divided by a scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub count: u64,
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

impl Default for Percentiles {
    fn default() -> Self {
        Self::new()
    }
}

impl Percentiles {
    /// An empty distribution.
    pub fn new() -> Self {
        // 3 significant digits is always a valid precision: `new` cannot fail with it; the
        // fallback keeps the no-panic rule without an unwrap.
        let hist = Histogram::new(SIGNIFICANT_DIGITS)
            .or_else(|_| Histogram::new(2))
            .unwrap_or_else(|_| unreachable!("hdrhistogram accepts 2-3 significant digits"));
        Percentiles {
            hist,
            min: u64::MAX,
            max: 0,
        }
    }

    /// The distribution of `values`.
    pub fn of(values: impl IntoIterator<Item = u64>) -> Self {
        let mut p = Self::new();
        for v in values {
            p.record(v);
        }
        p
    }

    /// The distribution of real `values` recorded in units of `1 / per_unit` (e.g. us values
    /// with `per_unit` 1000: ns resolution); negative and non-finite values count as 0.
    pub fn of_f64(values: impl IntoIterator<Item = f64>, per_unit: f64) -> Self {
        Self::of(values.into_iter().map(|v| {
            let x = (v * per_unit).round();
            if x.is_finite() && x > 0.0 {
                x as u64
            } else {
                0
            }
        }))
    }

    /// `quantile(q)` in the unit of [`Percentiles::of_f64`]'s values; 0 when empty (the
    /// benchmark reports' convention).
    pub fn quantile_f64(&self, q: f64, per_unit: f64) -> f64 {
        self.quantile(q).map_or(0.0, |v| v as f64 / per_unit)
    }

    /// Adds one value.
    pub fn record(&mut self, v: u64) {
        // Auto-resizing histograms accept every u64; saturate rather than fail if not.
        if self.hist.record(v).is_err() {
            let _ = self.hist.record(self.hist.high());
        }
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Adds every value of `other`.
    pub fn merge(&mut self, other: &Percentiles) {
        let _ = self.hist.add(&other.hist);
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }

    /// Values recorded.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The nearest-rank `q` quantile (0..=1, clamped); `None` when empty.
    pub fn quantile(&self, q: f64) -> Option<u64> {
        if self.count() == 0 {
            return None;
        }
        if q >= 1.0 {
            return Some(self.max);
        }
        if q <= 0.0 {
            return Some(self.min);
        }
        // Within the exact range the histogram's value is the value itself; above it, the top
        // of its bucket, which never exceeds the true maximum reported here.
        Some(self.hist.value_at_quantile(q).clamp(self.min, self.max))
    }

    /// The mean (within the histogram's resolution); `None` when empty.
    pub fn mean(&self) -> Option<f64> {
        (self.count() > 0).then(|| self.hist.mean())
    }

    /// The largest value; `None` when empty.
    pub fn max(&self) -> Option<u64> {
        (self.count() > 0).then_some(self.max)
    }

    /// The smallest value; `None` when empty.
    pub fn min(&self) -> Option<u64> {
        (self.count() > 0).then_some(self.min)
    }

    /// p50, p90, p99, p99.9 and max divided by `scale` (e.g. 1000.0: ns recorded, us reported);
    /// `None` when empty.
    pub fn summary(&self, scale: f64) -> Option<Summary> {
        let q = |x: f64| self.quantile(x).map(|v| v as f64 / scale);
        Some(Summary {
            count: self.count(),
            p50: q(0.5)?,
            p90: q(0.9)?,
            p99: q(0.99)?,
            p999: q(0.999)?,
            max: self.max()? as f64 / scale,
        })
    }

    /// Counts of values per bucket for a histogram picture: `(low, high, count)` of each
    /// non-empty bucket `[low, high)`, the first `[0, first)`, then each `base` (> 1) times
    /// wider. Every value is counted once (values above 2048 fall in the bucket of their
    /// histogram bucket's top, at most 0.1 % above them).
    pub fn log_buckets(&self, first: u64, base: f64) -> Vec<(u64, u64, u64)> {
        let mut out: Vec<(u64, u64, u64)> = Vec::new();
        if self.count() == 0 || base <= 1.0 {
            return out;
        }
        let (mut low, mut high) = (0u64, first.max(1));
        for v in self.hist.iter_recorded() {
            let value = v.value_iterated_to().min(self.max);
            while value >= high {
                low = high;
                high = ((high as f64) * base).ceil().max(high as f64 + 1.0) as u64;
            }
            match out.last_mut() {
                Some(last) if last.0 == low => last.2 += v.count_at_value(),
                _ => out.push((low, high, v.count_at_value())),
            }
        }
        out
    }
}

/// Nearest-rank `q` quantile of `values` (a convenience for one figure of a small sample).
pub fn quantile(values: impl IntoIterator<Item = u64>, q: f64) -> Option<u64> {
    Percentiles::of(values).quantile(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_of_one_to_a_hundred() {
        let p = Percentiles::of(1..=100);
        assert_eq!(p.quantile(0.5), Some(50));
        assert_eq!(p.quantile(0.9), Some(90));
        assert_eq!(p.quantile(0.99), Some(99));
        assert_eq!(p.quantile(0.999), Some(100));
        assert_eq!(p.quantile(1.0), Some(100));
        assert_eq!(p.quantile(0.0), Some(1));
        assert_eq!(p.quantile(0.011), Some(2), "ceil(1.1) = rank 2");
        assert_eq!((p.min(), p.max(), p.count()), (Some(1), Some(100), 100));
        assert_eq!(p.mean(), Some(50.5));
    }

    #[test]
    fn order_and_repeats_do_not_matter() {
        let p = Percentiles::of([7, 3, 3, 9, 3, 1000]);
        // Sorted: 3 3 3 7 9 1000. Rank ceil(0.5 * 6) = 3 -> 3; ceil(0.67 * 6) = 5 -> 9.
        assert_eq!(p.quantile(0.5), Some(3));
        assert_eq!(p.quantile(0.67), Some(9));
        assert_eq!(p.quantile(0.99), Some(1000));
        assert_eq!(quantile([5], 0.01), Some(5));
    }

    #[test]
    fn real_values_at_the_chosen_resolution() {
        let p = Percentiles::of_f64([1.5, 0.25, 3.0, -2.0, f64::NAN], 1000.0);
        // Recorded 1500, 250, 3000, 0, 0: sorted 0 0 250 1500 3000.
        assert_eq!(p.quantile_f64(0.5, 1000.0), 0.25);
        assert_eq!(p.quantile_f64(1.0, 1000.0), 3.0);
        assert_eq!(Percentiles::new().quantile_f64(0.5, 1000.0), 0.0);
    }

    #[test]
    fn empty_is_none() {
        let p = Percentiles::new();
        assert_eq!(p.quantile(0.5), None);
        assert_eq!(p.max(), None);
        assert!(p.summary(1.0).is_none());
        assert!(p.log_buckets(1, 2.0).is_empty());
    }

    #[test]
    fn large_values_within_a_tenth_of_a_percent_and_exact_max() {
        // 1..=10000 us in ns: p50 = 5000 us, p99 = 9900 us.
        let p = Percentiles::of((1..=10_000u64).map(|us| us * 1000));
        let s = p.summary(1000.0).unwrap_or_else(|| unreachable!());
        assert!((s.p50 - 5000.0).abs() <= 5.0, "{s:?}");
        assert!((s.p99 - 9900.0).abs() <= 9.9, "{s:?}");
        assert!((s.p999 - 9990.0).abs() <= 10.0, "{s:?}");
        assert_eq!(s.max, 10_000.0);
        assert_eq!(s.count, 10_000);
    }

    #[test]
    fn log_buckets_of_large_values_count_each_once() {
        let p = Percentiles::of((0..10_000u64).map(|i| 1000 + i * 37));
        let b = p.log_buckets(1000, 1.25);
        assert_eq!(b.iter().map(|x| x.2).sum::<u64>(), 10_000);
        assert!(b.windows(2).all(|w| w[0].1 <= w[1].0), "{b:?}");
    }

    #[test]
    fn merge_is_the_union() {
        let mut a = Percentiles::of(1..=50);
        a.merge(&Percentiles::of(51..=100));
        assert_eq!(a.quantile(0.5), Some(50));
        assert_eq!(a.max(), Some(100));
        assert_eq!(a.min(), Some(1));
    }

    #[test]
    fn log_buckets_count_every_value_once() {
        let p = Percentiles::of([0, 1, 2, 3, 5, 9, 17, 100]);
        let b = p.log_buckets(1, 2.0);
        assert_eq!(b.iter().map(|x| x.2).sum::<u64>(), 8);
        // [0,1): 0; [1,2): 1; [2,4): 2,3; [4,8): 5; [8,16): 9; [16,32): 17; [64,128): 100.
        assert_eq!(
            b,
            vec![
                (0, 1, 1),
                (1, 2, 1),
                (2, 4, 2),
                (4, 8, 1),
                (8, 16, 1),
                (16, 32, 1),
                (64, 128, 1)
            ]
        );
    }
}
