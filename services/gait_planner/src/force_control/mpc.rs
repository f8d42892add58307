//! Force control's side of the MPC link: which solutions are accepted, which forces are still
//! fresh, and the foot lever arms a request carries.

use super::*;

impl ForceController {
    /// Accept a new solution if it is sane and answers a request of this session.
    pub(super) fn ingest_solution(
        &mut self,
        ctx: &Ctx<'_>,
        s: &MpcSolutionInput,
        tick: u64,
        counters: &mut PlannerCounters,
    ) {
        if !s.valid {
            return;
        }
        let key = (s.request_tick, s.status);
        if self.last_seen_solution == Some(key) {
            return;
        }
        self.last_seen_solution = Some(key);
        let seg_ticks = u64::from(ctx.params.timing.mpc_period_ticks);
        let f_max = ctx.params.mpc.max_normal_force_n + MPC_FORCE_BOUND_SLACK_N;
        let ok = s.status == MpcSolveStatus::Ok
            && (1..=MPC_SOLUTION_STEPS).contains(&s.num_steps)
            && s.request_tick >= self.start_tick
            && s.request_tick <= tick
            && (s.request_tick - self.start_tick).is_multiple_of(seg_ticks)
            && self
                .solution
                .is_none_or(|old| s.request_tick >= old.request_tick)
            && s.forces_world_n[..s.num_steps].iter().flatten().all(|f| {
                f.iter().all(|v| v.is_finite()) && f[2] >= -MPC_FORCE_BOUND_SLACK_N && f[2] <= f_max
            });
        if !ok {
            counters.mpc_solutions_rejected += 1;
            return;
        }
        counters.mpc_solutions_accepted += 1;
        self.solution = Some(StoredSolution {
            request_tick: s.request_tick,
            num_steps: s.num_steps,
            forces_world_n: s.forces_world_n.map(|step| step.map(Vector3::from)),
        });
    }

    /// Forces of the stored solution for the step `tick` falls in, `None` when stale/missing.
    pub(super) fn fresh_forces(
        &self,
        ctx: &Ctx<'_>,
        tick: u64,
    ) -> Option<[Vector3<f64>; NUM_LEGS]> {
        let s = self.solution.as_ref()?;
        let age = tick.checked_sub(s.request_tick)?;
        if age > u64::from(ctx.params.timing.mpc_stale_after_ticks) {
            return None;
        }
        let step =
            ((age / u64::from(ctx.params.timing.mpc_period_ticks)) as usize).min(s.num_steps - 1);
        Some(s.forces_world_n[step])
    }
}

/// Foot positions relative to the CoM for the MPC, which holds each one over its horizon.
/// A stance foot: over the first step, whose forces are the ones applied (the CoM moves
/// `v dt` over it meanwhile). A swing foot: at its foothold, from where the CoM will be in the
/// middle of the stance part inside the horizon; its present position (behind the hip just
/// after lift-off) is where it will never push from. With the swing feet's present positions
/// the MPC mispredicted every later stance torque: the trotting trunk pitched 5 deg nose-down
/// at 0.5 m/s and the MPC's pitch correction pushed the robot 8 % too fast (MuJoCo sim).
/// A foot latched on an early touchdown stays where it is.
pub(super) fn mpc_lever_arms(
    phases: &[LegPhase; NUM_LEGS],
    legs: &[LegRuntime; NUM_LEGS],
    feet_world_m: &[Vector3<f64>; NUM_LEGS],
    com_world_m: &Vector3<f64>,
    v_com_world_m_s: &Vector3<f64>,
    step_s: f64,
    horizon_s: f64,
) -> [Vector3<f64>; NUM_LEGS] {
    std::array::from_fn(|i| {
        let ph = &phases[i];
        if ph.stance || legs[i].latched {
            feet_world_m[i] - (com_world_m + 0.5 * step_s * v_com_world_m_s)
        } else {
            let t_touchdown_s = ph.remaining_s.min(horizon_s);
            let t_liftoff_s = (ph.remaining_s + ph.stance_s).min(horizon_s);
            let t_mid_s = 0.5 * (t_touchdown_s + t_liftoff_s);
            legs[i].foothold_world_m - (com_world_m + t_mid_s * v_com_world_m_s)
        }
    })
}
