//! The service-specific heartbeat counters: one list per service, shared by the services that
//! fill `HeartbeatV2::counters` and by the orchestrator that reports them, so an index means the
//! same thing on both sides and every report can name what it prints.

use crate::{HEARTBEAT_COUNTERS, ServiceId};

/// How a counter combines over the instances of a restarted service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterKind {
    /// Counts events since the process started: a run's total is the sum over its instances.
    Cumulative,
    /// The current value of something (e.g. joints damping now): only the newest instance counts.
    Gauge,
    /// Largest value seen since the process started: a run's figure is the max over instances.
    Max,
}

/// One counter slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CounterDef {
    pub index: usize,
    pub name: &'static str,
    pub kind: CounterKind,
}

const fn c(index: usize, name: &'static str, kind: CounterKind) -> CounterDef {
    CounterDef { index, name, kind }
}
use CounterKind::{Cumulative, Gauge, Max};

/// can_driver.
pub mod driver {
    /// Ticks whose JointCommand(k) did not arrive by the deadline (realtime: 1.6 ms after the
    /// tick; lockstep: a 500 ms liveness wait, i.e. a stalled chain).
    pub const MISSED_COMMANDS: usize = 0;
    pub const REJECTED_FRAMES: usize = 1;
    /// Joints damping or passive now.
    pub const DAMPING_JOINTS: usize = 2;
    pub const UNHEALTHY_LEG_TICKS: usize = 3;
    pub const BUS_ERRORS: usize = 4;
    /// Robot clock: ticks the absolute-time loop woke too late for.
    pub const MISSED_TICKS: usize = 5;
    pub const CMD_JOINTS_REJECTED: usize = 6;
    pub const CMD_JOINTS_CLAMPED: usize = 7;
    /// Ticks whose chain compute (the stages' step times from the reply batch to the command
    /// frames: `Header::compute_ns` plus the driver's own) exceeded the 1.6 ms command budget.
    /// The deadline figure that means the same in lockstep and realtime.
    pub const CHAIN_OVER_BUDGET_TICKS: usize = 8;
    /// Largest chain compute of one tick (us).
    pub const CHAIN_COMPUTE_MAX_US: usize = 9;
    /// Safety-layer entries (rising edges, robot level) per cause.
    pub const SAFETY_HOLD_ENTRIES: usize = 10;
    pub const SAFETY_DAMP_STALE_ENTRIES: usize = 11;
    pub const SAFETY_DAMP_UNHEALTHY_ENTRIES: usize = 12;
    pub const SAFETY_DAMP_REQUEST_ENTRIES: usize = 13;
    pub const SAFETY_PASSIVE_REQUEST_ENTRIES: usize = 14;
    /// Start-up sequences sent again because a motor did not confirm it was enabled.
    pub const STARTUP_RETRIES: usize = 15;
    /// Tick of the newest entry into hold (`SAFETY_HOLD_ENTRIES`), 0 = none yet: with the
    /// counters at 10 Hz, the tick says when, to the tick (fault-injection reports).
    pub const SAFETY_HOLD_ENTRY_TICK: usize = 16;
    /// Tick of the newest entry into damping or passive of any cause (the sum of
    /// `SAFETY_DAMP_*_ENTRIES` and `SAFETY_PASSIVE_REQUEST_ENTRIES` grew), 0 = none yet.
    pub const SAFETY_DAMP_ENTRY_TICK: usize = 17;
    /// Entries into "some motor reports a fault bit" (rising edges, robot level): the driver
    /// then damps every joint while the fault lasts.
    pub const MOTOR_FAULT_ENTRIES: usize = 18;
    /// Tick of the newest `MOTOR_FAULT_ENTRIES` entry, 0 = none yet.
    pub const MOTOR_FAULT_ENTRY_TICK: usize = 19;
    /// Ticks the newest episodes began at (`sd_runtime::episode`: growths less than
    /// `EPISODE_QUIET_TICKS` apart are one episode), 0 = none yet. A fault report dates its
    /// detection to these; the newest-entry ticks above are up to a heartbeat late when
    /// entries repeat.
    pub const REJECTED_FRAMES_EPISODE_TICK: usize = 20;
    pub const UNHEALTHY_EPISODE_TICK: usize = 21;
    pub const SAFETY_HOLD_EPISODE_TICK: usize = 22;
    pub const SAFETY_DAMP_EPISODE_TICK: usize = 23;
    /// 0.5 s without a growth ends an episode.
    pub const EPISODE_QUIET_TICKS: u64 = 250;
}

