//! The CiA 402 drive profile subset: the state machine (statusword -> [`DriveState`],
//! [`Command`] -> controlword), cyclic synchronous position mode, and RPDO1 / TPDO1 with a
//! configurable [`PdoLayout`].

use crate::bus::{CanFrame, CanId};
use crate::cia301::{COB_RPDO1, COB_TPDO1, Cob, DecodeError, NodeId};
use crate::pdo::{MappedObject, PdoMapping};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Object 0x6040: controlword (u16).
pub const OD_CONTROLWORD: u16 = 0x6040;
/// Object 0x6007: abort connection option code (i16): what the drive does when it loses the
/// master (a consumed heartbeat times out): 0 nothing, 1 fault, 2 disable voltage, 3 quick stop.
pub const OD_ABORT_CONNECTION: u16 = 0x6007;
/// 0x6007 = 3: quick stop, then hold position (what the master configures).
pub const ABORT_CONNECTION_QUICK_STOP: i16 = 3;
/// 0x6007 = 1: fault (a typical factory setting).
pub const ABORT_CONNECTION_FAULT: i16 = 1;
/// 0x6007 = 2: disable voltage.
pub const ABORT_CONNECTION_DISABLE_VOLTAGE: i16 = 2;
/// Object 0x6041: statusword (u16).
pub const OD_STATUSWORD: u16 = 0x6041;
/// Object 0x6060: modes of operation (i8).
pub const OD_MODES_OF_OPERATION: u16 = 0x6060;
/// Object 0x6061: modes of operation display (i8).
pub const OD_MODES_OF_OPERATION_DISPLAY: u16 = 0x6061;
/// Object 0x6064: position actual value (i32, counts).
pub const OD_POSITION_ACTUAL: u16 = 0x6064;
/// Object 0x607A: target position (i32, counts).
pub const OD_TARGET_POSITION: u16 = 0x607A;
/// Object 0x60C2: interpolation time period, :1 the value (u8), :2 the index (i8): the period
/// is `value * 10^index` s (5 ms: 5 and -3).
pub const OD_INTERPOLATION_PERIOD: u16 = 0x60C2;
/// Modes of operation value for cyclic synchronous position (CSP).
pub const MODE_CSP: i8 = 8;
/// Device type (object 0x1000) of a CiA 402 servo drive: profile 402 (0x0192), servo (0x02).
pub const DEVICE_TYPE_SERVO: u32 = 0x0002_0192;
/// The bits of 0x1000 that name the device profile (402 = 0x0192); the upper ones are the
/// drive type, which vendors set their own way.
pub const DEVICE_TYPE_PROFILE_MASK: u32 = 0x0000_FFFF;

/// The states of the CiA 402 power drive state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveState {
    /// Not ready to switch on (initialising; left by the drive itself).
    NotReadyToSwitchOn,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage on, no torque).
    SwitchedOn,
    /// Operation enabled: following the target.
    OperationEnabled,
    /// Quick stop active: stopping or holding.
    QuickStopActive,
    /// Fault reaction active (left by the drive itself, into Fault).
    FaultReactionActive,
    /// Fault: waits for a fault reset.
    Fault,
}

impl DriveState {
    /// The state a statusword reports (CiA 402 table of statusword bits 0-3, 5, 6).
    ///
    /// # Errors
    /// [`DecodeError::UnknownStatusword`] for a bit pattern of no state.
    pub const fn from_statusword(statusword: u16) -> Result<Self, DecodeError> {
        match (statusword & 0x004F, statusword & 0x006F) {
            (0x0000, _) => Ok(Self::NotReadyToSwitchOn),
            (0x0040, _) => Ok(Self::SwitchOnDisabled),
            (0x000F, _) => Ok(Self::FaultReactionActive),
            (0x0008, _) => Ok(Self::Fault),
            (_, 0x0021) => Ok(Self::ReadyToSwitchOn),
            (_, 0x0023) => Ok(Self::SwitchedOn),
            (_, 0x0027) => Ok(Self::OperationEnabled),
            (_, 0x0007) => Ok(Self::QuickStopActive),
            _ => Err(DecodeError::UnknownStatusword(statusword)),
        }
    }

