//! The CANopen CiA 301 subset: node IDs, COB-IDs of the predefined connection set, NMT, SYNC,
//! EMCY, heartbeat and expedited SDO, each with an encoder and a decoder.
//!
//! Decoders take a [`CanFrame`] (or bytes) from the bus and return a typed [`DecodeError`]
//! for anything malformed; they never panic, whatever the input.

use crate::bus::{CanFrame, CanId};
use std::fmt;

/// COB-ID of NMT node control (master -> nodes).
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// Base COB-ID of EMCY (+ node ID).
pub const COB_EMCY: u16 = 0x080;
/// Base COB-ID of TPDO1 (node -> master, + node ID).
pub const COB_TPDO1: u16 = 0x180;
/// Base COB-ID of RPDO1 (master -> node, + node ID).
pub const COB_RPDO1: u16 = 0x200;
/// Base COB-ID of SDO server -> client ("tx" from the node, + node ID).
pub const COB_SDO_TX: u16 = 0x580;
/// Base COB-ID of SDO client -> server ("rx" at the node, + node ID).
pub const COB_SDO_RX: u16 = 0x600;
/// Base COB-ID of heartbeat / boot-up (+ node ID).
pub const COB_HEARTBEAT: u16 = 0x700;

/// Object 0x1016: consumer heartbeat time; sub 1 (u32) = node ID in bits 16..23, time (ms) in
/// bits 0..15 (0: not monitored).
pub const OD_HEARTBEAT_CONSUMER: u16 = 0x1016;
/// EMCY error code: heartbeat (or life guarding) error, a monitored node fell silent.
pub const EMCY_HEARTBEAT_ERROR: u16 = 0x8130;
/// EMCY error code: PDO not processed due to a length error (shorter than its mapping).
pub const EMCY_PDO_LENGTH: u16 = 0x8210;
/// EMCY error code: PDO length exceeded (longer than its mapping; the mapped bytes are used).
pub const EMCY_PDO_LENGTH_EXCEEDED: u16 = 0x8220;
/// EMCY error code (CiA 402): sync controller, here the SYNC supervised by 0x1006 stopped.
pub const EMCY_SYNC_LOST: u16 = 0x8700;
/// Error register bit 0: generic error (set with any other).
pub const ERROR_REGISTER_GENERIC: u8 = 0x01;
/// Error register bit 4: communication error.
pub const ERROR_REGISTER_COMMUNICATION: u8 = 0x10;

/// Object 0x1018: identity (sub 1 vendor ID, 2 product code, 3 revision, 4 serial; u32).
pub const OD_IDENTITY: u16 = 0x1018;
/// 0x1018 sub-index of the vendor ID.
pub const IDENTITY_VENDOR: u8 = 1;
/// 0x1018 sub-index of the product code.
pub const IDENTITY_PRODUCT: u8 = 2;

/// Object 0x1017: producer heartbeat time (u16, ms).
pub const OD_HEARTBEAT_PRODUCER: u16 = 0x1017;
/// Object 0x1000: device type (u32).
pub const OD_DEVICE_TYPE: u16 = 0x1000;

