//! Recording of a run (`stairdog sim --record FILE.mcap`, `--candump FILE`): a thread of the
//! orchestrator with its own iceoryx2 node subscribes to every topic with a recorder's buffer
//! (`sd_runtime::RecordingSubscriber`), wakes every 10 ms, and writes every message to the
//! MCAP file and every CAN frame to the candump log. The services' loops do not know it exists.
//!
//! Losses are counted, not hidden: a gap in a publisher's `seq` is a lost message (the recorder
//! fell more than `RECORDER_BUFFER` samples behind).

pub mod candump;
mod mcap_sink;

use anyhow::{Context, Result};
use mcap_sink::McapSink;
use sd_runtime::{RecordingSubscriber, open_node};
use shm_types::topics::{self, Topic};
use shm_types::{CanFrameBatchV1, MessageBytes, ServiceId};
use std::fmt::Debug;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What to record.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    pub mcap: Option<PathBuf>,
    pub candump: Option<PathBuf>,
}

impl RecordOptions {
    /// Anything to record at all.
    pub fn any(&self) -> bool {
        self.mcap.is_some() || self.candump.is_some()
    }
}

/// One topic's figures at the end of a recording.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ChannelReport {
    pub topic: String,
    pub messages: u64,
    /// Messages missing from the publisher's `seq` sequence.
    pub lost: u64,
}

/// The recording's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecordReport {
    pub channels: Vec<ChannelReport>,
    pub can_frames: u64,
    /// CPU time of the recording thread (user + system).
    pub cpu_s: f64,
}

/// Where the messages go.
struct Sinks {
    mcap: Option<McapSink>,
    candump: Option<candump::CandumpWriter>,
}

/// One subscribed topic.
trait Tap {
    fn drain(&mut self, sinks: &mut Sinks) -> Result<()>;
    fn report(&self) -> ChannelReport;
}

struct TopicTap<T: Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    topic: &'static str,
    sub: RecordingSubscriber<T>,
    channel: Option<u16>,
    /// A CAN topic: its frames also go to the candump log.
    can: bool,
    last_seq: u64,
    messages: u64,
    lost: u64,
}

impl<T: Debug + iceoryx2::prelude::ZeroCopySend + Copy + MessageBytes + 'static> Tap
    for TopicTap<T>
{
    fn drain(&mut self, sinks: &mut Sinks) -> Result<()> {
        let mut err = None;
        let (channel, can) = (self.channel, self.can);
        let (last_seq, messages, lost) = (&mut self.last_seq, &mut self.messages, &mut self.lost);
        self.sub.drain(|m| {
            let h = m.header();
            // A restarted publisher starts again at seq 1: a new stream, not a loss.
            if h.seq > *last_seq + 1 {
                *lost += h.seq - *last_seq - 1;
            }
            *last_seq = h.seq;
            *messages += 1;
            if err.is_some() {
                return;
            }
            if let (Some(id), Some(sink)) = (channel, sinks.mcap.as_mut())
                && let Err(e) = sink.write(id, h, m.as_bytes())
            {
                err = Some(e);
            }
            if let (true, Some(w)) = (can, sinks.candump.as_mut())
                && let Some(batch) = as_batch(m)
                && let Err(e) = w.write_batch(&batch)
            {
                err = Some(anyhow::Error::from(e).context("writing the candump log"));
            }
        });
        err.map_or(Ok(()), Err)
    }

    fn report(&self) -> ChannelReport {
        ChannelReport {
            topic: self.topic.to_owned(),
            messages: self.messages,
            lost: self.lost,
        }
    }
}

/// The CAN batch inside a message of a CAN topic (`TopicTap::can` is set for those only).
fn as_batch<T: MessageBytes>(m: &T) -> Option<CanFrameBatchV1> {
    CanFrameBatchV1::from_bytes(m.as_bytes())
}

fn tap<T: Debug + iceoryx2::prelude::ZeroCopySend + Copy + MessageBytes + 'static>(
    node: &iceoryx2::node::Node<sd_runtime::Ipc>,
    topic: &Topic<T>,
    sinks: &mut Sinks,
    can: bool,
) -> Result<Box<dyn Tap>> {
    let channel = match sinks.mcap.as_mut() {
        Some(s) => Some(s.channel::<T>(topic.name)?),
        None => None,
    };
    Ok(Box::new(TopicTap {
        topic: topic.name,
        sub: RecordingSubscriber::new(node, topic)?,
        channel,
        can,
        last_seq: 0,
        messages: 0,
        lost: 0,
    }))
}

