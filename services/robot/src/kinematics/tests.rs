//! Kinematics tests: closed form vs an independent rotation chain, Jacobian vs finite
//! differences, IK round trips, force-map round trips and statics.

use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;

use super::*;

fn params() -> RobotParams {
    match RobotParams::cyberdog2() {
        Ok(p) => p,
        Err(e) => panic!("shipped parameters do not load: {e}"),
    }
}

fn leg_of(i: usize) -> Leg {
    match Leg::from_index(i) {
        Some(l) => l,
        None => panic!("bad leg index {i}"),
    }
}

/// Map unit-interval samples into the leg's joint range.
fn q_in_range(p: &RobotParams, leg: Leg, u: [f64; 3]) -> Vector3<f64> {
    let lim = p.joint_limits_rad(leg);
    Vector3::from_fn(|i, _| lim[i][0] + u[i] * (lim[i][1] - lim[i][0]))
}

/// The leg as a chain of rotations (abad about +x, hip and knee about the rotated -y), built
/// without the closed form: the reference for FK and for the joint axes.
struct Chain {
    foot: Vector3<f64>,
    axes: [Vector3<f64>; 3],
    origins: [Vector3<f64>; 3],
}

fn chain(g: &Geometry, leg: Leg, q: &Vector3<f64>) -> Chain {
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), q[0]);
    let r_hip = rx * Rotation3::from_axis_angle(&Vector3::y_axis(), -q[1]);
    let r_knee = r_hip * Rotation3::from_axis_angle(&Vector3::y_axis(), -q[2]);
    let hip_origin = rx * Vector3::new(0.0, g.abad_link_m * leg.side_sign(), 0.0);
    let knee_origin = hip_origin + r_hip * Vector3::new(0.0, 0.0, -g.thigh_m);
    let foot = knee_origin + r_knee * Vector3::new(0.0, 0.0, -g.shank_m);
    let pitch_axis = rx * -Vector3::y();
    Chain {
        foot,
        axes: [Vector3::x(), pitch_axis, pitch_axis],
        origins: [Vector3::zeros(), hip_origin, knee_origin],
    }
}

fn sagittal_reach(g: &Geometry, q: &Vector3<f64>) -> f64 {
    g.thigh_m * q[1].cos() + g.shank_m * (q[1] + q[2]).cos()
}