/// contact_terrain.
pub mod contact {
    /// Legs in contact now.
    pub const CONTACTS: usize = 0;
    /// Touchdowns detected in the scheduled swing (rising edges of `early_touchdown`, per leg).
    pub const EARLY_TOUCHDOWNS: usize = 1;
    /// Feet whose touchdown point is fresh in the support plane now.
    pub const PLANE_FRESH_FEET: usize = 2;
    /// Scheduled stance starts without a touchdown confirmed by force (rising edges of `late`,
    /// per leg): the foot had not landed when its stance began.
    pub const LATE_TOUCHDOWNS: usize = 3;
}

/// estimator.
pub mod estimator {
    pub const INVALID_IMU_TICKS: usize = 0;
    pub const REJECTED_UPDATES: usize = 1;
    /// Legs the filter treats as stance now.
    pub const STANCE_LEGS: usize = 2;
    pub const INVALID_OUTPUT_TICKS: usize = 3;
    /// Entries into "the IMU is frozen" (its own sample counter or its values repeated for
    /// `imu_frozen_after_ticks`): its samples are then unusable until it moves again.
    pub const IMU_FROZEN_ENTRIES: usize = 4;
    /// Tick of the newest `IMU_FROZEN_ENTRIES` entry, 0 = none yet.
    pub const IMU_FROZEN_ENTRY_TICK: usize = 5;
    /// 1 while the IMU is judged frozen.
    pub const IMU_FROZEN: usize = 6;
    /// Tick the newest frozen episode ended at (the IMU moved again), 0 = none yet.
    pub const IMU_THAW_TICK: usize = 7;
}

/// gait_planner.
pub mod planner {
    pub const MPC_FALLBACK_TICKS: usize = 0;
    pub const INVALID_INPUT_TICKS: usize = 1;
    pub const MPC_REQUESTS: usize = 2;
    pub const MPC_ACCEPTED: usize = 3;
    pub const MPC_LOCKSTEP_MISSES: usize = 4;
    pub const IK_FAILURES: usize = 5;
    pub const EARLY_TOUCHDOWNS: usize = 6;
    pub const TORQUE_CLAMPS: usize = 7;
    /// Operator command messages refused: invalid (their validator failed, e.g. a NaN) or
    /// with values outside the robot's range. Each message counts once.
    pub const REJECTED_OPERATOR_COMMANDS: usize = 8;
    /// Stair gait: swings blocked by a riser or stair nose (the reflex re-planned them higher).
    pub const BLOCKED_SWINGS: usize = 9;
    /// Stair gait: stances begun without contact, the foot kept reaching down.
    pub const LATE_REACHES: usize = 10;
    /// Stair gait: changes of the parameter set (up / down / flat) the robot decided on.
    pub const STAIR_SET_CHANGES: usize = 11;
    /// The gait family running now (0 ordinary, 1 up, 2 down).
    pub const STAIR_FAMILY: usize = 12;
    /// Stair gait: stair edges known now (measured from the footfalls, not predicted).
    pub const EDGES_KNOWN: usize = 13;
    /// Stair gait: segments repeated waiting for a late foot before a lift-off.
    pub const TOUCHDOWN_WAITS: usize = 14;
    /// Fresh stand-ups because the driver had damped the robot longer than a glitch (its hold
    /// ran out while the chain was stalled, or a safe stop).
    pub const DRIVER_DAMPED_RESTARTS: usize = 15;
    /// Stair gait: landed stance feet found with no ground under them, which reached down again
    /// (gait_planner stairs/lost_ground.rs).
    pub const LOST_GROUND: usize = 16;
}