/// A CANopen node ID, 1..=127.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// Node ID 1.
    pub const MIN: Self = Self(1);
    /// Node ID 127.
    pub const MAX: Self = Self(127);

    /// The node ID `raw`, or `None` outside 1..=127.
    #[must_use]
    pub const fn new(raw: u8) -> Option<Self> {
        if raw >= 1 && raw <= 127 { Some(Self(raw)) } else { None }
    }

    /// The raw value, 1..=127.
    #[must_use]
    pub const fn get(self) -> u8 {
        self.0
    }

    /// `base + node`: the COB-ID of this node's object at `base`.
    #[must_use]
    pub const fn cob(self, base: u16) -> CanId {
        CanId::standard_masked(base + self.0 as u16)
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A malformed or unexpected frame, from any decoder of this crate. `Copy`, for the hot path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum DecodeError {
    /// The frame's COB-ID is not the one this decoder reads (or an extended ID).
    #[error("unexpected COB-ID 0x{id:X}")]
    WrongId {
        /// The identifier received.
        id: u32,
    },
    /// The frame has the wrong number of data bytes.
    #[error("{got} data bytes, expected {expected}")]
    WrongLength {
        /// The length the protocol requires (the smallest, where several are allowed).
        expected: u8,
        /// The length received.
        got: u8,
    },
    /// An NMT command specifier that CiA 301 does not define.
    #[error("unknown NMT command 0x{0:02X}")]
    UnknownNmtCommand(u8),
    /// A heartbeat state that CiA 301 does not define.
    #[error("unknown NMT state 0x{0:02X} in heartbeat")]
    UnknownNmtState(u8),
    /// An NMT frame addressed to node ID 128..=255.
    #[error("NMT frame for invalid node ID {0}")]
    InvalidNode(u8),
    /// An SDO command specifier outside the expedited subset (segmented or block transfer).
    #[error("SDO command specifier 0x{0:02X} is not in the expedited subset")]
    SdoNotExpedited(u8),
    /// A statusword that matches no CiA 402 state.
    #[error("statusword 0x{0:04X} matches no CiA 402 state")]
    UnknownStatusword(u16),
}

fn expect_len(frame: &CanFrame, len: u8) -> Result<(), DecodeError> {
    let got = u8::try_from(frame.len()).unwrap_or(u8::MAX);
    if got == len { Ok(()) } else { Err(DecodeError::WrongLength { expected: len, got }) }
}

/// Builds a classic frame of at most 8 bytes; the callers here pass fixed small arrays.
pub(crate) fn classic(id: CanId, data: &[u8]) -> CanFrame {
    CanFrame::new(id, data).unwrap_or(CanFrame::empty(id))
}

/// What a COB-ID of the predefined connection set means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cob {
    /// NMT node control.
    Nmt,
    /// SYNC.
    Sync,
    /// EMCY of a node.
    Emcy(NodeId),
    /// TPDO1 of a node.
    Tpdo1(NodeId),
    /// RPDO1 of a node.
    Rpdo1(NodeId),
    /// SDO reply from a node.
    SdoTx(NodeId),
    /// SDO request to a node.
    SdoRx(NodeId),
    /// Heartbeat or boot-up of a node.
    Heartbeat(NodeId),
    /// Anything else (other PDOs, extended IDs, LSS, ...).
    Other,
}

impl Cob {
    /// Classifies an identifier by the predefined connection set.
    #[must_use]
    pub fn of(id: CanId) -> Self {
        if id.is_extended() {
            return Self::Other;
        }
        let raw = id.raw();
        let function = raw & 0x780;
        let node = NodeId::new(u8::try_from(raw & 0x7F).unwrap_or(0));
        match (function, node) {
            (0x000, None) => Self::Nmt,
            (0x080, None) => Self::Sync,
            (0x080, Some(n)) => Self::Emcy(n),
            (0x180, Some(n)) => Self::Tpdo1(n),
            (0x200, Some(n)) => Self::Rpdo1(n),
            (0x580, Some(n)) => Self::SdoTx(n),
            (0x600, Some(n)) => Self::SdoRx(n),
            (0x700, Some(n)) => Self::Heartbeat(n),
            _ => Self::Other,
        }
    }
}

// ---------------------------------------------------------------------------------------- NMT

/// NMT node control commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// Start remote node (-> Operational).
    Start,
    /// Stop remote node (-> Stopped).
    Stop,
    /// Enter pre-operational.
    EnterPreOperational,
    /// Reset node (application and communication).
    ResetNode,
    /// Reset communication.
    ResetCommunication,
}

impl NmtCommand {
    /// The command specifier byte.
    #[must_use]
    pub const fn code(self) -> u8 {
        match self {
            Self::Start => 0x01,
            Self::Stop => 0x02,
            Self::EnterPreOperational => 0x80,
            Self::ResetNode => 0x81,
            Self::ResetCommunication => 0x82,
        }
    }

    /// The command of a specifier byte.
    ///
    /// # Errors
    /// [`DecodeError::UnknownNmtCommand`].
    pub const fn from_code(code: u8) -> Result<Self, DecodeError> {
        match code {
            0x01 => Ok(Self::Start),
            0x02 => Ok(Self::Stop),
            0x80 => Ok(Self::EnterPreOperational),
            0x81 => Ok(Self::ResetNode),
            0x82 => Ok(Self::ResetCommunication),
            c => Err(DecodeError::UnknownNmtCommand(c)),
        }
    }
}

