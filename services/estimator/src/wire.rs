//! The estimator's messages: its core's input from the topics of one tick and its output as a
//! BodyState. Shared by the service (`main.rs`) and offline replays (`stairdog replay`), so a
//! replay feeds the core exactly what the service did.

use crate::{EstimatorInput, EstimatorOutput};
use shm_types::*;

/// Oldest GaitState (ticks) whose stance phases still count.
pub const MAX_GAIT_AGE_TICKS: u64 = 5;

/// The core's input from the messages of tick k (the service's and `stairdog replay`'s).
pub fn to_input(
    s: &SensorFrameV1,
    c: &ContactStateV1,
    t: Option<&TerrainEstimateV1>,
    g: Option<&GaitStateV1>,
) -> EstimatorInput {
    let mut input = EstimatorInput {
        imu_quat_wxyz: s.imu_quat_wxyz,
        imu_gyro_body_rad_s: s.imu_gyro_body_rad_s,
        imu_accel_body_m_s2: s.imu_accel_body_m_s2,
        imu_valid: s.imu_valid == 1,
        imu_sample_seq: s.imu_sample_seq,
        q_rad: s.q_rad,
        dq_rad_s: s.dq_rad_s,
        joint_valid: [false; NUM_JOINTS],
        legs: Default::default(),
        plane_abc: [0.0; 3],
        plane_valid: false,
    };
    for j in 0..NUM_JOINTS {
        input.joint_valid[j] = s.joint_valid[j] == 1;
    }
    for leg in 0..NUM_LEGS {
        input.legs[leg].in_contact = c.contact[leg] == 1;
        // Permanent stance (no schedule) ramps like mid-stance.
        input.legs[leg].stance_phase = match g {
            Some(g) if g.scheduled_stance[leg] == 1 => g.phase[leg],
            Some(_) => 0.0,
            None => 0.5,
        };
    }
    if let Some(t) = t
        && t.validity == Validity::Valid.as_u8()
    {
        input.plane_abc = t.plane_abc;
        input.plane_valid = true;
    }
    input
}

/// The published BodyState of the core's output (header: the sensor frame's tick and time;
/// the port fills `seq` and `t_publish_ns`, the service `compute_ns`).
pub fn to_message(o: &EstimatorOutput, from: &Header) -> BodyStateV1 {
    let mut b = BodyStateV1::zeroed();
    b.header = Header {
        tick: from.tick,
        t_sensor_ns: from.t_sensor_ns,
        ..Header::default()
    };
    b.p_world_m = o.position_world_m;
    b.v_world_m_s = o.velocity_world_m_s;
    b.v_body_m_s = o.velocity_body_m_s;
    b.rpy_rad = o.rpy_rad;
    b.quat_wxyz = o.quat_wxyz;
    b.omega_body_rad_s = o.omega_body_rad_s;
    b.rel_height_m = o.relative_height_m;
    b.foot_p_world_m = o.foot_world_m;
    let finite = [
        b.p_world_m,
        b.v_world_m_s,
        b.v_body_m_s,
        b.rpy_rad,
        b.omega_body_rad_s,
    ]
    .iter()
    .flatten()
    .chain(b.quat_wxyz.iter())
    .chain(b.foot_p_world_m.as_flattened().iter())
    .all(|v| v.is_finite())
        && b.rel_height_m.is_finite();
    let st = &o.status;
    b.validity = if !finite || !st.orientation_valid {
        Validity::Invalid
    } else if st.position_valid && st.relative_height_valid {
        Validity::Valid
    } else {
        Validity::Degraded
    }
    .as_u8();
    if !finite {
        // Never publish NaN: readers reject it anyway; publish an explicit invalid state instead.
        let tick_header = b.header;
        b = BodyStateV1::zeroed();
        b.header = tick_header;
        b.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
    }
    b
}
