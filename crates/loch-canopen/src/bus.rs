//! The bus abstraction: [`CanFrame`], [`CanId`], [`BusError`], [`SendStatus`] and the
//! [`CanBus`] trait every backend implements.
//!
//! Non-blocking throughout, in the style of embassy's `TryReadError`: "nothing received yet"
//! is `Ok(None)` and "the transmit queue is full, try later" is `Ok(SendStatus::QueueFull)`;
//! only a broken bus is an `Err`.

use std::fmt;

/// Largest data length of a classic CAN frame.
pub const MAX_CLASSIC_LEN: usize = 8;
/// Largest data length of a CAN FD frame.
pub const MAX_FD_LEN: usize = 64;
/// Largest 11-bit (standard) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest 29-bit (extended) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// The data lengths a CAN FD frame can have above 8 bytes (ISO 11898-1:2015, DLC 9..15).
const FD_LONG_LENGTHS: [usize; 7] = [12, 16, 20, 24, 32, 48, 64];

/// A CAN identifier: 11-bit standard or 29-bit extended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanId {
    raw: u32,
    extended: bool,
}

impl CanId {
    /// An 11-bit standard identifier; `None` above `0x7FF`.
    #[must_use]
    pub const fn standard(raw: u16) -> Option<Self> {
        if raw as u32 <= MAX_STANDARD_ID { Some(Self { raw: raw as u32, extended: false }) } else { None }
    }

    /// A 29-bit extended identifier; `None` above `0x1FFF_FFFF`.
    #[must_use]
    pub const fn extended(raw: u32) -> Option<Self> {
        if raw <= MAX_EXTENDED_ID { Some(Self { raw, extended: true }) } else { None }
    }

    /// A standard identifier from the low 11 bits of `raw` (the higher bits are dropped).
    /// For COB-IDs computed from a validated node ID, which always fit.
    #[must_use]
    pub const fn standard_masked(raw: u16) -> Self {
        Self { raw: (raw as u32) & MAX_STANDARD_ID, extended: false }
    }

    /// The identifier's value (11 or 29 bits).
    #[must_use]
    pub const fn raw(self) -> u32 {
        self.raw
    }

    /// Whether this is a 29-bit extended identifier.
    #[must_use]
    pub const fn is_extended(self) -> bool {
        self.extended
    }
}

impl fmt::Display for CanId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.extended { write!(f, "{:08X}", self.raw) } else { write!(f, "{:03X}", self.raw) }
    }
}

/// Why a [`CanFrame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum FrameError {
    /// More than 8 data bytes for a classic frame.
    #[error("a classic CAN frame carries at most 8 data bytes, not {len}")]
    ClassicTooLong {
        /// The length asked for.
        len: usize,
    },
    /// Not one of the CAN FD lengths 0..=8, 12, 16, 20, 24, 32, 48, 64.
    #[error("{len} bytes is not a CAN FD data length (0..=8, 12, 16, 20, 24, 32, 48, 64)")]
    InvalidFdLength {
        /// The length asked for.
        len: usize,
    },
}

/// Whether `len` is a valid CAN FD data length (0..=8, 12, 16, 20, 24, 32, 48, 64).
#[must_use]
pub fn is_valid_fd_len(len: usize) -> bool {
    len <= MAX_CLASSIC_LEN || FD_LONG_LENGTHS.contains(&len)
}

/// The smallest valid CAN FD data length that holds `len` bytes; `None` above 64.
#[must_use]
pub fn fd_len_at_least(len: usize) -> Option<usize> {
    if len <= MAX_CLASSIC_LEN {
        return Some(len);
    }
    FD_LONG_LENGTHS.iter().copied().find(|&l| l >= len)
}

/// The data length code (DLC, 0..=15) of a valid CAN FD data length; `None` for any other.
#[must_use]
pub fn fd_dlc(len: usize) -> Option<u8> {
    if len <= MAX_CLASSIC_LEN {
        return u8::try_from(len).ok();
    }
    FD_LONG_LENGTHS.iter().position(|&l| l == len).and_then(|i| u8::try_from(9 + i).ok())
}