/// An NMT frame: `command` for one node, or for all nodes when `node` is `None` (node 0).
#[must_use]
pub fn encode_nmt(command: NmtCommand, node: Option<NodeId>) -> CanFrame {
    classic(CanId::standard_masked(COB_NMT), &[command.code(), node.map_or(0, NodeId::get)])
}

/// Decodes an NMT frame into the command and its node (`None`: all nodes).
///
/// # Errors
/// Wrong COB-ID or length, an unknown command, node ID above 127.
pub fn decode_nmt(frame: &CanFrame) -> Result<(NmtCommand, Option<NodeId>), DecodeError> {
    if Cob::of(frame.id()) != Cob::Nmt {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    }
    expect_len(frame, 2)?;
    let (cs, node) = match frame.data() {
        [cs, node] => (*cs, *node),
        _ => return Err(DecodeError::WrongLength { expected: 2, got: 0 }),
    };
    let command = NmtCommand::from_code(cs)?;
    match node {
        0 => Ok((command, None)),
        n => NodeId::new(n).map(|id| (command, Some(id))).ok_or(DecodeError::InvalidNode(n)),
    }
}

// --------------------------------------------------------------------------------------- SYNC

/// A SYNC frame: no data, or the one-byte counter (1..=240) of CiA 301 when `counter` is set.
/// As a CAN FD frame with the bit rate switch when `fd`.
#[must_use]
pub fn encode_sync(counter: Option<u8>, fd: bool) -> CanFrame {
    let id = CanId::standard_masked(COB_SYNC);
    let frame = match counter {
        Some(c) => CanFrame::new_kind(id, &[c], fd),
        None => CanFrame::new_kind(id, &[], fd),
    };
    frame.unwrap_or(CanFrame::empty(id))
}

/// Decodes a SYNC frame: its counter, if it has one.
///
/// # Errors
/// Wrong COB-ID, or more than one data byte.
pub fn decode_sync(frame: &CanFrame) -> Result<Option<u8>, DecodeError> {
    if Cob::of(frame.id()) != Cob::Sync {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    }
    match frame.data() {
        [] => Ok(None),
        [c] => Ok(Some(*c)),
        _ => Err(DecodeError::WrongLength { expected: 0, got: u8::try_from(frame.len()).unwrap_or(u8::MAX) }),
    }
}

// ---------------------------------------------------------------------------------- heartbeat

/// The NMT state a node reports in its heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// Boot-up message (sent once after initialisation).
    BootUp,
    /// Stopped.
    Stopped,
    /// Operational: PDOs are exchanged.
    Operational,
    /// Pre-operational: SDO and NMT only.
    PreOperational,
}

impl NmtState {
    /// The state byte in the heartbeat.
    #[must_use]
    pub const fn code(self) -> u8 {
        match self {
            Self::BootUp => 0x00,
            Self::Stopped => 0x04,
            Self::Operational => 0x05,
            Self::PreOperational => 0x7F,
        }
    }

    /// The state of a heartbeat byte; bit 7 (the node-guarding toggle bit) is ignored.
    ///
    /// # Errors
    /// [`DecodeError::UnknownNmtState`].
    pub const fn from_code(code: u8) -> Result<Self, DecodeError> {
        match code & 0x7F {
            0x00 => Ok(Self::BootUp),
            0x04 => Ok(Self::Stopped),
            0x05 => Ok(Self::Operational),
            0x7F => Ok(Self::PreOperational),
            _ => Err(DecodeError::UnknownNmtState(code)),
        }
    }
}

/// A heartbeat (or, with [`NmtState::BootUp`], boot-up) frame of `node`.
#[must_use]
pub fn encode_heartbeat(node: NodeId, state: NmtState) -> CanFrame {
    classic(node.cob(COB_HEARTBEAT), &[state.code()])
}