/// mpc_solver.
pub mod mpc {
    pub const SOLVES: usize = 0;
    pub const UNUSABLE: usize = 1;
    pub const REJECTED_REQUESTS: usize = 2;
    /// Iterations of the newest solve.
    pub const LAST_ITERATIONS: usize = 3;
    /// Requests never solved because a newer one arrived first (the solver fell behind).
    pub const SKIPPED_REQUESTS: usize = 4;
}

/// sim.
pub mod sim {
    /// Lockstep ticks whose driver frames did not come within the liveness wait.
    pub const LOCKSTEP_TIMEOUTS: usize = 0;
    pub const FRAMES_IN: usize = 1;
    pub const FRAMES_OUT: usize = 2;
    /// Simulated time now (ms).
    pub const SIM_TIME_MS: usize = 3;
    pub const BUS_OVER_BUDGET_TICKS: usize = 4;
    /// Motion frames that reached a motor with a non-finite or out-of-envelope value
    /// (`sim::envelope`): the run summary's `bad_commands_to_motors`.
    pub const BAD_COMMANDS_TO_MOTORS: usize = 5;
}

const DRIVER: &[CounterDef] = &[
    c(driver::MISSED_COMMANDS, "missed_commands", Cumulative),
    c(driver::REJECTED_FRAMES, "rejected_frames", Cumulative),
    c(driver::DAMPING_JOINTS, "damping_joints", Gauge),
    c(
        driver::UNHEALTHY_LEG_TICKS,
        "unhealthy_leg_ticks",
        Cumulative,
    ),
    c(driver::BUS_ERRORS, "bus_errors", Cumulative),
    c(driver::MISSED_TICKS, "missed_ticks", Cumulative),
    c(
        driver::CMD_JOINTS_REJECTED,
        "cmd_joints_rejected",
        Cumulative,
    ),
    c(driver::CMD_JOINTS_CLAMPED, "cmd_joints_clamped", Cumulative),
    c(
        driver::CHAIN_OVER_BUDGET_TICKS,
        "chain_over_budget_ticks",
        Cumulative,
    ),
    c(driver::CHAIN_COMPUTE_MAX_US, "chain_compute_max_us", Max),
    c(
        driver::SAFETY_HOLD_ENTRIES,
        "safety_hold_entries",
        Cumulative,
    ),
    c(
        driver::SAFETY_DAMP_STALE_ENTRIES,
        "safety_damp_stale_entries",
        Cumulative,
    ),
    c(
        driver::SAFETY_DAMP_UNHEALTHY_ENTRIES,
        "safety_damp_unhealthy_entries",
        Cumulative,
    ),
    c(
        driver::SAFETY_DAMP_REQUEST_ENTRIES,
        "safety_damp_request_entries",
        Cumulative,
    ),
    c(
        driver::SAFETY_PASSIVE_REQUEST_ENTRIES,
        "safety_passive_request_entries",
        Cumulative,
    ),
    c(driver::STARTUP_RETRIES, "startup_retries", Cumulative),
    c(
        driver::SAFETY_HOLD_ENTRY_TICK,
        "safety_hold_entry_tick",
        Gauge,
    ),
    c(
        driver::SAFETY_DAMP_ENTRY_TICK,
        "safety_damp_entry_tick",
        Gauge,
    ),
    c(
        driver::MOTOR_FAULT_ENTRIES,
        "motor_fault_entries",
        Cumulative,
    ),
    c(
        driver::MOTOR_FAULT_ENTRY_TICK,
        "motor_fault_entry_tick",
        Gauge,
    ),
    c(
        driver::REJECTED_FRAMES_EPISODE_TICK,
        "rejected_frames_episode_tick",
        Gauge,
    ),
    c(
        driver::UNHEALTHY_EPISODE_TICK,
        "unhealthy_episode_tick",
        Gauge,
    ),
    c(
        driver::SAFETY_HOLD_EPISODE_TICK,
        "safety_hold_episode_tick",
        Gauge,
    ),
    c(
        driver::SAFETY_DAMP_EPISODE_TICK,
        "safety_damp_episode_tick",
        Gauge,
    ),
];
const CONTACT: &[CounterDef] = &[
    c(contact::CONTACTS, "contacts", Gauge),
    c(contact::EARLY_TOUCHDOWNS, "early_touchdowns", Cumulative),
    c(contact::PLANE_FRESH_FEET, "plane_fresh_feet", Gauge),
    c(contact::LATE_TOUCHDOWNS, "late_touchdowns", Cumulative),
];
const ESTIMATOR: &[CounterDef] = &[
    c(
        estimator::INVALID_IMU_TICKS,
        "invalid_imu_ticks",
        Cumulative,
    ),
    c(estimator::REJECTED_UPDATES, "rejected_updates", Cumulative),
    c(estimator::STANCE_LEGS, "stance_legs", Gauge),
    c(
        estimator::INVALID_OUTPUT_TICKS,
        "invalid_output_ticks",
        Cumulative,
    ),
    c(
        estimator::IMU_FROZEN_ENTRIES,
        "imu_frozen_entries",
        Cumulative,
    ),
    c(
        estimator::IMU_FROZEN_ENTRY_TICK,
        "imu_frozen_entry_tick",
        Gauge,
    ),
    c(estimator::IMU_FROZEN, "imu_frozen", Gauge),
    c(estimator::IMU_THAW_TICK, "imu_thaw_tick", Gauge),
];
const PLANNER: &[CounterDef] = &[
    c(
        planner::MPC_FALLBACK_TICKS,
        "mpc_fallback_ticks",
        Cumulative,
    ),
    c(
        planner::INVALID_INPUT_TICKS,
        "invalid_input_ticks",
        Cumulative,
    ),
    c(planner::MPC_REQUESTS, "mpc_requests", Cumulative),
    c(planner::MPC_ACCEPTED, "mpc_accepted", Cumulative),
    c(
        planner::MPC_LOCKSTEP_MISSES,
        "mpc_lockstep_misses",
        Cumulative,
    ),
    c(planner::IK_FAILURES, "ik_failures", Cumulative),
    c(planner::EARLY_TOUCHDOWNS, "early_touchdowns", Cumulative),
    c(planner::TORQUE_CLAMPS, "torque_clamps", Cumulative),
    c(
        planner::REJECTED_OPERATOR_COMMANDS,
        "rejected_operator_commands",
        Cumulative,
    ),
    c(planner::BLOCKED_SWINGS, "blocked_swings", Cumulative),
    c(planner::LATE_REACHES, "late_reaches", Cumulative),
    c(planner::STAIR_SET_CHANGES, "stair_set_changes", Cumulative),
    c(planner::STAIR_FAMILY, "stair_family", Gauge),
    c(planner::EDGES_KNOWN, "edges_known", Gauge),
    c(planner::TOUCHDOWN_WAITS, "touchdown_waits", Cumulative),
    c(
        planner::DRIVER_DAMPED_RESTARTS,
        "driver_damped_restarts",
        Cumulative,
    ),
    c(planner::LOST_GROUND, "lost_ground", Cumulative),
];
const MPC: &[CounterDef] = &[
    c(mpc::SOLVES, "solves", Cumulative),
    c(mpc::UNUSABLE, "unusable", Cumulative),
    c(mpc::REJECTED_REQUESTS, "rejected_requests", Cumulative),
    c(mpc::LAST_ITERATIONS, "last_iterations", Gauge),
    c(mpc::SKIPPED_REQUESTS, "skipped_requests", Cumulative),
];
const SIM: &[CounterDef] = &[
    c(sim::LOCKSTEP_TIMEOUTS, "lockstep_timeouts", Cumulative),
    c(sim::FRAMES_IN, "frames_in", Cumulative),
    c(sim::FRAMES_OUT, "frames_out", Cumulative),
    c(sim::SIM_TIME_MS, "sim_time_ms", Gauge),
    c(
        sim::BUS_OVER_BUDGET_TICKS,
        "bus_over_budget_ticks",
        Cumulative,
    ),
    c(
        sim::BAD_COMMANDS_TO_MOTORS,
        "bad_commands_to_motors",
        Cumulative,
    ),
];

