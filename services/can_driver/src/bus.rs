//! The transport under the protocol: one [`CanBus`] per leg.
//!
//! On the robot it is [`SocketCanBus`]; in simulation the process shell provides a
//! shared-memory bus implementing the same trait; tests use [`LoopbackBus`].

use std::collections::VecDeque;
use std::io;

use socketcan::{CanDataFrame, EmbeddedFrame, ExtendedId, Id, Socket, StandardId};

use crate::protocol::CanFrame;

/// Why a bus operation failed. Open errors name the interface; per-frame errors do not
/// allocate (the caller knows the bus from [`CanBus::name`]).
#[derive(Debug, thiserror::Error)]
pub enum CanBusError {
    #[error(
        "CAN interface `{iface}` does not exist (ENODEV): is it up / is the adapter plugged in?"
    )]
    InterfaceMissing { iface: String },
    #[error(
        "this kernel has no SocketCAN support (EAFNOSUPPORT) while opening `{iface}`: load can/can_raw or run on the robot"
    )]
    CanUnsupported { iface: String },
    #[error(
        "CAN interface `{iface}` is down (ENETDOWN): `ip link set {iface} up type can bitrate 1000000`"
    )]
    InterfaceDown { iface: String },
    #[error("cannot open CAN interface `{iface}`")]
    Open {
        iface: String,
        #[source]
        source: io::Error,
    },
    #[error("frame not valid for CAN 2.0 (id {id:#x}, len {len})")]
    InvalidFrame { id: u32, len: u8 },
    #[error("transmit queue full (frame dropped)")]
    TxQueueFull,
    #[error("bus went down (ENETDOWN)")]
    Down,
    #[error("send failed")]
    Send(#[source] io::Error),
    #[error("receive failed")]
    Recv(#[source] io::Error),
}

/// One CAN bus, non-blocking both ways. Object-safe so buses can be boxed per leg.
pub trait CanBus {
    /// Queues one frame for transmission; never blocks.
    fn send(&mut self, frame: &CanFrame) -> Result<(), CanBusError>;
    /// Drains the frames already received into `out`, up to its length; never blocks.
    /// Returns how many were written.
    fn recv(&mut self, out: &mut [CanFrame]) -> Result<usize, CanBusError>;
    /// The interface name (for counters and logs).
    fn name(&self) -> &str;
}

/// Maps an open-time OS error to the clear variants NOTES.md documents.
fn open_error(iface: &str, e: io::Error) -> CanBusError {
    let iface = iface.to_owned();
    match e.raw_os_error() {
        Some(libc::ENODEV) => CanBusError::InterfaceMissing { iface },
        Some(libc::EAFNOSUPPORT) => CanBusError::CanUnsupported { iface },
        Some(libc::ENETDOWN) => CanBusError::InterfaceDown { iface },
        _ => CanBusError::Open { iface, source: e },
    }
}

fn send_error(e: io::Error) -> CanBusError {
    match e.raw_os_error() {
        Some(libc::ENOBUFS) | Some(libc::EAGAIN) => CanBusError::TxQueueFull,
        Some(libc::ENETDOWN) => CanBusError::Down,
        _ if e.kind() == io::ErrorKind::WouldBlock => CanBusError::TxQueueFull,
        _ => CanBusError::Send(e),
    }
}

fn to_socketcan(frame: &CanFrame) -> Option<CanDataFrame> {
    if !frame.is_well_formed() {
        return None;
    }
    let id: Id = if frame.extended {
        Id::Extended(ExtendedId::new(frame.id)?)
    } else {
        Id::Standard(StandardId::new(u16::try_from(frame.id).ok()?)?)
    };
    CanDataFrame::new(id, frame.payload())
}

fn from_socketcan(frame: &socketcan::CanFrame) -> Option<CanFrame> {
    let socketcan::CanFrame::Data(d) = frame else {
        return None;
    };
    let (id, extended) = match d.id() {
        Id::Standard(s) => (u32::from(s.as_raw()), false),
        Id::Extended(x) => (x.as_raw(), true),
    };
    let payload = d.data();
    let n = payload.len().min(8);
    let mut data = [0u8; 8];
    data[..n].copy_from_slice(&payload[..n]);
    Some(CanFrame {
        id,
        extended,
        len: n as u8,
        data,
    })
}

/// A raw SocketCAN socket on one interface, non-blocking.
pub struct SocketCanBus {
    iface: String,
    socket: socketcan::CanSocket,
    non_data_frames: u64,
}

impl SocketCanBus {
    /// Opens `iface` (e.g. `can0`) in non-blocking mode.
    pub fn open(iface: &str) -> Result<Self, CanBusError> {
        let socket = socketcan::CanSocket::open(iface).map_err(|e| open_error(iface, e))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| open_error(iface, e))?;
        Ok(Self {
            iface: iface.to_owned(),
            socket,
            non_data_frames: 0,
        })
    }

    /// Remote/error frames received and skipped so far (they carry no motor data).
    pub fn non_data_frames(&self) -> u64 {
        self.non_data_frames
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), CanBusError> {
        let f = to_socketcan(frame).ok_or(CanBusError::InvalidFrame {
            id: frame.id,
            len: frame.len,
        })?;
        self.socket.write_frame(&f).map_err(send_error)
    }

    fn recv(&mut self, out: &mut [CanFrame]) -> Result<usize, CanBusError> {
        let mut n = 0;
        while n < out.len() {
            match self.socket.read_frame() {
                Ok(f) => match from_socketcan(&f) {
                    Some(frame) => {
                        out[n] = frame;
                        n += 1;
                    }
                    None => self.non_data_frames += 1,
                },
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) if e.raw_os_error() == Some(libc::ENETDOWN) => {
                    return Err(CanBusError::Down);
                }
                Err(e) => return Err(CanBusError::Recv(e)),
            }
        }
        Ok(n)
    }

    fn name(&self) -> &str {
        &self.iface
    }
}

