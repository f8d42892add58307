//! gait_planner's wiring: its topics and the trigger loop around [`GaitPlanner::step`], generic
//! over the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the single-process
//! pipeline (`stairdog profile --single-process`, over `Local`) run the same code.
//!
//! MPC timing: the solution of the request made at tick k is applied from tick k + 1 on. In
//! lockstep the loop waits for it at tick k + 1 (bounded by a wall-clock timeout that counts as
//! a miss), so runs are deterministic; in realtime the newest valid solution is used.

use crate::params::CommandLimits;
use crate::{
    BodyStateInput, CommandStatus, ContactInput, ControlMode, GaitPlanner, JointStateInput,
    MpcSolutionInput, MpcSolveStatus, OperatorCommand, PlannerInput, PlannerOutput, TerrainInput,
};
use sd_runtime::clock::now_ns;
use sd_runtime::{ClockMode, Flavour, Flow, LatestSubscriber, Received, Shell, ShellError, Wake};
use shm_types::counters::planner as counter;
use shm_types::*;
use std::time::{Duration, Instant};

/// The step budget the heartbeats judge against.
pub const BUDGET: Duration = Duration::from_micros(1500);

/// Runs the planner until shutdown: BodyState(k) triggers; SensorFrame(k), ContactState(k),
/// TerrainEstimate(k), the operator command and MPC solutions are read; GaitState(k), an
/// MpcRequest every M ticks and JointCommand(k) are published. An operator command outside
/// `limits` is refused and counted.
pub fn serve<S: Flavour>(
    shell: &mut Shell<S>,
    planner: &mut GaitPlanner,
    limits: &CommandLimits,
    clock: ClockMode,
) -> Result<(), ShellError> {
    let mut sensor = shell.subscriber(&topics::SENSOR_FRAME)?;
    let mut contact = shell.subscriber(&topics::CONTACT_STATE)?;
    let mut terrain = shell.subscriber(&topics::TERRAIN)?;
    let mut body = shell.subscriber(&topics::BODY_STATE)?;
    let mut operator = shell.subscriber(&topics::OPERATOR_COMMAND)?;
    let mut solutions = shell.subscriber(&topics::MPC_SOLUTION)?;
    let mpc_doorbell = shell.trigger(&topics::MPC_SOLUTION)?;
    let mut commands = shell.publisher(&topics::JOINT_COMMAND)?;
    let mut gait_pub = shell.publisher(&topics::GAIT_STATE)?;
    let mut requests = shell.publisher(&topics::MPC_REQUEST)?;
    let trigger = shell.trigger(&topics::BODY_STATE)?;
    let lockstep = clock == ClockMode::Lockstep;

    let mut input = PlannerInput::default();
    let mut pending_request: Option<u64> = None;
    let mut applied = MpcSolutionInput::default();
    shell.run(&trigger, Duration::from_millis(50), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let Some(b) = body.take(stats) else {
            return Ok(Flow::Continue);
        };
        let tick = b.header.tick;
        stats.slow_step(tick);
        input.tick = tick;
        input.body = body_input(&b);
        // Inputs of the same tick only: anything older is stale and treated as missing.
        input.joints = sensor
            .fresh(tick, 0, stats)
            .map(|s| joint_input(&s))
            .unwrap_or_default();
        input.contact = contact
            .fresh(tick, 0, stats)
            .map(|c| contact_input(&c))
            .unwrap_or_default();
        input.terrain = terrain
            .fresh(tick, 0, stats)
            .map(|t| terrain_input(&t))
            .unwrap_or_default();
        // Each new operator message once: an invalid one (e.g. a NaN, refused by its
        // validator) or one out of the robot's range is refused and counted; the previous
        // command stays.
        match operator.receive() {
            Received::New(op) => {
                let c = operator_input(&op);
                if limits.violation(&c).is_none() {
                    input.command = c;
                } else {
                    stats.counters[counter::REJECTED_OPERATOR_COMMANDS] += 1;
                }
            }
            Received::Rejected(_) => {
                stats.rejected_inputs += 1;
                stats.counters[counter::REJECTED_OPERATOR_COMMANDS] += 1;
            }
            Received::Nothing => {}
        }
        // MPC: apply the answer to the pending request once it is there (lockstep: wait for it).
        if let Some(req_tick) = pending_request {
            let wait_start = now_ns();
            let deadline = Instant::now() + Duration::from_millis(if lockstep { 1000 } else { 0 });
            loop {
                if let Some(sol) = newest_solution(&mut solutions, stats) {
                    applied = sol;
                }
                if applied.request_tick >= req_tick || Instant::now() >= deadline {
                    break;
                }
                let _ = mpc_doorbell.timed_wait(|_| {}, Duration::from_millis(2));
            }
            // Waiting for the MPC process is not this stage's compute.
            stats.step_wait_ns += now_ns().saturating_sub(wait_start);
            if applied.request_tick >= req_tick {
                pending_request = None;
            } else if lockstep {
                stats.counters[counter::MPC_LOCKSTEP_MISSES] += 1;
                pending_request = None;
            }
        } else if let Some(sol) = newest_solution(&mut solutions, stats) {
            applied = sol;
        }
        input.mpc = applied;

        let out = planner.step(&input);
        let (mut cmd, mut gait, mut req) = to_messages(out, &b.header);
        let compute_ns = stats.chain_compute_ns(b.header.compute_ns);
        gait.header.compute_ns = compute_ns;
        if let Some(r) = &mut req {
            r.header.compute_ns = compute_ns;
        }
        if let Some(c) = &mut cmd {
            c.header.compute_ns = compute_ns;
        }
        let c = &out.counters;
        stats.counters[counter::MPC_FALLBACK_TICKS] = c.mpc_fallback_ticks;
        stats.counters[counter::INVALID_INPUT_TICKS] = c.invalid_input_ticks;
        stats.counters[counter::MPC_REQUESTS] = c.mpc_requests;
        stats.counters[counter::MPC_ACCEPTED] = c.mpc_solutions_accepted;
        stats.counters[counter::IK_FAILURES] = c.ik_failures;
        stats.counters[counter::EARLY_TOUCHDOWNS] = c.early_touchdowns;
        stats.counters[counter::TORQUE_CLAMPS] = c.torque_clamps;
        stats.counters[counter::BLOCKED_SWINGS] = c.blocked_swings;
        stats.counters[counter::LATE_REACHES] = c.late_reaches;
        stats.counters[counter::STAIR_SET_CHANGES] = c.stair_set_changes;
        stats.counters[counter::EDGES_KNOWN] = c.edges_known;
        stats.counters[counter::TOUCHDOWN_WAITS] = c.touchdown_waits;
        stats.counters[counter::LOST_GROUND] = c.lost_ground;
        stats.counters[counter::DRIVER_DAMPED_RESTARTS] = c.driver_damped_restarts;
        stats.counters[counter::STAIR_FAMILY] = u64::from(out.gait.family as u8);
        // GaitState before JointCommand: contact_terrain reads GaitState(k) at tick k+1, and the
        // driver's SensorFrame(k+1) is only produced after JointCommand(k).
        let r = gait_pub.publish(gait).and_then(|()| match req {
            Some(r) => {
                pending_request = Some(r.header.tick);
                requests.publish(r)
            }
            None => Ok(()),
        });
        let r = r.and_then(|()| match cmd {
            Some(c) => commands.publish(c),
            None => Ok(()),
        });
        r?;
        Ok(Flow::Continue)
    })
}

