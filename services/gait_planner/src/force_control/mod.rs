//! Force control: gait clock and transitions, early-touchdown hold, footholds and swing
//! trajectories, stance forces (newest MPC solution or the static fallback), leg control and the
//! MPC request. Frames: `_world` = world, `_body` = trunk axes, `_hip` = trunk axes at the hip.

use nalgebra::{Matrix3, Vector3};
use robot::{
    FORCE_MAP_MIN_ABS_DET_M3, Leg, NUM_LEGS, inverse_kinematics, joint_torque_from_foot_force,
};

use crate::foothold::{FootholdInput, compute_foothold};
use crate::forces::{ForceLimits, WrenchWorld, distribute_forces};
use crate::gait::{GaitFamily, GaitId, GaitTable, LegPhase};
use crate::io::{
    JointTarget, MAX_HORIZON, MPC_SOLUTION_STEPS, MPC_STATE_DIM, MpcSolutionInput, MpcSolveStatus,
    OperatorMode, PlannerCounters, PlannerInput, PlannerOutput,
};
use crate::kinematics::{BodyKinematics, Command, LegKinematics, wrap_angle, yaw_rotation};
use crate::leg_model::{LegMassModel, friction_compensation_nm, jacobian_rate_times_dq};
use crate::params::PlannerParams;
use crate::stairs::lane::LaneSteer;
use crate::stairs::{ReachNow, StairsState, heading};
use crate::swing::SwingTrajectory;
use mpc::mpc_lever_arms;
use servo::{servo_foot, swing_gains};

mod mpc;
mod servo;

/// Slack on the solver's own bounds (0 <= f_z <= f_max) before a solution is called absurd:
/// interior-point answers sit a hair outside their constraints.
const MPC_FORCE_BOUND_SLACK_N: f64 = 1.0;

/// Fixed data the controller reads (built once in `GaitPlanner::new`).
pub(crate) struct Ctx<'a> {
    pub params: &'a PlannerParams,
    pub robot: &'a robot::RobotParams,
    pub hips_body_m: &'a [Vector3<f64>; NUM_LEGS],
    pub nominal_foot_body_m: &'a [Vector3<f64>; NUM_LEGS],
    /// Lumped CoM in the body frame.
    pub com_body_m: Vector3<f64>,
    /// Leg link masses (gravity hold torques).
    pub leg_models: &'a [LegMassModel; NUM_LEGS],
}

