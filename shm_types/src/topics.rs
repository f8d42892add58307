//! Every topic of a stairdog run: name, payload type, producer -> consumers, rate.
//!
//! Each topic is a "latest value" iceoryx2 publish-subscribe service (one publisher, history 1,
//! buffer 1 for the services' subscribers, safe overflow on; a recorder's subscriber buffers up
//! to `sd_runtime::RECORDER_BUFFER` samples) plus an event service *of the same name* whose notification
//! says "a new sample is there": consumers wait on the event (WaitSet), then read the newest
//! sample. Runs are isolated by the iceoryx2 prefix, not by these names (see `sd_runtime`).
//!
//! | topic | type | producer -> consumers | rate |
//! |---|---|---|---|
//! | `stairdog/sensor_frame` | SensorFrameV1 | can_driver -> contact_terrain, estimator, gait_planner | 500 Hz |
//! | `stairdog/contact_state` | ContactStateV1 | contact_terrain -> estimator, gait_planner | 500 Hz |
//! | `stairdog/terrain` | TerrainEstimateV1 | contact_terrain -> estimator, gait_planner | 500 Hz |
//! | `stairdog/body_state` | BodyStateV1 | estimator -> gait_planner, contact_terrain (k-1) | 500 Hz |
//! | `stairdog/gait_state` | GaitStateV1 | gait_planner -> contact_terrain (k-1) | 500 Hz |
//! | `stairdog/joint_command` | JointCommandV1 | gait_planner -> can_driver | 500 Hz |
//! | `stairdog/mpc_request` | MpcRequestV1 | gait_planner -> mpc_solver | 500/M Hz |
//! | `stairdog/mpc_solution` | MpcSolutionV1 | mpc_solver -> gait_planner | 500/M Hz |
//! | `stairdog/operator_command` | OperatorCommandV1 | orchestrator -> gait_planner | on change, 10 Hz |
//! | `stairdog/operator_request` | OperatorCommandV1 | `stairdog command` -> orchestrator (adopted as the operator command) | on demand |
//! | `stairdog/safety_command` | SafetyCommandV1 | orchestrator -> can_driver | on change, 10 Hz |
//! | `stairdog/heartbeat/<service>` | HeartbeatV2 | each service -> orchestrator | 10 Hz |
//! | `stairdog/sim/can_tx` | CanFrameBatchV1 | can_driver -> sim | 500 Hz |
//! | `stairdog/sim/can_rx` | CanFrameBatchV1 | sim -> can_driver | 500 Hz |
//! | `stairdog/sim/imu` | ImuSampleV1 | sim -> can_driver | 500 Hz |
//! | `stairdog/sim/ground_truth` | GroundTruthV1 | sim -> orchestrator, tests (never a controller) | 500 Hz |

use crate::*;
use core::marker::PhantomData;

/// A typed topic: its iceoryx2 service name and who uses it.
#[derive(Debug)]
pub struct Topic<T> {
    pub name: &'static str,
    pub producer: ServiceId,
    pub consumers: &'static [ServiceId],
    /// Nominal publish rate (Hz); 0 = on change.
    pub rate_hz: f64,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    const fn new(
        name: &'static str,
        producer: ServiceId,
        consumers: &'static [ServiceId],
        rate_hz: f64,
    ) -> Self {
        Topic {
            name,
            producer,
            consumers,
            rate_hz,
            _payload: PhantomData,
        }
    }
}

use ServiceId::*;

pub const SENSOR_FRAME: Topic<SensorFrameV1> = Topic::new(
    "stairdog/sensor_frame",
    CanDriver,
    &[ContactTerrain, Estimator, GaitPlanner],
    500.0,
);
pub const CONTACT_STATE: Topic<ContactStateV1> = Topic::new(
    "stairdog/contact_state",
    ContactTerrain,
    &[Estimator, GaitPlanner],
    500.0,
);
pub const TERRAIN: Topic<TerrainEstimateV1> = Topic::new(
    "stairdog/terrain",
    ContactTerrain,
    &[Estimator, GaitPlanner],
    500.0,
);
pub const BODY_STATE: Topic<BodyStateV1> = Topic::new(
    "stairdog/body_state",
    Estimator,
    &[GaitPlanner, ContactTerrain],
    500.0,
);
pub const GAIT_STATE: Topic<GaitStateV1> =
    Topic::new("stairdog/gait_state", GaitPlanner, &[ContactTerrain], 500.0);
