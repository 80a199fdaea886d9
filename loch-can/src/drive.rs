//! An emulated CiA 402 drive ([`EmulatedDrive`]) and a set of them on one bus
//! ([`DriveBank`]): for the loopback tests and for the simulator.
//!
//! The drive boots (boot-up message, NMT pre-operational, Switch on disabled), answers NMT
//! and expedited SDO (0x1000, 0x1016, 0x1017, 0x6007, 0x6040, 0x6041, 0x6060, 0x6061, 0x6064,
//! 0x607A), produces its heartbeat once 0x1017 is set, consumes the heartbeat 0x1016:1 names
//! (from its first one on: silence past the consumer time is EMCY 0x8130 and the reaction
//! 0x6007 sets, by default a fault as many drives leave the factory), takes RPDO1 and acts on
//! it at the next SYNC (synchronous RPDO), answers each SYNC with TPDO1 while operational,
//! follows the controlword state machine, and in Operation enabled with mode 8 (CSP) tracks the
//! target through a first-order lag. It can be told to fault (EMCY with the error register bits
//! of its class, Fault reaction active for `fault_reaction_s`, Fault; EMCY 0x0000 when a fault
//! reset clears it) or to go silent (a cut cable: it neither receives nor sends). Time is
//! injected.

use crate::bus::{BusError, CanBus, CanFrame, SendStatus};
use crate::cia301::{
    Cob, EMCY_HEARTBEAT_ERROR, ERROR_REGISTER_COMMUNICATION, ERROR_REGISTER_GENERIC, Emcy, IDENTITY_PRODUCT,
    IDENTITY_VENDOR, NmtCommand, NmtState, NodeId, OD_DEVICE_TYPE, OD_HEARTBEAT_CONSUMER,
    OD_HEARTBEAT_PRODUCER, OD_IDENTITY, SDO_ABORT_LENGTH, SDO_ABORT_NO_OBJECT, SDO_ABORT_RANGE,
    SDO_ABORT_READ_ONLY, SdoData, SdoRequest, SdoResponse, decode_nmt, decode_sdo_request, encode_emcy,
    encode_heartbeat, encode_sdo_response,
};
use crate::cia402::{
    ABORT_CONNECTION_DISABLE_VOLTAGE, ABORT_CONNECTION_FAULT, ABORT_CONNECTION_QUICK_STOP,
    CONTROLWORD_FAULT_RESET, Command, DEVICE_TYPE_SERVO, DriveState, MODE_CSP, OD_ABORT_CONNECTION,
    OD_CONTROLWORD, OD_MODES_OF_OPERATION, OD_MODES_OF_OPERATION_DISPLAY, OD_POSITION_ACTUAL, OD_STATUSWORD,
    OD_TARGET_POSITION, PdoLayout, Rpdo1, STATUSWORD_FOLLOWING, STATUSWORD_REMOTE, Tpdo1, decode_rpdo1,
    encode_tpdo1,
};
use crate::config::CanSetup;

/// Parameters of an emulated drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Time constant of the first-order lag from target to position (s); 0 follows at once.
    pub lag_tau_s: f64,
    /// PDO layout (must match the master's).
    pub pdo: PdoLayout,
    /// Send TPDO1 as a CAN FD frame with bit rate switch.
    pub fd: bool,
    /// Position at power-on (counts).
    pub initial_position_counts: i32,
    /// How long braking to a stand lasts (s): a fault's reaction before the drive reports
    /// Fault ("fault reaction active" meanwhile), and the quick stop on a lost master before
    /// it switches off ("quick stop active" meanwhile, then Switch on disabled, as with the
    /// common quick stop option code 0x605A = 2: a master must enable it again from the start).
    pub fault_reaction_s: f64,
    /// Vendor ID and product code (0x1018:1, :2).
    pub identity: (u32, u32),
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            lag_tau_s: 0.01,
            pdo: PdoLayout::default(),
            fd: false,
            initial_position_counts: 0,
            fault_reaction_s: DEFAULT_FAULT_REACTION_S,
            identity: EMULATED_IDENTITY,
        }
    }
}