const UNIT: std::ops::Range<f64> = 0.0..1.0;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn closed_form_fk_matches_rotation_chain(li in 0usize..4, u0 in UNIT, u1 in UNIT, u2 in UNIT) {
        let p = params();
        let leg = leg_of(li);
        let q = q_in_range(&p, leg, [u0, u1, u2]);
        let fk = foot_position_hip_m(&p.geometry, leg, &q);
        prop_assert!((fk - chain(&p.geometry, leg, &q).foot).norm() < 1e-14, "q {q:?}");
        let body = foot_position_body_m(&p, leg, &q);
        prop_assert!((body - p.hip_position_body_m(leg) - fk).norm() < 1e-15);
    }

    #[test]
    fn jacobian_matches_central_differences(li in 0usize..4, u0 in UNIT, u1 in UNIT, u2 in UNIT) {
        let p = params();
        let g = &p.geometry;
        let leg = leg_of(li);
        let q = q_in_range(&p, leg, [u0, u1, u2]);
        let j = leg_jacobian(g, leg, &q);
        let h = 1e-6;
        for c in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            let fd = (foot_position_hip_m(g, leg, &qp) - foot_position_hip_m(g, leg, &qm)) / (2.0 * h);
            let err = (fd - j.column(c)).norm();
            // Truncation error ~ h^2 * |p'''| ~ 3e-13; rounding ~ eps * 0.3 / h ~ 7e-11.
            prop_assert!(err < 1e-9, "leg {leg:?} q {q:?} column {c}: err {err:e}");
        }
        let dq = Vector3::new(0.3, -1.2, 2.0);
        prop_assert!((foot_velocity_hip_m_s(&j, &dq) - j * dq).norm() < 1e-15);
    }

    /// IK(FK(q)) = q over the joint range wherever the answer is unique. The knee always is.
    /// Abad/hip are not: one foot point is reached with sagittal reach R = +r or R = -r, the
    /// second solution has abad' = abad + atan2(-R, a) - atan2(R, a) (a = side * abad_link),
    /// and both lie inside the abad limits when |R| < abad_link * tan(0.68) = 7.6 cm (foot near
    /// hip level; ~32 % of a uniform joint-range sample). IK documents that it returns the
    /// smaller |abad|, so we assert exactly that solution: q itself or its twin.
    #[test]
    fn ik_inverts_fk_over_the_joint_range(li in 0usize..4, u0 in UNIT, u1 in UNIT, u2 in UNIT) {
        let p = params();
        let g = &p.geometry;
        let leg = leg_of(li);
        let q = q_in_range(&p, leg, [u0, u1, u2]);
        let foot = foot_position_hip_m(g, leg, &q);
        let q_ik = match inverse_kinematics(g, leg, &foot) {
            Ok(v) => v,
            Err(e) => return Err(TestCaseError::fail(format!("q {q:?}: {e}"))),
        };
        prop_assert!((foot_position_hip_m(g, leg, &q_ik) - foot).norm() < 1e-12);
        prop_assert!((q_ik[2] - q[2]).abs() < 1e-9, "knee {q:?} -> {q_ik:?}");
        prop_assert!(q_ik[1] >= HIP_IK_WRAP_LOW_RAD && q_ik[1] < HIP_IK_WRAP_LOW_RAD + 2.0 * PI);
        let a = leg.side_sign() * g.abad_link_m;
        let r = sagittal_reach(g, &q);
        let twin_abad = wrap(q[0] + (-r).atan2(a) - r.atan2(a), -PI);
        if q[0].abs() < twin_abad.abs() - 1e-9 {
            prop_assert!((q_ik - q).norm() < 1e-9, "q {q:?} -> {q_ik:?}");
        } else if twin_abad.abs() < q[0].abs() - 1e-9 {
            prop_assert!((q_ik[0] - twin_abad).abs() < 1e-9, "q {q:?} twin {twin_abad} -> {q_ik:?}");
        } else {
            // |abad| tie within 1e-9: either solution is correct.
            prop_assert!((q_ik - q).norm() < 1e-9 || (q_ik[0] - twin_abad).abs() < 1e-9);
        }
    }

    #[test]
    fn force_round_trip_and_statics_match_screw_theory(
        li in 0usize..4, u0 in UNIT, u1 in UNIT, u2 in UNIT,
        fx in -150.0..150.0f64, fy in -150.0..150.0f64, fz in -150.0..150.0f64,
    ) {
        let p = params();
        let g = &p.geometry;
        let leg = leg_of(li);
        let q = q_in_range(&p, leg, [u0, u1, u2]);
        let j = leg_jacobian(g, leg, &q);
        let f = Vector3::new(fx, fy, fz);
        let tau = joint_torque_from_foot_force(&j, &f);
        // The motor balances the moment of the ground force about each joint axis.
        let c = chain(g, leg, &q);
        for i in 0..3 {
            let moment = c.axes[i].dot(&(c.foot - c.origins[i]).cross(&f));
            prop_assert!((tau[i] + moment).abs() < 1e-11, "joint {i}: {} vs {}", tau[i], -moment);
        }
        match foot_force_from_torque(&j, &tau) {
            Ok(back) => {
                prop_assert!(j.determinant().abs() >= FORCE_MAP_MIN_ABS_DET_M3);
                prop_assert!((back - f).norm() < 1e-9 * (1.0 + f.norm()), "{f:?} -> {back:?}");
            }
            Err(ForceMapError::NearSingular { det }) => {
                prop_assert!(det.abs() < FORCE_MAP_MIN_ABS_DET_M3);
                prop_assert_eq!(det, j.determinant());
            }
            Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
        }
    }
}

/// Hip and knee that put the foot `depth_m` straight below the hip pitch axis (abad = 0),
/// solved geometrically from the triangle hip-knee-foot, not with the crate's IK.
fn below_hip_pose(g: &Geometry, depth_m: f64) -> Vector3<f64> {
    let (l2, l3) = (g.thigh_m, g.shank_m);
    let knee = PI - ((l2 * l2 + l3 * l3 - depth_m * depth_m) / (2.0 * l2 * l3)).acos();
    // Angle at the hip between the vertical and the thigh; the knee sits behind (hip < 0).
    let hip = -((l2 * l2 + depth_m * depth_m - l3 * l3) / (2.0 * l2 * depth_m)).acos();
    Vector3::new(0.0, hip, knee)
}

