//! The world of the `--world` flags as a [`Scenario`]: one mapping for the sim process and for
//! the single-process pipeline of `stairdog profile`, so that both build the same world for a
//! seed (the pipeline once ran flat worlds only because this lived in the sim binary).

use crate::{Scenario, StartPose, Terrain};

/// Ground friction without `--friction` on a world that does not draw it.
pub const DEFAULT_FRICTION: f64 = 0.8;
/// The flags' defaults (`sim --help`).
pub const DEFAULT_RISE_M: f64 = 0.10;
pub const DEFAULT_RUN_M: f64 = 0.28;
pub const DEFAULT_STEPS: u32 = 4;
pub const DEFAULT_LANDING_M: f64 = 1.0;
pub const DEFAULT_SLOPE_DEG: f64 = 10.0;
/// Where a stairs world's first riser or a slope's foot is.
pub const START_X_M: f64 = 0.8;

/// Which world (the `--world` value: flat, stairs, slope).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WorldKind {
    Flat,
    Stairs,
    Slope,
}

/// The world flags of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldFlags {
    pub world: WorldKind,
    pub rise_m: f64,
    pub run_m: f64,
    pub steps: u32,
    pub landing_m: f64,
    /// Stairs: a flight back down after the landing. Slope: start on the plateau, facing down.
    pub down: bool,
    pub slope_deg: f64,
    /// None: a stairs world draws it per seed, other worlds take [`DEFAULT_FRICTION`].
    pub friction: Option<f64>,
    pub seed: u64,
}

impl WorldFlags {
    /// The scenario (not yet validated: the caller reports `validate()` with its own context).
    /// A stairs world is randomised per seed (`crate::stairs`: start x +-0.1 m, yaw +-5 deg,
    /// each rise +-0.01 m, friction 0.6-1.0 unless given) from streams of the seed that the
    /// noise never uses, so other worlds are unchanged.
    pub fn scenario(&self) -> Scenario {
        let stairs_draw =
            (self.world == WorldKind::Stairs).then(|| crate::draw_stairs_world(self.seed));
        let terrain = match self.world {
            WorldKind::Flat => Terrain::Flat,
            WorldKind::Stairs => Terrain::Stairs {
                start_x_m: START_X_M,
                rise_m: self.rise_m,
                run_m: self.run_m,
                steps: self.steps,
                width_m: 1.5,
                landing_m: self.landing_m,
                down: self.down,
                // validate() allows at most half the rise.
                rise_jitter_m: crate::stairs::RISE_JITTER_M.min(0.5 * self.rise_m),
            },
            WorldKind::Slope => Terrain::Slope {
                start_x_m: START_X_M,
                angle_deg: self.slope_deg,
                length_m: 3.0,
                width_m: 2.0,
            },
        };
        // `--down` on a slope: start on the plateau facing back down the ramp (walk with vx > 0).
        let start = match (&terrain, self.down) {
            (
                Terrain::Slope {
                    start_x_m,
                    angle_deg,
                    length_m,
                    ..
                },
                true,
            ) => StartPose {
                x_m: start_x_m + length_m * angle_deg.to_radians().cos() + 1.0,
                y_m: 0.0,
                yaw_rad: std::f64::consts::PI,
            },
            _ => StartPose {
                x_m: stairs_draw.map_or(0.0, |d| d.start_dx_m),
                y_m: 0.0,
                yaw_rad: stairs_draw.map_or(0.0, |d| d.start_yaw_deg.to_radians()),
            },
        };
        let friction = self
            .friction
            .or(stairs_draw.map(|d| d.friction))
            .unwrap_or(DEFAULT_FRICTION);
        let name = match (self.world, self.down) {
            (WorldKind::Flat, _) => "flat",
            (WorldKind::Stairs, _) => "stairs",
            (WorldKind::Slope, false) => "slope",
            (WorldKind::Slope, true) => "slope_down",
        };
        Scenario {
            name: name.to_owned(),
            seed: self.seed,
            friction,
            start,
            terrain,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn flags(world: WorldKind) -> WorldFlags {
        WorldFlags {
            world,
            rise_m: 0.12,
            run_m: 0.26,
            steps: 6,
            landing_m: DEFAULT_LANDING_M,
            down: true,
            slope_deg: 15.0,
            friction: None,
            seed: 7,
        }
    }

    #[test]
    fn a_stairs_world_is_the_flags_flight_with_the_seeds_draw() {
        let s = flags(WorldKind::Stairs).scenario();
        s.validate().unwrap();
        let d = crate::draw_stairs_world(7);
        assert_eq!(s.name, "stairs");
        assert_eq!(s.friction, d.friction);
        assert_eq!(s.start.x_m, d.start_dx_m);
        assert_eq!(s.start.yaw_rad, d.start_yaw_deg.to_radians());
        let Terrain::Stairs {
            rise_m,
            run_m,
            steps,
            down,
            ..
        } = s.terrain
        else {
            panic!("{:?}", s.terrain)
        };
        assert_eq!((rise_m, run_m, steps, down), (0.12, 0.26, 6, true));
        // A given friction wins over the draw.
        let mut f = flags(WorldKind::Stairs);
        f.friction = Some(0.5);
        assert_eq!(f.scenario().friction, 0.5);
    }

    #[test]
    fn a_slope_down_starts_on_the_plateau_facing_the_ramp() {
        let s = flags(WorldKind::Slope).scenario();
        s.validate().unwrap();
        assert_eq!(s.name, "slope_down");
        assert_eq!(s.friction, DEFAULT_FRICTION);
        assert_eq!(s.start.yaw_rad, std::f64::consts::PI);
        let top = START_X_M + 3.0 * 15.0_f64.to_radians().cos();
        assert!((s.start.x_m - (top + 1.0)).abs() < 1e-12);
        let mut up = flags(WorldKind::Slope);
        up.down = false;
        let s = up.scenario();
        assert_eq!(
            (s.name.as_str(), s.start.x_m, s.start.yaw_rad),
            ("slope", 0.0, 0.0)
        );
    }

    #[test]
    fn a_flat_world_draws_nothing() {
        let s = flags(WorldKind::Flat).scenario();
        assert_eq!(s.name, "flat");
        assert_eq!(s.terrain, Terrain::Flat);
        assert_eq!((s.start.x_m, s.start.yaw_rad, s.friction), (0.0, 0.0, 0.8));
        use clap::ValueEnum;
        assert_eq!(WorldKind::from_str("stairs", false), Ok(WorldKind::Stairs));
        assert!(WorldKind::from_str("moon", false).is_err());
    }
}
