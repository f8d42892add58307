//! One tick's chain from the message headers, and what the profile makes of it: the stage
//! latencies, each service's step compute, and whether `JointCommand(k)` reached the driver
//! by its deadline (and if not, which stage made it late). Pure: fed with headers, no clock.

use shm_types::Header;

/// The stages of a tick, each ending when its service publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sensor sample -> SensorFrame(k) published (the driver's wake-up and decode).
    Driver = 0,
    /// SensorFrame(k) -> ContactState(k).
    ContactTerrain = 1,
    /// ContactState(k) -> BodyState(k).
    Estimator = 2,
    /// BodyState(k) -> JointCommand(k).
    GaitPlanner = 3,
    /// JointCommand(k) -> the command frames on the bus (the driver received it and sent).
    DriverCommand = 4,
}

/// Stages before the command deadline (the ones that can make JointCommand(k) late).
pub const CHAIN_STAGES: usize = 4;
/// Every stage, in chain order.
pub const STAGES: [Stage; 5] = [
    Stage::Driver,
    Stage::ContactTerrain,
    Stage::Estimator,
    Stage::GaitPlanner,
    Stage::DriverCommand,
];

impl Stage {
    /// The stage's name in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Driver => "driver",
            Stage::ContactTerrain => "contact_terrain",
            Stage::Estimator => "estimator",
            Stage::GaitPlanner => "gait_planner",
            Stage::DriverCommand => "driver_command",
        }
    }
}

/// The messages of one tick the observer saw (`None`: not seen for this tick).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TickHeaders {
    pub tick: u64,
    pub sensor: Option<Header>,
    pub contact: Option<Header>,
    pub body: Option<Header>,
    pub command: Option<Header>,
    /// The driver's CAN batch of the tick (the command frames on the bus).
    pub frames: Option<Header>,
    /// Sensor, contact, body, command: a message of this tick may have been published but the
    /// observer never saw it (a newer one overwrote it first).
    pub unseen: [bool; CHAIN_STAGES],
}

/// Why a tick missed its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// This stage was slowest against its usual latency (its message came, late).
    Late(Stage),
    /// This stage's message of the tick never came: the chain broke there.
    Missing(Stage),
    /// The observer lost this stage's message (overwritten before it woke): unknown.
    Unobserved(Stage),
}

/// What one tick's headers say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickFigures {
    pub tick: u64,
    /// Latency of each stage (ns), where both of its ends were seen.
    pub stage_ns: [Option<u64>; 5],
    /// Sensor sample -> command frames on the bus (ns).
    pub e2e_ns: Option<u64>,
    /// Step compute of driver, contact_terrain, estimator, gait_planner this tick (ns), from
    /// the chain's `compute_ns` (each header carries the chain's sum so far).
    pub compute_ns: [Option<u64>; 4],
    /// The command arrived after the deadline, or never.
    pub missed: bool,
    /// Sensor, contact, body, command: seen by the observer.
    pub present: [bool; CHAIN_STAGES],
    /// Sensor, contact, body, command: not seen, maybe published (see `TickHeaders::unseen`).
    pub unseen: [bool; CHAIN_STAGES],
}

/// `a - b` of two publish times, if both are known.
fn gap(a: Option<u64>, b: Option<u64>) -> Option<u64> {
    Some(a?.saturating_sub(b?))
}

impl TickHeaders {
    /// The tick's figures against a command deadline of `deadline_ns` after the driver's tick
    /// start (the SensorFrame's publication minus the driver's own decode time).
    pub fn figures(&self, deadline_ns: u64) -> TickFigures {
        let p = |h: &Option<Header>| h.map(|h| h.t_publish_ns);
        let c = |h: &Option<Header>| h.map(|h| h.compute_ns);
        let t_sensor = self.sensor.map(|h| h.t_sensor_ns);
        let stage_ns = [
            gap(p(&self.sensor), t_sensor),
            gap(p(&self.contact), p(&self.sensor)),
            gap(p(&self.body), p(&self.contact)),
            gap(p(&self.command), p(&self.body)),
            // Frames sent before the command came (a miss) did not carry it: no such stage.
            gap(p(&self.frames), p(&self.command)).filter(|_| p(&self.frames) >= p(&self.command)),
        ];
        let driver_compute = match (c(&self.sensor), gap(c(&self.frames), c(&self.command))) {
            (Some(decode), Some(send)) => Some(decode + send),
            _ => None,
        };
        let compute_ns = [
            driver_compute,
            gap(c(&self.contact), c(&self.sensor)),
            gap(c(&self.body), c(&self.contact)),
            gap(c(&self.command), c(&self.body)),
        ];
        let tick_start = self
            .sensor
            .map(|h| h.t_publish_ns.saturating_sub(h.compute_ns));
        let missed = match (p(&self.command), tick_start) {
            (Some(cmd), Some(t0)) => cmd > t0 + deadline_ns,
            // A command the observer may have missed is not judged a miss.
            (None, Some(_)) => !self.unseen[Stage::GaitPlanner as usize],
            // Without the tick's SensorFrame nothing is known of its deadline.
            (_, None) => false,
        };
        let present = [
            self.sensor.is_some(),
            self.contact.is_some(),
            self.body.is_some(),
            self.command.is_some(),
        ];
        TickFigures {
            tick: self.tick,
            stage_ns,
            e2e_ns: gap(p(&self.frames), t_sensor),
            compute_ns,
            missed,
            present,
            unseen: self.unseen,
        }
    }
}