    /// The statusword bits 0-6 of this state, as an emulated drive reports them (bit 4
    /// "voltage enabled" set whenever the power stage is on).
    #[must_use]
    pub const fn statusword_bits(self) -> u16 {
        match self {
            Self::NotReadyToSwitchOn => 0x0000,
            Self::SwitchOnDisabled => 0x0040,
            Self::ReadyToSwitchOn => 0x0031,
            Self::SwitchedOn => 0x0033,
            Self::OperationEnabled => 0x0037,
            Self::QuickStopActive => 0x0017,
            Self::FaultReactionActive => 0x001F,
            Self::Fault => 0x0008,
        }
    }

    /// Whether the drive is in a fault state (Fault reaction active or Fault).
    #[must_use]
    pub const fn is_fault(self) -> bool {
        matches!(self, Self::FaultReactionActive | Self::Fault)
    }

    /// The state after `command` in this state, for a drive (transitions 2-12 and 16 of the
    /// CiA 402 state machine; 1, 13, 14 are the drive's own, 15 is [`Command::FaultReset`]
    /// seen as a rising edge of bit 7, which only acts in Fault).
    #[must_use]
    pub const fn after(self, command: Command) -> Self {
        use Command as C;
        match (self, command) {
            (Self::Fault, C::FaultReset) => Self::SwitchOnDisabled,
            (Self::NotReadyToSwitchOn | Self::FaultReactionActive | Self::Fault, _) => self,
            (_, C::FaultReset) => self,
            (Self::SwitchOnDisabled, C::Shutdown) => Self::ReadyToSwitchOn,
            (Self::SwitchOnDisabled, _) => self,
            (Self::ReadyToSwitchOn, C::SwitchOn) => Self::SwitchedOn,
            (Self::ReadyToSwitchOn, C::EnableOperation) => Self::OperationEnabled,
            (Self::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => Self::SwitchOnDisabled,
            (Self::ReadyToSwitchOn, C::Shutdown) => self,
            (Self::SwitchedOn, C::EnableOperation) => Self::OperationEnabled,
            (Self::SwitchedOn, C::Shutdown) => Self::ReadyToSwitchOn,
            (Self::SwitchedOn, C::DisableVoltage | C::QuickStop) => Self::SwitchOnDisabled,
            (Self::SwitchedOn, C::SwitchOn) => self,
            (Self::OperationEnabled, C::SwitchOn) => Self::SwitchedOn,
            (Self::OperationEnabled, C::Shutdown) => Self::ReadyToSwitchOn,
            (Self::OperationEnabled, C::DisableVoltage) => Self::SwitchOnDisabled,
            (Self::OperationEnabled, C::QuickStop) => Self::QuickStopActive,
            (Self::OperationEnabled, C::EnableOperation) => self,
            (Self::QuickStopActive, C::DisableVoltage) => Self::SwitchOnDisabled,
            (Self::QuickStopActive, C::EnableOperation) => Self::OperationEnabled,
            (Self::QuickStopActive, _) => self,
        }
    }

    /// Short name as used in reports.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::NotReadyToSwitchOn => "not ready to switch on",
            Self::SwitchOnDisabled => "switch on disabled",
            Self::ReadyToSwitchOn => "ready to switch on",
            Self::SwitchedOn => "switched on",
            Self::OperationEnabled => "operation enabled",
            Self::QuickStopActive => "quick stop active",
            Self::FaultReactionActive => "fault reaction active",
            Self::Fault => "fault",
        }
    }
}

impl fmt::Display for DriveState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The statusword (object 0x6041) with its bits named.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Statusword(pub u16);

impl Statusword {
    /// The CiA 402 state.
    ///
    /// # Errors
    /// [`DecodeError::UnknownStatusword`].
    pub const fn state(self) -> Result<DriveState, DecodeError> {
        DriveState::from_statusword(self.0)
    }

    const fn bit(self, n: u32) -> bool {
        self.0 & (1 << n) != 0
    }

    /// Bit 3: fault.
    #[must_use]
    pub const fn fault(self) -> bool {
        self.bit(3)
    }

    /// Bit 4: voltage enabled.
    #[must_use]
    pub const fn voltage_enabled(self) -> bool {
        self.bit(4)
    }

    /// Bit 7: warning.
    #[must_use]
    pub const fn warning(self) -> bool {
        self.bit(7)
    }

    /// Bit 9: remote (the controlword is processed).
    #[must_use]
    pub const fn remote(self) -> bool {
        self.bit(9)
    }

