//! [`SocketCanBus`]: a Linux SocketCAN raw socket (the `socketcan` crate), non-blocking,
//! classic CAN or CAN FD, opened by interface name.
//!
//! - `try_send`: a full socket buffer or driver queue (`EAGAIN`, `ENOBUFS`) is
//!   [`SendStatus::QueueFull`]; other errors are [`BusError::Io`] with the errno. A classic
//!   socket refuses FD frames with [`BusError::FdNotSupported`].
//! - `try_recv`: `EAGAIN` is `Ok(None)`. The socket subscribes to the bus-off and controller
//!   error frames: bus-off becomes [`BusError::BusOff`], error-passive (rx or tx)
//!   [`BusError::ErrorPassive`]; other error frames and remote frames are skipped.
//! - Frames sent on one socket reach the other sockets on the same interface (the kernel's
//!   default local loopback), which is how the conformance suite runs on `vcan`.

use crate::bus::{BusError, CanBus, CanFrame, CanId, SendStatus};
use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, CanSocket, EmbeddedFrame, ExtendedId, Frame, Id,
    Socket, SocketOptions, StandardId,
};
use std::io;

/// Error classes the socket subscribes to: controller problems (error-passive), bus-off,
/// restarted (linux/can/error.h).
const ERROR_MASK: u32 = 0x0004 | 0x0040 | 0x0100;
/// Error class bit: bus-off.
const ERR_BUSOFF: u32 = 0x0040;
/// Error class bit: controller problem, details in data[1].
const ERR_CRTL: u32 = 0x0004;
/// data[1] bits: rx or tx error-passive.
const CRTL_ERROR_PASSIVE: u8 = 0x10 | 0x20;
/// Frames skipped (remote, uninteresting error frames) per `try_recv` at most.
const SKIP_BUDGET: usize = 64;

#[derive(Debug)]
enum Sock {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

/// A SocketCAN endpoint. See the [module docs](self).
#[derive(Debug)]
pub struct SocketCanBus {
    sock: Sock,
    iface: String,
}

/// A SocketCAN interface that could not be opened or set up.
#[derive(Debug, thiserror::Error)]
#[error("SocketCAN interface {iface}: {step}: {source}")]
pub struct OpenError {
    /// The interface name.
    pub iface: String,
    /// What failed (open, non-blocking, error filter).
    pub step: &'static str,
    /// The OS error.
    #[source]
    pub source: io::Error,
}

impl SocketCanBus {
    /// Opens `iface` (e.g. `can0`, `vcan0`) for classic CAN, or for CAN FD and classic
    /// frames when `fd`. Non-blocking.
    ///
    /// # Errors
    /// [`OpenError`] naming the interface and the step.
    pub fn open(iface: &str, fd: bool) -> Result<Self, OpenError> {
        let err = |step: &'static str| move |source| OpenError { iface: iface.to_owned(), step, source };
        let sock = if fd {
            let s = CanFdSocket::open(iface).map_err(err("open CAN FD socket"))?;
            s.set_nonblocking(true).map_err(err("set non-blocking"))?;
            s.set_error_filter(ERROR_MASK).map_err(err("set error filter"))?;
            Sock::Fd(s)
        } else {
            let s = CanSocket::open(iface).map_err(err("open CAN socket"))?;
            s.set_nonblocking(true).map_err(err("set non-blocking"))?;
            s.set_error_filter(ERROR_MASK).map_err(err("set error filter"))?;
            Sock::Classic(s)
        };
        Ok(Self { sock, iface: iface.to_owned() })
    }