/// Every topic of a run: with only a candump log, the two CAN topics.
fn all_taps(
    node: &iceoryx2::node::Node<sd_runtime::Ipc>,
    sinks: &mut Sinks,
) -> Result<Vec<Box<dyn Tap>>> {
    let mut v = vec![
        tap(node, &topics::SIM_CAN_RX, sinks, true)?,
        tap(node, &topics::SIM_CAN_TX, sinks, true)?,
    ];
    if sinks.mcap.is_none() {
        return Ok(v);
    }
    v.extend([
        tap(node, &topics::SENSOR_FRAME, sinks, false)?,
        tap(node, &topics::CONTACT_STATE, sinks, false)?,
        tap(node, &topics::TERRAIN, sinks, false)?,
        tap(node, &topics::BODY_STATE, sinks, false)?,
        tap(node, &topics::GAIT_STATE, sinks, false)?,
        tap(node, &topics::JOINT_COMMAND, sinks, false)?,
        tap(node, &topics::MPC_REQUEST, sinks, false)?,
        tap(node, &topics::MPC_SOLUTION, sinks, false)?,
        tap(node, &topics::OPERATOR_COMMAND, sinks, false)?,
        tap(node, &topics::SAFETY_COMMAND, sinks, false)?,
        tap(node, &topics::SIM_IMU, sinks, false)?,
        tap(node, &topics::SIM_GROUND_TRUTH, sinks, false)?,
    ]);
    for s in ServiceId::ALL {
        v.push(tap(node, &topics::heartbeat(*s), sinks, false)?);
    }
    Ok(v)
}

/// A running recorder.
pub struct Recorder {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<RecordReport>>,
}

impl Recorder {
    /// Opens the files and subscribes to every topic of `prefix`; returns once subscribed, so
    /// that the services started afterwards lose nothing to it.
    pub fn start(prefix: &str, opts: &RecordOptions) -> Result<Recorder> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel::<Result<()>>();
        let (prefix, opts, flag) = (prefix.to_owned(), opts.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || record(&prefix, &opts, &flag, &ready_tx))
            .context("starting the recorder thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Recorder { stop, thread }),
            Ok(Err(e)) => Err(e),
            Err(_) => match thread.join() {
                Ok(Err(e)) => Err(e),
                _ => anyhow::bail!("the recorder thread ended before it was ready"),
            },
        }
    }

    /// Takes what is left, closes the files and returns the figures.
    pub fn finish(self) -> Result<RecordReport> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.join() {
            Ok(r) => r,
            Err(_) => anyhow::bail!("the recorder thread panicked"),
        }
    }
}

fn record(
    prefix: &str,
    opts: &RecordOptions,
    stop: &AtomicBool,
    ready: &mpsc::Sender<Result<()>>,
) -> Result<RecordReport> {
    let setup = || -> Result<_> {
        for p in opts.mcap.iter().chain(&opts.candump) {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
        }
        let node = open_node(prefix, "recorder")?;
        let mut sinks = Sinks {
            mcap: opts.mcap.as_deref().map(McapSink::create).transpose()?,
            candump: opts
                .candump
                .as_deref()
                .map(candump::CandumpWriter::create)
                .transpose()?,
        };
        let taps = all_taps(&node, &mut sinks)?;
        Ok((node, sinks, taps))
    };
    let (node, mut sinks, mut taps) = match setup() {
        Ok(x) => {
            let _ = ready.send(Ok(()));
            x
        }
        Err(e) => {
            let _ = ready.send(Err(anyhow::anyhow!("{e:#}")));
            return Err(e);
        }
    };
    let cpu0 = thread_cpu_s();
    loop {
        // Read the flag first: the drain after it takes everything published before the stop.
        let last = stop.load(Ordering::SeqCst);
        for t in &mut taps {
            t.drain(&mut sinks)?;
        }
        if last {
            break;
        }
        // 10 ms: 5 ticks of real time, 25 of a lockstep run at 5x real time, within the 64
        // samples of the buffer; a shorter period costs wake-ups (measured: docs/RECORDING.md).
        std::thread::sleep(Duration::from_millis(10));
    }
    let channels: Vec<ChannelReport> = taps.iter().map(|t| t.report()).collect();
    drop(taps);
    drop(node);
    let can_frames = sinks.candump.as_ref().map_or(0, |c| c.frames);
    if let Some(m) = sinks.mcap.take() {
        m.finish()?;
    }
    if let Some(c) = sinks.candump.take() {
        c.finish().context("flushing the candump log")?;
    }
    Ok(RecordReport {
        channels,
        can_frames,
        cpu_s: thread_cpu_s() - cpu0,
    })
}

/// CPU time of the calling thread (s).
fn thread_cpu_s() -> f64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map_or(0.0, |t| t.tv_sec() as f64 + t.tv_nsec() as f64 * 1e-9)
}