/// The emulated drive's vendor ID ("LOCH" in ASCII) and product code (0x1018:1, :2).
pub const EMULATED_IDENTITY: (u32, u32) = (0x4C4F_4348, 0x0000_0402);

/// Default duration of a fault reaction (s): a few control periods of braking.
pub const DEFAULT_FAULT_REACTION_S: f64 = 0.02;

/// The error register (0x1001) of an EMCY error code: bit 0 (generic) with every error, and the
/// bit of its class: current (0x2xxx, bit 1), voltage (0x3xxx, bit 2), temperature (0x4xxx,
/// bit 3), communication (0x8xxx, bit 4); 0 for "no error" (0x0000).
#[must_use]
pub const fn error_register(code: u16) -> u8 {
    let class = match code >> 12 {
        0 if code == 0 => return 0,
        2 => 0x02,
        3 => 0x04,
        4 => 0x08,
        8 => ERROR_REGISTER_COMMUNICATION,
        _ => 0,
    };
    ERROR_REGISTER_GENERIC | class
}

/// One emulated CiA 402 drive. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct EmulatedDrive {
    node: NodeId,
    params: DriveParams,
    booted: bool,
    nmt: NmtState,
    state: DriveState,
    last_controlword: u16,
    pending_rpdo: Option<Rpdo1>,
    target_counts: f64,
    position_counts: f64,
    mode: i8,
    heartbeat_ms: u16,
    last_heartbeat_s: f64,
    last_tick_s: Option<f64>,
    silent: bool,
    fault_pending: Option<u16>,
    syncs: u64,
    /// 0x1016:1 as written (node in bits 16..23, ms in 0..15); 0: no node monitored.
    consumer: u32,
    /// 0x6007.
    abort_option: i16,
    /// The monitored node's heartbeat came since the last tick.
    consumed_heard: bool,
    /// When it was last heard (monitoring starts with its first heartbeat).
    consumed_last_s: Option<f64>,
    /// It fell silent and the drive reacted (until it is heard again).
    consumed_lost: bool,
    /// When the fault reaction under way started.
    fault_reaction_since: Option<f64>,
    /// When the quick stop for a lost master started (it ends in Switch on disabled).
    lost_stop_since: Option<f64>,
}

impl EmulatedDrive {
    /// A drive at power-on: it boots at its first [`tick`](Self::tick).
    #[must_use]
    pub fn new(node: NodeId, params: DriveParams) -> Self {
        let p = f64::from(params.initial_position_counts);
        Self {
            node,
            params,
            booted: false,
            nmt: NmtState::BootUp,
            state: DriveState::NotReadyToSwitchOn,
            last_controlword: 0,
            pending_rpdo: None,
            target_counts: p,
            position_counts: p,
            mode: 0,
            heartbeat_ms: 0,
            last_heartbeat_s: 0.0,
            last_tick_s: None,
            silent: false,
            fault_pending: None,
            syncs: 0,
            consumer: 0,
            abort_option: ABORT_CONNECTION_FAULT,
            consumed_heard: false,
            consumed_last_s: None,
            consumed_lost: false,
            fault_reaction_since: None,
            lost_stop_since: None,
        }
    }

    /// The monitored node's heartbeat timed out and the drive reacted (0x6007): its master is
    /// lost. Cleared when the node is heard again.
    #[must_use]
    pub const fn master_lost(&self) -> bool {
        self.consumed_lost
    }

    /// The abort connection option code (0x6007) in force.
    #[must_use]
    pub const fn abort_option(&self) -> i16 {
        self.abort_option
    }

    /// The node whose heartbeat it monitors and the consumer time (ms), from 0x1016:1.
    #[must_use]
    pub fn consumed_heartbeat(&self) -> Option<(u8, u16)> {
        let ms = (self.consumer & 0xFFFF) as u16;
        let node = ((self.consumer >> 16) & 0xFF) as u8;
        (ms > 0 && node > 0).then_some((node, ms))
    }

    /// Its node ID.
    #[must_use]
    pub const fn node(&self) -> NodeId {
        self.node
    }

    /// CiA 402 state.
    #[must_use]
    pub const fn state(&self) -> DriveState {
        self.state
    }

    /// NMT state.
    #[must_use]
    pub const fn nmt(&self) -> NmtState {
        self.nmt
    }

