//! The simulator's own fault injection (`sim --fault SPEC`, `shm_types::sim_faults`): a frozen
//! IMU, frames lost or corrupted on one bus, a motor that faults. Applied by [`crate::SimCore`]
//! tick by tick, with a random stream of its own (ChaCha stream 3 of the run seed: the noise
//! stream 0 and the stairs' streams 1 and 2 draw exactly what they drew without faults), so a
//! lockstep run with faults is as deterministic as one without.
//!
//! Corruption is applied to the motors' replies only (what the driver must reject): a real bus
//! has a CRC, so corruption models a broken transceiver or a frame mangled by a bridge; a
//! corrupted *request* would be the motor's problem, and the motors here must never see a bad
//! command (`bad_commands_to_motors`).

use can_driver::protocol::CanFrame;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shm_types::{SimFaultKind, SimFaultSpec};

use crate::core::NUM_BUSES;

/// The fault bit a faulted simulated motor reports (CyberGear over-current).
pub const MOTOR_FAULT_BITS: u8 = can_driver::protocol::FAULT_OVER_CURRENT;

/// Frames the faults did something to (cumulative, per kind).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    pub frames_dropped: u64,
    pub frames_corrupted: u64,
    pub imu_frozen_ticks: u64,
}

/// The run's simulator faults (fixed after start-up: nothing allocates per tick).
#[derive(Debug, Clone)]
pub struct SimFaults {
    specs: Vec<SimFaultSpec>,
    rng: ChaCha8Rng,
    pub counts: FaultCounts,
}

/// How a reply was corrupted (one of three, drawn per frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Corruption {
    DataBit,
    IdBit,
    Length,
}

impl SimFaults {
    pub fn new(specs: &[SimFaultSpec], seed: u64) -> SimFaults {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(3);
        SimFaults {
            specs: specs.to_vec(),
            rng,
            counts: FaultCounts::default(),
        }
    }

    /// No faults at all.
    pub fn none() -> SimFaults {
        SimFaults::new(&[], 0)
    }

    /// Whether the IMU is frozen in `tick` (the tick being published).
    pub fn imu_frozen(&mut self, tick: u64) -> bool {
        let frozen = self
            .specs
            .iter()
            .any(|s| matches!(s.kind, SimFaultKind::ImuFreeze { .. }) && s.active(tick));
        self.counts.imu_frozen_ticks += u64::from(frozen);
        frozen
    }

    /// Whether `joint`'s motor is faulted in `tick`.
    pub fn motor_faulted(&self, joint: usize, tick: u64) -> bool {
        self.specs.iter().any(|s| {
            matches!(s.kind, SimFaultKind::MotorFault { joint: j } if j == joint) && s.active(tick)
        })
    }

    /// The largest drop / corruption probability on `bus` in `tick` (0: none active).
    fn probability(&self, bus: usize, tick: u64, corrupt: bool) -> f64 {
        self.specs
            .iter()
            .filter(|s| s.active(tick))
            .filter_map(|s| match s.kind {
                SimFaultKind::CanDrop { bus: b, p, .. } if b == bus && !corrupt => Some(p),
                SimFaultKind::CanCorrupt { bus: b, p, .. } if b == bus && corrupt => Some(p),
                _ => None,
            })
            .fold(0.0, f64::max)
    }

    /// Whether a frame on `bus` is lost in `tick` (either direction). Draws only while a drop
    /// fault is active.
    pub fn drops(&mut self, bus: usize, tick: u64) -> bool {
        debug_assert!(bus < NUM_BUSES);
        let p = self.probability(bus, tick, false);
        let lost = p > 0.0 && self.rng.random_bool(p);
        self.counts.frames_dropped += u64::from(lost);
        lost
    }

    /// Corrupts a reply on `bus` in `tick` with the active probability; true if it did.
    pub fn corrupt(&mut self, bus: usize, tick: u64, frame: &mut CanFrame) -> bool {
        let p = self.probability(bus, tick, true);
        if p <= 0.0 || !self.rng.random_bool(p) {
            return false;
        }
        let how = match self.rng.random_range(0..3u8) {
            0 => Corruption::DataBit,
            1 => Corruption::IdBit,
            _ => Corruption::Length,
        };
        match how {
            Corruption::DataBit => {
                let nbits = u32::from(frame.len.clamp(1, 8)) * 8;
                let bit = self.rng.random_range(0..nbits);
                frame.data[(bit / 8) as usize] ^= 1 << (bit % 8);
            }
            Corruption::IdBit => {
                let nbits = if frame.extended { 29 } else { 11 };
                frame.id ^= 1 << self.rng.random_range(0..nbits);
            }
            Corruption::Length => {
                // Any length but the right one (0..=8).
                let wrong = self.rng.random_range(0..8u8);
                frame.len = if wrong >= frame.len { wrong + 1 } else { wrong };
            }
        }
        self.counts.frames_corrupted += 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn faults(specs: &[&str]) -> SimFaults {
        let v: Vec<SimFaultSpec> = specs.iter().map(|s| s.parse().expect("spec")).collect();
        SimFaults::new(&v, 7)
    }

    #[test]
    fn faults_act_only_inside_their_window_and_on_their_target() {
        let mut f = faults(&[
            "imu_freeze@1+1",
            "motor_fault:FL_knee@2",
            "can_drop:2@1+1:1",
        ]);
        assert!(!f.imu_frozen(499) && f.imu_frozen(500) && !f.imu_frozen(1000));
        assert!(!f.motor_faulted(5, 999) && f.motor_faulted(5, 1000) && f.motor_faulted(5, 9999));
        assert!(!f.motor_faulted(4, 2000));
        assert!(f.drops(2, 500) && !f.drops(1, 500) && !f.drops(2, 1000));
        assert_eq!(f.counts.frames_dropped, 1);
    }

    #[test]
    fn corruption_is_seeded_and_every_corrupted_frame_differs_from_the_original() {
        let good = CanFrame {
            id: 0x0200_fd01,
            extended: true,
            len: 8,
            data: [1, 2, 3, 4, 5, 6, 7, 8],
        };
        let run = || {
            let mut f = faults(&["can_corrupt:0@0+10:0.5"]);
            (0..2000u64)
                .map(|t| {
                    let mut fr = good;
                    let hit = f.corrupt(0, t, &mut fr);
                    assert_eq!(hit, fr != good, "tick {t}: {fr:?}");
                    assert!(fr.len <= 8);
                    fr
                })
                .collect::<Vec<_>>()
        };
        let a = run();
        assert_eq!(a, run(), "same seed, same corruption");
        let hits = a.iter().filter(|f| **f != good).count();
        assert!((800..1200).contains(&hits), "{hits} of 2000 at p = 0.5");
        // All three kinds happen.
        assert!(a.iter().any(|f| f.len != 8));
        assert!(a.iter().any(|f| f.id != good.id));
        assert!(a.iter().any(|f| f.data != good.data));
    }
}