/// One CAN data frame, classic (0..=8 bytes) or CAN FD (0..=64 bytes of a valid FD length).
///
/// Plain fixed-size data (`Copy`, 72 bytes, no heap). The data bytes past [`len`](Self::len)
/// are always zero, so `==` compares frames by what is on the wire. Remote (RTR) and error
/// frames are not data frames: backends turn error frames into [`BusError`]s and drop remote
/// frames (CANopen as used here has no remote requests).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: CanId,
    len: u8,
    fd: bool,
    brs: bool,
    data: [u8; MAX_FD_LEN],
}

impl CanFrame {
    /// A classic frame.
    ///
    /// # Errors
    /// [`FrameError::ClassicTooLong`] for more than 8 bytes.
    pub fn new(id: CanId, data: &[u8]) -> Result<Self, FrameError> {
        if data.len() > MAX_CLASSIC_LEN {
            return Err(FrameError::ClassicTooLong { len: data.len() });
        }
        Ok(Self::filled(id, data, false, false))
    }

    /// A CAN FD frame; `brs` asks for the bit rate switch (data phase at the data bitrate).
    ///
    /// # Errors
    /// [`FrameError::InvalidFdLength`] unless `data.len()` is a valid FD length (see
    /// [`fd_len_at_least`] to pad).
    pub fn new_fd(id: CanId, data: &[u8], brs: bool) -> Result<Self, FrameError> {
        if !is_valid_fd_len(data.len()) {
            return Err(FrameError::InvalidFdLength { len: data.len() });
        }
        Ok(Self::filled(id, data, true, brs))
    }

    /// A frame of the kind asked for: CAN FD with the bit rate switch when `fd`, else classic.
    ///
    /// # Errors
    /// As [`new`](Self::new) or [`new_fd`](Self::new_fd).
    pub fn new_kind(id: CanId, data: &[u8], fd: bool) -> Result<Self, FrameError> {
        if fd { Self::new_fd(id, data, true) } else { Self::new(id, data) }
    }

    /// A classic frame with no data bytes (SYNC, for instance).
    #[must_use]
    pub const fn empty(id: CanId) -> Self {
        Self { id, len: 0, fd: false, brs: false, data: [0; MAX_FD_LEN] }
    }

    fn filled(id: CanId, src: &[u8], fd: bool, brs: bool) -> Self {
        let mut data = [0u8; MAX_FD_LEN];
        let n = src.len().min(MAX_FD_LEN);
        for (d, s) in data.iter_mut().zip(src.iter()).take(n) {
            *d = *s;
        }
        Self { id, len: u8::try_from(n).unwrap_or(0), fd, brs: fd && brs, data }
    }

    /// The identifier.
    #[must_use]
    pub const fn id(&self) -> CanId {
        self.id
    }

    /// The data bytes (`len()` of them).
    #[must_use]
    pub fn data(&self) -> &[u8] {
        self.data.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Number of data bytes.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the frame carries no data bytes.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether this is a CAN FD frame.
    #[must_use]
    pub const fn is_fd(&self) -> bool {
        self.fd
    }

    /// Whether the CAN FD bit rate switch is set (always false for classic frames).
    #[must_use]
    pub const fn brs(&self) -> bool {
        self.brs
    }
}

impl fmt::Debug for CanFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CanFrame({}{}", self.id, if self.fd { "##" } else { "#" })?;
        if self.fd {
            write!(f, "{}", if self.brs { '1' } else { '0' })?;
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        f.write_str(")")
    }
}

/// What happened to a frame handed to [`CanBus::try_send`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[must_use]
pub enum SendStatus {
    /// Queued for transmission (or delivered, for in-process backends).
    Sent,
    /// The transmit queue is full: nothing was queued; try again later. Not a bus error.
    QueueFull,
}

/// A broken or degraded bus. `Copy` so that the per-cycle path can store and report it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum BusError {
    /// The controller went bus-off (transmit error counter above 255): it takes no part in
    /// bus traffic until it is restarted.
    #[error("bus-off")]
    BusOff,
    /// The controller is error-passive (an error counter above 127): it still works, but the
    /// bus is degraded.
    #[error("error-passive")]
    ErrorPassive,
    /// A CAN FD frame was handed to a backend opened for classic CAN only.
    #[error("CAN FD frame on a classic CAN bus")]
    FdNotSupported,
    /// The other end of an in-process bus is gone.
    #[error("the other end of the bus is gone")]
    Disconnected,
    /// The backend received something that is not a valid data frame (dropped).
    #[error("invalid frame received")]
    InvalidFrame,
    /// An operating-system error (errno) from the socket.
    #[error("I/O error (errno {errno})")]
    Io {
        /// The raw OS error number.
        errno: i32,
    },
}