    /// Position (counts, rounded and saturated).
    #[must_use]
    pub fn position_counts(&self) -> i32 {
        saturate(self.position_counts)
    }

    /// The target it is following (counts).
    #[must_use]
    pub fn target_counts(&self) -> i32 {
        saturate(self.target_counts)
    }

    /// Modes of operation (0x6060).
    #[must_use]
    pub const fn mode(&self) -> i8 {
        self.mode
    }

    /// Heartbeat producer time (0x1017, ms).
    #[must_use]
    pub const fn heartbeat_ms(&self) -> u16 {
        self.heartbeat_ms
    }

    /// SYNCs seen while operational.
    #[must_use]
    pub const fn syncs(&self) -> u64 {
        self.syncs
    }

    /// Faults at the next tick with EMCY `code` (e.g. 0x2310 continuous over-current).
    pub fn inject_fault(&mut self, code: u16) {
        self.fault_pending = Some(code);
    }

    /// Goes silent (`true`: neither receives nor sends) or comes back.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Power cycle: boots again at the next tick, keeping its position.
    pub fn power_cycle(&mut self) {
        let position = self.position_counts;
        *self =
            Self { position_counts: position, target_counts: position, ..Self::new(self.node, self.params) };
    }

    fn statusword(&self) -> u16 {
        let mut sw = self.state.statusword_bits() | STATUSWORD_REMOTE;
        if self.state == DriveState::OperationEnabled && self.mode == MODE_CSP {
            sw |= STATUSWORD_FOLLOWING;
        }
        sw
    }

    fn emit(&self, out: &mut dyn FnMut(CanFrame), frame: CanFrame) {
        if !self.silent {
            out(frame);
        }
    }

    /// Handles one frame from the bus; replies go to `out`.
    pub fn handle(&mut self, frame: &CanFrame, out: &mut dyn FnMut(CanFrame)) {
        if self.silent || !self.booted {
            return;
        }
        match Cob::of(frame.id()) {
            Cob::Nmt => {
                if let Ok((command, target)) = decode_nmt(frame)
                    && target.is_none_or(|n| n == self.node)
                {
                    self.nmt_command(command, out);
                }
            }
            Cob::Sync if self.nmt == NmtState::Operational => self.sync(out),
            Cob::Heartbeat(n) if self.consumed_heartbeat().is_some_and(|(node, _)| node == n.get()) => {
                self.consumed_heard = true;
            }
            Cob::Rpdo1(n) if n == self.node && self.nmt == NmtState::Operational => {
                if let Ok((_, pdo)) = decode_rpdo1(frame, &self.params.pdo) {
                    self.pending_rpdo = Some(pdo);
                }
            }
            Cob::SdoRx(n) if n == self.node && self.nmt != NmtState::Stopped => {
                if let Ok((_, request)) = decode_sdo_request(frame)
                    && let Some(response) = self.sdo(&request)
                {
                    self.emit(out, encode_sdo_response(self.node, &response));
                }
            }
            _ => {}
        }
    }

    fn nmt_command(&mut self, command: NmtCommand, out: &mut dyn FnMut(CanFrame)) {
        match command {
            NmtCommand::Start => self.nmt = NmtState::Operational,
            NmtCommand::Stop => self.nmt = NmtState::Stopped,
            NmtCommand::EnterPreOperational => self.nmt = NmtState::PreOperational,
            NmtCommand::ResetNode => {
                self.power_cycle();
            }
            NmtCommand::ResetCommunication => {
                self.heartbeat_ms = 0;
                self.consumer = 0;
                self.consumed_last_s = None;
                self.consumed_lost = false;
                self.nmt = NmtState::PreOperational;
                self.emit(out, encode_heartbeat(self.node, NmtState::BootUp));
            }
        }
    }