fn newest_solution<S: Flavour>(
    sub: &mut LatestSubscriber<MpcSolutionV1, S>,
    stats: &mut sd_runtime::LoopStats,
) -> Option<MpcSolutionInput> {
    let s = sub.take(stats)?;
    let ok = matches!(
        MpcStatusCode::try_from(s.status),
        Ok(MpcStatusCode::Solved | MpcStatusCode::AlmostSolved)
    );
    Some(MpcSolutionInput {
        valid: true,
        status: if ok {
            MpcSolveStatus::Ok
        } else {
            MpcSolveStatus::Failed
        },
        request_tick: s.header.tick,
        num_steps: MPC_FORCE_STEPS,
        forces_world_n: s.forces_world_n,
    })
}

fn joint_input(s: &SensorFrameV1) -> JointStateInput {
    JointStateInput {
        valid: s.joint_valid.iter().all(|&v| v == 1),
        q_rad: s.q_rad,
        dq_rad_s: s.dq_rad_s,
        driver_damping: matches!(
            DriverStatus::try_from(s.driver_status),
            Ok(DriverStatus::Damping | DriverStatus::Passive)
        ),
    }
}

fn body_input(b: &BodyStateV1) -> BodyStateInput {
    let [w, x, y, z] = b.quat_wxyz;
    let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
        .to_rotation_matrix();
    let m = rot.matrix();
    BodyStateInput {
        valid: b.validity != Validity::Invalid.as_u8(),
        position_world_m: b.p_world_m,
        velocity_world_m_s: b.v_world_m_s,
        rpy_rad: b.rpy_rad,
        rotation_body_to_world: [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ],
        omega_body_rad_s: b.omega_body_rad_s,
        relative_height_m: b.rel_height_m,
    }
}

