//! The supervisor's view of the per-tick chain: the newest tick of each chain topic (sensor
//! frame, contact state, body state, gait state), read from the latest samples at every
//! supervision poll. A stage whose input has moved past its output, the output not moving, is
//! stalled; `policy.rs` decides what that means. One more subscriber per topic; the services do
//! nothing for it.

use anyhow::{Context, Result};
use sd_runtime::{HasHeader, Ipc, LatestSubscriber, Received};
use shm_types::{Validate, topics};
use std::fmt::Debug;

/// A subscriber and the tick of the newest valid sample it has seen.
struct Newest<T: Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    sub: LatestSubscriber<T>,
    tick: Option<u64>,
}

impl<T: Debug + iceoryx2::prelude::ZeroCopySend + Copy + HasHeader + Validate + 'static> Newest<T> {
    fn new(node: &iceoryx2::node::Node<Ipc>, t: &topics::Topic<T>) -> Result<Self> {
        Ok(Newest {
            sub: LatestSubscriber::new(node, t)
                .with_context(|| format!("chain watch: subscribing {}", t.name))?,
            tick: None,
        })
    }

    /// The newest tick so far (a refused sample changes nothing: its producer still counts as
    /// stuck where its last valid output was).
    fn poll(&mut self) -> Option<u64> {
        if let Received::New(m) = self.sub.receive() {
            self.tick = Some(m.header().tick);
        }
        self.tick
    }
}

/// The four chain topics, in chain order (index = `deploy::chain_position` of the producer).
pub struct ChainWatch {
    sensor: Newest<shm_types::SensorFrameV1>,
    contact: Newest<shm_types::ContactStateV1>,
    body: Newest<shm_types::BodyStateV1>,
    gait: Newest<shm_types::GaitStateV1>,
}

impl ChainWatch {
    pub fn new(node: &iceoryx2::node::Node<Ipc>) -> Result<Self> {
        Ok(ChainWatch {
            sensor: Newest::new(node, &topics::SENSOR_FRAME)?,
            contact: Newest::new(node, &topics::CONTACT_STATE)?,
            body: Newest::new(node, &topics::BODY_STATE)?,
            gait: Newest::new(node, &topics::GAIT_STATE)?,
        })
    }

    /// The newest tick of each chain topic (`None`: nothing seen yet).
    pub fn poll(&mut self) -> [Option<u64>; 4] {
        [
            self.sensor.poll(),
            self.contact.poll(),
            self.body.poll(),
            self.gait.poll(),
        ]
    }
}