/// The counters a service fills, in index order.
pub fn defs(service: ServiceId) -> &'static [CounterDef] {
    match service {
        ServiceId::CanDriver => DRIVER,
        ServiceId::ContactTerrain => CONTACT,
        ServiceId::Estimator => ESTIMATOR,
        ServiceId::GaitPlanner => PLANNER,
        ServiceId::MpcSolver => MPC,
        ServiceId::Sim => SIM,
        _ => &[],
    }
}

/// The counters a service fills, each with its name: what `stairdog status` and the run
/// summaries print (never a bare array that only the code can decode).
pub fn named(
    service: ServiceId,
    counters: &[u64; HEARTBEAT_COUNTERS],
) -> impl Iterator<Item = (&'static str, u64)> + '_ {
    defs(service).iter().map(|d| (d.name, counters[d.index]))
}

/// Combines the counters of a service's instances (oldest first) into the run's figures.
pub fn combine(
    service: ServiceId,
    instances: &[[u64; HEARTBEAT_COUNTERS]],
) -> [u64; HEARTBEAT_COUNTERS] {
    let mut out = [0u64; HEARTBEAT_COUNTERS];
    for d in defs(service) {
        out[d.index] = match d.kind {
            Cumulative => instances.iter().map(|c| c[d.index]).sum(),
            Max => instances.iter().map(|c| c[d.index]).max().unwrap_or(0),
            Gauge => instances.last().map_or(0, |c| c[d.index]),
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_list_is_in_index_order_without_gaps_and_fits() {
        for s in [
            ServiceId::CanDriver,
            ServiceId::ContactTerrain,
            ServiceId::Estimator,
            ServiceId::GaitPlanner,
            ServiceId::MpcSolver,
            ServiceId::Sim,
        ] {
            let d = defs(s);
            assert!(!d.is_empty() && d.len() <= HEARTBEAT_COUNTERS);
            for (i, def) in d.iter().enumerate() {
                assert_eq!(def.index, i, "{s:?} {}", def.name);
            }
        }
    }

    #[test]
    fn named_gives_every_defined_counter_its_value() {
        let mut c = [0u64; HEARTBEAT_COUNTERS];
        c[mpc::SOLVES] = 41;
        c[mpc::SKIPPED_REQUESTS] = 3;
        let n: Vec<_> = named(ServiceId::MpcSolver, &c).collect();
        assert_eq!(n.len(), defs(ServiceId::MpcSolver).len());
        assert_eq!(n[0], ("solves", 41));
        assert_eq!(n[mpc::SKIPPED_REQUESTS], ("skipped_requests", 3));
        assert_eq!(named(ServiceId::Orchestrator, &c).count(), 0);
    }

    #[test]
    fn restarted_instances_add_up_by_kind() {
        let mut a = [0u64; HEARTBEAT_COUNTERS];
        let mut b = [0u64; HEARTBEAT_COUNTERS];
        a[driver::MISSED_COMMANDS] = 7;
        b[driver::MISSED_COMMANDS] = 2;
        a[driver::DAMPING_JOINTS] = 12;
        b[driver::DAMPING_JOINTS] = 0;
        a[driver::CHAIN_COMPUTE_MAX_US] = 900;
        b[driver::CHAIN_COMPUTE_MAX_US] = 300;
        let t = combine(ServiceId::CanDriver, &[a, b]);
        assert_eq!(t[driver::MISSED_COMMANDS], 9, "cumulative: summed");
        assert_eq!(t[driver::DAMPING_JOINTS], 0, "gauge: newest instance");
        assert_eq!(t[driver::CHAIN_COMPUTE_MAX_US], 900, "max over instances");
        assert_eq!(combine(ServiceId::CanDriver, &[]), [0; HEARTBEAT_COUNTERS]);
    }
}
