//! The profile's observer: an extra subscriber of the run's topics on the orchestrator's side
//! (the services do nothing more for it). It wakes when the driver sends a tick's command
//! frames or the planner publishes a command, reads the newest header of each topic, gathers
//! each tick's chain in a ring and judges the tick once it is complete (or `FINAL_LAG_TICKS`
//! later). It also reads the service processes' CPU time and RSS from /proc a few times a second.

use super::deadline::DeadlineStats;
use super::procstat::{self, ProcSample};
use super::ticks::{Cause, TickHeaders};
use anyhow::{Context, Result, anyhow};
use iceoryx2::prelude::{
    CallbackProgression, SignalHandlingMode, SynchronousMultiplexing, WaitSetBuilder, ZeroCopySend,
};
use sd_runtime::percentile::Percentiles;
use sd_runtime::{Flavour, HasHeader, LatestSubscriber, Received, doorbell, open_node_as};
use shm_types::{Header, Validate, topics};
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Ticks gathered at once (a chain later than this is judged incomplete).
const RING_TICKS: usize = 64;
/// A tick is judged this many ticks after the newest frames (a late command still counts).
const FINAL_LAG_TICKS: u64 = 8;
/// /proc is read this often.
const PROC_PERIOD: Duration = Duration::from_millis(500);
/// The live figures (`ObserverConfig::live`) are copied this often.
const LIVE_PERIOD: Duration = Duration::from_millis(100);
/// The driver's command deadline after its tick start (can_driver's COMMAND_DEADLINE).
pub const COMMAND_DEADLINE_NS: u64 = 1_600_000;

/// What the observer is told.
#[derive(Debug, Clone)]
pub struct ObserverConfig {
    pub prefix: String,
    /// Ticks from the first one seen that are left out (start-up, stand-up transients).
    pub warmup_ticks: u64,
    /// Ticks of the per-tick timeline kept for the picture.
    pub timeline_ticks: usize,
    /// The processes to read from /proc: (service name, pid).
    pub pids: Vec<(String, u32)>,
    /// Where the deadline figures so far are copied twice a second (`stairdog status`).
    pub live: Option<Arc<Mutex<LiveDeadline>>>,
}

/// The deadline figures so far, for a live display.
#[derive(Debug, Clone, Default)]
pub struct LiveDeadline {
    pub ticks: u64,
    pub misses: u64,
    /// (stage, late, missing, not observed) per chain stage.
    pub by_stage: Vec<(&'static str, u64, u64, u64)>,
    pub rolling_miss_rate: f64,
    pub max_rolling_miss_rate: f64,
    /// (tick, e2e us, cause) of the worst missed ticks, worst first.
    pub worst: Vec<(u64, Option<f64>, String)>,
    pub e2e_p50_us: Option<f64>,
    pub e2e_p99_us: Option<f64>,
    pub lost_samples: u64,
}

impl LiveDeadline {
    fn of(d: &DeadlineStats, lost: &Lost) -> Self {
        let q = |x: f64| d.e2e.quantile(x).map(|v| v as f64 / 1e3);
        LiveDeadline {
            ticks: d.ticks,
            misses: d.misses,
            by_stage: d.misses_by_stage().collect(),
            rolling_miss_rate: d.rolling_miss_rate(),
            max_rolling_miss_rate: f64::from(d.max_window_misses)
                / super::deadline::WINDOW_TICKS as f64,
            worst: d
                .worst
                .iter()
                .take(3)
                .map(|w| {
                    let cause = match w.cause {
                        Some(Cause::Late(s)) => format!("{} late", s.name()),
                        Some(Cause::Missing(s)) => format!("{} missing", s.name()),
                        Some(Cause::Unobserved(s)) => format!("{} not observed", s.name()),
                        None => "?".to_owned(),
                    };
                    (
                        w.figures.tick,
                        w.figures.e2e_ns.map(|v| v as f64 / 1e3),
                        cause,
                    )
                })
                .collect(),
            e2e_p50_us: q(0.5),
            e2e_p99_us: q(0.99),
            lost_samples: lost.sensor_frame
                + lost.contact_state
                + lost.body_state
                + lost.joint_command
                + lost.can_tx,
        }
    }
}

/// One process's CPU time over the profiled ticks.
#[derive(Debug, Clone)]
pub struct ProcFigures {
    pub name: String,
    pub pid: u32,
    /// (tick, sample) at the end of the warm-up and at the newest reading.
    pub first: Option<(u64, ProcSample)>,
    pub last: Option<(u64, ProcSample)>,
    pub max_rss_mb: f64,
}

impl ProcFigures {
    /// CPU time per tick (us) between the first and last reading.
    pub fn cpu_per_tick_us(&self) -> Option<f64> {
        let ((t0, a), (t1, b)) = (self.first?, self.last?);
        (t1 > t0).then(|| (b.cpu_s - a.cpu_s) * 1e6 / (t1 - t0) as f64)
    }
}

/// Samples of each topic the observer never saw (a newer one overwrote it first).
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Lost {
    pub sensor_frame: u64,
    pub contact_state: u64,
    pub body_state: u64,
    pub joint_command: u64,
    pub can_tx: u64,
    pub mpc_request: u64,
    pub mpc_solution: u64,
}

/// Everything observed.
#[derive(Debug)]
pub struct Observed {
    pub deadline: DeadlineStats,
    /// MpcRequest published -> MpcSolution published (ns).
    pub mpc_latency: Percentiles,
    /// The solver's own solve time (ns).
    pub mpc_solve: Percentiles,
    pub procs: Vec<ProcFigures>,
    pub lost: Lost,
    /// Ticks judged before the warm-up ended (not in the figures).
    pub warmup_ticks_seen: u64,
}

/// Starts the observer thread over the iceoryx2 flavour `S` of the run (`Ipc`: the processes;
/// `Local`: the single-process pipeline); it runs until `stop` is set.
pub fn spawn<S: Flavour>(cfg: ObserverConfig, stop: Arc<AtomicBool>) -> JoinHandle<Result<Observed>>
where
    sd_runtime::Listener<S>: SynchronousMultiplexing,
{
    std::thread::spawn(move || observe::<S>(&cfg, &stop))
}

/// A subscriber with the sequence number of its last sample (to count the ones never seen).
struct Tracked<T: Debug + ZeroCopySend + 'static, S: Flavour> {
    sub: LatestSubscriber<T, S>,
    last_seq: u64,
    last_tick: u64,
}

