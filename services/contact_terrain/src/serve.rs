//! contact_terrain's wiring: its topics and the trigger loop around [`ContactTerrain::step`],
//! generic over the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the
//! single-process pipeline (`stairdog profile --single-process`, over `Local`) run the same code.

use crate::{ContactInput, ContactOutput, ContactTerrain, GaitFamily, LegSchedule};
use sd_runtime::{Flavour, Flow, Shell, ShellError, Wake};
use shm_types::counters::contact as counter;
use shm_types::*;
use std::time::Duration;

/// BodyState/GaitState may lag the sensor by one tick (k-1) by design; allow a few more.
const MAX_FEEDBACK_AGE_TICKS: u64 = 5;

/// The step budget the heartbeats judge against.
pub const BUDGET: Duration = Duration::from_micros(500);

/// Runs contact_terrain until shutdown: SensorFrame(k) triggers; BodyState(k-1) and
/// GaitState(k-1) are read; TerrainEstimate(k), then ContactState(k) are published.
pub fn serve<S: Flavour>(
    shell: &mut Shell<S>,
    core: &mut ContactTerrain,
) -> Result<(), ShellError> {
    let mut sensor = shell.subscriber(&topics::SENSOR_FRAME)?;
    let mut body = shell.subscriber(&topics::BODY_STATE)?;
    let mut gait = shell.subscriber(&topics::GAIT_STATE)?;
    let mut contact_pub = shell.publisher(&topics::CONTACT_STATE)?;
    let mut terrain_pub = shell.publisher(&topics::TERRAIN)?;
    let trigger = shell.trigger(&topics::SENSOR_FRAME)?;
    let mut input = ContactInput {
        q_rad: [0.0; NUM_JOINTS],
        dq_rad_s: [0.0; NUM_JOINTS],
        tau_nm: [0.0; NUM_JOINTS],
        joint_valid: [false; NUM_JOINTS],
        schedule: [LegSchedule::Stance { phase: 0.5 }; NUM_LEGS],
        gait_family: GaitFamily::Ordinary,
        body_position_world_m: [0.0; 3],
        body_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        body_valid: false,
        desired_yaw_rad: 0.0,
    };
    // Each leg's early / late flags of the previous tick, for counting events.
    let mut prev_flags = [(false, false); NUM_LEGS];
    shell.run(&trigger, Duration::from_millis(50), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let Some(s) = sensor.take(stats) else {
            return Ok(Flow::Continue);
        };
        let tick = s.header.tick;
        stats.slow_step(tick);
        input.q_rad = s.q_rad;
        input.dq_rad_s = s.dq_rad_s;
        input.tau_nm = s.tau_nm;
        for j in 0..NUM_JOINTS {
            input.joint_valid[j] = s.joint_valid[j] == 1;
        }
        match body.fresh(tick, MAX_FEEDBACK_AGE_TICKS, stats) {
            Some(b) if b.validity != Validity::Invalid.as_u8() => {
                input.body_position_world_m = b.p_world_m;
                input.body_quat_wxyz = b.quat_wxyz;
                input.body_valid = true;
            }
            _ => input.body_valid = false,
        }
        match gait.fresh(tick, MAX_FEEDBACK_AGE_TICKS, stats) {
            Some(g) => {
                for leg in 0..NUM_LEGS {
                    input.schedule[leg] = if g.scheduled_stance[leg] == 1 {
                        LegSchedule::Stance {
                            phase: g.phase[leg],
                        }
                    } else {
                        LegSchedule::Swing {
                            phase: g.phase[leg],
                        }
                    };
                }
                input.gait_family = match shm_types::GaitFamily::try_from(g.family) {
                    Ok(shm_types::GaitFamily::Up) => GaitFamily::StairsUp,
                    Ok(shm_types::GaitFamily::Down) => GaitFamily::StairsDown,
                    _ => GaitFamily::Ordinary,
                };
                input.desired_yaw_rad = g.desired_yaw_rad;
            }
            // No schedule (planner not up yet): every foot is assumed in permanent stance.
            None => input.schedule = [LegSchedule::Stance { phase: 0.5 }; NUM_LEGS],
        }
        let out = core.step(&input);
        stats.counters[counter::CONTACTS] = out.legs.iter().filter(|l| l.in_contact).count() as u64;
        // Events, not ticks: a latched early touchdown stays set for the rest of its swing and
        // a late foot stays late until its load confirms it.
        for (leg, l) in out.legs.iter().enumerate() {
            let (was_early, was_late) = prev_flags[leg];
            stats.counters[counter::EARLY_TOUCHDOWNS] += u64::from(l.early_touchdown && !was_early);
            stats.counters[counter::LATE_TOUCHDOWNS] += u64::from(l.late && !was_late);
            prev_flags[leg] = (l.early_touchdown, l.late);
        }
        stats.counters[counter::PLANE_FRESH_FEET] = u64::from(out.plane.fresh_feet);
        let (contact_msg, terrain_msg) = to_messages(out, &s.header);
        let (mut contact_msg, mut terrain_msg) = (contact_msg, terrain_msg);
        terrain_msg.header.compute_ns = stats.chain_compute_ns(s.header.compute_ns);
        // Terrain first: the estimator is triggered by ContactState and reads Terrain of the same tick.
        terrain_pub.publish(terrain_msg)?;
        contact_msg.header.compute_ns = stats.chain_compute_ns(s.header.compute_ns);
        contact_pub.publish(contact_msg)?;
        Ok(Flow::Continue)
    })
}

fn to_messages(out: &ContactOutput, from: &Header) -> (ContactStateV1, TerrainEstimateV1) {
    let header = Header {
        tick: from.tick,
        t_sensor_ns: from.t_sensor_ns,
        ..Header::default()
    };
    let mut c = ContactStateV1::zeroed();
    c.header = header;
    let mut any_valid = false;
    for (leg, l) in out.legs.iter().enumerate() {
        let finite = l.force_body_n.iter().all(|v| v.is_finite());
        c.force_body_n[leg] = if finite { l.force_body_n } else { [0.0; 3] };
        c.contact_probability[leg] = if l.touchdown_score.is_finite() {
            l.touchdown_score.clamp(0.0, 1.0)
        } else {
            0.0
        };
        c.contact[leg] = u8::from(l.in_contact);
        c.early_touchdown[leg] = u8::from(l.early_touchdown);
        c.late[leg] = u8::from(l.late);
        c.force_valid[leg] = u8::from(l.force_valid && finite);
        any_valid |= l.force_valid;
    }
    c.validity = if any_valid {
        Validity::Valid
    } else {
        Validity::Degraded
    }
    .as_u8();
    let p = &out.plane;
    let mut t = TerrainEstimateV1::zeroed();
    t.header = header;
    let finite = [
        p.a_m,
        p.b,
        p.c,
        p.desired_roll_rad,
        p.desired_pitch_rad,
        p.slope_rad,
    ]
    .iter()
    .chain(p.normal_world.iter())
    .all(|v| v.is_finite());
    if finite {
        t.plane_abc = [p.a_m, p.b, p.c];
        t.normal_world = p.normal_world;
        t.desired_roll_rad = p.desired_roll_rad;
        t.desired_pitch_rad = p.desired_pitch_rad;
        t.slope_rad = p.slope_rad;
        t.confidence_feet = p.fresh_feet.min(NUM_LEGS as u8);
    } else {
        t.normal_world = [0.0, 0.0, 1.0];
    }
    t.validity = if p.valid && finite {
        Validity::Valid
    } else {
        Validity::Invalid
    }
    .as_u8();
    (c, t)
}
