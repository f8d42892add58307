//! The stair flight as built (seeded tread heights) and the per-seed randomisation of a stairs
//! world, so the simulator, the MJCF and the run summary agree on the same geometry.
//!
//! Every draw comes from its own ChaCha stream of the scenario seed (`WORLD_STREAM`,
//! `TREAD_STREAM`), never from the simulator's noise stream (stream 0): randomising a stairs
//! world changes nothing in the noise sequence, and flat or slope worlds draw nothing here, so
//! their lockstep runs stay bit-identical.

use crate::Terrain;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Stream of the start pose and friction draws.
const WORLD_STREAM: u64 = 1;
/// Stream of the tread height jitter.
const TREAD_STREAM: u64 = 2;

/// Per-seed randomisation ranges of a stairs world (issue 13).
pub const START_X_JITTER_M: f64 = 0.1;
pub const START_YAW_JITTER_DEG: f64 = 5.0;
pub const RISE_JITTER_M: f64 = 0.01;
pub const FRICTION_RANGE: (f64, f64) = (0.6, 1.0);

/// What one seed draws for a stairs world (the rise jitter is drawn later, per tread, by
/// [`Terrain::stair_geometry`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StairsWorldDraw {
    /// Offset of the start along world x (m).
    pub start_dx_m: f64,
    pub start_yaw_deg: f64,
    pub friction: f64,
}

/// The draws of `seed`: start offset +-0.1 m, yaw +-5 deg, friction in [0.6, 1.0].
pub fn draw_stairs_world(seed: u64) -> StairsWorldDraw {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(WORLD_STREAM);
    StairsWorldDraw {
        start_dx_m: rng.random_range(-START_X_JITTER_M..=START_X_JITTER_M),
        start_yaw_deg: rng.random_range(-START_YAW_JITTER_DEG..=START_YAW_JITTER_DEG),
        friction: rng.random_range(FRICTION_RANGE.0..=FRICTION_RANGE.1),
    }
}

/// A stair flight as built: where each edge is and how high each tread is (world frame, the
/// flight runs along +x). Edges are the x where the ground height changes.
#[derive(Debug, Clone, PartialEq)]
pub struct StairGeometry {
    /// x of each riser going up (the first at the terrain's `start_x_m`).
    pub up_edge_x_m: Vec<f64>,
    /// Top of the tread beyond each up edge (the last is the top landing).
    pub up_tread_z_m: Vec<f64>,
    /// x of each drop going down (empty without `down`); the first at the landing's end.
    pub down_edge_x_m: Vec<f64>,
    /// Top of the tread beyond each down edge (the last is the exit floor, 0).
    pub down_tread_z_m: Vec<f64>,
    /// x of the last edge: beyond it lies the exit floor (the top landing without `down`).
    pub exit_edge_x_m: f64,
    /// The flight spans |y| <= this (its boxes are centred on y = 0).
    pub half_width_m: f64,
}

impl StairGeometry {
    /// Rise of each up step (m).
    pub fn rises_up_m(&self) -> Vec<f64> {
        steps_of(0.0, &self.up_tread_z_m)
    }

    /// Drop of each down step (m, positive).
    pub fn drops_down_m(&self) -> Vec<f64> {
        let top = self.up_tread_z_m.last().copied().unwrap_or(0.0);
        steps_of(top, &self.down_tread_z_m)
            .into_iter()
            .map(|d| -d)
            .collect()
    }
}

fn steps_of(start_z_m: f64, treads_z_m: &[f64]) -> Vec<f64> {
    let mut prev = start_z_m;
    treads_z_m
        .iter()
        .map(|&z| {
            let d = z - prev;
            prev = z;
            d
        })
        .collect()
}

/// Tread tops of one flight: cumulative rises, each perturbed by a uniform draw in +-jitter.
fn cumulative_treads(rise_m: f64, steps: u32, jitter_m: f64, rng: &mut impl Rng) -> Vec<f64> {
    let mut h = 0.0;
    (0..steps)
        .map(|_| {
            let j = if jitter_m > 0.0 {
                rng.random_range(-jitter_m..=jitter_m)
            } else {
                0.0
            };
            h += rise_m + j;
            h
        })
        .collect()
}