    /// Bit 11: internal limit active.
    #[must_use]
    pub const fn internal_limit(self) -> bool {
        self.bit(11)
    }

    /// Bit 12 in CSP: the drive follows the target (0: target ignored).
    #[must_use]
    pub const fn following_target(self) -> bool {
        self.bit(12)
    }

    /// Bit 13 in CSP: following error.
    #[must_use]
    pub const fn following_error(self) -> bool {
        self.bit(13)
    }
}

/// Bit 9 of the statusword: remote.
pub const STATUSWORD_REMOTE: u16 = 1 << 9;
/// Bit 12 of the statusword in CSP: drive follows the command value.
pub const STATUSWORD_FOLLOWING: u16 = 1 << 12;
/// Bit 7 of the controlword: fault reset (acts on a rising edge).
pub const CONTROLWORD_FAULT_RESET: u16 = 1 << 7;

/// The device control commands of CiA 402, written as a controlword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// Shutdown (transitions 2, 6, 8): 0x0006.
    Shutdown,
    /// Switch on, also "disable operation" (transitions 3, 5): 0x0007.
    SwitchOn,
    /// Enable operation (transitions 4, 16; 3+4 from Ready to switch on): 0x000F.
    EnableOperation,
    /// Disable voltage (transitions 7, 9, 10, 12): 0x0000.
    DisableVoltage,
    /// Quick stop (transitions 7, 10, 11): 0x0002.
    QuickStop,
    /// Fault reset (transition 15, on the rising edge of bit 7): 0x0080.
    FaultReset,
}

impl Command {
    /// The controlword of this command.
    #[must_use]
    pub const fn controlword(self) -> u16 {
        match self {
            Self::Shutdown => 0x0006,
            Self::SwitchOn => 0x0007,
            Self::EnableOperation => 0x000F,
            Self::DisableVoltage => 0x0000,
            Self::QuickStop => 0x0002,
            Self::FaultReset => CONTROLWORD_FAULT_RESET,
        }
    }

    /// The command a controlword gives by its bits 0-3 (bit 7, fault reset, acts on its
    /// rising edge and is left to the caller; see [`DriveState::after`]). Total: every
    /// controlword is some command.
    #[must_use]
    pub const fn from_controlword(controlword: u16) -> Self {
        let switch_on = controlword & 0x1 != 0;
        let enable_voltage = controlword & 0x2 != 0;
        let quick_stop_off = controlword & 0x4 != 0;
        let enable_operation = controlword & 0x8 != 0;
        match (enable_voltage, quick_stop_off, switch_on, enable_operation) {
            (false, _, _, _) => Self::DisableVoltage,
            (true, false, _, _) => Self::QuickStop,
            (true, true, false, _) => Self::Shutdown,
            (true, true, true, false) => Self::SwitchOn,
            (true, true, true, true) => Self::EnableOperation,
        }
    }
}

/// What the master wants of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Goal {
    /// Power stage off (Switch on disabled).
    Disabled,
    /// Following the target (Operation enabled).
    Enabled,
    /// Holding by quick stop (Quick stop active, or off if not enabled).
    QuickStop,
}

/// The next command towards `goal` from `state`: the switch-on sequence
/// (shutdown -> switch on -> enable operation), quick stop, disable.
/// In Fault it returns [`Command::DisableVoltage`] (bit 7 low); the fault reset edge is the
/// caller's.
#[must_use]
pub const fn next_command(state: DriveState, goal: Goal) -> Command {
    use DriveState as S;
    match (goal, state) {
        (_, S::NotReadyToSwitchOn | S::FaultReactionActive | S::Fault) => Command::DisableVoltage,
        (Goal::Disabled, _) => Command::DisableVoltage,
        (Goal::Enabled, S::SwitchOnDisabled) => Command::Shutdown,
        (Goal::Enabled, S::ReadyToSwitchOn) => Command::SwitchOn,
        (Goal::Enabled, S::SwitchedOn | S::OperationEnabled | S::QuickStopActive) => Command::EnableOperation,
        (Goal::QuickStop, S::OperationEnabled | S::QuickStopActive) => Command::QuickStop,
        (Goal::QuickStop, S::SwitchOnDisabled | S::ReadyToSwitchOn | S::SwitchedOn) => {
            Command::DisableVoltage
        }
    }
}