    fn sync(&mut self, out: &mut dyn FnMut(CanFrame)) {
        self.syncs += 1;
        if let Some(pdo) = self.pending_rpdo.take() {
            let cw = pdo.controlword;
            let reset_edge =
                cw & CONTROLWORD_FAULT_RESET != 0 && self.last_controlword & CONTROLWORD_FAULT_RESET == 0;
            self.last_controlword = cw;
            let before = self.state;
            if reset_edge {
                let before = self.state;
                self.state = self.state.after(Command::FaultReset);
                if before == DriveState::Fault && self.state != DriveState::Fault {
                    // "Error reset / no error": the master clears what the last EMCY said.
                    self.emit(
                        out,
                        encode_emcy(self.node, &Emcy { code: 0, register: 0, manufacturer: [0; 5] }),
                    );
                }
            } else if !before.is_fault() {
                self.state = self.state.after(Command::from_controlword(cw));
            }
            match self.state {
                DriveState::OperationEnabled if self.mode == MODE_CSP => {
                    self.target_counts = f64::from(pdo.target_position);
                }
                _ => self.target_counts = self.position_counts,
            }
        }
        let tpdo = Tpdo1 { statusword: self.statusword(), position_actual: self.position_counts() };
        self.emit(out, encode_tpdo1(self.node, &self.params.pdo, &tpdo, self.params.fd));
    }

    fn sdo(&mut self, request: &SdoRequest) -> Option<SdoResponse> {
        match *request {
            SdoRequest::Download { addr, data } => {
                let abort = |code| Some(SdoResponse::Abort { addr, code });
                match (addr.index, addr.sub, data.len()) {
                    (OD_MODES_OF_OPERATION, 0, 1) => {
                        self.mode = i8::from_le_bytes([data.bytes().first().copied().unwrap_or(0)]);
                    }
                    (OD_HEARTBEAT_PRODUCER, 0, 2) => {
                        self.heartbeat_ms = u16::try_from(data.as_u32()).unwrap_or(u16::MAX);
                    }
                    (OD_CONTROLWORD, 0, 2) => {
                        self.pending_rpdo = Some(Rpdo1 {
                            controlword: u16::try_from(data.as_u32()).unwrap_or(0),
                            target_position: self.position_counts(),
                        });
                    }
                    (OD_HEARTBEAT_CONSUMER, 1, 4) => {
                        self.consumer = data.as_u32();
                        self.consumed_last_s = None;
                        self.consumed_lost = false;
                    }
                    (OD_ABORT_CONNECTION, 0, 2) => {
                        let v = i16::from_le_bytes([data.bytes()[0], data.bytes()[1]]);
                        if !(0..=3).contains(&v) {
                            return abort(SDO_ABORT_RANGE);
                        }
                        self.abort_option = v;
                    }
                    (OD_HEARTBEAT_CONSUMER, 0, _) => return abort(SDO_ABORT_READ_ONLY),
                    (
                        OD_MODES_OF_OPERATION | OD_HEARTBEAT_PRODUCER | OD_CONTROLWORD | OD_ABORT_CONNECTION,
                        0,
                        _,
                    )
                    | (OD_HEARTBEAT_CONSUMER, 1, _) => {
                        return abort(SDO_ABORT_LENGTH);
                    }
                    _ => return abort(SDO_ABORT_NO_OBJECT),
                }
                Some(SdoResponse::DownloadAck { addr })
            }
            SdoRequest::Upload { addr } => {
                let data = match (addr.index, addr.sub) {
                    (OD_DEVICE_TYPE, 0) => SdoData::u32(DEVICE_TYPE_SERVO),
                    (OD_IDENTITY, 0) => SdoData::u8(4),
                    (OD_IDENTITY, IDENTITY_VENDOR) => SdoData::u32(self.params.identity.0),
                    (OD_IDENTITY, IDENTITY_PRODUCT) => SdoData::u32(self.params.identity.1),
                    (OD_IDENTITY, 3 | 4) => SdoData::u32(0),
                    (OD_HEARTBEAT_PRODUCER, 0) => SdoData::u16(self.heartbeat_ms),
                    (OD_HEARTBEAT_CONSUMER, 0) => SdoData::u8(1),
                    (OD_HEARTBEAT_CONSUMER, 1) => SdoData::u32(self.consumer),
                    (OD_ABORT_CONNECTION, 0) => {
                        SdoData::u16(u16::from_le_bytes(self.abort_option.to_le_bytes()))
                    }
                    (OD_CONTROLWORD, 0) => SdoData::u16(self.last_controlword),
                    (OD_STATUSWORD, 0) => SdoData::u16(self.statusword()),
                    (OD_MODES_OF_OPERATION | OD_MODES_OF_OPERATION_DISPLAY, 0) => SdoData::i8(self.mode),
                    (OD_POSITION_ACTUAL, 0) => {
                        SdoData::u32(u32::from_le_bytes(self.position_counts().to_le_bytes()))
                    }
                    (OD_TARGET_POSITION, 0) => {
                        SdoData::u32(u32::from_le_bytes(self.target_counts().to_le_bytes()))
                    }
                    _ => return Some(SdoResponse::Abort { addr, code: SDO_ABORT_NO_OBJECT }),
                };
                Some(SdoResponse::Upload { addr, data })
            }
            SdoRequest::Abort { .. } => None,
        }
    }

