//! The planner core: mode state machine (passive -> stand-up -> joint hold -> force control),
//! input validation and the degraded damping output.
//!
//! Mode rules:
//! - `Passive` command: zero torque at once, from any mode.
//! - `Stand`/`Walk` from passive: minimum-jerk stand-up from the measured pose, then joint PD
//!   hold. Stand-up and hold read only the joints (they must work before the estimator has
//!   converged); force control also needs a valid body state.
//! - From the hold, after `stand_up.settle_s`, `Walk` (or `Stand` with
//!   `stand_up.force_stand_enabled`) hands over to force control, blending the joint PD out and
//!   the forces in over `stand_up.force_blend_s`; walking starts only after the blend. Once in
//!   force control a `Stand` command selects the four-feet stand gait (no return to joint PD).
//! - Invalid joints or command (or body in force control): damping around the last safe target,
//!   `CommandStatus::Degraded`. A glitch of at most `degraded.resume_within_ticks` resumes the
//!   previous mode; a longer one restarts from passive (and so with a fresh stand-up).
//! - The driver damping the robot on its own (its hold of a missing command ran out, a safe
//!   stop) for longer than `degraded.resume_within_ticks`: the robot has sagged or sat down, so
//!   the planner restarts from passive too, with a fresh stand-up from the measured pose. This
//!   also covers a planner that saw nothing of the damping: its trigger (BodyState) stopped with
//!   a stalled estimator, and its first input after the gap shows the driver damping.

use nalgebra::Vector3;
use robot::{Leg, NUM_JOINTS, NUM_LEGS, RobotParams, joint_torque_from_foot_force};

use crate::force_control::{Ctx, ForceController};
use crate::gait::{GaitFamily, GaitId};
use crate::io::{
    CommandStatus, ControlMode, JointTarget, OperatorMode, PlannerInput, PlannerOutput,
};
use crate::kinematics::{BodyKinematics, Command, LegKinematics, legs_from_joints};
use crate::leg_model::{LegMassModel, whole_body_com_body_m};
use crate::params::{PlannerParams, PlannerParamsValidateError};
use crate::stand_up::{StandPoseBuildError, StandUpProfile, nominal_foot_hip_m, stand_pose_rad};

/// Why the planner cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerSetupError {
    #[error(transparent)]
    Params(#[from] PlannerParamsValidateError),
    #[error("stand pose")]
    StandPose(#[from] StandPoseBuildError),
    #[error(
        "stance.tau_limit_nm ({planner_nm} N m) exceeds the actuator limit ({actuator_nm} N m)"
    )]
    TorqueLimit { planner_nm: f64, actuator_nm: f64 },
}

#[derive(Debug, Clone)]
enum Mode {
    Passive,
    StandingUp {
        start_tick: u64,
        profile: StandUpProfile,
    },
    JointHold {
        since_tick: u64,
    },
    Force {
        blend_start_tick: u64,
    },
}

/// Gait planner + leg controller core. Allocation-free after [`GaitPlanner::new`].
pub struct GaitPlanner {
    params: PlannerParams,
    robot: RobotParams,
    hips_body_m: [Vector3<f64>; NUM_LEGS],
    nominal_foot_body_m: [Vector3<f64>; NUM_LEGS],
    com_body_m: Vector3<f64>,
    leg_models: [LegMassModel; NUM_LEGS],
    stand_pose_rad: [f64; NUM_JOINTS],
    mode: Mode,
    /// Session state of force control (reset in place when force control starts).
    force: ForceController,
    /// First tick of the current run of invalid inputs.
    degraded_since_tick: Option<u64>,
    /// The newest tick whose sensor frame showed the driver following or holding commands.
    driver_following_tick: Option<u64>,
    /// Restarted for a driver damp that still goes on: the stand-up starts again every tick
    /// (from the measured pose) until the driver follows again, and is counted once.
    damped_restart: bool,
    last_safe_q_des_rad: [f64; NUM_JOINTS],
    output: PlannerOutput,
}