/// In-memory test double: frames sent are kept for inspection, frames injected are
/// received. Fixed capacity (allocated in `new`), so a full queue behaves like a real one.
pub struct LoopbackBus {
    name: String,
    sent: VecDeque<CanFrame>,
    incoming: VecDeque<CanFrame>,
    capacity: usize,
}

impl LoopbackBus {
    pub fn new(name: &str, capacity: usize) -> Self {
        Self {
            name: name.to_owned(),
            sent: VecDeque::with_capacity(capacity),
            incoming: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Makes `frame` available to the next `recv`; false (dropped) when full.
    pub fn inject(&mut self, frame: CanFrame) -> bool {
        if self.incoming.len() >= self.capacity {
            return false;
        }
        self.incoming.push_back(frame);
        true
    }

    /// The oldest frame sent and not yet taken.
    pub fn take_sent(&mut self) -> Option<CanFrame> {
        self.sent.pop_front()
    }

    pub fn sent_len(&self) -> usize {
        self.sent.len()
    }
}

impl CanBus for LoopbackBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), CanBusError> {
        if !frame.is_well_formed() {
            return Err(CanBusError::InvalidFrame {
                id: frame.id,
                len: frame.len,
            });
        }
        if self.sent.len() >= self.capacity {
            return Err(CanBusError::TxQueueFull);
        }
        self.sent.push_back(*frame);
        Ok(())
    }

    fn recv(&mut self, out: &mut [CanFrame]) -> Result<usize, CanBusError> {
        let mut n = 0;
        while n < out.len() {
            let Some(f) = self.incoming.pop_front() else {
                break;
            };
            out[n] = f;
            n += 1;
        }
        Ok(n)
    }