pub const JOINT_COMMAND: Topic<JointCommandV1> =
    Topic::new("stairdog/joint_command", GaitPlanner, &[CanDriver], 500.0);
pub const MPC_REQUEST: Topic<MpcRequestV1> =
    Topic::new("stairdog/mpc_request", GaitPlanner, &[MpcSolver], 33.3);
pub const MPC_SOLUTION: Topic<MpcSolutionV1> =
    Topic::new("stairdog/mpc_solution", MpcSolver, &[GaitPlanner], 33.3);
pub const OPERATOR_COMMAND: Topic<OperatorCommandV1> = Topic::new(
    "stairdog/operator_command",
    Orchestrator,
    &[GaitPlanner],
    0.0,
);
/// A new operator command from `stairdog command` (a short-lived process of the orchestrator's
/// binary); the supervisor validates it and, if it is within the robot's range, publishes it on
/// [`OPERATOR_COMMAND`] from then on.
pub const OPERATOR_REQUEST: Topic<OperatorCommandV1> = Topic::new(
    "stairdog/operator_request",
    Orchestrator,
    &[Orchestrator],
    0.0,
);
pub const SAFETY_COMMAND: Topic<SafetyCommandV1> =
    Topic::new("stairdog/safety_command", Orchestrator, &[CanDriver], 10.0);
pub const SIM_CAN_TX: Topic<CanFrameBatchV1> =
    Topic::new("stairdog/sim/can_tx", CanDriver, &[Sim], 500.0);
pub const SIM_CAN_RX: Topic<CanFrameBatchV1> =
    Topic::new("stairdog/sim/can_rx", Sim, &[CanDriver], 500.0);
pub const SIM_IMU: Topic<ImuSampleV1> = Topic::new("stairdog/sim/imu", Sim, &[CanDriver], 500.0);
pub const SIM_GROUND_TRUTH: Topic<GroundTruthV1> =
    Topic::new("stairdog/sim/ground_truth", Sim, &[Orchestrator], 500.0);

/// The heartbeat topic of one service.
pub const fn heartbeat(service: ServiceId) -> Topic<HeartbeatV2> {
    let name = match service {
        CanDriver => "stairdog/heartbeat/can_driver",
        Estimator => "stairdog/heartbeat/estimator",
        ContactTerrain => "stairdog/heartbeat/contact_terrain",
        GaitPlanner => "stairdog/heartbeat/gait_planner",
        MpcSolver => "stairdog/heartbeat/mpc_solver",
        Sim => "stairdog/heartbeat/sim",
        Orchestrator => "stairdog/heartbeat/orchestrator",
    };
    Topic::new(name, service, &[Orchestrator], 10.0)
}

/// Heartbeat rate every service publishes at (wall time).
pub const HEARTBEAT_HZ: f64 = 10.0;

/// Names of every data topic (for listings and cleanup).
pub const ALL_DATA_TOPICS: &[&str] = &[
    SENSOR_FRAME.name,
    CONTACT_STATE.name,
    TERRAIN.name,
    BODY_STATE.name,
    GAIT_STATE.name,
    JOINT_COMMAND.name,
    MPC_REQUEST.name,
    MPC_SOLUTION.name,
    OPERATOR_COMMAND.name,
    OPERATOR_REQUEST.name,
    SAFETY_COMMAND.name,
    SIM_CAN_TX.name,
    SIM_CAN_RX.name,
    SIM_IMU.name,
    SIM_GROUND_TRUTH.name,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_are_unique_and_producers_do_not_consume_their_own_topic() {
        let mut names: Vec<&str> = ALL_DATA_TOPICS.to_vec();
        for s in ServiceId::ALL {
            names.push(heartbeat(*s).name);
        }
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate topic name");
        assert!(!SENSOR_FRAME.consumers.contains(&SENSOR_FRAME.producer));
        assert!(!SIM_GROUND_TRUTH.consumers.iter().any(|c| matches!(
            c,
            CanDriver | Estimator | ContactTerrain | GaitPlanner | MpcSolver
        )));
    }
}