impl Terrain {
    /// The flight of a stairs terrain as built for `seed` (None for other terrains). The MJCF
    /// builds its boxes from this, and the run summary judges steps against the same numbers.
    pub fn stair_geometry(&self, seed: u64) -> Option<StairGeometry> {
        let Terrain::Stairs {
            start_x_m,
            rise_m,
            run_m,
            steps,
            landing_m,
            down,
            rise_jitter_m,
            width_m,
        } = *self
        else {
            return None;
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(TREAD_STREAM);
        let up = cumulative_treads(rise_m, steps, rise_jitter_m, &mut rng);
        let up_edge_x_m: Vec<f64> = (0..steps)
            .map(|i| start_x_m + f64::from(i) * run_m)
            .collect();
        let top = up.last().copied().unwrap_or(0.0);
        let (down_edge_x_m, down_tread_z_m) = if down {
            // The descent drops by the same jittered rises in a seeded order: each step stays
            // within the jitter and the flight ends exactly on the floor (rescaling fresh draws
            // to the top height pushed single steps past the jitter bound).
            let mut drops = steps_of(0.0, &up);
            drops.shuffle(&mut rng);
            let x0 = start_x_m + f64::from(steps) * run_m + landing_m;
            let xs = (0..steps).map(|j| x0 + f64::from(j) * run_m).collect();
            let mut z = top;
            let mut zs: Vec<f64> = drops
                .iter()
                .map(|d| {
                    z -= d;
                    z
                })
                .collect();
            if let Some(last) = zs.last_mut() {
                *last = 0.0;
            }
            (xs, zs)
        } else {
            (Vec::new(), Vec::new())
        };
        let exit_edge_x_m = down_edge_x_m
            .last()
            .or(up_edge_x_m.last())
            .copied()
            .unwrap_or(start_x_m);
        Some(StairGeometry {
            up_edge_x_m,
            up_tread_z_m: up,
            down_edge_x_m,
            down_tread_z_m,
            exit_edge_x_m,
            half_width_m: width_m / 2.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stairs(down: bool, jitter_m: f64) -> Terrain {
        Terrain::Stairs {
            start_x_m: 0.8,
            rise_m: 0.08,
            run_m: 0.3,
            steps: 5,
            width_m: 1.5,
            landing_m: 1.0,
            down,
            rise_jitter_m: jitter_m,
        }
    }

    #[test]
    fn same_seed_same_world_other_seed_other_world() {
        assert_eq!(draw_stairs_world(7), draw_stairs_world(7));
        assert_ne!(draw_stairs_world(7), draw_stairs_world(8));
        let t = stairs(true, 0.01);
        assert_eq!(t.stair_geometry(7), t.stair_geometry(7));
        assert_ne!(t.stair_geometry(7), t.stair_geometry(8));
        for seed in 0..50 {
            let d = draw_stairs_world(seed);
            assert!(d.start_dx_m.abs() <= 0.1 && d.start_yaw_deg.abs() <= 5.0);
            assert!((0.6..=1.0).contains(&d.friction));
            let g = t.stair_geometry(seed).unwrap();
            for r in g.rises_up_m() {
                assert!((r - 0.08).abs() <= 0.01 + 1e-12, "{r}");
            }
        }
    }

    #[test]
    fn a_flight_up_and_down_ends_on_the_floor() {
        let g = stairs(true, 0.01).stair_geometry(3).unwrap();
        assert_eq!(g.up_edge_x_m.len(), 5);
        assert_eq!(g.down_edge_x_m.len(), 5);
        assert!((g.up_edge_x_m[4] - 2.0).abs() < 1e-12);
        assert!(
            (g.down_edge_x_m[0] - 3.3).abs() < 1e-12,
            "after the landing"
        );
        assert_eq!(g.down_tread_z_m[4], 0.0);
        assert!((g.exit_edge_x_m - 4.5).abs() < 1e-12);
        let drops: f64 = g.drops_down_m().iter().sum();
        assert!((drops - g.up_tread_z_m[4]).abs() < 1e-12);
        for d in g.drops_down_m() {
            assert!((d - 0.08).abs() <= 0.01 + 1e-12, "{d}");
        }
        let flat = stairs(false, 0.0).stair_geometry(3).unwrap();
        assert!(flat.rises_up_m().iter().all(|r| (r - 0.08).abs() < 1e-12));
        assert!((flat.exit_edge_x_m - 2.0).abs() < 1e-12);
        assert!(Terrain::Flat.stair_geometry(3).is_none());
    }
}
