//! estimator process: SensorFrame(k) + ContactState(k) + TerrainEstimate(k) (+ GaitState(k-1)
//! for stance phases) -> BodyState(k) with relative height. Triggered by ContactState(k).

use anyhow::{Context, Result};
use clap::Parser;
use estimator::{Estimator, EstimatorInput, EstimatorOutput, EstimatorParams};
use robot::RobotParams;
use sd_runtime::{Flow, ServiceArgs, Shell, Wake};
use shm_types::*;
use std::time::Duration;

const MAX_GAIT_AGE_TICKS: u64 = 5;

use shm_types::counters::estimator as counter;

#[derive(Parser, Debug)]
#[command(about = "stairdog state estimator process (odometry with relative height)")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("estimator", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    let config = args
        .shell
        .required_config("services/estimator/config/estimator.toml")?;
    let params =
        EstimatorParams::load(&config).with_context(|| format!("loading {}", config.display()))?;
    let mut core = Estimator::new(params, robot).context("setting up the estimator")?;
    let mut shell = Shell::start(
        ServiceId::Estimator,
        &args.shell,
        Duration::from_micros(500),
    )?;
    let mut sensor = shell.subscriber(&topics::SENSOR_FRAME)?;
    let mut contact = shell.subscriber(&topics::CONTACT_STATE)?;
    let mut terrain = shell.subscriber(&topics::TERRAIN)?;
    let mut gait = shell.subscriber(&topics::GAIT_STATE)?;
    let mut body_pub = shell.publisher(&topics::BODY_STATE)?;
    let trigger = shell.trigger(&topics::CONTACT_STATE)?;
    shell.run(&trigger, Duration::from_millis(50), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let Some(c) = contact.take(stats) else {
            return Ok(Flow::Continue);
        };
        let tick = c.header.tick;
        // The sensor frame of the same tick is required: without it there is nothing to estimate from.
        let Some(s) = sensor.fresh(tick, 0, stats) else {
            return Ok(Flow::Continue);
        };
        let t = terrain.fresh(tick, 0, stats);
        let g = gait.fresh(tick, MAX_GAIT_AGE_TICKS, stats);
        let input = to_input(&s, &c, t.as_ref(), g.as_ref());
        let out = core.step(&input);
        stats.counters[counter::INVALID_IMU_TICKS] = u64::from(out.invalid_imu_ticks);
        stats.counters[counter::REJECTED_UPDATES] = u64::from(out.rejected_updates);
        stats.counters[counter::STANCE_LEGS] = u64::from(out.status.stance_legs);
        let mut msg = to_message(out, &s.header);
        // The chain's compute comes through the trigger (ContactState), not the sensor frame.
        msg.header.compute_ns = stats.chain_compute_ns(c.header.compute_ns);
        if msg.validity == Validity::Invalid.as_u8() {
            stats.counters[counter::INVALID_OUTPUT_TICKS] += 1;
        }
        body_pub.publish(msg)?;
        Ok(Flow::Continue)
    })?;
    Ok(())
}

fn to_input(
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

fn to_message(o: &EstimatorOutput, from: &Header) -> BodyStateV1 {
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
