//! A frozen IMU: one that goes on being read every tick but reports the same measurement, as a
//! stuck sensor (or a reader that lost it and repeats its buffer) does. Its samples look valid
//! (finite, a unit quaternion) and would be integrated as "the robot stands perfectly still",
//! so they must be recognised: the IMU's own sample counter does not advance, or (for an IMU
//! without a counter, `sample_seq` 0) gyro and accelerometer repeat bit for bit, which a live
//! sensor's noise never does for more than a tick or two. After `after_ticks` such repeats in a
//! row the IMU is frozen until it moves again; the estimator then treats its samples as invalid.

/// The detector's state (plain data, no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenImuDetector {
    after_ticks: u32,
    last: Option<(u32, [f64; 6])>,
    repeats: u32,
    frozen: bool,
    /// Times the IMU was judged frozen (rising edges).
    pub entries: u32,
}

impl FrozenImuDetector {
    pub fn new(after_ticks: u32) -> Self {
        Self {
            after_ticks,
            last: None,
            repeats: 0,
            frozen: false,
            entries: 0,
        }
    }

    /// Judges this tick's sample (`valid`: the driver passed a fresh, well-formed one; an
    /// invalid tick tells nothing and changes nothing). Returns whether the IMU is frozen.
    pub fn update(
        &mut self,
        valid: bool,
        sample_seq: u32,
        gyro: [f64; 3],
        accel: [f64; 3],
    ) -> bool {
        if !valid {
            return self.frozen;
        }
        let values = [gyro[0], gyro[1], gyro[2], accel[0], accel[1], accel[2]];
        let repeated = self.last.is_some_and(|(seq, v)| {
            (sample_seq != 0 && seq == sample_seq)
                || v.iter()
                    .zip(&values)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        });
        self.repeats = if repeated {
            self.repeats.saturating_add(1)
        } else {
            0
        };
        self.last = Some((sample_seq, values));
        let frozen = self.repeats >= self.after_ticks;
        if frozen && !self.frozen {
            self.entries = self.entries.saturating_add(1);
        }
        self.frozen = frozen;
        frozen
    }

    pub fn frozen(&self) -> bool {
        self.frozen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn live(k: u32) -> ([f64; 3], [f64; 3]) {
        let n = f64::from(k) * 1e-4;
        ([n, -n, 0.5 * n], [0.1 + n, 0.0, 9.81 - n])
    }

    #[test]
    fn a_repeated_counter_freezes_after_the_threshold_and_a_new_sample_thaws() {
        let mut d = FrozenImuDetector::new(5);
        for k in 1..=10 {
            let (g, a) = live(k);
            assert!(!d.update(true, k, g, a));
        }
        // Stuck at sample 10: the same counter, and here the same values too.
        let (g, a) = live(10);
        let frozen: Vec<bool> = (0..7).map(|_| d.update(true, 10, g, a)).collect();
        assert_eq!(frozen, [false, false, false, false, true, true, true]);
        assert_eq!(d.entries, 1);
        // Invalid ticks (the driver found no fresh sample) change nothing.
        assert!(d.update(false, 0, [0.0; 3], [0.0; 3]));
        let (g, a) = live(11);
        assert!(!d.update(true, 11, g, a));
        assert_eq!(d.entries, 1);
    }

    #[test]
    fn a_sample_passed_twice_is_not_a_freeze() {
        // In realtime the driver may hand the same sample on for up to two ticks.
        let mut d = FrozenImuDetector::new(5);
        for k in 1..=50u32 {
            let (g, a) = live(k / 2);
            assert!(!d.update(true, k / 2 + 1, g, a), "tick {k}");
        }
        assert_eq!(d.entries, 0);
    }

    #[test]
    fn without_a_counter_repeated_values_freeze_it() {
        let mut d = FrozenImuDetector::new(3);
        let (g, a) = live(1);
        assert!(!d.update(true, 0, g, a));
        let (g2, a2) = live(2);
        assert!(
            !d.update(true, 0, g2, a2),
            "seq 0 is no counter: new values are live"
        );
        let r: Vec<bool> = (0..4).map(|_| d.update(true, 0, g2, a2)).collect();
        assert_eq!(r, [false, false, true, true]);
    }
}