/// A CAN bus endpoint: non-blocking send and receive of [`CanFrame`]s.
///
/// Implementations never block and never allocate per frame. Frames sent on one endpoint
/// arrive in order at the other endpoints of the same bus. The conformance suite
/// ([`crate::conformance`]) states the contract as tests; run it for every backend.
pub trait CanBus {
    /// Queues `frame` for transmission.
    ///
    /// `Ok(SendStatus::QueueFull)` when there is no room now (not an error: the caller decides
    /// whether to retry or drop).
    ///
    /// # Errors
    /// A [`BusError`] when the bus is broken (bus-off, I/O error), or
    /// [`BusError::FdNotSupported`] for an FD frame on a classic bus.
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError>;

    /// The next received frame, `Ok(None)` when nothing is pending.
    ///
    /// # Errors
    /// A [`BusError`] when the bus reports a fault (bus-off, error-passive, I/O error). The
    /// call after an error carries on with the next frame.
    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError>;

    /// Whether this endpoint sends and receives CAN FD frames.
    fn supports_fd(&self) -> bool {
        false
    }
}

impl<B: CanBus + ?Sized> CanBus for &mut B {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        (**self).try_send(frame)
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        (**self).try_recv()
    }

    fn supports_fd(&self) -> bool {
        (**self).supports_fd()
    }
}

impl<B: CanBus + ?Sized> CanBus for Box<B> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        (**self).try_send(frame)
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        (**self).try_recv()
    }

    fn supports_fd(&self) -> bool {
        (**self).supports_fd()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_range_checked() {
        assert!(CanId::standard(0x7FF).is_some());
        assert!(CanId::standard(0x800).is_none());
        assert!(CanId::extended(0x1FFF_FFFF).is_some());
        assert!(CanId::extended(0x2000_0000).is_none());
        assert_eq!(CanId::standard_masked(0x8FF).raw(), 0x0FF);
    }

    #[test]
    fn classic_and_fd_lengths() {
        let id = CanId::standard(0x123).unwrap();
        assert!(CanFrame::new(id, &[0; 8]).is_ok());
        assert_eq!(CanFrame::new(id, &[0; 9]), Err(FrameError::ClassicTooLong { len: 9 }));
        for len in 0..=64 {
            assert_eq!(CanFrame::new_fd(id, &[0xAA; 64][..len], true).is_ok(), is_valid_fd_len(len));
        }
        assert_eq!(fd_len_at_least(9), Some(12));
        assert_eq!(fd_len_at_least(49), Some(64));
        assert_eq!(fd_len_at_least(65), None);
        assert_eq!(fd_dlc(64), Some(15));
        assert_eq!(fd_dlc(12), Some(9));
        assert_eq!(fd_dlc(13), None);
    }

    #[test]
    fn unused_bytes_are_zero_and_equality_is_by_wire_content() {
        let id = CanId::standard(0x1).unwrap();
        let a = CanFrame::new(id, &[1, 2, 3]).unwrap();
        let b = CanFrame::new(id, &[1, 2, 3]).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.data(), &[1, 2, 3]);
        assert_ne!(a, CanFrame::new_fd(id, &[1, 2, 3], false).unwrap());
        // BRS is meaningless on classic frames and never set there.
        assert!(!CanFrame::new(id, &[]).unwrap().brs());
        assert_eq!(format!("{a:?}"), "CanFrame(001#010203)");
    }
}