/// Decodes a heartbeat frame into the node and its state.
///
/// # Errors
/// Wrong COB-ID or length, an unknown state.
pub fn decode_heartbeat(frame: &CanFrame) -> Result<(NodeId, NmtState), DecodeError> {
    let Cob::Heartbeat(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    expect_len(frame, 1)?;
    let state = frame.data().first().copied().unwrap_or(0);
    Ok((node, NmtState::from_code(state)?))
}

// --------------------------------------------------------------------------------------- EMCY

/// An emergency message (CiA 301 7.2.7.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Emcy {
    /// Emergency error code (CiA 301 / CiA 402 table); 0x0000 is "error reset or no error".
    pub code: u16,
    /// Error register (object 0x1001).
    pub register: u8,
    /// Manufacturer-specific bytes.
    pub manufacturer: [u8; 5],
}

impl Emcy {
    /// Whether this is the "error reset / no error" message (code 0x0000).
    #[must_use]
    pub const fn is_reset(&self) -> bool {
        self.code == 0
    }
}

/// An EMCY frame of `node`.
#[must_use]
pub fn encode_emcy(node: NodeId, emcy: &Emcy) -> CanFrame {
    let [c0, c1] = emcy.code.to_le_bytes();
    let [m0, m1, m2, m3, m4] = emcy.manufacturer;
    classic(node.cob(COB_EMCY), &[c0, c1, emcy.register, m0, m1, m2, m3, m4])
}

/// Decodes an EMCY frame (exactly 8 bytes) into its node and content.
///
/// # Errors
/// Wrong COB-ID or length.
pub fn decode_emcy(frame: &CanFrame) -> Result<(NodeId, Emcy), DecodeError> {
    let Cob::Emcy(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    expect_len(frame, 8)?;
    match *frame.data() {
        [c0, c1, register, m0, m1, m2, m3, m4] => Ok((
            node,
            Emcy { code: u16::from_le_bytes([c0, c1]), register, manufacturer: [m0, m1, m2, m3, m4] },
        )),
        _ => Err(DecodeError::WrongLength { expected: 8, got: 0 }),
    }
}

// ---------------------------------------------------------------------------------------- SDO

/// An object dictionary address: index and sub-index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct OdAddress {
    /// Index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
}

impl OdAddress {
    /// `index:sub`.
    #[must_use]
    pub const fn new(index: u16, sub: u8) -> Self {
        Self { index, sub }
    }
}

impl fmt::Display for OdAddress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "0x{:04X}:{}", self.index, self.sub)
    }
}

/// 1..=4 bytes of an expedited SDO transfer, little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoData {
    bytes: [u8; 4],
    len: u8,
}

impl SdoData {
    /// The first `len` (1..=4, clamped) bytes of `bytes`; the rest are zeroed.
    #[must_use]
    pub fn new(bytes: [u8; 4], len: u8) -> Self {
        let len = len.clamp(1, 4);
        let mut b = [0u8; 4];
        for (i, (d, s)) in b.iter_mut().zip(bytes).enumerate() {
            if i < usize::from(len) {
                *d = s;
            }
        }
        Self { bytes: b, len }
    }

    /// One byte.
    #[must_use]
    pub fn u8(v: u8) -> Self {
        Self::new([v, 0, 0, 0], 1)
    }

    /// One signed byte.
    #[must_use]
    pub fn i8(v: i8) -> Self {
        Self::new([v.to_le_bytes()[0], 0, 0, 0], 1)
    }

    /// Two bytes.
    #[must_use]
    pub fn u16(v: u16) -> Self {
        let [a, b] = v.to_le_bytes();
        Self::new([a, b, 0, 0], 2)
    }

    /// Four bytes.
    #[must_use]
    pub fn u32(v: u32) -> Self {
        Self::new(v.to_le_bytes(), 4)
    }

    /// The bytes (1..=4).
    #[must_use]
    pub fn bytes(&self) -> &[u8] {
        self.bytes.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// Number of bytes, 1..=4.
    #[must_use]
    pub const fn len(&self) -> u8 {
        self.len
    }

    /// Always false: an expedited transfer carries at least one byte.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// The value as an unsigned integer (zero-extended).
    #[must_use]
    pub const fn as_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }
}