impl<T: Debug + ZeroCopySend + Copy + HasHeader + Validate + 'static, S: Flavour> Tracked<T, S> {
    fn new(node: &iceoryx2::node::Node<S>, t: &topics::Topic<T>) -> Result<Self> {
        Ok(Tracked {
            sub: LatestSubscriber::new(node, t)
                .with_context(|| format!("subscribing {}", t.name))?,
            last_seq: 0,
            last_tick: 0,
        })
    }

    /// The newest sample if new, and the ticks after the previous sample's that may have had a
    /// sample the observer lost (samples skipped by seq are added to `lost`): empty when none
    /// was skipped.
    fn poll(&mut self, lost: &mut u64) -> Option<(T, std::ops::Range<u64>)> {
        let Received::New(m) = self.sub.receive() else {
            return None;
        };
        let (seq, tick) = (m.header().seq, m.header().tick);
        let mut unseen = 0..0;
        if self.last_seq != 0 && seq > self.last_seq + 1 {
            *lost += seq - self.last_seq - 1;
            unseen = self.last_tick + 1..tick;
        }
        self.last_seq = seq;
        self.last_tick = tick;
        Some((m, unseen))
    }
}

/// Which field of a tick's headers a topic fills.
#[derive(Clone, Copy)]
enum Slot {
    Sensor,
    Contact,
    Body,
    Command,
    Frames,
}

impl Slot {
    /// Index in `TickHeaders::unseen` (the frames are not part of the chain's deadline).
    fn chain_index(self) -> Option<usize> {
        match self {
            Slot::Sensor => Some(0),
            Slot::Contact => Some(1),
            Slot::Body => Some(2),
            Slot::Command => Some(3),
            Slot::Frames => None,
        }
    }
}

/// The ring of ticks being gathered and the figures of the judged ones.
struct Gather {
    ring: [TickHeaders; RING_TICKS],
    /// The next tick to judge (0 until the first frames arrive).
    next: u64,
    first_tick: u64,
    warmup_ticks: u64,
    warmup_seen: u64,
    stats: DeadlineStats,
}

impl Gather {
    fn new(warmup_ticks: u64, timeline_ticks: usize) -> Self {
        Gather {
            ring: [TickHeaders::default(); RING_TICKS],
            next: 0,
            first_tick: 0,
            warmup_ticks,
            warmup_seen: 0,
            stats: DeadlineStats::new(timeline_ticks),
        }
    }