impl GaitPlanner {
    /// Validates the parameters and precomputes the stand pose.
    pub fn new(params: PlannerParams, robot: RobotParams) -> Result<Self, PlannerSetupError> {
        params.validate()?;
        if params.stance.tau_limit_nm > robot.actuator.torque_max_nm {
            return Err(PlannerSetupError::TorqueLimit {
                planner_nm: params.stance.tau_limit_nm,
                actuator_nm: robot.actuator.torque_max_nm,
            });
        }
        // Body height is the trunk origin above the GROUND; the kinematics end at the foot
        // sphere's centre, one foot radius above it.
        let height_m = robot.stance.nominal_height_m - robot.geometry.foot_radius_m;
        let stand_pose = stand_pose_rad(&robot, params.stance.foot_lateral_offset_m, height_m)?;
        let hips_body_m = Leg::ALL.map(|leg| robot.hip_position_body_m(leg));
        let nominal_foot_body_m = Leg::ALL.map(|leg| {
            hips_body_m[leg.index()]
                + nominal_foot_hip_m(leg, params.stance.foot_lateral_offset_m, height_m)
        });
        // The MPC's rigid body is the whole robot: its CoM from the links at the stand pose
        // (robot.mpc.com_offset_x_m is the trunk's own CoM, 18 mm too far forward).
        let leg_models = LegMassModel::all(&robot);
        let com_body_m = whole_body_com_body_m(&robot, &leg_models, &stand_pose);
        Ok(Self {
            params,
            robot,
            hips_body_m,
            nominal_foot_body_m,
            com_body_m,
            leg_models,
            stand_pose_rad: stand_pose,
            mode: Mode::Passive,
            force: ForceController::idle(),
            degraded_since_tick: None,
            driver_following_tick: None,
            damped_restart: false,
            last_safe_q_des_rad: stand_pose,
            output: PlannerOutput::default(),
        })
    }

    /// The stand pose the stand-up goes to (joint order 3 * leg + joint).
    pub fn stand_pose_rad(&self) -> &[f64; NUM_JOINTS] {
        &self.stand_pose_rad
    }

    /// The parameters in use.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// Current control mode.
    pub fn mode(&self) -> ControlMode {
        if self.degraded_since_tick.is_some() {
            return ControlMode::Degraded;
        }
        match self.mode {
            Mode::Passive => ControlMode::Passive,
            Mode::StandingUp { .. } => ControlMode::StandingUp,
            Mode::JointHold { .. } => ControlMode::JointHold,
            Mode::Force { .. } => ControlMode::ForceControl,
        }
    }

