//! [`Loopback`]: an in-process bus with two ends and fixed-capacity queues.
//!
//! Chosen over an echo mode because it is what every test needs: the master on one end, the
//! emulated drives ([`crate::drive::DriveBank`]) on the other. What one end sends, the other
//! receives, in order. Each direction has its own queue of `capacity` frames, allocated once
//! at construction; a send into a full queue returns [`SendStatus::QueueFull`] and queues
//! nothing (back-pressure, as a full transmit queue of a real controller). The ends are
//! `Send`, so the two sides may run on different threads.
//!
//! Fault injection for tests: [`Loopback::set_bus_off`] makes an end bus-off (every call
//! returns [`BusError::BusOff`], frames sent to it are lost) and [`Loopback::inject_error`]
//! makes its next `try_recv` report one error, as an error frame would.

use crate::bus::{BusError, CanBus, CanFrame, SendStatus};
use std::sync::{Arc, Mutex, MutexGuard};

/// A bounded FIFO of frames in a buffer allocated once.
#[derive(Debug)]
struct FrameQueue {
    buf: Box<[CanFrame]>,
    head: usize,
    len: usize,
}

impl FrameQueue {
    fn new(capacity: usize, fill: CanFrame) -> Self {
        Self { buf: vec![fill; capacity.max(1)].into_boxed_slice(), head: 0, len: 0 }
    }

    fn push(&mut self, frame: CanFrame) -> bool {
        let cap = self.buf.len();
        if self.len >= cap {
            return false;
        }
        let tail = (self.head + self.len) % cap;
        if let Some(slot) = self.buf.get_mut(tail) {
            *slot = frame;
            self.len += 1;
            true
        } else {
            false
        }
    }

    fn pop(&mut self) -> Option<CanFrame> {
        if self.len == 0 {
            return None;
        }
        let frame = self.buf.get(self.head).copied();
        self.head = (self.head + 1) % self.buf.len();
        self.len -= 1;
        frame
    }
}

#[derive(Debug)]
struct Shared {
    /// `inbox[i]`: frames waiting for end `i`.
    inbox: [FrameQueue; 2],
    alive: [bool; 2],
    bus_off: [bool; 2],
    pending_error: [Option<BusError>; 2],
}

/// One end of an in-process two-ended CAN bus. See the [module docs](self).
#[derive(Debug)]
pub struct Loopback {
    shared: Arc<Mutex<Shared>>,
    side: usize,
    fd: bool,
}

impl Loopback {
    /// Two connected ends, each direction queueing up to `capacity` frames (at least 1), CAN FD
    /// capable.
    #[must_use]
    pub fn pair(capacity: usize) -> (Self, Self) {
        Self::pair_with(capacity, true)
    }

    /// Two connected ends for classic CAN only: an FD frame is refused with
    /// [`BusError::FdNotSupported`].
    #[must_use]
    pub fn pair_classic(capacity: usize) -> (Self, Self) {
        Self::pair_with(capacity, false)
    }