/// A request from the SDO client (the master) to a node's server, expedited only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Write `data` to `addr` (initiate download, expedited, size indicated).
    Download {
        /// Object.
        addr: OdAddress,
        /// Value.
        data: SdoData,
    },
    /// Read `addr` (initiate upload).
    Upload {
        /// Object.
        addr: OdAddress,
    },
    /// Abort the transfer at `addr` with an abort code.
    Abort {
        /// Object.
        addr: OdAddress,
        /// CiA 301 abort code.
        code: u32,
    },
}

/// A reply from a node's SDO server, expedited only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// The download to `addr` was accepted.
    DownloadAck {
        /// Object.
        addr: OdAddress,
    },
    /// The value of `addr` (expedited upload).
    Upload {
        /// Object.
        addr: OdAddress,
        /// Value.
        data: SdoData,
    },
    /// The transfer at `addr` was aborted with a CiA 301 abort code.
    Abort {
        /// Object.
        addr: OdAddress,
        /// Abort code (e.g. 0x0602_0000 object does not exist).
        code: u32,
    },
}

/// Abort code: object does not exist in the object dictionary.
pub const SDO_ABORT_NO_OBJECT: u32 = 0x0602_0000;
/// Abort code: data type does not match, length of service parameter does not match.
pub const SDO_ABORT_LENGTH: u32 = 0x0607_0010;
/// Abort code: attempt to write a read-only object.
pub const SDO_ABORT_READ_ONLY: u32 = 0x0601_0002;
/// Abort code: value range of parameter exceeded.
pub const SDO_ABORT_RANGE: u32 = 0x0609_0030;
/// Abort code: command specifier not valid or unknown.
pub const SDO_ABORT_COMMAND: u32 = 0x0504_0001;
/// Abort code: SDO protocol timed out.
pub const SDO_ABORT_TIMEOUT: u32 = 0x0504_0000;
/// SDO abort code: sub-index does not exist.
pub const SDO_ABORT_NO_SUB: u32 = 0x0609_0011;
/// SDO abort code: data cannot be stored because of the present device state (e.g. a PDO's
/// mapping written while the PDO is valid).
pub const SDO_ABORT_DEVICE_STATE: u32 = 0x0800_0022;
/// SDO abort code: the object cannot be mapped to the PDO.
pub const SDO_ABORT_NOT_MAPPABLE: u32 = 0x0604_0041;
/// SDO abort code: the mapped objects would exceed the PDO's length.
pub const SDO_ABORT_PDO_LENGTH: u32 = 0x0604_0042;

fn sdo_frame(id: CanId, cs: u8, addr: OdAddress, payload: [u8; 4]) -> CanFrame {
    let [i0, i1] = addr.index.to_le_bytes();
    let [d0, d1, d2, d3] = payload;
    classic(id, &[cs, i0, i1, addr.sub, d0, d1, d2, d3])
}

fn sdo_fields(frame: &CanFrame) -> Result<(u8, OdAddress, [u8; 4]), DecodeError> {
    expect_len(frame, 8)?;
    match *frame.data() {
        [cs, i0, i1, sub, d0, d1, d2, d3] => {
            Ok((cs, OdAddress::new(u16::from_le_bytes([i0, i1]), sub), [d0, d1, d2, d3]))
        }
        _ => Err(DecodeError::WrongLength { expected: 8, got: 0 }),
    }
}

/// The length of an expedited transfer from its command byte (bits e, s and n).
fn expedited_len(cs: u8) -> Result<u8, DecodeError> {
    let expedited = cs & 0x02 != 0;
    let size_indicated = cs & 0x01 != 0;
    match (expedited, size_indicated) {
        (true, true) => Ok(4u8.saturating_sub((cs >> 2) & 0x03)),
        (true, false) => Ok(4),
        (false, _) => Err(DecodeError::SdoNotExpedited(cs)),
    }
}

/// The frame (COB-ID 0x600 + node) of an SDO request to `node`.
#[must_use]
pub fn encode_sdo_request(node: NodeId, request: &SdoRequest) -> CanFrame {
    let id = node.cob(COB_SDO_RX);
    match *request {
        SdoRequest::Download { addr, data } => {
            sdo_frame(id, 0x23 | (4u8.saturating_sub(data.len()) << 2), addr, data.bytes)
        }
        SdoRequest::Upload { addr } => sdo_frame(id, 0x40, addr, [0; 4]),
        SdoRequest::Abort { addr, code } => sdo_frame(id, 0x80, addr, code.to_le_bytes()),
    }
}