// ----------------------------------------------------------------------------------- PDO

/// An object mapped into RPDO1 (master -> drive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RxObject {
    /// 0x6040 controlword, u16.
    Controlword,
    /// 0x607A target position, i32 counts.
    TargetPosition,
}

/// An object mapped into TPDO1 (drive -> master).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TxObject {
    /// 0x6041 statusword, u16.
    Statusword,
    /// 0x6064 position actual value, i32 counts.
    PositionActual,
}

impl RxObject {
    /// Its place in the object dictionary, as a mapping entry names it.
    #[must_use]
    pub const fn mapped(self) -> MappedObject {
        match self {
            Self::Controlword => MappedObject::new(OD_CONTROLWORD, 0, 16),
            Self::TargetPosition => MappedObject::new(OD_TARGET_POSITION, 0, 32),
        }
    }
}

impl TxObject {
    /// Its place in the object dictionary, as a mapping entry names it.
    #[must_use]
    pub const fn mapped(self) -> MappedObject {
        match self {
            Self::Statusword => MappedObject::new(OD_STATUSWORD, 0, 16),
            Self::PositionActual => MappedObject::new(OD_POSITION_ACTUAL, 0, 32),
        }
    }
}

const fn rx_size(o: RxObject) -> usize {
    match o {
        RxObject::Controlword => 2,
        RxObject::TargetPosition => 4,
    }
}

const fn tx_size(o: TxObject) -> usize {
    match o {
        TxObject::Statusword => 2,
        TxObject::PositionActual => 4,
    }
}

/// The order of the objects in RPDO1 and TPDO1, as mapped in the drives (objects 0x1600 and
/// 0x1A00). Each PDO is 6 bytes, little-endian. The master writes this mapping into every
/// drive at start-up and reads it back ([`crate::pdo`]), whatever the drive's factory mapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdoLayout {
    /// RPDO1 objects in order; default `["controlword", "target_position"]`.
    pub rpdo1: [RxObject; 2],
    /// TPDO1 objects in order; default `["statusword", "position_actual"]`.
    pub tpdo1: [TxObject; 2],
}

impl Default for PdoLayout {
    fn default() -> Self {
        Self {
            rpdo1: [RxObject::Controlword, RxObject::TargetPosition],
            tpdo1: [TxObject::Statusword, TxObject::PositionActual],
        }
    }
}

/// Data length of RPDO1 and TPDO1 (bytes).
pub const PDO1_LEN: usize = 6;

impl PdoLayout {
    /// Whether each PDO maps each of its two objects exactly once.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.rpdo1[0] != self.rpdo1[1] && self.tpdo1[0] != self.tpdo1[1]
    }

    /// RPDO1's mapping (0x1600), as the master writes it.
    #[must_use]
    pub fn rpdo1_mapping(&self) -> PdoMapping {
        PdoMapping::of(&self.rpdo1.map(RxObject::mapped))
    }

    /// TPDO1's mapping (0x1A00), as the master writes it.
    #[must_use]
    pub fn tpdo1_mapping(&self) -> PdoMapping {
        PdoMapping::of(&self.tpdo1.map(TxObject::mapped))
    }

    /// Length of RPDO1 in bytes.
    #[must_use]
    pub fn rpdo1_len(&self) -> usize {
        self.rpdo1.iter().map(|&o| rx_size(o)).sum()
    }

    /// Length of TPDO1 in bytes.
    #[must_use]
    pub fn tpdo1_len(&self) -> usize {
        self.tpdo1.iter().map(|&o| tx_size(o)).sum()
    }
}

/// RPDO1 content: controlword and target position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rpdo1 {
    /// Controlword (0x6040).
    pub controlword: u16,
    /// Target position (0x607A), counts.
    pub target_position: i32,
}

/// TPDO1 content: statusword and position actual value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Tpdo1 {
    /// Statusword (0x6041).
    pub statusword: u16,
    /// Position actual value (0x6064), counts.
    pub position_actual: i32,
}

