//! Layout and validation tests of the wire types.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use core::mem::{offset_of, size_of};
use shm_types::*;

#[test]
fn sizes_are_multiples_of_eight_and_stable() {
    assert_eq!(size_of::<Header>(), 40);
    assert_eq!(offset_of!(Header, compute_ns), 32);
    assert_eq!(size_of::<SensorFrameV1>() % 8, 0);
    assert_eq!(size_of::<JointCommandV1>(), 528);
    assert_eq!(size_of::<CanFrameRaw>(), 16);
    assert_eq!(offset_of!(SensorFrameV1, q_rad), 40);
    assert_eq!(offset_of!(JointCommandV1, q_des_rad), 40);
    assert_eq!(offset_of!(JointCommandV1, tau_ff_nm), 40 + 4 * 96);
    assert_eq!(
        size_of::<HeartbeatV2>(),
        40 + (6 + HEARTBEAT_COUNTERS) * 8 + 8
    );
    assert_eq!(
        offset_of!(GroundTruthV1, fallen),
        size_of::<GroundTruthV1>() - 1
    );
}

#[test]
fn enums_round_trip_and_reject_unknown_codes() {
    for m in OperatorMode::ALL {
        assert_eq!(OperatorMode::try_from(m.as_u8()), Ok(*m));
    }
    assert!(OperatorMode::try_from(200).is_err());
    for s in ServiceId::ALL {
        assert_eq!(ServiceId::from_binary_name(s.binary_name()), Some(*s));
    }
    assert!(matches!(
        MpcStatusCode::try_from(99),
        Err(MessageRejectError::BadEnum { .. })
    ));
}

fn good_command() -> JointCommandV1 {
    let mut c = JointCommandV1::zeroed();
    c.validity = Validity::Valid.as_u8();
    c.gait = GaitId::Stand.as_u8();
    c.kp_nm_rad = [40.0; NUM_JOINTS];
    c.kd_nm_s_rad = [1.0; NUM_JOINTS];
    c
}

#[test]
fn joint_command_validation_rejects_nan_negative_gains_and_bad_enums() {
    assert_eq!(good_command().validate(), Ok(()));
    let mut c = good_command();
    c.tau_ff_nm[5] = f64::NAN;
    assert_eq!(
        c.validate(),
        Err(MessageRejectError::NonFinite { field: "tau_ff_nm" })
    );
    let mut c = good_command();
    c.kp_nm_rad[0] = -1.0;
    assert_eq!(
        c.validate(),
        Err(MessageRejectError::OutOfRange { field: "kp_nm_rad" })
    );
    let mut c = good_command();
    c.gait = 77;
    assert!(matches!(
        c.validate(),
        Err(MessageRejectError::BadEnum { .. })
    ));
    let mut c = good_command();
    c.validity = Validity::Invalid.as_u8();
    assert!(c.validate().is_err());
    assert!(
        JointCommandV1::zeroed().validate().is_err(),
        "all-zero command must not be usable"
    );
}

#[test]
fn sensor_frame_validation_checks_only_valid_joints_and_the_quaternion() {
    let mut s = SensorFrameV1::zeroed();
    s.driver_status = DriverStatus::Running.as_u8();
    s.q_rad[3] = f64::NAN; // joint 3 invalid: ignored
    s.imu_valid = 1;
    s.imu_quat_wxyz = [1.0, 0.0, 0.0, 0.0];
    assert_eq!(s.validate(), Ok(()));
    s.joint_valid[3] = 1;
    assert!(s.validate().is_err());
    s.joint_valid[3] = 0;
    s.imu_quat_wxyz = [2.0, 0.0, 0.0, 0.0];
    assert!(s.validate().is_err());
}

#[test]
fn mpc_request_rejects_horizon_out_of_range() {
    let mut r = MpcRequestV1::zeroed();
    r.dt_s = 0.03;
    r.mu = 0.4;
    r.horizon = 10;
    assert_eq!(r.validate(), Ok(()));
    r.horizon = (MAX_HORIZON + 1) as u32;
    assert!(r.validate().is_err());
    r.horizon = 0;
    assert!(r.validate().is_err());
}

#[test]
fn freshness() {
    use shm_types::Validate as _;
    let _ = HeartbeatV2::zeroed().validate();
    assert!(shm_types_fresh(10, 10, 0).is_ok());
    assert!(matches!(
        shm_types_fresh(11, 10, 5),
        Err(MessageRejectError::FromTheFuture { .. })
    ));
    assert!(matches!(
        shm_types_fresh(3, 10, 5),
        Err(MessageRejectError::Stale { .. })
    ));
}

fn shm_types_fresh(tick: u64, current: u64, max_age: u64) -> Result<(), MessageRejectError> {
    shm_types::check_fresh(tick, current, max_age)
}
