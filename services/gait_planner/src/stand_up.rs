//! Stand-up: minimum-jerk joint-space interpolation from the pose measured when the stand was
//! requested to the stand pose. Joint space needs no body estimate, so it is the first thing
//! that closes the loop on a lying robot.

use nalgebra::Vector3;
use robot::{Leg, NUM_JOINTS, NUM_LEGS, RobotParams, inverse_kinematics};

use crate::swing::min_jerk;

/// Joint-space profile q(t) = q0 + (q1 - q0) s(t / T) with the minimum-jerk s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandUpProfile {
    pub q_start_rad: [f64; NUM_JOINTS],
    pub q_target_rad: [f64; NUM_JOINTS],
    pub duration_s: f64,
}

/// One sample of the profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandUpSample {
    pub q_rad: [f64; NUM_JOINTS],
    pub dq_rad_s: [f64; NUM_JOINTS],
    /// Progress s in [0, 1] (1 = at the target).
    pub progress: f64,
}

impl StandUpProfile {
    /// Sample at `t_s` since the start (clamped to [0, duration]).
    pub fn sample(&self, t_s: f64) -> StandUpSample {
        let tau = (t_s / self.duration_s).clamp(0.0, 1.0);
        let (s, ds, _) = min_jerk(tau);
        let mut q_rad = [0.0; NUM_JOINTS];
        let mut dq_rad_s = [0.0; NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            let d = self.q_target_rad[j] - self.q_start_rad[j];
            q_rad[j] = self.q_start_rad[j] + d * s;
            dq_rad_s[j] = d * ds / self.duration_s;
        }
        StandUpSample {
            q_rad,
            dq_rad_s,
            progress: s,
        }
    }
}

/// Why the stand pose cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StandPoseBuildError {
    /// IK has no solution for the nominal foot point.
    #[error("no IK solution for leg {leg:?} at the nominal stand height")]
    Unreachable { leg: Leg },
    /// The IK solution violates a joint limit.
    #[error("stand pose of leg {leg:?} joint {joint} ({q_rad} rad) is outside its limits")]
    OutsideLimits { leg: Leg, joint: usize, q_rad: f64 },
}

/// Nominal foot (sphere centre) of `leg` in its hip frame: under the thigh
/// (`lateral_offset_m` outward) at `height_m` below the hip. Callers pass the body height minus
/// the foot radius.
pub fn nominal_foot_hip_m(leg: Leg, lateral_offset_m: f64, height_m: f64) -> Vector3<f64> {
    Vector3::new(0.0, leg.side_sign() * lateral_offset_m, -height_m)
}

/// Joint pose of the nominal stand: IK of [`nominal_foot_hip_m`] for every leg, checked
/// against the joint limits.
pub fn stand_pose_rad(
    robot: &RobotParams,
    lateral_offset_m: f64,
    height_m: f64,
) -> Result<[f64; NUM_JOINTS], StandPoseBuildError> {
    let mut q = [0.0; NUM_JOINTS];
    for leg in Leg::ALL {
        let p = nominal_foot_hip_m(leg, lateral_offset_m, height_m);
        let q_leg = inverse_kinematics(&robot.geometry, leg, &p)
            .map_err(|_| StandPoseBuildError::Unreachable { leg })?;
        let limits = robot.joint_limits_rad(leg);
        for joint in 0..3 {
            let v = q_leg[joint];
            if !(limits[joint][0]..=limits[joint][1]).contains(&v) {
                return Err(StandPoseBuildError::OutsideLimits {
                    leg,
                    joint,
                    q_rad: v,
                });
            }
            q[3 * leg.index() + joint] = v;
        }
    }
    debug_assert_eq!(NUM_LEGS * 3, NUM_JOINTS);
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use robot::foot_position_hip_m;

    fn robot() -> RobotParams {
        match RobotParams::cyberdog2() {
            Ok(r) => r,
            Err(e) => panic!("robot params: {e}"),
        }
    }

    #[test]
    fn stand_pose_puts_feet_under_the_hips_at_nominal_height() {
        let r = robot();
        let q = match stand_pose_rad(&r, 0.094, 0.25) {
            Ok(q) => q,
            Err(e) => panic!("{e}"),
        };
        for leg in Leg::ALL {
            let i = 3 * leg.index();
            let q_leg = Vector3::new(q[i], q[i + 1], q[i + 2]);
            let p = foot_position_hip_m(&r.geometry, leg, &q_leg);
            assert!(
                (p - nominal_foot_hip_m(leg, 0.094, 0.25)).norm() < 1e-9,
                "{leg:?} {p}"
            );
            // Controller convention: hip negative, knee positive when standing.
            assert!(q[i + 1] < 0.0 && q[i + 2] > 0.0);
        }
        assert!(stand_pose_rad(&r, 0.094, 0.5).is_err());
    }

    #[test]
    fn interpolation_hits_the_target_at_the_end_and_is_smooth() {
        let r = robot();
        let lying = r.stance.lying_pose_rad;
        let mut q0 = [0.0; NUM_JOINTS];
        for leg in 0..NUM_LEGS {
            q0[3 * leg..3 * leg + 3].copy_from_slice(&lying);
        }
        let q1 = match stand_pose_rad(&r, 0.094, 0.25) {
            Ok(q) => q,
            Err(e) => panic!("{e}"),
        };
        let prof = StandUpProfile {
            q_start_rad: q0,
            q_target_rad: q1,
            duration_s: 1.5,
        };
        let start = prof.sample(0.0);
        let end = prof.sample(1.5);
        for j in 0..NUM_JOINTS {
            assert!((start.q_rad[j] - q0[j]).abs() < 1e-15);
            assert!((end.q_rad[j] - q1[j]).abs() < 1e-12);
            assert!(start.dq_rad_s[j].abs() < 1e-15 && end.dq_rad_s[j].abs() < 1e-12);
        }
        assert!((end.progress - 1.0).abs() < 1e-15);
        // Velocity bounded by the minimum-jerk peak 1.875 |dq| / T and consistent with q(t).
        let dt = 0.002;
        let mut prev = start;
        for k in 1..=750 {
            let s = prof.sample(f64::from(k) * dt);
            for j in 0..NUM_JOINTS {
                let peak = 1.875 * (q1[j] - q0[j]).abs() / 1.5;
                assert!(s.dq_rad_s[j].abs() <= peak + 1e-12);
                let fd = (s.q_rad[j] - prev.q_rad[j]) / dt;
                let mid = 0.5 * (s.dq_rad_s[j] + prev.dq_rad_s[j]);
                assert!((fd - mid).abs() < 1e-3, "joint {j} at tick {k}");
            }
            prev = s;
        }
    }
}
