//! `nan:TOPIC@T` faults: one poisoned message (a NaN where a number must be) published on a
//! topic of the run. Its consumer must reject it and count the rejection; nothing of it may
//! reach the motors. The orchestrator publishes the poison from a port of its own (the
//! operator command's, or one opened for the fault: it takes the topic's second publisher
//! slot, which a restarted producer overlapping a hung one would otherwise use).

use crate::fault_watch::Count;
use anyhow::Result;
use sd_runtime::{Ipc, LatestPublisher};
use shm_types::{
    BodyStateV1, JointCommandV1, OperatorCommandV1, ServiceId, Zeroed, counters, topics,
};

/// The orchestrator's ports on the control chain's topics, opened only for a run with a
/// `nan:` fault on them.
#[derive(Default)]
pub struct PoisonPorts {
    joint: Option<LatestPublisher<JointCommandV1>>,
    body: Option<LatestPublisher<BodyStateV1>>,
}

impl PoisonPorts {
    /// Opens a port for every chain topic in `topics` (operator_command has one already).
    pub fn open(node: &iceoryx2::node::Node<Ipc>, wanted: &[PoisonTopic]) -> Result<PoisonPorts> {
        let mut p = PoisonPorts::default();
        if wanted.contains(&PoisonTopic::JointCommand) {
            p.joint = Some(LatestPublisher::new(node, &topics::JOINT_COMMAND)?);
        }
        if wanted.contains(&PoisonTopic::BodyState) {
            p.body = Some(LatestPublisher::new(node, &topics::BODY_STATE)?);
        }
        Ok(p)
    }

    /// Publishes the poisoned message of a chain topic for `tick` (false: no port for it).
    pub fn publish(&mut self, topic: PoisonTopic, tick: u64) -> Result<bool> {
        match (topic, &mut self.joint, &mut self.body) {
            (PoisonTopic::JointCommand, Some(p), _) => {
                p.publish(PoisonTopic::poison_joint_command(tick))?;
            }
            (PoisonTopic::BodyState, _, Some(p)) => {
                p.publish(PoisonTopic::poison_body_state(tick))?;
            }
            _ => return Ok(false),
        }
        Ok(true)
    }
}

/// A topic a `nan:` fault can poison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoisonTopic {
    /// `OperatorCommand` (the orchestrator is its publisher): vx = NaN; the planner must
    /// refuse it (`rejected_operator_commands`) and keep the previous command.
    OperatorCommand,
    /// `JointCommand` (the control chain's last message, to the driver): every target NaN;
    /// the driver's validator must refuse it (`rejected_inputs`) and hold the last good one.
    JointCommand,
    /// `BodyState` (the estimator's): position NaN; the planner's validator must refuse it
    /// (`rejected_inputs`): that tick has no command, the driver holds.
    BodyState,
}

impl PoisonTopic {
    /// Every topic a `nan:` fault knows, by its spec name.
    pub const ALL: [PoisonTopic; 3] = [
        PoisonTopic::OperatorCommand,
        PoisonTopic::JointCommand,
        PoisonTopic::BodyState,
    ];

    /// The name in a fault spec (`nan:operator_command@4`).
    pub fn name(self) -> &'static str {
        match self {
            PoisonTopic::OperatorCommand => "operator_command",
            PoisonTopic::JointCommand => "joint_command",
            PoisonTopic::BodyState => "body_state",
        }
    }

    /// Every name, for error messages.
    pub fn names() -> String {
        Self::ALL.map(Self::name).join(", ")
    }

    /// The topic of a spec name.
    pub fn from_name(name: &str) -> Option<PoisonTopic> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The service that consumes the topic and must reject the poison.
    pub fn consumer(self) -> ServiceId {
        match self {
            PoisonTopic::OperatorCommand | PoisonTopic::BodyState => ServiceId::GaitPlanner,
            PoisonTopic::JointCommand => ServiceId::CanDriver,
        }
    }

    /// The consumer's count of the rejection.
    pub fn rejection_counter(self) -> Count {
        match self {
            PoisonTopic::OperatorCommand => {
                Count::Slot(counters::planner::REJECTED_OPERATOR_COMMANDS)
            }
            PoisonTopic::JointCommand | PoisonTopic::BodyState => Count::RejectedInputs,
        }
    }

    /// The report's name of [`PoisonTopic::rejection_counter`].
    pub fn rejection_counter_name(self) -> &'static str {
        match self {
            PoisonTopic::OperatorCommand => "rejected_operator_commands",
            PoisonTopic::JointCommand | PoisonTopic::BodyState => "rejected_inputs",
        }
    }

    /// `good` poisoned: the same command with a NaN forward speed.
    pub fn poison_operator(good: OperatorCommandV1) -> OperatorCommandV1 {
        OperatorCommandV1 {
            vx_m_s: f64::NAN,
            ..good
        }
    }

    /// A joint command for `tick` whose every target is NaN (otherwise well-formed).
    pub fn poison_joint_command(tick: u64) -> JointCommandV1 {
        let mut c = JointCommandV1::zeroed();
        c.header.tick = tick;
        c.validity = shm_types::Validity::Valid.as_u8();
        c.q_des_rad = [f64::NAN; shm_types::NUM_JOINTS];
        c.tau_ff_nm = [f64::NAN; shm_types::NUM_JOINTS];
        c
    }

    /// A body state for `tick` with a NaN position (otherwise well-formed).
    pub fn poison_body_state(tick: u64) -> BodyStateV1 {
        let mut b = BodyStateV1::zeroed();
        b.header.tick = tick;
        b.validity = shm_types::Validity::Valid.as_u8();
        b.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
        b.p_world_m = [f64::NAN, 0.0, 0.25];
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Validate;

    #[test]
    fn names_round_trip_and_unknown_ones_are_none() {
        for t in PoisonTopic::ALL {
            assert_eq!(PoisonTopic::from_name(t.name()), Some(t));
        }
        assert_eq!(PoisonTopic::from_name("joint_commands"), None);
        assert!(PoisonTopic::names().contains("body_state"));
    }

    #[test]
    fn the_poisoned_operator_command_keeps_all_but_its_speed() {
        let mut good = OperatorCommandV1::zeroed();
        good.mode = 2;
        good.vy_m_s = 0.1;
        let bad = PoisonTopic::poison_operator(good);
        assert!(bad.vx_m_s.is_nan());
        assert_eq!((bad.mode, bad.vy_m_s), (2, 0.1));
    }

    #[test]
    fn the_poisoned_chain_messages_fail_only_on_their_nan() {
        // Well-formed but for the NaN: the validators must refuse them for that reason.
        let c = PoisonTopic::poison_joint_command(7);
        assert_eq!(c.header.tick, 7);
        let e = c.validate().expect_err("a NaN target");
        assert!(e.to_string().contains("q_des_rad"), "{e}");
        let mut fixed = c;
        fixed.q_des_rad = [0.0; 12];
        fixed.tau_ff_nm = [0.0; 12];
        assert!(fixed.validate().is_ok());
        let b = PoisonTopic::poison_body_state(7);
        let e = b.validate().expect_err("a NaN position");
        assert!(e.to_string().contains("p_world_m"), "{e}");
        let mut fixed = b;
        fixed.p_world_m = [0.0; 3];
        assert!(fixed.validate().is_ok());
    }
}