    fn put(&mut self, slot: Slot, h: Header, unseen: std::ops::Range<u64>) {
        // Ticks whose sample of this topic the observer may have lost (at most a ring's).
        let from = unseen
            .start
            .max(unseen.end.saturating_sub(RING_TICKS as u64));
        for t in from..unseen.end {
            if let (Some(r), Some(i)) = (self.record(t), slot.chain_index()) {
                r.unseen[i] = true;
            }
        }
        let t = h.tick;
        let Some(r) = self.record(t) else {
            return;
        };
        let field = match slot {
            Slot::Sensor => &mut r.sensor,
            Slot::Contact => &mut r.contact,
            Slot::Body => &mut r.body,
            Slot::Command => &mut r.command,
            Slot::Frames => &mut r.frames,
        };
        *field = Some(h);
    }

    /// The record of tick `t` being gathered (`None`: already judged, or before the start).
    fn record(&mut self, t: u64) -> Option<&mut TickHeaders> {
        if self.next == 0 || t < self.next {
            return None;
        }
        // A tick a whole ring ahead: judge what is in the way first.
        if t >= self.next.saturating_add(RING_TICKS as u64) {
            self.judge_up_to(t - (RING_TICKS as u64 - 1));
        }
        let r = &mut self.ring[(t % RING_TICKS as u64) as usize];
        if r.tick != t {
            *r = TickHeaders {
                tick: t,
                ..TickHeaders::default()
            };
        }
        Some(r)
    }

    /// Judges every tick before `end`.
    fn judge_up_to(&mut self, end: u64) {
        // The ring holds no tick a whole ring past `next`: judge what it holds, then jump.
        let held_end = end.min(self.next.saturating_add(RING_TICKS as u64));
        while self.next < held_end {
            let t = self.next;
            let r = self.ring[(t % RING_TICKS as u64) as usize];
            // A tick of which nothing at all was seen is not judged (the observer was away).
            if r.tick == t {
                if t < self.first_tick + self.warmup_ticks {
                    self.warmup_seen += 1;
                } else {
                    self.stats.add(&r.figures(COMMAND_DEADLINE_NS));
                }
            }
            self.next += 1;
        }
        self.next = self.next.max(end);
    }

    /// The driver sent tick `t`'s frames: ticks `FINAL_LAG_TICKS` older are complete.
    fn frames_sent(&mut self, t: u64) {
        if self.next == 0 {
            self.next = t;
            self.first_tick = t;
        }
        self.judge_up_to(t.saturating_sub(FINAL_LAG_TICKS));
    }

    fn profiling(&self) -> bool {
        self.next != 0 && self.next >= self.first_tick + self.warmup_ticks
    }
}