    /// Advances the drive to `now_s`: boot, fault reaction, motion, heartbeat.
    pub fn tick(&mut self, now_s: f64, out: &mut dyn FnMut(CanFrame)) {
        if !now_s.is_finite() {
            return;
        }
        let dt = self.last_tick_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_tick_s = Some(now_s);
        if !self.booted {
            self.booted = true;
            self.nmt = NmtState::PreOperational;
            self.state = DriveState::SwitchOnDisabled;
            self.last_heartbeat_s = now_s;
            self.emit(out, encode_heartbeat(self.node, NmtState::BootUp));
            return;
        }
        if self.state == DriveState::FaultReactionActive {
            let since = *self.fault_reaction_since.get_or_insert(now_s);
            if now_s - since >= self.params.fault_reaction_s {
                self.state = DriveState::Fault;
                self.fault_reaction_since = None;
            }
        }
        if let Some(code) = self.fault_pending.take() {
            self.state = DriveState::FaultReactionActive;
            self.fault_reaction_since = Some(now_s);
            self.target_counts = self.position_counts;
            let emcy = Emcy { code, register: error_register(code), manufacturer: [0; 5] };
            self.emit(out, encode_emcy(self.node, &emcy));
        }
        self.watch_consumed(now_s, out);
        if let Some(since) = self.lost_stop_since {
            if self.state != DriveState::QuickStopActive {
                self.lost_stop_since = None;
            } else if now_s - since >= self.params.fault_reaction_s {
                self.state = self.state.after(Command::DisableVoltage);
                self.lost_stop_since = None;
            }
        }
        if self.state == DriveState::OperationEnabled && self.mode == MODE_CSP {
            let tau = self.params.lag_tau_s;
            let alpha = if tau > 0.0 { 1.0 - (-dt / tau).exp() } else { 1.0 };
            self.position_counts += (self.target_counts - self.position_counts) * alpha;
        }
        if self.heartbeat_ms > 0 && now_s - self.last_heartbeat_s >= f64::from(self.heartbeat_ms) / 1000.0 {
            self.last_heartbeat_s = now_s;
            self.emit(out, encode_heartbeat(self.node, self.nmt));
        }
    }
}

impl EmulatedDrive {
    /// Heartbeat consumer (0x1016): once the monitored node has been heard, silence longer than
    /// the consumer time is a heartbeat event: EMCY 0x8130 and the reaction of 0x6007.
    fn watch_consumed(&mut self, now_s: f64, out: &mut dyn FnMut(CanFrame)) {
        if std::mem::take(&mut self.consumed_heard) {
            self.consumed_last_s = Some(now_s);
            self.consumed_lost = false;
            return;
        }
        let Some((_, ms)) = self.consumed_heartbeat() else { return };
        let Some(last) = self.consumed_last_s else { return };
        if self.consumed_lost || now_s - last <= f64::from(ms) / 1000.0 {
            return;
        }
        self.consumed_lost = true;
        let register = ERROR_REGISTER_GENERIC | ERROR_REGISTER_COMMUNICATION;
        self.emit(
            out,
            encode_emcy(self.node, &Emcy { code: EMCY_HEARTBEAT_ERROR, register, manufacturer: [0; 5] }),
        );
        if self.state.is_fault() {
            return;
        }
        self.target_counts = self.position_counts;
        self.state = match self.abort_option {
            ABORT_CONNECTION_FAULT => {
                self.fault_reaction_since = Some(now_s);
                DriveState::FaultReactionActive
            }
            ABORT_CONNECTION_DISABLE_VOLTAGE => self.state.after(Command::DisableVoltage),
            ABORT_CONNECTION_QUICK_STOP => {
                let after = self.state.after(Command::QuickStop);
                if after == DriveState::QuickStopActive {
                    self.lost_stop_since = Some(now_s);
                }
                after
            }
            _ => self.state,
        };
    }
}