    /// Runs one 2 ms tick.
    pub fn step(&mut self, input: &PlannerInput) -> &PlannerOutput {
        let tick = input.tick;
        self.output.tick = tick;
        self.output.mpc_request_due = false;
        let legs = legs_from_joints(&self.robot, &self.hips_body_m, &input.joints);
        let cmd = Command::sanitise(&input.command, &self.params.command_limits);
        let body = BodyKinematics::from_input(&input.body);
        let needs_body = matches!(self.mode, Mode::Force { .. });
        let (Some(legs), Some(cmd)) = (legs, cmd) else {
            self.degrade(tick);
            return &self.output;
        };
        if needs_body && body.is_none() {
            self.degrade(tick);
            return &self.output;
        }
        let resume_within = u64::from(self.params.degraded.resume_within_ticks);
        if let Some(since) = self.degraded_since_tick.take()
            && tick.saturating_sub(since) > resume_within
        {
            self.mode = Mode::Passive;
        }
        if !input.joints.driver_damping {
            self.driver_following_tick = Some(tick);
            self.damped_restart = false;
        } else if let Some(since) = self.driver_following_tick
            && tick.saturating_sub(since) > resume_within
            && !matches!(self.mode, Mode::Passive)
        {
            self.mode = Mode::Passive;
            if !self.damped_restart {
                self.output.counters.driver_damped_restarts += 1;
            }
            self.damped_restart = true;
        }
        self.update_mode(tick, &cmd, body.as_ref(), &legs, &input.joints.q_rad);
        self.output.command.status = CommandStatus::Valid;
        self.output.command.mode = self.mode();
        self.output.gait = Default::default();
        match self.mode {
            Mode::Passive => {
                for (j, t) in self.output.command.joints.iter_mut().enumerate() {
                    *t = JointTarget {
                        q_des_rad: input.joints.q_rad[j],
                        ..JointTarget::default()
                    };
                }
            }
            Mode::StandingUp {
                start_tick,
                profile,
            } => {
                let t_s = tick.saturating_sub(start_tick) as f64 * self.params.timing.tick_s;
                let s = profile.sample(t_s);
                let p = &self.params.stand_up;
                let ff = gravity_feed_forward(
                    &self.robot,
                    &self.params,
                    &legs,
                    p.gravity_ff_fraction * s.progress,
                );
                for (j, target) in self.output.command.joints.iter_mut().enumerate() {
                    *target = JointTarget {
                        q_des_rad: s.q_rad[j],
                        dq_des_rad_s: s.dq_rad_s[j],
                        kp_nm_rad: p.kp_nm_rad[j % 3],
                        kd_nm_s_rad: p.kd_nm_s_rad[j % 3],
                        tau_ff_nm: ff[j],
                    };
                }
                self.mark_standing(body.as_ref(), &legs);
            }
            Mode::JointHold { .. } => {
                let hold = hold_targets(&self.robot, &self.params, &self.stand_pose_rad, &legs);
                self.output.command.joints = hold;
                self.mark_standing(body.as_ref(), &legs);
            }
            Mode::Force { blend_start_tick } => {
                let Some(body) = body else {
                    // Unreachable: checked above; keep the safe answer anyway.
                    self.degrade(tick);
                    return &self.output;
                };
                let blend_s =
                    tick.saturating_sub(blend_start_tick) as f64 * self.params.timing.tick_s;
                let alpha = if self.params.stand_up.force_blend_s > 0.0 {
                    (blend_s / self.params.stand_up.force_blend_s).min(1.0)
                } else {
                    1.0
                };
                let ctx = Ctx {
                    params: &self.params,
                    robot: &self.robot,
                    hips_body_m: &self.hips_body_m,
                    nominal_foot_body_m: &self.nominal_foot_body_m,
                    com_body_m: self.com_body_m,
                    leg_models: &self.leg_models,
                };
                self.force.step(
                    &ctx,
                    input,
                    &cmd,
                    &body,
                    &legs,
                    alpha >= 1.0,
                    &mut self.output,
                );
                if alpha < 1.0 {
                    let hold = hold_targets(&self.robot, &self.params, &self.stand_pose_rad, &legs);
                    for (t, h) in self.output.command.joints.iter_mut().zip(hold.iter()) {
                        *t = blend(h, t, alpha);
                    }
                }
            }
        }
        self.clamp_torques();
        for (q, t) in self
            .last_safe_q_des_rad
            .iter_mut()
            .zip(self.output.command.joints.iter())
        {
            *q = t.q_des_rad;
        }
        &self.output
    }

    fn update_mode(
        &mut self,
        tick: u64,
        cmd: &Command,
        body: Option<&BodyKinematics>,
        legs: &[LegKinematics; NUM_LEGS],
        q_measured_rad: &[f64; NUM_JOINTS],
    ) {
        if cmd.mode == OperatorMode::Passive {
            self.mode = Mode::Passive;
            return;
        }
        let tick_s = self.params.timing.tick_s;
        let wants_force = cmd.mode.walks() || self.params.stand_up.force_stand_enabled;
        match &self.mode {
            Mode::Passive => {
                self.mode = Mode::StandingUp {
                    start_tick: tick,
                    profile: StandUpProfile {
                        q_start_rad: *q_measured_rad,
                        q_target_rad: self.stand_pose_rad,
                        duration_s: self.params.stand_up.duration_s,
                    },
                };
                self.output.counters.stand_ups += 1;
            }
            Mode::StandingUp {
                start_tick,
                profile,
            } => {
                if tick.saturating_sub(*start_tick) as f64 * tick_s >= profile.duration_s {
                    self.mode = Mode::JointHold { since_tick: tick };
                }
            }
            Mode::JointHold { since_tick } => {
                let settled = tick.saturating_sub(*since_tick) as f64 * tick_s
                    >= self.params.stand_up.settle_s;
                if let (true, true, Some(b)) = (wants_force, settled, body) {
                    self.force = ForceController::start(tick, b, legs);
                    self.mode = Mode::Force {
                        blend_start_tick: tick,
                    };
                }
            }
            Mode::Force { .. } => {}
        }
    }

    /// Gait state outside force control: all feet down, no schedule.
    fn mark_standing(&mut self, body: Option<&BodyKinematics>, legs: &[LegKinematics; NUM_LEGS]) {
        let g = &mut self.output.gait;
        g.gait = GaitId::Stand;
        g.family = GaitFamily::Ordinary;
        if let Some(b) = body {
            g.desired_yaw_rad = b.rpy_rad.z;
        }
        for (i, l) in g.legs.iter_mut().enumerate() {
            l.scheduled_stance = true;
            l.foothold_world_m =
                body.map_or([0.0; 3], |b| b.point_to_world(&legs[i].p_body_m).into());
        }
    }