#[derive(Debug, Clone, Copy)]
struct LegRuntime {
    was_stance: bool,
    liftoff_world_m: Vector3<f64>,
    latched: bool,
    latch_world_m: Vector3<f64>,
    foothold_world_m: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct StoredSolution {
    request_tick: u64,
    num_steps: usize,
    forces_world_n: [[Vector3<f64>; NUM_LEGS]; MPC_SOLUTION_STEPS],
}

/// State of one force-control session (from the hand-over after stand-up to passive).
#[derive(Debug, Clone)]
pub(crate) struct ForceController {
    start_tick: u64,
    gait: GaitId,
    gait_start_tick: u64,
    legs: [LegRuntime; NUM_LEGS],
    desired_yaw_rad: f64,
    solution: Option<StoredSolution>,
    last_seen_solution: Option<(u64, MpcSolveStatus)>,
    /// Footfalls, the up/down/flat decision, reflexes and reaches (stair modes only).
    stairs: StairsState,
}

fn table(params: &PlannerParams, gait: GaitId) -> &GaitTable {
    match gait {
        GaitId::Stand => &params.gaits.stand,
        GaitId::Trot => &params.gaits.trot,
        GaitId::SlowTrot => &params.gaits.slow_trot,
        GaitId::StairsUp => &params.gaits.stairs_up,
        GaitId::StairsDown => &params.gaits.stairs_down,
    }
}

fn diag(v: &[f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::from(*v))
}

fn scaled(v: &[f64; 3], s: f64) -> [f64; 3] {
    v.map(|x| x * s)
}

/// J^-1 v, or zero near a singularity (a joint velocity target is only a feed-forward).
fn joint_velocity_for(j: &Matrix3<f64>, v_m_s: &Vector3<f64>) -> Vector3<f64> {
    if j.determinant().abs() < FORCE_MAP_MIN_ABS_DET_M3 {
        return Vector3::zeros();
    }
    j.try_inverse()
        .map_or_else(Vector3::zeros, |inv| inv * v_m_s)
}

/// One leg's joint targets before torque clamping.
struct LegTargets {
    q_des_rad: Vector3<f64>,
    dq_des_rad_s: Vector3<f64>,
    kp_nm_rad: [f64; 3],
    kd_nm_s_rad: [f64; 3],
    tau_nm: Vector3<f64>,
}

impl LegTargets {
    fn write(&self, leg: Leg, joints: &mut [JointTarget]) {
        for k in 0..3 {
            joints[3 * leg.index() + k] = JointTarget {
                q_des_rad: self.q_des_rad[k],
                dq_des_rad_s: self.dq_des_rad_s[k],
                kp_nm_rad: self.kp_nm_rad[k],
                kd_nm_s_rad: self.kd_nm_s_rad[k],
                tau_ff_nm: self.tau_nm[k],
            };
        }
    }
}

/// Gains of a Cartesian foot-position servo.
struct ServoGains {
    kp_cartesian_n_m: [f64; 3],
    kd_cartesian_n_s_m: [f64; 3],
    joint_kp_nm_rad: [f64; 3],
    joint_kd_nm_s_rad: [f64; 3],
}

impl ForceController {
    /// Start a session at `tick` in the stand gait; all feet assumed on the ground.
    pub fn start(tick: u64, body: &BodyKinematics, legs: &[LegKinematics; NUM_LEGS]) -> Self {
        let rt = |leg: Leg| {
            let p = body.point_to_world(&legs[leg.index()].p_body_m);
            LegRuntime {
                was_stance: true,
                liftoff_world_m: p,
                latched: false,
                latch_world_m: p,
                foothold_world_m: p,
            }
        };
        Self {
            start_tick: tick,
            gait: GaitId::Stand,
            gait_start_tick: tick,
            legs: Leg::ALL.map(rt),
            desired_yaw_rad: body.rpy_rad.z,
            solution: None,
            last_seen_solution: None,
            stairs: StairsState::new(),
        }
    }

    /// Placeholder before the first session (never stepped: `start` replaces it).
    pub fn idle() -> Self {
        let rt = LegRuntime {
            was_stance: true,
            liftoff_world_m: Vector3::zeros(),
            latched: false,
            latch_world_m: Vector3::zeros(),
            foothold_world_m: Vector3::zeros(),
        };
        Self {
            start_tick: 0,
            gait: GaitId::Stand,
            gait_start_tick: 0,
            legs: [rt; NUM_LEGS],
            desired_yaw_rad: 0.0,
            solution: None,
            last_seen_solution: None,
            stairs: StairsState::new(),
        }
    }

    /// Gait requested by the command (walk only once `allow_walk`); in the `stairs` mode the
    /// set the robot decided on from its footfalls.
    fn desired_gait(&self, cmd: &Command, allow_walk: bool) -> GaitId {
        if !allow_walk {
            return GaitId::Stand;
        }
        match cmd.mode {
            OperatorMode::Walk => cmd.walk_gait,
            OperatorMode::StairsUp => GaitId::StairsUp,
            OperatorMode::StairsDown => GaitId::StairsDown,
            OperatorMode::Stairs => match self.stairs.decision.family() {
                GaitFamily::Up => GaitId::StairsUp,
                GaitFamily::Down => GaitId::StairsDown,
                GaitFamily::Ordinary if self.stairs.decision.walks_landing() => GaitId::StairsDown,
                GaitFamily::Ordinary => cmd.walk_gait,
            },
            OperatorMode::Passive | OperatorMode::Stand => GaitId::Stand,
        }
    }