fn put(buf: &mut [u8; PDO1_LEN], offset: usize, bytes: &[u8]) {
    if let Some(dst) = buf.get_mut(offset..offset + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}

fn get<const N: usize>(data: &[u8], offset: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(src) = data.get(offset..offset + N) {
        out.copy_from_slice(src);
    }
    out
}

/// The RPDO1 frame (COB-ID 0x200 + node), a CAN FD frame with bit rate switch when `fd`.
#[must_use]
pub fn encode_rpdo1(node: NodeId, layout: &PdoLayout, pdo: &Rpdo1, fd: bool) -> CanFrame {
    let mut buf = [0u8; PDO1_LEN];
    let mut offset = 0;
    for &o in &layout.rpdo1 {
        match o {
            RxObject::Controlword => put(&mut buf, offset, &pdo.controlword.to_le_bytes()),
            RxObject::TargetPosition => put(&mut buf, offset, &pdo.target_position.to_le_bytes()),
        }
        offset += rx_size(o);
    }
    let id = node.cob(COB_RPDO1);
    CanFrame::new_kind(id, &buf, fd).unwrap_or(CanFrame::empty(id))
}

fn pdo_len_ok(frame: &CanFrame) -> Result<(), DecodeError> {
    if frame.len() == PDO1_LEN {
        Ok(())
    } else {
        Err(DecodeError::WrongLength {
            expected: PDO1_LEN as u8,
            got: u8::try_from(frame.len()).unwrap_or(u8::MAX),
        })
    }
}

/// Decodes an RPDO1 frame (what a drive reads).
///
/// # Errors
/// Wrong COB-ID or length.
pub fn decode_rpdo1(frame: &CanFrame, layout: &PdoLayout) -> Result<(NodeId, Rpdo1), DecodeError> {
    let Cob::Rpdo1(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    pdo_len_ok(frame)?;
    let data = frame.data();
    let mut pdo = Rpdo1 { controlword: 0, target_position: 0 };
    let mut offset = 0;
    for &o in &layout.rpdo1 {
        match o {
            RxObject::Controlword => pdo.controlword = u16::from_le_bytes(get(data, offset)),
            RxObject::TargetPosition => pdo.target_position = i32::from_le_bytes(get(data, offset)),
        }
        offset += rx_size(o);
    }
    Ok((node, pdo))
}

/// The TPDO1 frame (COB-ID 0x180 + node) of a drive, CAN FD with bit rate switch when `fd`.
#[must_use]
pub fn encode_tpdo1(node: NodeId, layout: &PdoLayout, pdo: &Tpdo1, fd: bool) -> CanFrame {
    let mut buf = [0u8; PDO1_LEN];
    let mut offset = 0;
    for &o in &layout.tpdo1 {
        match o {
            TxObject::Statusword => put(&mut buf, offset, &pdo.statusword.to_le_bytes()),
            TxObject::PositionActual => put(&mut buf, offset, &pdo.position_actual.to_le_bytes()),
        }
        offset += tx_size(o);
    }
    let id = node.cob(COB_TPDO1);
    CanFrame::new_kind(id, &buf, fd).unwrap_or(CanFrame::empty(id))
}

/// Decodes a TPDO1 frame (what the master reads).
///
/// # Errors
/// Wrong COB-ID or length.
pub fn decode_tpdo1(frame: &CanFrame, layout: &PdoLayout) -> Result<(NodeId, Tpdo1), DecodeError> {
    let Cob::Tpdo1(node) = Cob::of(frame.id()) else {
        return Err(DecodeError::WrongId { id: frame.id().raw() });
    };
    pdo_len_ok(frame)?;
    let data = frame.data();
    let mut pdo = Tpdo1 { statusword: 0, position_actual: 0 };
    let mut offset = 0;
    for &o in &layout.tpdo1 {
        match o {
            TxObject::Statusword => pdo.statusword = u16::from_le_bytes(get(data, offset)),
            TxObject::PositionActual => pdo.position_actual = i32::from_le_bytes(get(data, offset)),
        }
        offset += tx_size(o);
    }
    Ok((node, pdo))
}

/// `CanId` of RPDO1 of `node` (for filters and tests).
#[must_use]
pub const fn rpdo1_id(node: NodeId) -> CanId {
    node.cob(COB_RPDO1)
}

/// `CanId` of TPDO1 of `node`.
#[must_use]
pub const fn tpdo1_id(node: NodeId) -> CanId {
    node.cob(COB_TPDO1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [DriveState; 8] = [
        DriveState::NotReadyToSwitchOn,
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];

    #[test]
    fn statusword_round_trips_with_other_bits_set() {
        for s in ALL {
            assert_eq!(DriveState::from_statusword(s.statusword_bits()), Ok(s));
            // Warning, remote, target reached, following bits do not change the state.
            assert_eq!(DriveState::from_statusword(s.statusword_bits() | 0xFF80), Ok(s), "{s}");
        }
        // Values from CiA 402 examples.
        assert_eq!(DriveState::from_statusword(0x0250), Ok(DriveState::SwitchOnDisabled));
        assert_eq!(DriveState::from_statusword(0x0237), Ok(DriveState::OperationEnabled));
        assert_eq!(DriveState::from_statusword(0x0218), Ok(DriveState::Fault));
        // Bits 0-3 = 0b0001 with bit 5 clear: no state.
        assert_eq!(DriveState::from_statusword(0x0001), Err(DecodeError::UnknownStatusword(1)));
    }

    #[test]
    fn controlword_round_trips() {
        for c in [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::DisableVoltage,
            Command::QuickStop,
        ] {
            assert_eq!(Command::from_controlword(c.controlword()), c);
        }
        assert_eq!(Command::from_controlword(0x000D), Command::DisableVoltage);
        assert_eq!(Command::from_controlword(0x000B), Command::QuickStop);
    }

    #[test]
    fn switch_on_sequence_reaches_operation_enabled() {
        let mut s = DriveState::SwitchOnDisabled;
        let mut commands = Vec::new();
        for _ in 0..5 {
            let c = next_command(s, Goal::Enabled);
            commands.push(c);
            s = s.after(c);
        }
        assert_eq!(s, DriveState::OperationEnabled);
        assert_eq!(&commands[..3], &[Command::Shutdown, Command::SwitchOn, Command::EnableOperation]);
    }

    #[test]
    fn quick_stop_fault_and_reset() {
        let s = DriveState::OperationEnabled.after(Command::QuickStop);
        assert_eq!(s, DriveState::QuickStopActive);
        assert_eq!(s.after(Command::EnableOperation), DriveState::OperationEnabled);
        assert_eq!(s.after(Command::DisableVoltage), DriveState::SwitchOnDisabled);
        // Fault: nothing but a fault reset leaves it.
        for c in [Command::Shutdown, Command::SwitchOn, Command::EnableOperation, Command::QuickStop] {
            assert_eq!(DriveState::Fault.after(c), DriveState::Fault);
        }
        assert_eq!(DriveState::Fault.after(Command::FaultReset), DriveState::SwitchOnDisabled);
        assert_eq!(DriveState::OperationEnabled.after(Command::FaultReset), DriveState::OperationEnabled);
        assert_eq!(next_command(DriveState::Fault, Goal::Enabled), Command::DisableVoltage);
        assert_eq!(next_command(DriveState::OperationEnabled, Goal::QuickStop), Command::QuickStop);
    }

    #[test]
    fn pdo_bytes_follow_the_layout() {
        let node = NodeId::new(3).unwrap();
        let pdo = Rpdo1 { controlword: 0x000F, target_position: -2 };
        let f = encode_rpdo1(node, &PdoLayout::default(), &pdo, false);
        assert_eq!(f.id().raw(), 0x203);
        assert_eq!(f.data(), &[0x0F, 0x00, 0xFE, 0xFF, 0xFF, 0xFF]);
        let swapped =
            PdoLayout { rpdo1: [RxObject::TargetPosition, RxObject::Controlword], ..PdoLayout::default() };
        let g = encode_rpdo1(node, &swapped, &pdo, true);
        assert!(g.is_fd() && g.brs());
        assert_eq!(g.data(), &[0xFE, 0xFF, 0xFF, 0xFF, 0x0F, 0x00]);
        assert_eq!(decode_rpdo1(&g, &swapped), Ok((node, pdo)));
        let t = Tpdo1 { statusword: 0x1237, position_actual: 123_456 };
        let f = encode_tpdo1(node, &PdoLayout::default(), &t, false);
        assert_eq!(f.id().raw(), 0x183);
        assert_eq!(decode_tpdo1(&f, &PdoLayout::default()), Ok((node, t)));
        let short = CanFrame::new(f.id(), &[0; 4]).unwrap();
        assert_eq!(
            decode_tpdo1(&short, &PdoLayout::default()),
            Err(DecodeError::WrongLength { expected: 6, got: 4 })
        );
    }
}
