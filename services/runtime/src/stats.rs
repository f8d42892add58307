//! Loop counters published in heartbeats (no logging per cycle).

use shm_types::{HeartbeatV1, ServiceId, ServiceState, Zeroed};

/// Per-service loop statistics.
#[derive(Debug, Clone)]
pub struct LoopStats {
    pub cycles: u64,
    pub last_step_ns: u64,
    pub max_step_ns: u64,
    pub overruns: u64,
    pub stale_inputs: u64,
    pub rejected_inputs: u64,
    /// Service-specific counters (meaning documented by each service).
    pub counters: [u64; 8],
    pub state: ServiceState,
    /// Step time above which a cycle counts as an overrun.
    pub budget_ns: u64,
}

impl LoopStats {
    /// New statistics with an overrun budget.
    pub fn new(budget_ns: u64) -> Self {
        LoopStats {
            cycles: 0,
            last_step_ns: 0,
            max_step_ns: 0,
            overruns: 0,
            stale_inputs: 0,
            rejected_inputs: 0,
            counters: [0; 8],
            state: ServiceState::Starting,
            budget_ns,
        }
    }

    /// Records one step's duration.
    pub fn record_step(&mut self, step_ns: u64) {
        self.cycles += 1;
        self.last_step_ns = step_ns;
        self.max_step_ns = self.max_step_ns.max(step_ns);
        if step_ns > self.budget_ns {
            self.overruns += 1;
        }
    }

    /// Fills a heartbeat message (header set by the publisher).
    pub fn to_heartbeat(&self, service: ServiceId) -> HeartbeatV1 {
        let mut hb = HeartbeatV1::zeroed();
        hb.cycles = self.cycles;
        hb.last_step_ns = self.last_step_ns;
        hb.max_step_ns = self.max_step_ns;
        hb.overruns = self.overruns;
        hb.stale_inputs = self.stale_inputs;
        hb.rejected_inputs = self.rejected_inputs;
        hb.counters = self.counters;
        hb.pid = std::process::id();
        hb.service = service.as_u8();
        hb.state = self.state.as_u8();
        hb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overruns_and_max_are_tracked() {
        let mut s = LoopStats::new(1000);
        s.record_step(500);
        s.record_step(1500);
        s.record_step(700);
        assert_eq!(
            (s.cycles, s.overruns, s.max_step_ns, s.last_step_ns),
            (3, 1, 1500, 700)
        );
        let hb = s.to_heartbeat(ServiceId::Estimator);
        assert_eq!(hb.service, ServiceId::Estimator.as_u8());
        assert_eq!(hb.pid, std::process::id());
    }
}