    /// Runs one tick; writes joint targets (unclamped, unblended), gait state and, on segment
    /// boundaries, the MPC request into `out`.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        ctx: &Ctx<'_>,
        input: &PlannerInput,
        cmd: &Command,
        body: &BodyKinematics,
        legs: &[LegKinematics; NUM_LEGS],
        allow_walk: bool,
        out: &mut PlannerOutput,
    ) {
        let p = ctx.params;
        let tick = input.tick;
        let seg_ticks = p.timing.mpc_period_ticks;
        let counters = &mut out.counters;

        // Gait switch, only on a segment boundary that is safe for the running gait.
        let stairs_mode = cmd.mode.is_stairs();
        let stair_changes_before = self.stairs.decision.changes;
        if stairs_mode {
            self.stairs.on_body(&p.stairs, &body.p_world_m);
        }
        let desired = self.desired_gait(cmd, allow_walk);
        let ticks_in_gait = tick.saturating_sub(self.gait_start_tick);
        if desired != self.gait && ticks_in_gait.is_multiple_of(u64::from(seg_ticks)) {
            let t = table(p, self.gait);
            let seg = ((ticks_in_gait % t.cycle_ticks(seg_ticks)) / u64::from(seg_ticks)) as u32;
            if t.is_safe_boundary(seg) {
                self.gait = desired;
                self.gait_start_tick = tick;
                counters.gait_transitions += 1;
            }
        }
        let gait_table = table(p, self.gait);
        let cycle = gait_table.cycle_ticks(seg_ticks);
        let ticks_in_gait = tick.saturating_sub(self.gait_start_tick);
        let mut in_cycle = ticks_in_gait % cycle;
        // On a flight, no lift-off while a foot the trunk counts on is still reaching for its
        // tread: the segment being left runs again (stairs/wait.rs).
        if stairs_mode
            && gait_table.family != GaitFamily::Ordinary
            && ticks_in_gait >= u64::from(seg_ticks)
            && in_cycle.is_multiple_of(u64::from(seg_ticks))
        {
            let next = (in_cycle / u64::from(seg_ticks)) as u32;
            let pending = Leg::ALL.map(|l| self.stairs.reach_pending(l));
            let max =
                p.stairs.wait.max_segments[usize::from(gait_table.family == GaitFamily::Down)];
            if self.stairs.wait.repeat(gait_table, next, pending, max) {
                self.gait_start_tick += u64::from(seg_ticks);
                in_cycle = (in_cycle + cycle - u64::from(seg_ticks)) % cycle;
            }
        }
        let phases: [LegPhase; NUM_LEGS] =
            std::array::from_fn(|l| gait_table.leg_phase(l, in_cycle, seg_ticks, p.timing.tick_s));

        // On a flight (the up or down set in the stairs mode) the flight's plane, as the
        // footfalls measure it, sets the trunk's attitude (below) and its heading: the trunk
        // turns toward the flight's fall line (stairs/heading.rs); and the trunk goes slower
        // than commanded by the set's `speed_scale` (down, a trunk at the operator's 0.3 m/s ran
        // away to 0.6-0.9 m/s within a few steps).
        let yaw = body.rpy_rad.z;
        let on_flight = stairs_mode && gait_table.family != GaitFamily::Ordinary;
        // Index of the flight's set in the [up, down] parameter pairs.
        let set = usize::from(gait_table.family == GaitFamily::Down);
        let heading_xy = [yaw.cos(), yaw.sin()];
        // One fit per tick, judged against the attitude's and the heading's span.
        let plane = on_flight
            .then(|| {
                self.stairs
                    .memory
                    .flight_plane(heading_xy, p.stairs.slope_footfalls)
            })
            .flatten();
        let slopes = |min_span_m: f64| {
            plane
                .filter(|f| f.span_m >= min_span_m)
                .map(|f| (f.along, f.across))
        };
        let flight_slopes = slopes(p.stairs.slope_min_span_m);
        let hp = &p.stairs.heading;
        let align_rad_s = if on_flight {
            slopes(hp.min_span_m).map_or(0.0, |(along, across)| {
                heading::align_yaw_rate_rad_s(hp, along, across)
            })
        } else {
            0.0
        };
        // In the stairs mode the trunk keeps to its lane (stairs/lane.rs) while it walks.
        let lane = if stairs_mode && self.gait != GaitId::Stand {
            let steering = cmd.v_yaw_frame_m_s.y != 0.0 || cmd.yaw_rate_rad_s != 0.0;
            self.stairs.lane.steer(
                &p.stairs.lane,
                [body.p_world_m.x, body.p_world_m.y],
                yaw,
                self.desired_yaw_rad,
                steering,
                align_rad_s * p.timing.tick_s,
            )
        } else {
            self.stairs.lane.reset();
            LaneSteer::default()
        };
        let stairs_cmd;
        let cmd = if stairs_mode {
            let scale = if on_flight {
                p.stairs.speed_scale[set]
            } else {
                1.0
            };
            let [vx, vy] = lane.v_yaw_frame_m_s;
            stairs_cmd = Command {
                v_yaw_frame_m_s: cmd.v_yaw_frame_m_s * scale + Vector3::new(vx, vy, 0.0),
                yaw_rate_rad_s: cmd.yaw_rate_rad_s + align_rad_s + lane.yaw_rate_rad_s,
                ..*cmd
            };
            &stairs_cmd
        } else {
            cmd
        };

        // Desired yaw: integrated command, kept within reach of the measured yaw.
        let yaw_err = wrap_angle(self.desired_yaw_rad + cmd.yaw_rate_rad_s * p.timing.tick_s - yaw)
            .clamp(-p.fallback.max_yaw_error_rad, p.fallback.max_yaw_error_rad);
        self.desired_yaw_rad = wrap_angle(yaw + yaw_err);

        // Support plane and attitude reference; flat under the body when terrain is missing.
        let terrain = &input.terrain;
        let terrain_ok = terrain.valid
            && terrain.plane_abc.iter().all(|v| v.is_finite())
            && terrain.desired_roll_rad.is_finite()
            && terrain.desired_pitch_rad.is_finite();
        let (plane_abc, mut roll_des, mut pitch_des) = if terrain_ok {
            (
                terrain.plane_abc,
                terrain.desired_roll_rad,
                terrain.desired_pitch_rad,
            )
        } else {
            counters.terrain_invalid_ticks += 1;
            (
                [body.p_world_m.z - body.relative_height_m, 0.0, 0.0],
                0.0,
                0.0,
            )
        };

        // On a flight the trunk pitches with the flight as its footfalls measure it (the
        // support plane through the stance feet jumps with the treads they straddle), follows
        // the tilt only in part (fully, on 0.12 / 0.26 m stairs, it overshot past 0.6 rad), and
        // stands higher (head and belly clear the noses, the hips reach higher).
        let body_height_m = if on_flight {
            let k = p.stairs.attitude_scale[set];
            if let Some((along, across)) = flight_slopes {
                // ZYX angles of the plane z = s * along + l * across in the yaw frame.
                pitch_des = -along.atan();
                roll_des = (across / (1.0 + along * along + across * across).sqrt()).asin();
            }
            roll_des *= k;
            pitch_des *= k;
            p.stairs.body_height_m[set]
        } else {
            cmd.body_height_m
        };

        // Swing bookkeeping: lift-off points, early-touchdown latch, footholds.
        let v_cmd_world = yaw_rotation(yaw) * cmd.v_yaw_frame_m_s;
        let gate = p.swing.contact_gate_phase[gait_table.family.index()];
        let contact = &input.contact;
        let contact_ok = contact.valid && contact.legs.iter().all(|c| c.probability.is_finite());
        let mut support = [false; NUM_LEGS];
        let mut reach = [ReachNow::No; NUM_LEGS];
        let feet_world: [Vector3<f64>; NUM_LEGS] =
            std::array::from_fn(|i| body.point_to_world(&legs[i].p_body_m));
        let foot_radius_m = ctx.robot.geometry.foot_radius_m;
        for leg in Leg::ALL {
            let i = leg.index();
            let ph = phases[i];
            let p_world = feet_world[i];
            let rt = &mut self.legs[i];
            let in_contact = contact_ok && contact.legs[i].contact;
            let mut ground_lost = false;
            if ph.stance {
                if stairs_mode && !rt.was_stance {
                    // A stance begun in contact (latched or not) is a landing; without, the
                    // foot keeps reaching.
                    if in_contact {
                        self.stairs
                            .on_landing(&p.stairs, leg, p_world, heading_xy, foot_radius_m);
                    } else {
                        self.stairs.start_reach(&p.stairs, leg, p_world, tick);
                    }
                } else if stairs_mode {
                    let c = contact_ok.then_some(contact.legs[i].contact);
                    ground_lost = self.stairs.watch_ground(&p.stairs, leg, c, p_world, tick);
                }
                rt.latched = false;
                rt.foothold_world_m = p_world;
            } else {
                if rt.was_stance {
                    rt.liftoff_world_m = p_world;
                    rt.latched = false;
                    self.stairs.on_swing_start(leg);
                }
                if !rt.latched && contact_ok && contact.legs[i].early_touchdown && ph.phase >= gate
                {
                    rt.latched = true;
                    rt.latch_world_m = p_world;
                    counters.early_touchdowns += 1;
                }
                if !rt.latched {
                    let fh = compute_foothold(
                        &p.foothold,
                        &FootholdInput {
                            body_position_world_m: body.p_world_m,
                            body_velocity_world_m_s: body.v_world_m_s,
                            yaw_rad: yaw,
                            v_cmd_world_m_s: v_cmd_world,
                            yaw_rate_cmd_rad_s: cmd.yaw_rate_rad_s,
                            nominal_foot_body_m: ctx.nominal_foot_body_m[i],
                            swing_remaining_s: ph.remaining_s,
                            stance_s: ph.stance_s,
                            plane_abc,
                            foot_radius_m: ctx.robot.geometry.foot_radius_m,
                        },
                    );
                    rt.foothold_world_m = fh.foothold_world_m;
                }
            }
            rt.was_stance = ph.stance;
            reach[i] = if stairs_mode && ph.stance {
                self.stairs
                    .reach_now(&p.stairs, leg, tick, p.timing.tick_s, in_contact)
            } else {
                ReachNow::No
            };
            match reach[i] {
                ReachNow::Began(..) if ground_lost => counters.lost_ground += 1,
                ReachNow::Began(..) => counters.late_reaches += 1,
                ReachNow::Ended { landed: true } => {
                    self.stairs
                        .on_landing(&p.stairs, leg, p_world, heading_xy, foot_radius_m);
                }
                _ => {}
            }
            support[i] = (ph.stance && !reach[i].reaching()) || rt.latched;
        }

        // Stance forces: newest fresh MPC solution, else the static distribution.
        self.ingest_solution(ctx, &input.mpc, tick, counters);
        let rot = body.rot_body_to_world;
        let com_offset_world = rot * ctx.com_body_m;
        let com_world = body.p_world_m + com_offset_world;
        let foot_rel_com: [Vector3<f64>; NUM_LEGS] =
            std::array::from_fn(|i| feet_world[i] - com_world);
        let forces_world = match self.fresh_forces(ctx, tick) {
            Some(mut f) => {
                for i in 0..NUM_LEGS {
                    if !support[i] {
                        f[i] = Vector3::zeros();
                    }
                }
                f
            }
            None => {
                counters.mpc_fallback_ticks += 1;
                let fb = &p.fallback;
                let v = body.v_world_m_s;
                let height_err_m = body_height_m - body.relative_height_m;
                let att_err = Vector3::new(
                    roll_des - body.rpy_rad.x,
                    pitch_des - body.rpy_rad.y,
                    wrap_angle(self.desired_yaw_rad - yaw),
                );
                let correction = WrenchWorld {
                    force_n: Vector3::new(
                        fb.velocity_kd_n_s_m * (v_cmd_world.x - v.x),
                        fb.velocity_kd_n_s_m * (v_cmd_world.y - v.y),
                        fb.height_kp_n_m * height_err_m - fb.height_kd_n_s_m * v.z,
                    ),
                    torque_nm: diag(&fb.attitude_kp_nm_rad) * att_err
                        - diag(&fb.attitude_kd_nm_s_rad) * body.omega_world_rad_s,
                };
                distribute_forces(
                    ctx.robot.mpc.mass_kg,
                    p.mpc.gravity_m_s2,
                    &support,
                    &foot_rel_com,
                    &correction,
                    fb.wrench_damping,
                    &ForceLimits {
                        mu: p.mpc.friction_coefficient,
                        max_normal_force_n: p.mpc.max_normal_force_n,
                    },
                )
            }
        };

        // Leg control.
        let rot_t = rot.transpose();
        let v_cmd_body = rot_t * v_cmd_world;
        let omega_cmd_body = rot_t * Vector3::new(0.0, 0.0, cmd.yaw_rate_rad_s);
        let gravity_body = rot_t * Vector3::new(0.0, 0.0, -p.mpc.gravity_m_s2);
        for leg in Leg::ALL {
            let i = leg.index();
            let lk = &legs[i];
            let ph = phases[i];
            let rt = self.legs[i];
            let f_body = rot_t * forces_world[i];
            let tau_force = joint_torque_from_foot_force(&lk.jacobian, &f_body);
            let targets = if let Some((p_des, v_des)) = reach[i].target() {
                servo_foot(
                    ctx,
                    leg,
                    lk,
                    body,
                    &p_des,
                    &v_des,
                    &swing_gains(p),
                    Vector3::zeros(),
                    counters,
                )
            } else if ph.stance {
                let v_des_rel = -(v_cmd_body + omega_cmd_body.cross(&lk.p_body_m));
                let f_damp = diag(&p.stance.kd_cartesian_n_s_m) * (v_des_rel - lk.v_rel_body_m_s);
                let st = &p.stance;
                let tau_gravity = if st.leg_gravity_compensation {
                    ctx.leg_models[i].gravity_hold_torque_nm(&lk.q_rad, &gravity_body)
                } else {
                    Vector3::zeros()
                };
                let tau_friction = friction_compensation_nm(
                    &lk.dq_rad_s,
                    ctx.robot.actuator.dry_friction_nm,
                    st.friction_compensation_fraction,
                    st.friction_compensation_band_rad_s,
                );
                LegTargets {
                    q_des_rad: lk.q_rad,
                    dq_des_rad_s: joint_velocity_for(&lk.jacobian, &v_des_rel),
                    kp_nm_rad: [0.0; 3],
                    kd_nm_s_rad: st.joint_kd_nm_s_rad,
                    tau_nm: tau_force
                        + lk.jacobian.transpose() * f_damp
                        + tau_gravity
                        + tau_friction,
                }
            } else if rt.latched {
                let s = p.swing.early_touchdown_gain_scale;
                let gains = ServoGains {
                    kp_cartesian_n_m: scaled(&p.swing.kp_cartesian_n_m, s),
                    kd_cartesian_n_s_m: scaled(&p.swing.kd_cartesian_n_s_m, s),
                    joint_kp_nm_rad: scaled(&p.swing.joint_kp_nm_rad, s),
                    joint_kd_nm_s_rad: scaled(&p.swing.joint_kd_nm_s_rad, s),
                };
                servo_foot(
                    ctx,
                    leg,
                    lk,
                    body,
                    &rt.latch_world_m,
                    &Vector3::zeros(),
                    &gains,
                    tau_force,
                    counters,
                )
            } else {
                // The walk mode's swing; the stair modes fly it on their flat set.
                let ordinary = SwingTrajectory {
                    start_world_m: rt.liftoff_world_m,
                    landing_world_m: rt.foothold_world_m,
                    height_m: cmd.step_height_m,
                    depth_m: p.swing.depth_m,
                    descent_fraction: p.swing.descent_fraction,
                    duration_s: ph.swing_s,
                };
                let sample = if stairs_mode {
                    self.stair_swing_sample(
                        ctx,
                        leg,
                        &ph,
                        gait_table.family,
                        &ordinary,
                        &feet_world[i],
                        body,
                        lk,
                        input,
                        counters,
                    )
                } else {
                    ordinary.sample(ph.phase)
                };
                let gains = swing_gains(p);
                servo_foot(
                    ctx,
                    leg,
                    lk,
                    body,
                    &sample.p_world_m,
                    &sample.v_world_m_s,
                    &gains,
                    if p.swing.inertia_feed_forward {
                        // tau = M(q) qdd with J qdd = a - Jdot qdot (the trajectory's
                        // acceleration relative to the trunk, whose own is neglected); the
                        // Coriolis torques are left to the PD.
                        let a_rel = rot_t * sample.a_world_m_s2
                            - jacobian_rate_times_dq(
                                &ctx.robot.geometry,
                                leg,
                                &lk.q_rad,
                                &lk.dq_rad_s,
                            );
                        let qdd = joint_velocity_for(&lk.jacobian, &a_rel);
                        ctx.leg_models[i].mass_matrix_kg_m2(&lk.q_rad) * qdd
                    } else {
                        Vector3::zeros()
                    },
                    counters,
                )
            };
            targets.write(leg, &mut out.command.joints);
        }

        // Gait state.
        let g = &mut out.gait;
        g.active = true;
        g.gait = self.gait;
        g.family = gait_table.family;
        g.contact_gate_phase = gate;
        g.desired_yaw_rad = self.desired_yaw_rad;
        for ((out_leg, ph), rt) in g.legs.iter_mut().zip(phases.iter()).zip(self.legs.iter()) {
            out_leg.scheduled_stance = ph.stance;
            out_leg.phase = ph.phase;
            out_leg.swing_phase = if ph.stance { 0.0 } else { ph.phase };
            out_leg.touchdown_latched = rt.latched;
            out_leg.foothold_world_m = rt.foothold_world_m.into();
        }

        // MPC request on every segment boundary.
        if in_cycle.is_multiple_of(u64::from(seg_ticks)) {
            let seg_now = (in_cycle / u64::from(seg_ticks)) as u32;
            let next_table = table(p, desired);
            let switch_at = if desired != self.gait {
                (1..p.timing.mpc_horizon as u32).find(|j| gait_table.is_safe_boundary(seg_now + j))
            } else {
                None
            };
            let req = &mut out.mpc_request;
            req.tick = tick;
            req.horizon = p.timing.mpc_horizon;
            req.dt_s = p.segment_s();
            req.mu = p.mpc.friction_coefficient;
            let v_com = body.v_world_m_s + body.omega_world_rad_s.cross(&com_offset_world);
            req.x0 = [
                body.rpy_rad.x,
                body.rpy_rad.y,
                yaw,
                com_world.x,
                com_world.y,
                com_world.z,
                body.omega_world_rad_s.x,
                body.omega_world_rad_s.y,
                body.omega_world_rad_s.z,
                v_com.x,
                v_com.y,
                v_com.z,
            ];
            let dt = req.dt_s;
            let z0 = com_world.z + (body_height_m - body.relative_height_m);
            let mut xy = com_world;
            // Unwrapped next to the measured yaw in x0 (no 2 pi jump between x0 and x_ref).
            let yaw_des = yaw + wrap_angle(self.desired_yaw_rad - yaw);
            for k in 0..MAX_HORIZON {
                if k >= req.horizon {
                    req.x_ref[k] = [0.0; MPC_STATE_DIM];
                    req.contact_schedule[k] = [0; NUM_LEGS];
                    continue;
                }
                let kf = k as f64;
                xy += yaw_rotation(yaw_des + cmd.yaw_rate_rad_s * (kf + 0.5) * dt)
                    * cmd.v_yaw_frame_m_s
                    * dt;
                // From the integrated desired yaw, not the measured one: a reference that
                // restarts at the measured yaw every solve only asks for a yaw RATE, so any
                // lag (turning ~10 % short) or heading drift is never corrected.
                let yaw_k = yaw_des + cmd.yaw_rate_rad_s * (kf + 1.0) * dt;
                let v_k = yaw_rotation(yaw_k) * cmd.v_yaw_frame_m_s;
                let z_k =
                    z0 + plane_abc[1] * (xy.x - com_world.x) + plane_abc[2] * (xy.y - com_world.y);
                req.x_ref[k] = [
                    roll_des,
                    pitch_des,
                    yaw_k,
                    xy.x,
                    xy.y,
                    z_k,
                    0.0,
                    0.0,
                    cmd.yaw_rate_rad_s,
                    v_k.x,
                    v_k.y,
                    0.0,
                ];
                for (i, r) in reach.iter().enumerate() {
                    let stance = match switch_at {
                        Some(j) if k as u32 >= j => next_table.stance_in_segment(i, k as u32 - j),
                        _ => gait_table.stance_in_segment(i, seg_now + k as u32),
                    };
                    // Now: a reaching foot is no support, a latched one is.
                    let now = k == 0;
                    req.contact_schedule[k][i] = u8::from(
                        (stance && !(now && r.reaching())) || (now && self.legs[i].latched),
                    );
                }
            }
            let lever_arms = mpc_lever_arms(
                &phases,
                &self.legs,
                &feet_world,
                &com_world,
                &v_com,
                dt,
                dt * req.horizon as f64,
            );
            req.foot_rel_com_world_m = lever_arms.map(|r| r.into());
            out.mpc_request_due = true;
            counters.mpc_requests += 1;
        }
        counters.stair_set_changes += self.stairs.decision.changes - stair_changes_before;
        counters.edges_known = self.stairs.edges.edges().filter(|e| e.measured).count() as u64;
        counters.touchdown_waits = self.stairs.wait.total;
    }