fn observe<S: Flavour>(cfg: &ObserverConfig, stop: &AtomicBool) -> Result<Observed>
where
    sd_runtime::Listener<S>: SynchronousMultiplexing,
{
    let node = open_node_as::<S>(&cfg.prefix, "profile")?;
    let mut sensor = Tracked::new(&node, &topics::SENSOR_FRAME)?;
    let mut contact = Tracked::new(&node, &topics::CONTACT_STATE)?;
    let mut body = Tracked::new(&node, &topics::BODY_STATE)?;
    let mut command = Tracked::new(&node, &topics::JOINT_COMMAND)?;
    let mut frames = Tracked::new(&node, &topics::SIM_CAN_TX)?;
    let mut request = Tracked::new(&node, &topics::MPC_REQUEST)?;
    let mut solution = Tracked::new(&node, &topics::MPC_SOLUTION)?;
    let frames_bell = doorbell(&node, &topics::SIM_CAN_TX)?;
    let command_bell = doorbell(&node, &topics::JOINT_COMMAND)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _g1 = waitset
        .attach_notification(&frames_bell)
        .map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _g2 = waitset
        .attach_notification(&command_bell)
        .map_err(|e| anyhow!("waitset: {e:?}"))?;

    let mut g = Gather::new(cfg.warmup_ticks, cfg.timeline_ticks);
    let mut lost = Lost::default();
    let mut mpc_latency = Percentiles::new();
    let mut mpc_solve = Percentiles::new();
    let mut pending_request: Option<Header> = None;
    let mut procs: Vec<ProcFigures> = cfg
        .pids
        .iter()
        .map(|(name, pid)| ProcFigures {
            name: name.clone(),
            pid: *pid,
            first: None,
            last: None,
            max_rss_mb: 0.0,
        })
        .collect();
    let mut next_proc = Instant::now();
    let mut next_live = Instant::now();
    let mut newest_frames_tick = 0u64;

    while !stop.load(Ordering::SeqCst) {
        let _ = waitset.wait_and_process_once_with_timeout(
            |_| CallbackProgression::Continue,
            Duration::from_millis(100),
        );
        let _ = frames_bell.try_wait(|_| {});
        let _ = command_bell.try_wait(|_| {});
        // Chain order, so that a tick's frames are judged after its other messages are in.
        if let Some((m, unseen)) = sensor.poll(&mut lost.sensor_frame) {
            g.put(Slot::Sensor, m.header, unseen);
        }
        if let Some((m, unseen)) = contact.poll(&mut lost.contact_state) {
            g.put(Slot::Contact, m.header, unseen);
        }
        if let Some((m, unseen)) = body.poll(&mut lost.body_state) {
            g.put(Slot::Body, m.header, unseen);
        }
        if let Some((m, unseen)) = command.poll(&mut lost.joint_command) {
            g.put(Slot::Command, m.header, unseen);
        }
        if let Some((m, _)) = request.poll(&mut lost.mpc_request) {
            pending_request = Some(m.header);
        }
        if let Some((m, _)) = solution.poll(&mut lost.mpc_solution)
            && let Some(req) = pending_request
            && req.tick == m.header.tick
            && g.profiling()
        {
            mpc_latency.record(m.header.t_publish_ns.saturating_sub(req.t_publish_ns));
            mpc_solve.record((m.solve_time_us.max(0.0) * 1e3) as u64);
            pending_request = None;
        }
        // The driver's shutdown batch belongs to no tick (the pipeline stops with the observer).
        if let Some((m, unseen)) = frames.poll(&mut lost.can_tx)
            && m.header.tick != shm_types::SHUTDOWN_TICK
        {
            g.put(Slot::Frames, m.header, unseen);
            newest_frames_tick = m.header.tick;
            g.frames_sent(m.header.tick);
        }
        let now = Instant::now();
        if now >= next_live {
            next_live = now + LIVE_PERIOD;
            if let Some(live) = &cfg.live
                && let Ok(mut l) = live.lock()
            {
                *l = LiveDeadline::of(&g.stats, &lost);
            }
        }
        if now >= next_proc {
            next_proc += PROC_PERIOD;
            if g.profiling() {
                for p in &mut procs {
                    if let Some(s) = procstat::sample(p.pid) {
                        p.first.get_or_insert((newest_frames_tick, s));
                        p.last = Some((newest_frames_tick, s));
                        p.max_rss_mb = p.max_rss_mb.max(s.rss_mb);
                    }
                }
            }
        }
    }
    // The last FINAL_LAG_TICKS ticks are not judged: their chains were cut by the end.
    Ok(Observed {
        deadline: g.stats,
        mpc_latency,
        mpc_solve,
        procs,
        lost,
        warmup_ticks_seen: g.warmup_seen,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gather() -> Gather {
        Gather::new(0, 16)
    }

    fn header(tick: u64) -> Header {
        Header {
            tick,
            ..Header::default()
        }
    }

    #[test]
    fn ticks_are_judged_once_their_frames_are_old_enough() {
        let mut g = gather();
        for t in 100..120 {
            g.put(Slot::Sensor, header(t), 0..0);
            g.put(Slot::Frames, header(t), 0..0);
            g.frames_sent(t);
        }
        assert_eq!(g.next, 119 - FINAL_LAG_TICKS);
        // 101..=110: tick 100's headers came before the first frames started the ring.
        assert_eq!(g.stats.ticks, 10);
    }

    #[test]
    fn a_tick_far_ahead_judges_what_the_ring_holds_and_jumps_without_overflow() {
        // A header with an absurd tick (u64::MAX: what the driver's shutdown batch carries)
        // must neither overflow nor walk 2^64 ticks.
        let mut g = gather();
        for t in 10..20 {
            g.put(Slot::Frames, header(t), 0..0);
            g.frames_sent(t);
        }
        assert_eq!(g.stats.ticks, 0, "nothing old enough yet");
        g.put(Slot::Frames, header(u64::MAX), 0..0);
        assert_eq!(g.next, u64::MAX - (RING_TICKS as u64 - 1));
        // The ticks the ring still held (11..=19) were judged first.
        assert_eq!(g.stats.ticks, 9);
        // Ticks reported unseen just below it are gathered, not judged past or overflowed.
        g.put(Slot::Frames, header(u64::MAX), u64::MAX - 5..u64::MAX);
        assert_eq!(g.next, u64::MAX - (RING_TICKS as u64 - 1));
        assert_eq!(g.stats.ticks, 9);
    }
}
