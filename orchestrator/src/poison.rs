//! `nan:TOPIC@T` faults: one poisoned message (a NaN where a number must be) published on a
//! topic of the run. Its consumer must reject it and count the rejection; nothing of it may
//! reach the motors. The orchestrator publishes the poison from a port it owns already.

use shm_types::{OperatorCommandV1, ServiceId, counters};

/// A topic a `nan:` fault can poison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoisonTopic {
    /// `OperatorCommand` (the orchestrator is its publisher): vx = NaN; the planner must
    /// refuse it (`rejected_operator_commands`) and keep the previous command.
    OperatorCommand,
}

impl PoisonTopic {
    /// Every topic a `nan:` fault knows, by its spec name.
    pub const ALL: [PoisonTopic; 1] = [PoisonTopic::OperatorCommand];

    /// The name in a fault spec (`nan:operator_command@4`).
    pub fn name(self) -> &'static str {
        match self {
            PoisonTopic::OperatorCommand => "operator_command",
        }
    }

    /// The topic of a spec name.
    pub fn from_name(name: &str) -> Option<PoisonTopic> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The service that consumes the topic and must reject the poison.
    pub fn consumer(self) -> ServiceId {
        match self {
            PoisonTopic::OperatorCommand => ServiceId::GaitPlanner,
        }
    }

    /// The consumer's heartbeat counter (cumulative) that counts the rejection.
    pub fn rejection_counter(self) -> usize {
        match self {
            PoisonTopic::OperatorCommand => counters::planner::REJECTED_OPERATOR_COMMANDS,
        }
    }

    /// `good` poisoned: the same command with a NaN forward speed.
    pub fn poison_operator(good: OperatorCommandV1) -> OperatorCommandV1 {
        OperatorCommandV1 {
            vx_m_s: f64::NAN,
            ..good
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Zeroed;

    #[test]
    fn names_round_trip_and_unknown_ones_are_none() {
        for t in PoisonTopic::ALL {
            assert_eq!(PoisonTopic::from_name(t.name()), Some(t));
        }
        assert_eq!(PoisonTopic::from_name("joint_commands"), None);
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
}