impl TickFigures {
    /// The stage that made a missed tick late: the first stage whose message never came, else
    /// the chain stage furthest above its usual latency (`usual_ns[stage]`, e.g. the run's
    /// median so far). `None` for a tick in time.
    pub fn cause(&self, usual_ns: &[u64; CHAIN_STAGES]) -> Option<Cause> {
        if !self.missed {
            return None;
        }
        // Message i ends stage i (sensor: driver, ..., command: gait_planner).
        if let Some(i) = (0..CHAIN_STAGES).find(|&i| !self.present[i]) {
            return Some(if self.unseen[i] {
                Cause::Unobserved(STAGES[i])
            } else {
                Cause::Missing(STAGES[i])
            });
        }
        (0..CHAIN_STAGES)
            .max_by_key(|&i| self.stage_ns[i].unwrap_or(0).saturating_sub(usual_ns[i]) as i128)
            .map(|i| Cause::Late(STAGES[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(tick: u64, t_sensor_ns: u64, t_publish_ns: u64, compute_ns: u64) -> Option<Header> {
        Some(Header {
            tick,
            t_sensor_ns,
            t_publish_ns,
            seq: tick,
            compute_ns,
        })
    }

    /// A tick sampled at 1000 ns: the driver publishes at +50 us (10 us decode), contact
    /// terrain at +100, the estimator at +160, the planner at `cmd_at`, frames 20 us later.
    fn chain(cmd_at: u64) -> TickHeaders {
        let t = 1000;
        TickHeaders {
            tick: 7,
            sensor: h(7, t, t + 50_000, 10_000),
            contact: h(7, t, t + 100_000, 30_000),
            body: h(7, t, t + 160_000, 55_000),
            command: h(7, t, t + cmd_at, 80_000),
            frames: h(7, t, t + cmd_at + 20_000, 85_000),
            unseen: [false; 4],
        }
    }

    #[test]
    fn stage_latencies_and_compute_from_the_headers() {
        let f = chain(230_000).figures(1_600_000);
        assert_eq!(
            f.stage_ns,
            [
                Some(50_000),
                Some(50_000),
                Some(60_000),
                Some(70_000),
                Some(20_000)
            ]
        );
        assert_eq!(f.e2e_ns, Some(250_000));
        // Driver: 10 us decode + 5 us from the command to the frames.
        assert_eq!(
            f.compute_ns,
            [Some(15_000), Some(20_000), Some(25_000), Some(25_000)]
        );
        assert!(!f.missed);
        assert_eq!(f.cause(&[0; 4]), None);
        // Frames that went out before a late command did not carry it.
        let mut late = chain(230_000);
        late.frames = h(7, 1000, 1000 + 200_000, 20_000);
        assert_eq!(late.figures(1_600_000).stage_ns[4], None);
    }

    #[test]
    fn a_late_command_is_a_miss_blamed_on_the_stage_furthest_above_its_usual() {
        // The tick started at 1000 + 50 us - 10 us; deadline 1.6 ms later.
        let f = chain(40_000 + 1_600_000 + 1).figures(1_600_000);
        assert!(f.missed);
        // The planner took 1.48 ms against a usual 70 us.
        let usual = [50_000, 50_000, 60_000, 70_000];
        assert_eq!(f.cause(&usual), Some(Cause::Late(Stage::GaitPlanner)));
        // Just in time is not a miss.
        assert!(!chain(40_000 + 1_600_000).figures(1_600_000).missed);
        // Compared with its usual latency, not in absolute terms: a driver stage usually at
        // 10 us that took 50 us is further above its usual than a planner at 1.48 ms whose
        // usual is 1.5 ms.
        let usual = [10_000, 50_000, 60_000, 1_500_000];
        assert_eq!(f.cause(&usual), Some(Cause::Late(Stage::Driver)));
    }

    #[test]
    fn a_missing_message_breaks_the_chain_at_its_stage() {
        let mut t = chain(230_000);
        t.body = None;
        t.command = None;
        let f = t.figures(1_600_000);
        assert!(f.missed, "no command for the tick");
        assert_eq!(f.stage_ns[2], None);
        assert_eq!(f.cause(&[0; 4]), Some(Cause::Missing(Stage::Estimator)));
        // A body state the observer lost is unknown, not missing.
        t.unseen[2] = true;
        assert_eq!(
            t.figures(1_600_000).cause(&[0; 4]),
            Some(Cause::Unobserved(Stage::Estimator))
        );
        // A command it lost is not judged a miss at all.
        t.unseen[3] = true;
        assert!(!t.figures(1_600_000).missed);
        t.unseen = [false; 4];
        // Without the SensorFrame nothing is judged.
        t.sensor = None;
        assert!(!t.figures(1_600_000).missed);
    }
}