fn saturate(counts: f64) -> i32 {
    if counts.is_nan() {
        return 0;
    }
    // `as` saturates at the i32 range.
    #[allow(clippy::cast_possible_truncation)]
    let c = counts.round() as i32;
    c
}

/// The emulated drives of one bus, stepped together against a bus endpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveBank {
    drives: Vec<EmulatedDrive>,
    tx_queue_full: u64,
    tx_errors: u64,
}

/// Frames read per [`DriveBank::step`] at most.
const BANK_RX_BUDGET: usize = 1024;

impl DriveBank {
    /// A bank of the given drives.
    #[must_use]
    pub fn new(drives: Vec<EmulatedDrive>) -> Self {
        Self { drives, tx_queue_full: 0, tx_errors: 0 }
    }

    /// The drives of bus `bus` of a validated config, with `params` (the layout and the FD
    /// flag are taken from the config) and each drive's power-on position from
    /// `initial_counts(joint index)`.
    #[must_use]
    pub fn for_bus(
        setup: &CanSetup,
        bus: usize,
        params: DriveParams,
        initial_counts: impl Fn(usize) -> i32,
    ) -> Self {
        let fd = setup.buses.get(bus).is_some_and(|b| b.fd);
        let drives = setup
            .joints
            .iter()
            .enumerate()
            .filter(|(_, j)| j.bus == bus)
            .map(|(i, j)| {
                EmulatedDrive::new(
                    j.node,
                    DriveParams { pdo: setup.pdo, fd, initial_position_counts: initial_counts(i), ..params },
                )
            })
            .collect();
        Self::new(drives)
    }

    /// The drives.
    #[must_use]
    pub fn drives(&self) -> &[EmulatedDrive] {
        &self.drives
    }

    /// The drive of `node`.
    pub fn drive_mut(&mut self, node: NodeId) -> Option<&mut EmulatedDrive> {
        self.drives.iter_mut().find(|d| d.node == node)
    }

    /// The drive of `node`.
    #[must_use]
    pub fn drive(&self, node: NodeId) -> Option<&EmulatedDrive> {
        self.drives.iter().find(|d| d.node == node)
    }

    /// Replies that did not fit the bus's transmit queue, and send errors, so far.
    #[must_use]
    pub const fn tx_lost(&self) -> (u64, u64) {
        (self.tx_queue_full, self.tx_errors)
    }

    /// Reads every pending frame and hands it to every drive (a CAN bus is a broadcast
    /// medium), then ticks every drive to `now_s`. Replies are sent on `bus` at once.
    pub fn step<B: CanBus + ?Sized>(&mut self, now_s: f64, bus: &mut B) {
        let Self { drives, tx_queue_full, tx_errors } = self;
        for _ in 0..BANK_RX_BUDGET {
            let frame = match bus.try_recv() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(BusError::ErrorPassive | BusError::InvalidFrame) => continue,
                Err(_) => break,
            };
            let mut send = |f: CanFrame| send_counted(bus, tx_queue_full, tx_errors, &f);
            for d in drives.iter_mut() {
                d.handle(&frame, &mut send);
            }
        }
        let mut send = |f: CanFrame| send_counted(bus, tx_queue_full, tx_errors, &f);
        for d in drives.iter_mut() {
            d.tick(now_s, &mut send);
        }
    }
}