fn contact_input(c: &ContactStateV1) -> ContactInput {
    let mut out = ContactInput {
        valid: c.validity != Validity::Invalid.as_u8(),
        ..Default::default()
    };
    for (leg, l) in out.legs.iter_mut().enumerate() {
        l.contact = c.contact[leg] == 1;
        l.early_touchdown = c.early_touchdown[leg] == 1;
        l.probability = c.contact_probability[leg];
        l.force_body_n = c.force_body_n[leg];
        l.force_valid = c.force_valid[leg] == 1;
    }
    out
}

fn terrain_input(t: &TerrainEstimateV1) -> TerrainInput {
    TerrainInput {
        valid: t.validity != Validity::Invalid.as_u8(),
        plane_abc: t.plane_abc,
        desired_roll_rad: t.desired_roll_rad,
        desired_pitch_rad: t.desired_pitch_rad,
    }
}

/// The planner's reading of a wire operator command (an unknown mode is passive, an unknown
/// gait the trot); the orchestrator checks commands against the limits through it too.
pub fn operator_input(o: &OperatorCommandV1) -> OperatorCommand {
    use crate::OperatorMode as M;
    let mode = match shm_types::OperatorMode::try_from(o.mode) {
        Ok(shm_types::OperatorMode::Stand) => M::Stand,
        Ok(shm_types::OperatorMode::Walk) => M::Walk,
        Ok(shm_types::OperatorMode::StairsUp) => M::StairsUp,
        Ok(shm_types::OperatorMode::StairsDown) => M::StairsDown,
        Ok(shm_types::OperatorMode::Stairs) => M::Stairs,
        _ => M::Passive,
    };
    OperatorCommand {
        mode,
        vx_body_m_s: o.vx_m_s,
        vy_body_m_s: o.vy_m_s,
        yaw_rate_rad_s: o.wz_rad_s,
        body_height_m: o.body_height_m,
        step_height_m: o.step_height_m,
        walk_gait: match shm_types::GaitId::try_from(o.walk_gait) {
            Ok(shm_types::GaitId::SlowTrot) => crate::GaitId::SlowTrot,
            _ => crate::GaitId::Trot,
        },
    }
}

