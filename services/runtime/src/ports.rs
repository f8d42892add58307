//! "Latest value" ports: a publish-subscribe service (history 1, buffer 1, safe overflow) plus an
//! event service of the same name used as the "new sample" doorbell.
//!
//! Every port is generic over the iceoryx2 service variant `S`: [`Ipc`] (shared memory between
//! processes, the default) or [`crate::Local`] (threads of one process, `stairdog profile
//! --single-process`); the settings are the same for both.

use crate::{Ipc, clock::now_ns};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ServiceName, ZeroCopySend};
use iceoryx2::service::Service;
use shm_types::topics::Topic;
use shm_types::{MessageRejectError, Validate};
use std::fmt::Debug;
use thiserror::Error;

/// A port could not be created or used.
#[derive(Debug, Error)]
pub enum PortError {
    #[error("topic {topic}: {what}: {detail}")]
    Setup {
        topic: &'static str,
        what: &'static str,
        detail: String,
    },
    #[error("topic {topic}: send failed: {detail}")]
    Send { topic: &'static str, detail: String },
}

pub use shm_types::HasHeader;

pub(crate) fn setup(topic: &'static str, what: &'static str) -> impl Fn(String) -> PortError {
    move |detail| PortError::Setup {
        topic,
        what,
        detail,
    }
}

fn service_name(topic: &'static str) -> Result<ServiceName, PortError> {
    ServiceName::new(topic).map_err(|e| setup(topic, "service name")(format!("{e:?}")))
}

/// Largest buffer a subscriber may ask for: the services' own subscribers keep 1 (latest value),
/// a recorder (`RecordingSubscriber`) takes this many so that it can lag behind a tick or sixty.
pub const RECORDER_BUFFER: usize = 64;

/// The publish-subscribe half of a latest-value topic. Every port opens it with the same
/// settings, so whichever process comes first creates it compatibly.
pub(crate) fn latest_service<T: Debug + ZeroCopySend + 'static, S: Service>(
    node: &Node<S>,
    t: &'static str,
) -> Result<PsFactory<T, S>, PortError> {
    node.service_builder(&service_name(t)?)
        .publish_subscribe::<T>()
        .history_size(1)
        .subscriber_max_buffer_size(RECORDER_BUFFER)
        .enable_safe_overflow(true)
        // 2, not 1: a restarted publisher may overlap a hung predecessor until it is killed.
        .max_publishers(2)
        .max_subscribers(8)
        .max_nodes(16)
        .open_or_create()
        .map_err(|e| setup(t, "publish-subscribe service")(format!("{e:?}")))
}

/// The doorbell half of a latest-value topic (an event service of the same name).
fn event_service<S: Service>(
    node: &Node<S>,
    t: &'static str,
) -> Result<EventFactory<S>, PortError> {
    node.service_builder(&service_name(t)?)
        .event()
        .max_notifiers(4)
        .max_listeners(8)
        .max_nodes(16)
        .open_or_create()
        .map_err(|e| setup(t, "event service")(format!("{e:?}")))
}

type PsFactory<T, S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type EventFactory<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

/// Opens a doorbell listener for a topic (the trigger a service loop waits on).
pub fn doorbell<T, S: Service>(node: &Node<S>, topic: &Topic<T>) -> Result<Listener<S>, PortError> {
    let t = topic.name;
    let ev = event_service(node, t)?;
    ev.listener_builder()
        .create()
        .map_err(|e| setup(t, "listener")(format!("{e:?}")))
}

/// Publishing end of a latest-value topic. Sets `seq` and `t_publish_ns` in the header.
pub struct LatestPublisher<T: Debug + ZeroCopySend + 'static, S: Service = Ipc> {
    topic: &'static str,
    publisher: Publisher<S, T, ()>,
    notifier: Notifier<S>,
    seq: u64,
}

impl<T: Debug + ZeroCopySend + Copy + HasHeader + 'static, S: Service> LatestPublisher<T, S> {
    /// Opens (or creates) the topic's services and a publisher + notifier.
    pub fn new(node: &Node<S>, topic: &Topic<T>) -> Result<Self, PortError> {
        let t = topic.name;
        let ps = latest_service::<T, S>(node, t)?;
        let publisher = ps
            .publisher_builder()
            .create()
            .map_err(|e| setup(t, "publisher")(format!("{e:?}")))?;
        let ev = event_service(node, t)?;
        let notifier = ev
            .notifier_builder()
            .create()
            .map_err(|e| setup(t, "notifier")(format!("{e:?}")))?;
        Ok(LatestPublisher {
            topic: t,
            publisher,
            notifier,
            seq: 0,
        })
    }

    /// Publishes `msg` (header `seq` and `t_publish_ns` are filled here) and rings the doorbell.
    pub fn publish(&mut self, mut msg: T) -> Result<(), PortError> {
        self.seq += 1;
        let h = msg.header_mut();
        h.seq = self.seq;
        h.t_publish_ns = now_ns();
        let send = |detail: String| PortError::Send {
            topic: self.topic,
            detail,
        };
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| send(format!("{e:?}")))?;
        sample
            .write_payload(msg)
            .send()
            .map_err(|e| send(format!("{e:?}")))?;
        self.notifier.notify().map_err(|e| send(format!("{e:?}")))?;
        Ok(())
    }

    /// Numbers the next message `seq + 1`. A short-lived publisher (a command-line tool) starts
    /// after a number its predecessors never used (e.g. the wall clock's ns): a subscriber takes
    /// a sample with the number it saw last for a repeat of that one.
    pub fn continue_after(&mut self, seq: u64) {
        self.seq = seq;
    }

    /// Messages published so far.
    pub fn seq(&self) -> u64 {
        self.seq
    }
}