    fn pair_with(capacity: usize, fd: bool) -> (Self, Self) {
        let fill = CanFrame::empty(crate::bus::CanId::standard_masked(0));
        let shared = Arc::new(Mutex::new(Shared {
            inbox: [FrameQueue::new(capacity, fill), FrameQueue::new(capacity, fill)],
            alive: [true, true],
            bus_off: [false, false],
            pending_error: [None, None],
        }));
        (Self { shared: Arc::clone(&shared), side: 0, fd }, Self { shared, side: 1, fd })
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        // A panic elsewhere while holding the lock leaves the queues consistent (every update
        // is a single push or pop), so a poisoned lock is used as it is.
        self.shared.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Makes this end bus-off (`true`) or recovers it (`false`). While bus-off every call on
    /// this end returns [`BusError::BusOff`] and frames the other end sends to it are lost.
    pub fn set_bus_off(&self, bus_off: bool) {
        let mut s = self.lock();
        if let Some(b) = s.bus_off.get_mut(self.side) {
            *b = bus_off;
        }
    }

    /// The next `try_recv` on this end returns `Err(error)` once (as an error frame would).
    pub fn inject_error(&self, error: BusError) {
        let mut s = self.lock();
        if let Some(e) = s.pending_error.get_mut(self.side) {
            *e = Some(error);
        }
    }

    /// Number of frames waiting to be received on this end.
    #[must_use]
    pub fn pending(&self) -> usize {
        self.lock().inbox.get(self.side).map_or(0, |q| q.len)
    }
}

impl Drop for Loopback {
    fn drop(&mut self) {
        let mut s = self.lock();
        if let Some(a) = s.alive.get_mut(self.side) {
            *a = false;
        }
    }
}

impl CanBus for Loopback {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        if frame.is_fd() && !self.fd {
            return Err(BusError::FdNotSupported);
        }
        let other = 1 - self.side;
        let mut s = self.lock();
        if s.bus_off.get(self.side).copied().unwrap_or(false) {
            return Err(BusError::BusOff);
        }
        if !s.alive.get(other).copied().unwrap_or(false) {
            return Err(BusError::Disconnected);
        }
        if s.bus_off.get(other).copied().unwrap_or(false) {
            // The frame goes onto the wire but the bus-off receiver cannot take it.
            return Ok(SendStatus::Sent);
        }
        let queued = s.inbox.get_mut(other).is_some_and(|q| q.push(*frame));
        Ok(if queued { SendStatus::Sent } else { SendStatus::QueueFull })
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        let side = self.side;
        let mut s = self.lock();
        if let Some(err) = s.pending_error.get_mut(side).and_then(Option::take) {
            return Err(err);
        }
        if s.bus_off.get(side).copied().unwrap_or(false) {
            return Err(BusError::BusOff);
        }
        match s.inbox.get_mut(side).and_then(FrameQueue::pop) {
            Some(frame) => Ok(Some(frame)),
            None if !s.alive.get(1 - side).copied().unwrap_or(false) => Err(BusError::Disconnected),
            None => Ok(None),
        }
    }

    fn supports_fd(&self) -> bool {
        self.fd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::CanId;

    fn frame(n: u8) -> CanFrame {
        CanFrame::new(CanId::standard(0x100).unwrap(), &[n]).unwrap()
    }

    #[test]
    fn bus_off_and_injected_errors() {
        let (mut a, mut b) = Loopback::pair(4);
        b.inject_error(BusError::ErrorPassive);
        assert_eq!(a.try_send(&frame(1)), Ok(SendStatus::Sent));
        assert_eq!(b.try_recv(), Err(BusError::ErrorPassive));
        assert_eq!(b.try_recv(), Ok(Some(frame(1))));
        b.set_bus_off(true);
        assert_eq!(b.try_recv(), Err(BusError::BusOff));
        assert_eq!(b.try_send(&frame(2)), Err(BusError::BusOff));
        assert_eq!(a.try_send(&frame(3)), Ok(SendStatus::Sent)); // lost
        b.set_bus_off(false);
        assert_eq!(b.try_recv(), Ok(None));
    }

    #[test]
    fn dropped_peer_is_disconnected() {
        let (mut a, b) = Loopback::pair(4);
        drop(b);
        assert_eq!(a.try_send(&frame(1)), Err(BusError::Disconnected));
        assert_eq!(a.try_recv(), Err(BusError::Disconnected));
    }

    #[test]
    fn classic_pair_refuses_fd() {
        let (mut a, _b) = Loopback::pair_classic(4);
        let fd = CanFrame::new_fd(CanId::standard(1).unwrap(), &[0; 12], true).unwrap();
        assert_eq!(a.try_send(&fd), Err(BusError::FdNotSupported));
        assert!(!a.supports_fd());
    }
}
