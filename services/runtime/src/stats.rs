//! Loop counters published in heartbeats (no logging per cycle).

use shm_types::{HeartbeatV2, ServiceId, ServiceState, Zeroed};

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
    pub counters: [u64; shm_types::HEARTBEAT_COUNTERS],
    pub state: ServiceState,
    /// Step time above which a cycle counts as an overrun.
    pub budget_ns: u64,
    /// CLOCK_MONOTONIC time the current step began (set by the loop before each step).
    pub step_start_ns: u64,
    /// Time of the current step spent waiting for another process (not compute), ns.
    pub step_wait_ns: u64,
    /// An injected slow-down (`--fault-slow`), None in every ordinary run.
    pub slow: Option<crate::slow::SlowStep>,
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
            counters: [0; shm_types::HEARTBEAT_COUNTERS],
            state: ServiceState::Starting,
            budget_ns,
            step_start_ns: 0,
            step_wait_ns: 0,
            slow: None,
        }
    }

    /// Fault injection: sleeps inside the step of `tick` if a `--fault-slow` window covers it
    /// (counted as this step's compute, as a slow computation would be). A no-op otherwise.
    pub fn slow_step(&mut self, tick: u64) {
        if let Some(d) = self.slow.and_then(|s| s.delay(tick)) {
            std::thread::sleep(d);
        }
    }

    /// Marks the start of a step at `now_ns`.
    pub fn begin_step(&mut self, now_ns: u64) {
        self.step_start_ns = now_ns;
        self.step_wait_ns = 0;
    }

    /// Compute time of the current step up to `now_ns`: elapsed minus waits.
    pub fn step_compute_ns(&self, now_ns: u64) -> u64 {
        now_ns
            .saturating_sub(self.step_start_ns)
            .saturating_sub(self.step_wait_ns)
    }

    /// `compute_ns` for a message derived from an input with `upstream_compute_ns`: the chain's
    /// compute so far plus this step's (see `Header::compute_ns`).
    pub fn chain_compute_ns(&self, upstream_compute_ns: u64) -> u64 {
        upstream_compute_ns.saturating_add(self.step_compute_ns(crate::clock::now_ns()))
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
    pub fn to_heartbeat(&self, service: ServiceId) -> HeartbeatV2 {
        let mut hb = HeartbeatV2::zeroed();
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
    fn step_compute_excludes_waits() {
        let mut s = LoopStats::new(1000);
        s.begin_step(10_000);
        s.step_wait_ns = 300;
        assert_eq!(s.step_compute_ns(11_000), 700);
        // A new step forgets the previous step's waits.
        s.begin_step(20_000);
        assert_eq!(s.step_compute_ns(20_500), 500);
        // Clock readings before the start never underflow.
        assert_eq!(s.step_compute_ns(19_000), 0);
    }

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