/// What a receive found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received<T> {
    /// A new, structurally valid message.
    New(T),
    /// Nothing new since the last call.
    Nothing,
    /// A new message that failed validation (counted by the subscriber).
    Rejected(MessageRejectError),
}

/// Subscribing end of a latest-value topic, with its doorbell listener.
pub struct LatestSubscriber<T: Debug + ZeroCopySend + 'static, S: Service = Ipc> {
    topic: &'static str,
    subscriber: Subscriber<S, T, ()>,
    last_valid: Option<T>,
    last_seq: u64,
    /// Messages rejected by validation since start.
    pub rejected: u64,
}

impl<T: Debug + ZeroCopySend + Copy + HasHeader + Validate + 'static, S: Service>
    LatestSubscriber<T, S>
{
    /// Opens (or creates) the topic's services and a subscriber + listener.
    pub fn new(node: &Node<S>, topic: &Topic<T>) -> Result<Self, PortError> {
        let t = topic.name;
        let ps = latest_service::<T, S>(node, t)?;
        let subscriber = ps
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| setup(t, "subscriber")(format!("{e:?}")))?;
        Ok(LatestSubscriber {
            topic: t,
            subscriber,
            last_valid: None,
            last_seq: 0,
            rejected: 0,
        })
    }

    /// The newest valid sample since the last call. Every pending sample is validated, so a
    /// bad one is counted even when a good one (another publisher's: a restarted producer, an
    /// injected `nan:` fault) arrived after it in the same call; `Rejected` only when nothing
    /// valid and new came.
    pub fn receive(&mut self) -> Received<T> {
        let mut newest: Option<T> = None;
        let mut refused: Option<MessageRejectError> = None;
        // Bounded: one sample per publisher (buffer 1), a few publishers at most.
        for _ in 0..8 {
            let msg = match self.subscriber.receive() {
                Ok(Some(sample)) => *sample,
                Ok(None) | Err(_) => break,
            };
            // A restarted publisher begins again at seq 1: accept a lower seq as a new stream.
            if msg.header().seq == self.last_seq && self.last_seq != 0 {
                continue;
            }
            self.last_seq = msg.header().seq;
            match msg.validate() {
                Ok(()) => newest = Some(msg),
                Err(e) => {
                    self.rejected += 1;
                    refused = Some(e);
                }
            }
        }
        match (newest, refused) {
            (Some(msg), _) => {
                self.last_valid = Some(msg);
                Received::New(msg)
            }
            (None, Some(e)) => Received::Rejected(e),
            (None, None) => Received::Nothing,
        }
    }

    /// The newest new valid message, or `None`; every rejected one is counted in `stats`.
    pub fn take(&mut self, stats: &mut crate::LoopStats) -> Option<T> {
        let before = self.rejected;
        let r = self.receive();
        stats.rejected_inputs += self.rejected - before;
        match r {
            Received::New(m) => Some(m),
            Received::Nothing | Received::Rejected(_) => None,
        }
    }

    /// Receives (counting rejections), then returns the latest valid message if it is exactly
    /// from `tick` (lockstep chains) or at most `max_age` ticks older; a stale one is counted.
    pub fn fresh(&mut self, tick: u64, max_age: u64, stats: &mut crate::LoopStats) -> Option<T> {
        let _ = self.take(stats);
        let m = *self.latest()?;
        match shm_types::check_fresh(m.header().tick, tick, max_age) {
            Ok(()) => Some(m),
            Err(_) => {
                stats.stale_inputs += 1;
                None
            }
        }
    }

    /// The last valid message ever received (judge its freshness from its header).
    pub fn latest(&self) -> Option<&T> {
        self.last_valid.as_ref()
    }

    /// Receives, then returns the latest valid message (new or not).
    pub fn update(&mut self) -> Option<&T> {
        let _ = self.receive();
        self.latest()
    }

    /// The topic name.
    pub fn topic(&self) -> &'static str {
        self.topic
    }
}
