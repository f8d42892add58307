//! What tells that a fault was noticed, for the faults no supervisor event reports: a counter
//! of the service that must notice it, from that service's heartbeats. A fault is detected
//! once the counter grew past its value at the injection; when the service also keeps the tick
//! of its newest entry or episode (`entry_tick`, at or after the injection), the detection is
//! dated to that tick, else to the sim
//! tick at which the orchestrator saw the heartbeat (heartbeats come at 10 Hz: up to ~50 ticks
//! late in realtime).

use crate::faults::FaultSpec;
use shm_types::counters::{driver, estimator, planner};
use shm_types::{HeartbeatV2, ServiceId, SimFaultKind};

/// Where the count is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    /// A cumulative slot of the heartbeat's service-specific counters.
    Slot(usize),
    /// The heartbeat's `rejected_inputs`: messages its validators refused, any topic.
    RejectedInputs,
}

/// The counter that tells a fault was noticed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watch {
    pub service: ServiceId,
    pub counter: Count,
    /// The name the report gives it.
    pub name: &'static str,
    /// A gauge with the tick of the newest entry counted by `counter`, or (for counters that
    /// grow every few ticks while the fault lasts) the tick the newest episode of them began.
    pub entry_tick: Option<usize>,
    /// A gauge with the tick the newest episode ended at (the service saw the fault go).
    pub end_tick: Option<usize>,
}

impl Watch {
    /// The count in a heartbeat of the watched service.
    pub fn value(&self, hb: &HeartbeatV2) -> u64 {
        match self.counter {
            Count::Slot(i) => hb.counters[i],
            Count::RejectedInputs => hb.rejected_inputs,
        }
    }
}

/// The watch of `spec`; None for process faults (the supervisor reports those).
pub fn watch(spec: &FaultSpec) -> Option<Watch> {
    let w = |service, counter, name, entry_tick, end_tick| Watch {
        service,
        counter,
        name,
        entry_tick,
        end_tick,
    };
    match spec {
        FaultSpec::Kill { .. } | FaultSpec::Stop { .. } => None,
        // A slow solver: the planner goes without its answers; a slow chain stage: the chain's
        // compute goes over the driver's command budget.
        FaultSpec::Slow {
            target: ServiceId::MpcSolver,
            ..
        } => Some(w(
            ServiceId::GaitPlanner,
            Count::Slot(planner::MPC_FALLBACK_TICKS),
            "mpc_fallback_ticks",
            None,
            None,
        )),
        FaultSpec::Slow { .. } => Some(w(
            ServiceId::CanDriver,
            Count::Slot(driver::CHAIN_OVER_BUDGET_TICKS),
            "chain_over_budget_ticks",
            None,
            None,
        )),
        FaultSpec::Nan { topic, .. } => Some(w(
            topic.consumer(),
            topic.rejection_counter(),
            topic.rejection_counter_name(),
            None,
            None,
        )),
        FaultSpec::Sim(s) => Some(match s.kind {
            SimFaultKind::ImuFreeze { .. } => w(
                ServiceId::Estimator,
                Count::Slot(estimator::IMU_FROZEN_ENTRIES),
                "imu_frozen_entries",
                Some(estimator::IMU_FROZEN_ENTRY_TICK),
                Some(estimator::IMU_THAW_TICK),
            ),
            // Lost replies: a joint silent for the driver's motor timeout makes its leg
            // unhealthy (a lone lost frame is not noticed: the next tick's reply covers it).
            SimFaultKind::CanDrop { .. } => w(
                ServiceId::CanDriver,
                Count::Slot(driver::UNHEALTHY_LEG_TICKS),
                "unhealthy_leg_ticks",
                Some(driver::UNHEALTHY_EPISODE_TICK),
                None,
            ),
            SimFaultKind::CanCorrupt { .. } => w(
                ServiceId::CanDriver,
                Count::Slot(driver::REJECTED_FRAMES),
                "rejected_frames",
                Some(driver::REJECTED_FRAMES_EPISODE_TICK),
                None,
            ),
            SimFaultKind::MotorFault { .. } => w(
                ServiceId::CanDriver,
                Count::Slot(driver::MOTOR_FAULT_ENTRIES),
                "motor_fault_entries",
                Some(driver::MOTOR_FAULT_ENTRY_TICK),
                None,
            ),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_counter_watched_is_a_cumulative_counter_of_its_service_and_named_so() {
        use shm_types::counters::{CounterKind, defs};
        for spec in [
            "nan:operator_command@1",
            "nan:joint_command@1",
            "nan:body_state@1",
            "imu_freeze@1+1",
            "can_drop:0@1+1:0.5",
            "can_corrupt:0@1+1:0.5",
            "motor_fault:FL_knee@1",
            "slow:estimator@1+1:3",
            "slow:mpc_solver@1+1:30",
        ] {
            let f: FaultSpec = spec.parse().expect("spec");
            let w = watch(&f).expect("watched");
            if let Count::Slot(i) = w.counter {
                let d = defs(w.service)
                    .iter()
                    .find(|d| d.index == i)
                    .expect("defined");
                assert_eq!(d.kind, CounterKind::Cumulative, "{spec}");
                assert_eq!(d.name, w.name, "{spec}");
            } else {
                assert_eq!(w.name, "rejected_inputs", "{spec}");
            }
            for g in [w.entry_tick, w.end_tick].into_iter().flatten() {
                let d = defs(w.service)
                    .iter()
                    .find(|d| d.index == g)
                    .expect("gauge");
                assert_eq!(d.kind, CounterKind::Gauge, "{spec}");
            }
        }
        assert!(watch(&"kill:estimator@1".parse().expect("spec")).is_none());
    }
}