#[test]
fn weight_on_a_foot_below_the_hip_loads_knee_and_abad_only() {
    let p = params();
    let g = &p.geometry;
    let fz = p.total_mass_kg() * 9.81 / 4.0;
    for leg in Leg::ALL {
        let q = below_hip_pose(g, p.stance.nominal_height_m);
        let foot = foot_position_hip_m(g, leg, &q);
        assert!(foot.x.abs() < 1e-12, "foot not below the hip: {foot:?}");
        assert!((foot.z + p.stance.nominal_height_m).abs() < 1e-12);
        assert!(
            q[1] < 0.0 && q[2] > 0.0,
            "standing convention violated: {q:?}"
        );

        let j = leg_jacobian(g, leg, &q);
        let tau = joint_torque_from_foot_force(&j, &Vector3::new(0.0, 0.0, fz));
        // Hip: the force passes through the hip axis, no moment.
        assert!(tau[1].abs() < 1e-12, "hip torque {}", tau[1]);
        // Knee: moment arm = horizontal distance knee -> foot = l2 |sin hip|; the knee must
        // resist folding, i.e. push towards extension = negative.
        let arm_m = g.thigh_m * q[1].sin().abs();
        assert!(tau[2] < 0.0);
        assert!(
            (tau[2] + arm_m * fz).abs() < 1e-12,
            "knee torque {}",
            tau[2]
        );
        // ~20.9 N on a ~9.5 cm arm: about 2 N m, well inside the 12 N m limit.
        assert!(
            tau[2].abs() > 1.5 && tau[2].abs() < 2.5,
            "knee torque {}",
            tau[2]
        );
        // Abad: the foot sits abad_link sideways (outward); the ground's push rolls the leg
        // inward and the abad resists: tau = -side * l1 * fz.
        assert!((tau[0] + leg.side_sign() * g.abad_link_m * fz).abs() < 1e-12);

        // And back: the measured torques give the load.
        let f = match foot_force_from_torque(&j, &tau) {
            Ok(f) => f,
            Err(e) => panic!("{e}"),
        };
        assert!((f - Vector3::new(0.0, 0.0, fz)).norm() < 1e-9, "{f:?}");
    }
}

#[test]
fn foot_ahead_of_the_hip_needs_negative_hip_torque() {
    let p = params();
    let g = &p.geometry;
    let q = Vector3::new(0.0, -0.5, 1.4);
    let foot = foot_position_hip_m(g, Leg::FL, &q);
    assert!(foot.x > 0.0);
    let fz = 20.0;
    let tau =
        joint_torque_from_foot_force(&leg_jacobian(g, Leg::FL, &q), &Vector3::new(0.0, 0.0, fz));
    // The upward push ahead of the hip would swing the foot forward (raise the hip angle).
    assert!(
        (tau[1] + foot.x * fz).abs() < 1e-12,
        "hip torque {}",
        tau[1]
    );
}

#[test]
fn straight_or_level_leg_is_near_singular() {
    let p = params();
    let g = &p.geometry;
    let tau = Vector3::new(0.1, 1.0, -2.0);
    for leg in Leg::ALL {
        // Straight leg: knee = 0.
        let j = leg_jacobian(g, leg, &Vector3::new(0.1, -0.3, 0.0));
        match foot_force_from_torque(&j, &tau) {
            Err(ForceMapError::NearSingular { det }) => assert!(det.abs() < 1e-15),
            other => panic!("straight leg gave {other:?}"),
        }
        // Nearly straight (2 deg): still refused.
        let j = leg_jacobian(g, leg, &Vector3::new(0.0, -0.3, 0.035));
        assert!(matches!(
            foot_force_from_torque(&j, &tau),
            Err(ForceMapError::NearSingular { .. })
        ));
        // Foot level with the hip pitch axis in the leg plane (R = 0), knee in range.
        let knee: f64 = 1.2;
        let hip = -(g.shank_m * knee.sin()).atan2(g.thigh_m + g.shank_m * knee.cos()) - PI / 2.0;
        let q = Vector3::new(0.2, hip, knee);
        assert!(sagittal_reach(g, &q).abs() < 1e-12);
        assert!(matches!(
            foot_force_from_torque(&leg_jacobian(g, leg, &q), &tau),
            Err(ForceMapError::NearSingular { .. })
        ));
        // A standing pose is fine.
        let j = leg_jacobian(g, leg, &below_hip_pose(g, 0.25));
        assert!(j.determinant().abs() > 5.0 * FORCE_MAP_MIN_ABS_DET_M3);
        assert!(foot_force_from_torque(&j, &tau).is_ok());
    }
    let j = leg_jacobian(g, Leg::FR, &below_hip_pose(g, 0.25));
    assert_eq!(
        foot_force_from_torque(&j, &Vector3::new(f64::NAN, 0.0, 0.0)),
        Err(ForceMapError::NonFinite)
    );
}