    /// The interface name.
    #[must_use]
    pub fn iface(&self) -> &str {
        &self.iface
    }
}

fn to_id(id: CanId) -> Option<Id> {
    if id.is_extended() {
        ExtendedId::new(id.raw()).map(Id::Extended)
    } else {
        StandardId::new(u16::try_from(id.raw()).ok()?).map(Id::Standard)
    }
}

fn from_raw_id(raw: u32, extended: bool) -> Option<CanId> {
    if extended { CanId::extended(raw) } else { CanId::standard(u16::try_from(raw).ok()?) }
}

fn errno(e: &io::Error) -> i32 {
    e.raw_os_error().unwrap_or(0)
}

impl CanBus for SocketCanBus {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        let id = to_id(frame.id()).ok_or(BusError::InvalidFrame)?;
        let result = match (&self.sock, frame.is_fd()) {
            (Sock::Classic(_), true) => return Err(BusError::FdNotSupported),
            (Sock::Classic(s), false) => {
                let f = CanDataFrame::new(id, frame.data()).ok_or(BusError::InvalidFrame)?;
                s.write_frame(&f)
            }
            (Sock::Fd(s), false) => {
                let f = CanDataFrame::new(id, frame.data()).ok_or(BusError::InvalidFrame)?;
                s.write_frame(&f)
            }
            (Sock::Fd(s), true) => {
                let flags = if frame.brs() { FdFlags::BRS } else { FdFlags::empty() };
                let f = CanFdFrame::with_flags(id, frame.data(), flags).ok_or(BusError::InvalidFrame)?;
                s.write_frame(&f)
            }
        };
        match result {
            Ok(()) => Ok(SendStatus::Sent),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.raw_os_error() == Some(libc::ENOBUFS) => {
                Ok(SendStatus::QueueFull)
            }
            Err(e) => Err(BusError::Io { errno: errno(&e) }),
        }
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        for _ in 0..SKIP_BUDGET {
            let read = match &self.sock {
                Sock::Classic(s) => s.read_frame().map(CanAnyFrame::from),
                Sock::Fd(s) => s.read_frame(),
            };
            let any = match read {
                Ok(f) => f,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(BusError::Io { errno: errno(&e) }),
            };
            match any {
                CanAnyFrame::Normal(f) => {
                    let id = from_raw_id(Frame::raw_id(&f), EmbeddedFrame::is_extended(&f))
                        .ok_or(BusError::InvalidFrame)?;
                    return CanFrame::new(id, EmbeddedFrame::data(&f))
                        .map(Some)
                        .map_err(|_| BusError::InvalidFrame);
                }
                CanAnyFrame::Fd(f) => {
                    let id = from_raw_id(Frame::raw_id(&f), EmbeddedFrame::is_extended(&f))
                        .ok_or(BusError::InvalidFrame)?;
                    return CanFrame::new_fd(id, EmbeddedFrame::data(&f), f.is_brs())
                        .map(Some)
                        .map_err(|_| BusError::InvalidFrame);
                }
                CanAnyFrame::Remote(_) => {}
                CanAnyFrame::Error(e) => {
                    let bits = e.error_bits();
                    if bits & ERR_BUSOFF != 0 {
                        return Err(BusError::BusOff);
                    }
                    let ctrl = EmbeddedFrame::data(&e).get(1).copied().unwrap_or(0);
                    if bits & ERR_CRTL != 0 && ctrl & CRTL_ERROR_PASSIVE != 0 {
                        return Err(BusError::ErrorPassive);
                    }
                }
            }
        }
        Ok(None)
    }

    fn supports_fd(&self) -> bool {
        matches!(self.sock, Sock::Fd(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opening_a_missing_interface_names_it() {
        let e = SocketCanBus::open("nosuchcan9", false).unwrap_err();
        assert_eq!(e.iface, "nosuchcan9");
        assert!(e.to_string().contains("nosuchcan9"), "{e}");
    }

    #[test]
    fn ids_convert_both_ways() {
        let s = CanId::standard(0x7FF).unwrap();
        assert!(matches!(to_id(s), Some(Id::Standard(_))));
        let x = CanId::extended(0x1FFF_FFFF).unwrap();
        assert!(matches!(to_id(x), Some(Id::Extended(_))));
        assert_eq!(from_raw_id(0x7FF, false), Some(s));
        assert_eq!(from_raw_id(0x800, false), None);
    }
}