/// Decodes an SDO request (what a node's server reads).
///
/// # Errors
/// Wrong COB-ID or length, a non-expedited or unknown command specifier.
pub fn decode_sdo_request(frame: &CanFrame) -> Result<(NodeId, SdoRequest), DecodeError> {
    let Cob::SdoRx(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    let (cs, addr, payload) = sdo_fields(frame)?;
    let request = match cs >> 5 {
        1 => SdoRequest::Download { addr, data: SdoData::new(payload, expedited_len(cs)?) },
        2 => SdoRequest::Upload { addr },
        4 => SdoRequest::Abort { addr, code: u32::from_le_bytes(payload) },
        _ => return Err(DecodeError::SdoNotExpedited(cs)),
    };
    Ok((node, request))
}

/// The frame (COB-ID 0x580 + node) of an SDO reply from `node`.
#[must_use]
pub fn encode_sdo_response(node: NodeId, response: &SdoResponse) -> CanFrame {
    let id = node.cob(COB_SDO_TX);
    match *response {
        SdoResponse::DownloadAck { addr } => sdo_frame(id, 0x60, addr, [0; 4]),
        SdoResponse::Upload { addr, data } => {
            sdo_frame(id, 0x43 | (4u8.saturating_sub(data.len()) << 2), addr, data.bytes)
        }
        SdoResponse::Abort { addr, code } => sdo_frame(id, 0x80, addr, code.to_le_bytes()),
    }
}

/// Decodes an SDO reply (what the master reads).
///
/// # Errors
/// Wrong COB-ID or length, a non-expedited or unknown command specifier.
pub fn decode_sdo_response(frame: &CanFrame) -> Result<(NodeId, SdoResponse), DecodeError> {
    let Cob::SdoTx(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    let (cs, addr, payload) = sdo_fields(frame)?;
    let response = match cs >> 5 {
        3 => SdoResponse::DownloadAck { addr },
        2 => SdoResponse::Upload { addr, data: SdoData::new(payload, expedited_len(cs)?) },
        4 => SdoResponse::Abort { addr, code: u32::from_le_bytes(payload) },
        _ => return Err(DecodeError::SdoNotExpedited(cs)),
    };
    Ok((node, response))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn node_ids() {
        assert!(NodeId::new(0).is_none());
        assert!(NodeId::new(128).is_none());
        assert_eq!(n(127).cob(COB_HEARTBEAT).raw(), 0x77F);
    }

    #[test]
    fn classify_predefined_connection_set() {
        let id = |raw| CanId::standard(raw).unwrap();
        assert_eq!(Cob::of(id(0x000)), Cob::Nmt);
        assert_eq!(Cob::of(id(0x080)), Cob::Sync);
        assert_eq!(Cob::of(id(0x081)), Cob::Emcy(n(1)));
        assert_eq!(Cob::of(id(0x18E)), Cob::Tpdo1(n(14)));
        assert_eq!(Cob::of(id(0x201)), Cob::Rpdo1(n(1)));
        assert_eq!(Cob::of(id(0x585)), Cob::SdoTx(n(5)));
        assert_eq!(Cob::of(id(0x605)), Cob::SdoRx(n(5)));
        assert_eq!(Cob::of(id(0x70E)), Cob::Heartbeat(n(14)));
        assert_eq!(Cob::of(id(0x700)), Cob::Other);
        assert_eq!(Cob::of(id(0x001)), Cob::Other);
        assert_eq!(Cob::of(CanId::extended(0x181).unwrap()), Cob::Other);
    }

    #[test]
    fn nmt_round_trip_and_errors() {
        let f = encode_nmt(NmtCommand::Start, Some(n(3)));
        assert_eq!(f.id().raw(), 0);
        assert_eq!(f.data(), &[0x01, 3]);
        assert_eq!(decode_nmt(&f), Ok((NmtCommand::Start, Some(n(3)))));
        assert_eq!(decode_nmt(&encode_nmt(NmtCommand::ResetNode, None)), Ok((NmtCommand::ResetNode, None)));
        let bad = CanFrame::new(CanId::standard(0).unwrap(), &[0x03, 1]).unwrap();
        assert_eq!(decode_nmt(&bad), Err(DecodeError::UnknownNmtCommand(3)));
        let bad = CanFrame::new(CanId::standard(0).unwrap(), &[0x01, 200]).unwrap();
        assert_eq!(decode_nmt(&bad), Err(DecodeError::InvalidNode(200)));
        let bad = CanFrame::new(CanId::standard(0).unwrap(), &[0x01]).unwrap();
        assert_eq!(decode_nmt(&bad), Err(DecodeError::WrongLength { expected: 2, got: 1 }));
    }

    #[test]
    fn sync_heartbeat_emcy() {
        assert_eq!(decode_sync(&encode_sync(None, false)), Ok(None));
        assert_eq!(decode_sync(&encode_sync(Some(7), true)), Ok(Some(7)));
        let hb = encode_heartbeat(n(9), NmtState::PreOperational);
        assert_eq!((hb.id().raw(), hb.data()), (0x709, &[0x7F][..]));
        assert_eq!(decode_heartbeat(&hb), Ok((n(9), NmtState::PreOperational)));
        let bad = CanFrame::new(n(9).cob(COB_HEARTBEAT), &[0x06]).unwrap();
        assert_eq!(decode_heartbeat(&bad), Err(DecodeError::UnknownNmtState(6)));
        let e = Emcy { code: 0x2310, register: 0x03, manufacturer: [1, 2, 3, 4, 5] };
        let f = encode_emcy(n(2), &e);
        assert_eq!(f.data(), &[0x10, 0x23, 0x03, 1, 2, 3, 4, 5]);
        assert_eq!(decode_emcy(&f), Ok((n(2), e)));
        assert_eq!(decode_emcy(&encode_sync(None, false)), Err(DecodeError::WrongId { id: 0x80 }));
    }

    #[test]
    fn sdo_frames_match_cia301_bytes() {
        // Write 0x6060:0 = 8 (one byte): 2F 60 60 00 08 00 00 00.
        let req = SdoRequest::Download { addr: OdAddress::new(0x6060, 0), data: SdoData::i8(8) };
        let f = encode_sdo_request(n(1), &req);
        assert_eq!(f.id().raw(), 0x601);
        assert_eq!(f.data(), &[0x2F, 0x60, 0x60, 0x00, 0x08, 0, 0, 0]);
        assert_eq!(decode_sdo_request(&f), Ok((n(1), req)));
        // Write 0x1017:0 = 100 ms (two bytes): 2B 17 10 00 64 00 00 00.
        let req = SdoRequest::Download { addr: OdAddress::new(0x1017, 0), data: SdoData::u16(100) };
        assert_eq!(encode_sdo_request(n(1), &req).data(), &[0x2B, 0x17, 0x10, 0, 100, 0, 0, 0]);
        let ack = SdoResponse::DownloadAck { addr: OdAddress::new(0x6060, 0) };
        let f = encode_sdo_response(n(1), &ack);
        assert_eq!((f.id().raw(), f.data()[0]), (0x581, 0x60));
        assert_eq!(decode_sdo_response(&f), Ok((n(1), ack)));
        let up = SdoResponse::Upload { addr: OdAddress::new(0x1000, 0), data: SdoData::u32(0x0002_0192) };
        assert_eq!(decode_sdo_response(&encode_sdo_response(n(1), &up)), Ok((n(1), up)));
        let abort = SdoResponse::Abort { addr: OdAddress::new(0x2000, 1), code: SDO_ABORT_NO_OBJECT };
        assert_eq!(decode_sdo_response(&encode_sdo_response(n(1), &abort)), Ok((n(1), abort)));
        // A segmented upload reply is outside the subset.
        let seg = CanFrame::new(n(1).cob(COB_SDO_TX), &[0x41, 0, 0x10, 0, 10, 0, 0, 0]).unwrap();
        assert_eq!(decode_sdo_response(&seg), Err(DecodeError::SdoNotExpedited(0x41)));
    }
}