    fn name(&self) -> &str {
        &self.name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An interface name of valid length (Linux allows 15 bytes, IFNAMSIZ 16 with the NUL)
    /// that no machine running these tests is expected to have.
    const ABSENT_IFACE: &str = "sdnocan9z";

    #[test]
    fn missing_interface_is_a_clear_error_naming_it() {
        // The test needs the name to be free: never pass silently on a machine that has it.
        let sys = std::path::Path::new("/sys/class/net").join(ABSENT_IFACE);
        assert!(
            !sys.exists(),
            "{} exists: this test needs an interface named `{ABSENT_IFACE}` to be absent",
            sys.display()
        );
        // The name lookup comes before the socket, so a missing interface is ENODEV whether
        // or not the kernel has AF_CAN.
        let err = match SocketCanBus::open(ABSENT_IFACE) {
            Ok(_) => panic!("opened `{ABSENT_IFACE}`, which does not exist"),
            Err(e) => e,
        };
        let msg = err.to_string();
        assert!(msg.contains(&format!("`{ABSENT_IFACE}`")), "{msg}");
        assert!(
            matches!(&err, CanBusError::InterfaceMissing { iface } if iface == ABSENT_IFACE),
            "unexpected variant: {err:?}"
        );
    }

    #[test]
    fn too_long_interface_name_is_a_missing_interface_naming_it() {
        // 16 bytes: longer than any Linux interface name can be, so it can exist nowhere.
        // There is no variant of its own: the name lookup (glibc if_nametoindex) answers ENODEV.
        let name = "sdnocan9zsdnocan";
        assert_eq!(name.len(), 16);
        let err = match SocketCanBus::open(name) {
            Ok(_) => panic!("opened `{name}`, a name longer than IFNAMSIZ allows"),
            Err(e) => e,
        };
        assert!(err.to_string().contains(&format!("`{name}`")), "{err}");
        assert!(
            matches!(&err, CanBusError::InterfaceMissing { iface } if iface == name),
            "unexpected variant: {err:?}"
        );
    }

    #[test]
    fn open_errors_map_raw_os_errors() {
        let e = open_error("can0", io::Error::from_raw_os_error(libc::ENODEV));
        assert!(matches!(&e, CanBusError::InterfaceMissing { iface } if iface == "can0"));
        assert!(e.to_string().contains("ENODEV"));
        let e = open_error("can1", io::Error::from_raw_os_error(libc::EAFNOSUPPORT));
        assert!(matches!(&e, CanBusError::CanUnsupported { iface } if iface == "can1"));
        assert!(e.to_string().contains("EAFNOSUPPORT"));
        let e = open_error("can2", io::Error::from_raw_os_error(libc::ENETDOWN));
        assert!(matches!(e, CanBusError::InterfaceDown { .. }));
        let e = open_error("can3", io::Error::from_raw_os_error(libc::EPERM));
        assert!(matches!(e, CanBusError::Open { .. }));
        assert!(e.to_string().contains("can3"));
    }

    #[test]
    fn send_errors_map_queue_full_and_down() {
        assert!(matches!(
            send_error(io::Error::from_raw_os_error(libc::ENOBUFS)),
            CanBusError::TxQueueFull
        ));
        assert!(matches!(
            send_error(io::Error::from(io::ErrorKind::WouldBlock)),
            CanBusError::TxQueueFull
        ));
        assert!(matches!(
            send_error(io::Error::from_raw_os_error(libc::ENETDOWN)),
            CanBusError::Down
        ));
        assert!(matches!(
            send_error(io::Error::from_raw_os_error(libc::EIO)),
            CanBusError::Send(_)
        ));
    }

    #[test]
    fn socketcan_frame_conversion_round_trips() {
        let ext = CanFrame::new(0x0284_02FD, true, [1, 2, 3, 4, 5, 6, 7, 8]);
        let sc = to_socketcan(&ext).unwrap();
        assert_eq!(from_socketcan(&socketcan::CanFrame::Data(sc)), Some(ext));
        let std6 = CanFrame {
            id: 0x7FF,
            extended: false,
            len: 6,
            data: [9, 8, 7, 6, 5, 4, 0, 0],
        };
        let sc = to_socketcan(&std6).unwrap();
        assert_eq!(from_socketcan(&socketcan::CanFrame::Data(sc)), Some(std6));
        // Out-of-format frames are refused, not truncated.
        assert!(to_socketcan(&CanFrame::new(0x800, false, [0; 8])).is_none());
        assert!(to_socketcan(&CanFrame::new(0x2000_0000, true, [0; 8])).is_none());
        let mut long = ext;
        long.len = 9;
        assert!(to_socketcan(&long).is_none());
    }

    #[test]
    fn loopback_is_fifo_bounded_and_object_safe() {
        let mut lb = LoopbackBus::new("lb0", 2);
        let a = CanFrame::new(1, false, [1; 8]);
        let b = CanFrame::new(2, false, [2; 8]);
        {
            let bus: &mut dyn CanBus = &mut lb;
            assert_eq!(bus.name(), "lb0");
            bus.send(&a).unwrap();
            bus.send(&b).unwrap();
            assert!(matches!(bus.send(&a), Err(CanBusError::TxQueueFull)));
            let mut bad = a;
            bad.len = 12;
            assert!(matches!(
                bus.send(&bad),
                Err(CanBusError::InvalidFrame { .. })
            ));
        }
        assert_eq!(lb.take_sent(), Some(a));
        assert_eq!(lb.take_sent(), Some(b));
        assert_eq!(lb.take_sent(), None);

        assert!(lb.inject(b));
        assert!(lb.inject(a));
        assert!(!lb.inject(a));
        let mut out = [CanFrame::default(); 1];
        assert_eq!(lb.recv(&mut out).unwrap(), 1);
        assert_eq!(out[0], b);
        assert_eq!(lb.recv(&mut out).unwrap(), 1);
        assert_eq!(out[0], a);
        assert_eq!(lb.recv(&mut out).unwrap(), 0);
    }
}
