//! The simulator's CAN bus over iceoryx2: every node on `loch/can/<bus>` publishes the frames
//! it sends and receives everyone else's, as on a wire (a node does not hear itself). Sending
//! never blocks; like a real bus, a receiver that does not keep up loses its oldest frames.

use loch_canopen::bus::{BusError, CanBus, CanFrame, CanId, SendStatus};
use loch_msg::{
    CanFrameMsg, IpcNode, IpcSetupError, Publisher, Subscriber, can_flags, can_service_name, monotonic_ns,
};
use std::collections::VecDeque;

/// Frames a receive may hold between two `try_recv` calls: the service's queue depth.
const RX_QUEUE: usize = 256;

/// Why the bus could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum IpcBusError {
    /// Not a valid bus name.
    #[error("bus name `{bus}`: {reason}")]
    Name {
        /// The name.
        bus: String,
        /// Why.
        reason: String,
    },
    /// The service could not be opened.
    #[error(transparent)]
    Ipc(#[from] IpcSetupError),
}

/// One node's end of a simulated CAN bus.
pub struct IpcCanBus {
    publisher: Publisher<CanFrameMsg>,
    subscriber: Subscriber<CanFrameMsg>,
    rx: VecDeque<CanFrame>,
    seq: u64,
    fd: bool,
    dropped_invalid: u64,
}

impl IpcCanBus {
    /// Joins bus `bus` (`loch/can/<bus>`) through `node`; `fd`: CAN FD frames allowed.
    pub fn open(node: &IpcNode, bus: &str, fd: bool) -> Result<Self, IpcBusError> {
        let name = can_service_name(bus)
            .map_err(|e| IpcBusError::Name { bus: bus.to_string(), reason: e.to_string() })?;
        let publisher = node.publisher::<CanFrameMsg>(&name)?;
        let mut subscriber = node.subscriber::<CanFrameMsg>(&name)?;
        subscriber.ignore_publisher(publisher.id());
        Ok(Self {
            publisher,
            subscriber,
            rx: VecDeque::with_capacity(RX_QUEUE),
            seq: 0,
            fd,
            dropped_invalid: 0,
        })
    }

    /// Connects to the other nodes that joined since (done on every send anyway).
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.publisher.update_connections().map_err(|_| BusError::Disconnected)
    }

    /// Frames received that were not valid CAN frames (dropped, counted).
    #[must_use]
    pub fn dropped_invalid(&self) -> u64 {
        self.dropped_invalid
    }
}

/// A frame as the message carries it.
#[must_use]
pub fn to_msg(frame: &CanFrame, seq: u64, t_ns: u64) -> Option<CanFrameMsg> {
    let mut flags = 0;
    if frame.id().is_extended() {
        flags |= can_flags::EXTENDED;
    }
    if frame.is_fd() {
        flags |= can_flags::FD;
        if frame.brs() {
            flags |= can_flags::BRS;
        }
    }
    CanFrameMsg::new(seq, t_ns, frame.id().raw(), flags, frame.data()).ok()
}

/// The frame a message carries; `None` for remote and error frames and anything malformed.
#[must_use]
pub fn from_msg(msg: &CanFrameMsg) -> Option<CanFrame> {
    if msg.has(can_flags::RTR) || msg.has(can_flags::ERROR) {
        return None;
    }
    let id = if msg.has(can_flags::EXTENDED) {
        CanId::extended(msg.id)?
    } else {
        CanId::standard(u16::try_from(msg.id).ok()?)?
    };
    if msg.has(can_flags::FD) {
        CanFrame::new_fd(id, msg.data(), msg.has(can_flags::BRS)).ok()
    } else {
        CanFrame::new(id, msg.data()).ok()
    }
}

impl CanBus for IpcCanBus {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        if frame.is_fd() && !self.fd {
            return Err(BusError::FdNotSupported);
        }
        self.seq += 1;
        let msg = to_msg(frame, self.seq, monotonic_ns()).ok_or(BusError::InvalidFrame)?;
        self.publisher.update_connections().map_err(|_| BusError::Disconnected)?;
        self.publisher.publish_copy(&msg).map_err(|_| BusError::Disconnected)?;
        Ok(SendStatus::Sent)
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        if self.rx.is_empty() {
            let rx = &mut self.rx;
            let mut invalid = 0;
            let fd = self.fd;
            let drained = self
                .subscriber
                .try_recv_all(|msg| match from_msg(&msg) {
                    Some(f) if fd || !f.is_fd() => {
                        if rx.len() < RX_QUEUE {
                            rx.push_back(f);
                        }
                    }
                    _ => invalid += 1,
                })
                .map_err(|_| BusError::Disconnected)?;
            self.dropped_invalid += invalid + drained.rejected as u64;
        }
        Ok(self.rx.pop_front())
    }

    fn supports_fd(&self) -> bool {
        self.fd
    }
}