fn send_counted<B: CanBus + ?Sized>(bus: &mut B, queue_full: &mut u64, errors: &mut u64, frame: &CanFrame) {
    match bus.try_send(frame) {
        Ok(SendStatus::Sent) => {}
        Ok(SendStatus::QueueFull) => *queue_full += 1,
        Err(_) => *errors += 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia301::{OdAddress, encode_nmt, encode_sdo_request};

    fn n(id: u8) -> NodeId {
        NodeId::new(id).expect("node id")
    }

    /// A drive booted and operational, consuming node 127's heartbeat for 100 ms, with
    /// 0x6007 = `option`, in Operation enabled when `option` allows.
    fn drive(option: i16) -> (EmulatedDrive, Vec<CanFrame>) {
        let mut d = EmulatedDrive::new(n(3), DriveParams::default());
        let mut out = Vec::new();
        let mut push = |f: CanFrame| out.push(f);
        d.tick(0.0, &mut push);
        d.handle(&encode_nmt(NmtCommand::Start, Some(n(3))), &mut push);
        for (addr, data) in [
            (OdAddress::new(OD_MODES_OF_OPERATION, 0), SdoData::i8(MODE_CSP)),
            (OdAddress::new(OD_HEARTBEAT_CONSUMER, 1), SdoData::u32((127 << 16) | 100)),
            (OdAddress::new(OD_ABORT_CONNECTION, 0), SdoData::u16(option.cast_unsigned())),
        ] {
            d.handle(&encode_sdo_request(n(3), &SdoRequest::Download { addr, data }), &mut push);
        }
        for cw in [0x06, 0x07, 0x0F] {
            d.handle(
                &encode_sdo_request(
                    n(3),
                    &SdoRequest::Download { addr: OdAddress::new(OD_CONTROLWORD, 0), data: SdoData::u16(cw) },
                ),
                &mut push,
            );
            d.handle(&crate::cia301::encode_sync(None, false), &mut push);
        }
        assert_eq!(d.state(), DriveState::OperationEnabled);
        assert_eq!(d.consumed_heartbeat(), Some((127, 100)));
        (d, out)
    }

    fn emcys(frames: &[CanFrame]) -> Vec<Emcy> {
        frames.iter().filter_map(|f| crate::cia301::decode_emcy(f).ok().map(|(_, e)| e)).collect()
    }

    #[test]
    fn monitoring_starts_with_the_first_heartbeat() {
        let (mut d, _) = drive(ABORT_CONNECTION_QUICK_STOP);
        let mut out = Vec::new();
        // Never heard: no reaction however long.
        for k in 1..100 {
            d.tick(f64::from(k) * 0.01, &mut |f| out.push(f));
        }
        assert_eq!(d.state(), DriveState::OperationEnabled);
        assert!(emcys(&out).is_empty());
    }

    #[test]
    fn a_lost_master_gets_the_configured_reaction_and_an_emcy() {
        for (option, after) in [
            (ABORT_CONNECTION_QUICK_STOP, DriveState::SwitchOnDisabled),
            (ABORT_CONNECTION_FAULT, DriveState::Fault),
            (ABORT_CONNECTION_DISABLE_VOLTAGE, DriveState::SwitchOnDisabled),
            (0, DriveState::OperationEnabled),
        ] {
            let (mut d, _) = drive(option);
            let mut out = Vec::new();
            let heartbeat = encode_heartbeat(n(127), NmtState::Operational);
            // Heard every 50 ms for a second: nothing happens.
            for k in 0..=20 {
                d.handle(&heartbeat, &mut |f| out.push(f));
                d.tick(1.0 + f64::from(k) * 0.05, &mut |f| out.push(f));
            }
            assert_eq!(d.state(), DriveState::OperationEnabled, "option {option}");
            // Another node's heartbeat does not count.
            d.handle(&encode_heartbeat(n(5), NmtState::Operational), &mut |f| out.push(f));
            d.tick(2.09, &mut |f| out.push(f));
            assert_eq!(d.state(), DriveState::OperationEnabled, "option {option}: within 100 ms");
            d.tick(2.11, &mut |f| out.push(f));
            // Braking first, for the braking time.
            d.tick(2.12, &mut |f| out.push(f));
            match option {
                ABORT_CONNECTION_FAULT => assert_eq!(d.state(), DriveState::FaultReactionActive),
                ABORT_CONNECTION_QUICK_STOP => assert_eq!(d.state(), DriveState::QuickStopActive),
                _ => {}
            }
            d.tick(2.14, &mut |f| out.push(f));
            assert_eq!(d.state(), after, "option {option}");
            assert!(d.master_lost());
            let e = emcys(&out);
            assert_eq!(e.len(), 1, "option {option}: {e:?}");
            assert_eq!((e[0].code, e[0].register), (EMCY_HEARTBEAT_ERROR, 0x11), "option {option}");
            // Heard again: the loss clears (the state stays until the master acts).
            d.handle(&heartbeat, &mut |f| out.push(f));
            d.tick(2.2, &mut |f| out.push(f));
            assert!(!d.master_lost());
        }
    }

    #[test]
    fn a_fault_sets_its_error_register_bits_and_a_reset_says_no_error() {
        assert_eq!(error_register(0x2310), 0x03, "current");
        assert_eq!(error_register(0x3210), 0x05, "voltage");
        assert_eq!(error_register(0x4310), 0x09, "temperature");
        assert_eq!(error_register(0x8130), 0x11, "communication");
        assert_eq!(error_register(0x5000), 0x01, "generic only");
        assert_eq!(error_register(0x0000), 0x00, "no error");
        let (mut d, _) = drive(ABORT_CONNECTION_QUICK_STOP);
        let mut out = Vec::new();
        d.inject_fault(0x2310);
        d.tick(1.0, &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::FaultReactionActive);
        d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
        d.tick(1.01, &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::FaultReactionActive, "for fault_reaction_s");
        d.tick(1.03, &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::Fault);
        // Fault reset (a rising edge of bit 7 at a SYNC): EMCY 0x0000 with the register clear.
        for cw in [0x00, 0x80] {
            d.handle(
                &encode_sdo_request(
                    n(3),
                    &SdoRequest::Download { addr: OdAddress::new(OD_CONTROLWORD, 0), data: SdoData::u16(cw) },
                ),
                &mut |f| out.push(f),
            );
            d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
        }
        assert_eq!(d.state(), DriveState::SwitchOnDisabled);
        let e: Vec<(u16, u8)> = emcys(&out).iter().map(|e| (e.code, e.register)).collect();
        assert_eq!(e, [(0x2310, 0x03), (0x0000, 0x00)]);
        // The statusword showed the reaction at the SYNC during it.
        let shown = out.iter().filter_map(|f| {
            crate::cia402::decode_tpdo1(f, &PdoLayout::default()).ok().map(|(_, t)| t.statusword)
        });
        assert!(
            shown
                .into_iter()
                .any(|sw| DriveState::from_statusword(sw) == Ok(DriveState::FaultReactionActive))
        );
    }

    #[test]
    fn the_consumer_objects_read_back_and_refuse_bad_writes() {
        let (mut d, _) = drive(ABORT_CONNECTION_QUICK_STOP);
        let mut replies = Vec::new();
        let mut ask = |d: &mut EmulatedDrive, r: SdoRequest| {
            d.handle(&encode_sdo_request(n(3), &r), &mut |f| replies.push(f));
            crate::cia301::decode_sdo_response(replies.last().expect("a reply")).expect("sdo").1
        };
        let consumer = OdAddress::new(OD_HEARTBEAT_CONSUMER, 1);
        assert_eq!(
            ask(&mut d, SdoRequest::Upload { addr: consumer }),
            SdoResponse::Upload { addr: consumer, data: SdoData::u32((127 << 16) | 100) }
        );
        let option = OdAddress::new(OD_ABORT_CONNECTION, 0);
        assert_eq!(
            ask(&mut d, SdoRequest::Upload { addr: option }),
            SdoResponse::Upload { addr: option, data: SdoData::u16(3) }
        );
        assert_eq!(
            ask(&mut d, SdoRequest::Download { addr: option, data: SdoData::u16(7) }),
            SdoResponse::Abort { addr: option, code: SDO_ABORT_RANGE }
        );
        let count = OdAddress::new(OD_HEARTBEAT_CONSUMER, 0);
        assert_eq!(
            ask(&mut d, SdoRequest::Download { addr: count, data: SdoData::u8(2) }),
            SdoResponse::Abort { addr: count, code: SDO_ABORT_READ_ONLY }
        );
    }
}
