//! The shared-memory bus to the simulator: four [`CanBus`]es over one pair of iceoryx2 topics
//! (`stairdog/sim/can_tx` driver -> sim, `stairdog/sim/can_rx` sim -> driver), one batch of frames
//! per bus per tick. The driver core does not know whether it talks to this or to SocketCAN.

use crate::bus::{CanBus, CanBusError};
use crate::protocol::CanFrame;
use sd_runtime::{Flavour, Ipc, LatestPublisher, LatestSubscriber, Received};
use shm_types::{CanFrameBatchV1, CanFrameRaw, Header, MAX_FRAMES_PER_BUS, NUM_BUSES, Zeroed};
use std::cell::RefCell;
use std::rc::Rc;

/// The link shared by the four simulated buses (over either iceoryx2 flavour).
pub struct SimLink<S: Flavour = Ipc> {
    tx: LatestPublisher<CanFrameBatchV1, S>,
    rx: LatestSubscriber<CanFrameBatchV1, S>,
    out: CanFrameBatchV1,
    inbox: CanFrameBatchV1,
    read_pos: [usize; NUM_BUSES],
    /// Frames that did not fit into a batch (counted, not sent).
    pub tx_overflow: u64,
    /// Batches that failed validation.
    pub rx_rejected: u64,
}

impl<S: Flavour> SimLink<S> {
    /// Opens the two topics.
    pub fn new(
        tx: LatestPublisher<CanFrameBatchV1, S>,
        rx: LatestSubscriber<CanFrameBatchV1, S>,
    ) -> Self {
        SimLink {
            tx,
            rx,
            out: CanFrameBatchV1::zeroed(),
            inbox: CanFrameBatchV1::zeroed(),
            read_pos: [0; NUM_BUSES],
            tx_overflow: 0,
            rx_rejected: 0,
        }
    }

    /// Takes the newest reply batch, if a new one arrived; returns its header.
    pub fn receive(&mut self) -> Option<Header> {
        match self.rx.receive() {
            Received::New(b) => {
                self.inbox = b;
                self.read_pos = [0; NUM_BUSES];
                Some(b.header)
            }
            Received::Rejected(_) => {
                self.rx_rejected += 1;
                None
            }
            Received::Nothing => None,
        }
    }

    /// Publishes the frames queued for this tick and starts a new batch.
    pub fn flush(&mut self, header: Header) -> Result<(), sd_runtime::PortError> {
        self.out.header = header;
        let r = self.tx.publish(self.out);
        self.out = CanFrameBatchV1::zeroed();
        r
    }

    fn push(&mut self, bus: usize, f: &CanFrame) -> bool {
        let n = usize::from(self.out.count[bus]);
        if n >= MAX_FRAMES_PER_BUS {
            self.tx_overflow += 1;
            return false;
        }
        self.out.frames[bus][n] = CanFrameRaw {
            id: f.id,
            len: f.len,
            extended: u8::from(f.extended),
            _pad: [0; 2],
            data: f.data,
        };
        self.out.count[bus] += 1;
        true
    }

    fn pop(&mut self, bus: usize) -> Option<CanFrame> {
        let n = usize::from(self.inbox.count[bus]).min(MAX_FRAMES_PER_BUS);
        let i = self.read_pos[bus];
        if i >= n {
            return None;
        }
        self.read_pos[bus] += 1;
        let f = &self.inbox.frames[bus][i];
        Some(CanFrame {
            id: f.id,
            extended: f.extended == 1,
            len: f.len,
            data: f.data,
        })
    }
}

/// One simulated bus.
pub struct ShmCanBus<S: Flavour = Ipc> {
    link: Rc<RefCell<SimLink<S>>>,
    bus: usize,
    name: String,
}

impl<S: Flavour> ShmCanBus<S> {
    /// The four buses of a link, in leg order.
    pub fn four(
        link: &Rc<RefCell<SimLink<S>>>,
        names: &[String; NUM_BUSES],
    ) -> [ShmCanBus<S>; NUM_BUSES] {
        std::array::from_fn(|bus| ShmCanBus {
            link: link.clone(),
            bus,
            name: names[bus].clone(),
        })
    }
}

impl<S: Flavour> CanBus for ShmCanBus<S> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), CanBusError> {
        if !frame.is_well_formed() {
            return Err(CanBusError::InvalidFrame {
                id: frame.id,
                len: frame.len,
            });
        }
        if self.link.borrow_mut().push(self.bus, frame) {
            Ok(())
        } else {
            Err(CanBusError::TxQueueFull)
        }
    }

    fn recv(&mut self, out: &mut [CanFrame]) -> Result<usize, CanBusError> {
        let mut link = self.link.borrow_mut();
        let mut n = 0;
        while n < out.len() {
            match link.pop(self.bus) {
                Some(f) => {
                    out[n] = f;
                    n += 1;
                }
                None => break,
            }
        }
        Ok(n)
    }

    fn name(&self) -> &str {
        &self.name
    }
}