    fn clamp_torques(&mut self) {
        let limit = self.params.stance.tau_limit_nm;
        let mut clamped = false;
        for t in self.output.command.joints.iter_mut() {
            if t.tau_ff_nm.abs() > limit {
                t.tau_ff_nm = t.tau_ff_nm.clamp(-limit, limit);
                clamped = true;
            }
        }
        if clamped {
            self.output.counters.torque_clamps += 1;
        }
    }

    /// Damping around the last safe target; nothing from this tick's inputs is used.
    fn degrade(&mut self, tick: u64) {
        self.degraded_since_tick.get_or_insert(tick);
        self.output.counters.invalid_input_ticks += 1;
        self.output.mpc_request_due = false;
        self.output.gait.active = false;
        self.output.command.status = CommandStatus::Degraded;
        self.output.command.mode = ControlMode::Degraded;
        let kd = self.params.degraded.damping_kd_nm_s_rad;
        for (t, q) in self
            .output
            .command
            .joints
            .iter_mut()
            .zip(self.last_safe_q_des_rad.iter())
        {
            *t = JointTarget {
                q_des_rad: *q,
                dq_des_rad_s: 0.0,
                kp_nm_rad: 0.0,
                kd_nm_s_rad: kd,
                tau_ff_nm: 0.0,
            };
        }
    }
}

/// Joint torques carrying `fraction` of the static m g / 4 load per foot (body-vertical).
fn gravity_feed_forward(
    robot: &RobotParams,
    params: &PlannerParams,
    legs: &[LegKinematics; NUM_LEGS],
    fraction: f64,
) -> [f64; NUM_JOINTS] {
    let f_on_foot = Vector3::new(
        0.0,
        0.0,
        fraction * robot.mpc.mass_kg * params.mpc.gravity_m_s2 / NUM_LEGS as f64,
    );
    let mut tau = [0.0; NUM_JOINTS];
    for (i, l) in legs.iter().enumerate() {
        let t = joint_torque_from_foot_force(&l.jacobian, &f_on_foot);
        tau[3 * i..3 * i + 3].copy_from_slice(t.as_slice());
    }
    tau
}

/// Joint PD hold of the stand pose (with the full gravity feed-forward fraction).
fn hold_targets(
    robot: &RobotParams,
    params: &PlannerParams,
    stand_pose_rad: &[f64; NUM_JOINTS],
    legs: &[LegKinematics; NUM_LEGS],
) -> [JointTarget; NUM_JOINTS] {
    let p = &params.stand_up;
    let ff = gravity_feed_forward(robot, params, legs, p.gravity_ff_fraction);
    std::array::from_fn(|j| JointTarget {
        q_des_rad: stand_pose_rad[j],
        dq_des_rad_s: 0.0,
        kp_nm_rad: p.hold_kp_nm_rad[j % 3],
        kd_nm_s_rad: p.hold_kd_nm_s_rad[j % 3],
        tau_ff_nm: ff[j],
    })
}

/// (1 - a) * hold + a * force as one PD law: gains add, targets are gain-weighted means.
fn blend(hold: &JointTarget, force: &JointTarget, a: f64) -> JointTarget {
    let kp = (1.0 - a) * hold.kp_nm_rad + a * force.kp_nm_rad;
    let kd = (1.0 - a) * hold.kd_nm_s_rad + a * force.kd_nm_s_rad;
    let q = if kp > 0.0 {
        ((1.0 - a) * hold.kp_nm_rad * hold.q_des_rad + a * force.kp_nm_rad * force.q_des_rad) / kp
    } else {
        force.q_des_rad
    };
    let dq = if kd > 0.0 {
        ((1.0 - a) * hold.kd_nm_s_rad * hold.dq_des_rad_s
            + a * force.kd_nm_s_rad * force.dq_des_rad_s)
            / kd
    } else {
        force.dq_des_rad_s
    };
    JointTarget {
        q_des_rad: q,
        dq_des_rad_s: dq,
        kp_nm_rad: kp,
        kd_nm_s_rad: kd,
        tau_ff_nm: (1.0 - a) * hold.tau_ff_nm + a * force.tau_ff_nm,
    }
}
