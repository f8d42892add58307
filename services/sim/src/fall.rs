//! The one definition of a fall, used by the run summary and written into every truth log, so
//! `stairdog sim`, `validate-estimation` and the stair benchmark judge the same thing.
//!
//! Heights are measured above the terrain under the trunk, not in world z: a robot lying on a
//! plateau, a ramp or a stair landing is fallen, and one standing on the top step is not.

/// Trunk origin closer than this to the ground below it: fallen (standing is 0.25 m).
pub const FALL_HEIGHT_ABOVE_GROUND_M: f64 = 0.12;
/// |roll| or |pitch| above this: fallen.
pub const FALL_TILT_RAD: f64 = 1.0;

/// Why a tick counts as fallen (the first that applies, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FallCause {
    /// |roll| or |pitch| above [`FALL_TILT_RAD`].
    TippedOver,
    /// Trunk origin below [`FALL_HEIGHT_ABOVE_GROUND_M`] over the terrain under it (a NaN height
    /// counts here: it is no evidence of standing).
    LowOverGround,
    /// The trunk touches the world (a belly on a stair nose).
    TrunkContact,
}

/// The cause of a fall, or None when the trunk stands: upright, high enough, touching nothing.
pub fn fall_cause(
    height_above_ground_m: f64,
    roll_rad: f64,
    pitch_rad: f64,
    trunk_contact: bool,
) -> Option<FallCause> {
    // Each test holds only for a number: a NaN angle or height fails it.
    let upright = roll_rad.abs() <= FALL_TILT_RAD && pitch_rad.abs() <= FALL_TILT_RAD;
    let high_enough = height_above_ground_m >= FALL_HEIGHT_ABOVE_GROUND_M;
    if !upright {
        Some(FallCause::TippedOver)
    } else if !high_enough {
        Some(FallCause::LowOverGround)
    } else if trunk_contact {
        Some(FallCause::TrunkContact)
    } else {
        None
    }
}

/// True when the trunk is low over the ground, tipped over, or touching the world.
pub fn is_fallen(
    height_above_ground_m: f64,
    roll_rad: f64,
    pitch_rad: f64,
    trunk_contact: bool,
) -> bool {
    fall_cause(height_above_ground_m, roll_rad, pitch_rad, trunk_contact).is_some()
}

impl crate::GroundTruth {
    /// Roll, pitch, yaw (rad, ZYX) of the trunk.
    pub fn rpy_rad(&self) -> [f64; 3] {
        let [w, x, y, z] = self.base_quat_wxyz;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        [roll, pitch, yaw]
    }

    /// Trunk origin above the terrain straight below it.
    pub fn height_above_ground_m(&self) -> f64 {
        self.base_pos_world_m[2] - self.ground_under_trunk_z_m
    }

    /// [`fall_cause`] of this state.
    pub fn fall_cause(&self) -> Option<FallCause> {
        let [roll, pitch, _] = self.rpy_rad();
        fall_cause(
            self.height_above_ground_m(),
            roll,
            pitch,
            self.trunk_contact,
        )
    }

    /// [`is_fallen`] of this state.
    pub fn fallen(&self) -> bool {
        self.fall_cause().is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standing_is_not_fallen_and_each_cause_alone_is() {
        assert!(!is_fallen(0.25, 0.1, -0.2, false));
        assert!(
            is_fallen(0.08, 0.0, 0.0, false),
            "lying, wherever the ground is"
        );
        assert!(is_fallen(0.25, 1.2, 0.0, false), "rolled over");
        assert!(is_fallen(0.25, 0.0, -1.1, false), "pitched over");
        assert!(is_fallen(0.20, 0.0, 0.0, true), "belly on a stair nose");
        assert!(is_fallen(f64::NAN, 0.0, 0.0, false));
    }

    #[test]
    fn the_cause_is_the_first_rule_broken() {
        assert_eq!(fall_cause(0.25, 0.1, -0.2, false), None);
        assert_eq!(
            fall_cause(0.25, 0.0, -1.1, false),
            Some(FallCause::TippedOver)
        );
        assert_eq!(
            fall_cause(0.05, 1.2, 0.0, true),
            Some(FallCause::TippedOver)
        );
        assert_eq!(
            fall_cause(f64::NAN, f64::NAN, 0.0, false),
            Some(FallCause::TippedOver)
        );
        assert_eq!(
            fall_cause(0.08, 0.0, 0.0, true),
            Some(FallCause::LowOverGround)
        );
        assert_eq!(
            fall_cause(f64::NAN, 0.0, 0.0, false),
            Some(FallCause::LowOverGround)
        );
        assert_eq!(
            fall_cause(0.20, 0.0, 0.0, true),
            Some(FallCause::TrunkContact)
        );
    }
}