fn shm_gait(out: &PlannerOutput) -> shm_types::GaitId {
    use shm_types::GaitId as G;
    match out.command.mode {
        ControlMode::Passive | ControlMode::Degraded => G::Passive,
        ControlMode::StandingUp => G::StandUp,
        ControlMode::JointHold => G::Stand,
        ControlMode::ForceControl => match out.gait.gait {
            crate::GaitId::Stand => G::Stand,
            crate::GaitId::Trot => G::Trot,
            crate::GaitId::SlowTrot => G::SlowTrot,
            crate::GaitId::StairsUp => G::StairsUp,
            crate::GaitId::StairsDown => G::StairsDown,
        },
    }
}

fn to_messages(
    out: &PlannerOutput,
    from: &Header,
) -> (Option<JointCommandV1>, GaitStateV1, Option<MpcRequestV1>) {
    let header = Header {
        tick: from.tick,
        t_sensor_ns: from.t_sensor_ns,
        ..Header::default()
    };
    let gait_id = shm_gait(out);
    let mut g = GaitStateV1::zeroed();
    g.header = header;
    g.gait = gait_id.as_u8();
    g.family = out.gait.family as u8;
    g.mode = out.command.mode as u8;
    g.mode = match out.command.mode {
        ControlMode::Passive | ControlMode::Degraded => shm_types::OperatorMode::Passive,
        ControlMode::StandingUp | ControlMode::JointHold => shm_types::OperatorMode::Stand,
        ControlMode::ForceControl => shm_types::OperatorMode::Walk,
    }
    .as_u8();
    g.touchdown_gate = out.gait.contact_gate_phase.clamp(0.0, 1.0);
    g.desired_yaw_rad = out.gait.desired_yaw_rad;
    for (leg, l) in out.gait.legs.iter().enumerate() {
        // Outside force control every foot is (scheduled) on the ground.
        let stance = !out.gait.active || l.scheduled_stance;
        g.scheduled_stance[leg] = u8::from(stance);
        // Permanent stance (no schedule running) is reported as mid-stance (phase 0.5).
        g.phase[leg] = if !out.gait.active {
            0.5
        } else if stance {
            l.phase.clamp(0.0, 1.0)
        } else {
            l.swing_phase.clamp(0.0, 1.0)
        };
        g.foothold_world_m[leg] = l.foothold_world_m;
    }
    let all_finite = out.command.joints.iter().all(|j| {
        j.q_des_rad.is_finite()
            && j.dq_des_rad_s.is_finite()
            && j.kp_nm_rad.is_finite()
            && j.kd_nm_s_rad.is_finite()
            && j.tau_ff_nm.is_finite()
    });
    // Never publish a command built from garbage: the driver then holds and damps on its own.
    let cmd = all_finite.then(|| {
        let mut c = JointCommandV1::zeroed();
        c.header = header;
        c.gait = gait_id.as_u8();
        c.validity = match out.command.status {
            CommandStatus::Valid => Validity::Valid,
            CommandStatus::Degraded => Validity::Degraded,
        }
        .as_u8();
        for (j, t) in out.command.joints.iter().enumerate() {
            c.q_des_rad[j] = t.q_des_rad;
            c.dq_des_rad_s[j] = t.dq_des_rad_s;
            c.kp_nm_rad[j] = t.kp_nm_rad.max(0.0);
            c.kd_nm_s_rad[j] = t.kd_nm_s_rad.max(0.0);
            c.tau_ff_nm[j] = t.tau_ff_nm;
        }
        c
    });
    let req = out.mpc_request().map(|r| {
        let mut m = MpcRequestV1::zeroed();
        m.header = Header {
            tick: r.tick,
            ..header
        };
        m.dt_s = r.dt_s;
        m.mu = r.mu;
        m.x0 = r.x0;
        m.x_ref = r.x_ref;
        m.r_foot_world_m = r.foot_rel_com_world_m;
        m.horizon = r.horizon as u32;
        m.contact = r.contact_schedule;
        m
    });
    (cmd, g, req)
}