#[test]
fn ik_rejects_unreachable_points_and_reports_the_distance() {
    let p = params();
    let g = &p.geometry;
    let side = Leg::FL.side_sign();
    // Too far: 0.30 m below the hip, beyond thigh + shank = 0.29391 m.
    match inverse_kinematics(g, Leg::FL, &Vector3::new(0.0, side * g.abad_link_m, -0.30)) {
        Err(LegIkError::OutOfReach {
            distance_m, max_m, ..
        }) => {
            assert!((distance_m - 0.30).abs() < 1e-12);
            assert!((max_m - (g.thigh_m + g.shank_m)).abs() < 1e-15);
        }
        other => panic!("got {other:?}"),
    }
    // Exactly straight is not in the knee-positive branch either.
    let straight = foot_position_hip_m(g, Leg::RR, &Vector3::new(0.1, -0.2, 0.0));
    assert!(matches!(
        inverse_kinematics(g, Leg::RR, &straight),
        Err(LegIkError::OutOfReach { .. })
    ));
    // Too close to the hip pitch axis: |l3 - l2| = 0.054 m.
    match inverse_kinematics(g, Leg::FR, &Vector3::new(0.0, -g.abad_link_m, -0.04)) {
        Err(LegIkError::OutOfReach {
            distance_m, min_m, ..
        }) => {
            assert!((distance_m - 0.04).abs() < 1e-12);
            assert!((min_m - (g.shank_m - g.thigh_m)).abs() < 1e-15);
        }
        other => panic!("got {other:?}"),
    }
    // Inside the abad offset cylinder.
    assert!(matches!(
        inverse_kinematics(g, Leg::FR, &Vector3::new(0.0, 0.02, -0.05)),
        Err(LegIkError::InsideAbadOffset { .. })
    ));
    assert_eq!(
        inverse_kinematics(g, Leg::FR, &Vector3::new(f64::INFINITY, 0.0, -0.2)),
        Err(LegIkError::NonFinite)
    );
}

#[test]
fn ik_of_the_nominal_stance_and_lying_pose() {
    let p = params();
    let g = &p.geometry;
    for leg in Leg::ALL {
        let side = leg.side_sign();
        let q = match inverse_kinematics(
            g,
            leg,
            &Vector3::new(0.0, side * g.abad_link_m, -p.stance.nominal_height_m),
        ) {
            Ok(q) => q,
            Err(e) => panic!("{e}"),
        };
        assert!(
            (q - below_hip_pose(g, p.stance.nominal_height_m)).norm() < 1e-12,
            "{q:?}"
        );
        let lying = Vector3::from(p.stance.lying_pose_rad);
        let back = inverse_kinematics(g, leg, &foot_position_hip_m(g, leg, &lying));
        assert!(
            matches!(back, Ok(v) if (v - lying).norm() < 1e-9),
            "{back:?}"
        );
    }
}

#[test]
fn wrap_stays_in_its_interval() {
    let range = HIP_IK_WRAP_LOW_RAD..HIP_IK_WRAP_LOW_RAD + 2.0 * PI;
    for a in [-10.0, -PI, -PI - 0.5, -0.5, 0.0, PI, 2.0 * PI, 7.5] {
        let w = wrap(a, HIP_IK_WRAP_LOW_RAD);
        assert!(range.contains(&w), "{a} -> {w}");
        let turns = (w - a) / (2.0 * PI);
        assert!((turns - turns.round()).abs() < 1e-12, "{a} -> {w}");
    }
    // The rear hip's published lower limit lies just below -pi and must not wrap.
    let rear_low = params().limits.rear_hip_rad[0];
    assert!(rear_low < -PI);
    assert_eq!(wrap(rear_low, HIP_IK_WRAP_LOW_RAD), rear_low);
}
