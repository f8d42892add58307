//! A recorder's subscriber: every sample of a latest-value topic, not only the newest. It opens
//! the topic with the services' own settings (`ports::latest_service`) and a buffer of
//! [`RECORDER_BUFFER`] samples, so a recorder that wakes every few milliseconds sees every
//! message; the services' loops are not involved (observation only).

use crate::Ipc;
use crate::ports::{PortError, RECORDER_BUFFER, latest_service, setup};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::Service;
use shm_types::topics::Topic;
use std::fmt::Debug;

/// Every sample of one topic, in publication order.
pub struct RecordingSubscriber<T: Debug + ZeroCopySend + 'static, S: Service = Ipc> {
    subscriber: Subscriber<S, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static, S: Service> RecordingSubscriber<T, S> {
    /// Opens (or creates) the topic's publish-subscribe service and a subscriber.
    pub fn new(node: &Node<S>, topic: &Topic<T>) -> Result<Self, PortError> {
        let t = topic.name;
        let subscriber = latest_service::<T, S>(node, t)?
            .subscriber_builder()
            .buffer_size(RECORDER_BUFFER)
            .create()
            .map_err(|e| setup(t, "recording subscriber")(format!("{e:?}")))?;
        Ok(RecordingSubscriber { subscriber })
    }

    /// Hands every sample received since the last call to `f`, oldest first; returns how many.
    pub fn drain(&mut self, mut f: impl FnMut(&T)) -> usize {
        let mut n = 0;
        while let Ok(Some(sample)) = self.subscriber.receive() {
            f(&sample);
            n += 1;
        }
        n
    }
}