    /// The stair gait's swing target for one leg this tick, after the blocked-swing reflex.
    #[allow(clippy::too_many_arguments)]
    fn stair_swing_sample(
        &mut self,
        ctx: &Ctx<'_>,
        leg: Leg,
        ph: &LegPhase,
        family: GaitFamily,
        ordinary: &SwingTrajectory,
        foot_world_m: &Vector3<f64>,
        body: &BodyKinematics,
        lk: &LegKinematics,
        input: &PlannerInput,
        counters: &mut PlannerCounters,
    ) -> crate::swing::SwingSample {
        let sp = &ctx.params.stairs;
        let rot = &body.rot_body_to_world;
        let foot_v_world = body.v_world_m_s
            + rot * (body.omega_body_rad_s.cross(&lk.p_body_m) + lk.v_rel_body_m_s);
        let hip_world = body.point_to_world(&ctx.hips_body_m[leg.index()]);
        let apex_cap_z_m = hip_world.z - sp.min_hip_to_apex_m;
        let plan = self
            .stairs
            .plan_swing(sp, family, leg, ordinary, apex_cap_z_m);
        let sample = self.stairs.sample(leg, &plan, ph.phase);
        let c = &input.contact;
        let l = &c.legs[leg.index()];
        let force_world =
            (c.valid && l.force_valid && l.force_body_n.iter().all(|v| v.is_finite()))
                .then(|| rot * Vector3::from(l.force_body_n));
        // Going down, a force against the swing is the foot meeting its tread, not a riser
        // (on a landing walked with the down set it may be one: the next flight up).
        if (family != GaitFamily::Down || self.stairs.decision.walks_landing())
            && self.stairs.check_blocked(
                sp,
                leg,
                ph.phase,
                ph.swing_s,
                &sample,
                foot_world_m,
                &foot_v_world,
                force_world,
                &ordinary.start_world_m,
                &plan.landing_world_m(),
                apex_cap_z_m,
            )
        {
            counters.blocked_swings += 1;
            return self.stairs.sample(leg, &plan, ph.phase);
        }
        sample
    }
}
