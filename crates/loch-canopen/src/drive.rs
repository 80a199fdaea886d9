//! An emulated CiA 402 drive ([`EmulatedDrive`]) and a set of them on one bus
//! ([`DriveBank`]): for the loopback tests and for the simulator.
//!
//! The drive boots (boot-up message, NMT pre-operational, Switch on disabled) and answers NMT
//! and expedited SDO: 0x1000, 0x1006, 0x1016, 0x1017, 0x1018, the PDO objects 0x1400, 0x1600,
//! 0x1800, 0x1A00, 0x6007, 0x6040, 0x6041, 0x6060, 0x6061, 0x6064, 0x607A, 0x60C2. Its PDOs
//! start from a factory set-up ([`FactoryPdo`], restored by a reset communication) and run on
//! the mapping and transmission types in force, changed by CiA 301's procedure only. It
//! produces its heartbeat once 0x1017 is set, consumes the heartbeat 0x1016:1 names and, once
//! 0x1006 is set, supervises the SYNC (from the first of each: silence past the consumer time
//! is EMCY 0x8130, no SYNC for `sync_loss_periods` EMCY 0x8700, and either the reaction 0x6007
//! sets, by default a fault as many drives leave the factory). It follows the controlword
//! state machine, and in Operation enabled with mode 8 (CSP) tracks the target through a
//! first-order lag. It can be told to fault (EMCY with the error register bits of its class,
//! Fault reaction active for `fault_reaction_s`, Fault; EMCY 0x0000 when a fault reset clears
//! it), to go silent (a cut cable: it neither receives nor sends) or to keep its mapping
//! read-only. Time is injected.

use crate::bus::{BusError, CanBus, CanFrame, CanId, SendStatus};
use crate::cia301::{
    COB_RPDO1, COB_TPDO1, Cob, EMCY_HEARTBEAT_ERROR, EMCY_PDO_LENGTH, EMCY_PDO_LENGTH_EXCEEDED,
    EMCY_SYNC_LOST, ERROR_REGISTER_COMMUNICATION, ERROR_REGISTER_GENERIC, Emcy, IDENTITY_PRODUCT,
    IDENTITY_VENDOR, NmtCommand, NmtState, NodeId, OD_DEVICE_TYPE, OD_HEARTBEAT_CONSUMER,
    OD_HEARTBEAT_PRODUCER, OD_IDENTITY, OdAddress, SDO_ABORT_DEVICE_STATE, SDO_ABORT_LENGTH,
    SDO_ABORT_NO_OBJECT, SDO_ABORT_NO_SUB, SDO_ABORT_NOT_MAPPABLE, SDO_ABORT_PDO_LENGTH, SDO_ABORT_RANGE,
    SDO_ABORT_READ_ONLY, SdoData, SdoRequest, SdoResponse, decode_nmt, decode_sdo_request, encode_emcy,
    encode_heartbeat, encode_sdo_response,
};
use crate::cia402::{
    ABORT_CONNECTION_DISABLE_VOLTAGE, ABORT_CONNECTION_FAULT, ABORT_CONNECTION_QUICK_STOP,
    CONTROLWORD_FAULT_RESET, Command, DEVICE_TYPE_SERVO, DriveState, MODE_CSP, OD_ABORT_CONNECTION,
    OD_CONTROLWORD, OD_INTERPOLATION_PERIOD, OD_MODES_OF_OPERATION, OD_MODES_OF_OPERATION_DISPLAY,
    OD_POSITION_ACTUAL, OD_STATUSWORD, OD_TARGET_POSITION, PdoLayout, Rpdo1, RxObject, STATUSWORD_FOLLOWING,
    STATUSWORD_REMOTE, TxObject,
};
use crate::config::CanSetup;
use crate::pdo::{
    COB_ID_INVALID, MappedObject, OD_COMM_CYCLE_PERIOD, OD_RPDO1_COMM, OD_RPDO1_MAPPING, OD_TPDO1_COMM,
    OD_TPDO1_MAPPING, PdoMapping, SUB_COB_ID, SUB_EVENT_TIMER, SUB_INHIBIT_TIME, SUB_TRANSMISSION_TYPE,
    TRANSMISSION_EVENT_PROFILE, TRANSMISSION_EVENT_VENDOR, TRANSMISSION_SYNC_EVERY, TRANSMISSION_SYNC_MAX,
};

/// Parameters of an emulated drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveParams {
    /// Time constant of the first-order lag from target to position (s); 0 follows at once.
    pub lag_tau_s: f64,
    /// The PDO set-up it leaves the factory with (and returns to on a reset communication);
    /// the master maps the PDOs its configuration names over it.
    pub factory: FactoryPdo,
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
    /// SYNC supervision: with a communication cycle period (0x1006) written, once operational
    /// and past its first SYNC, a drive that sees no SYNC for this many periods reports EMCY
    /// 0x8700 and reacts as 0x6007 says (the tolerance is the vendor's; 20 periods rides out
    /// the host stalls measured on a machine without a real-time kernel, about 7 periods).
    pub sync_loss_periods: f64,
}

/// A drive's PDO set-up as it leaves the factory: each PDO's mapping and transmission type,
/// valid on the predefined COB-IDs. [`FactoryPdo::default`] is a common one that LOCH cannot
/// use as it is: RPDO1 carries the controlword only and acts on arrival (type 255), TPDO1 the
/// statusword and the mode display (0x6061) and goes out on change (type 255).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FactoryPdo {
    /// RPDO1 mapping (0x1600).
    pub rpdo1: PdoMapping,
    /// RPDO1 transmission type (0x1400:2).
    pub rpdo1_type: u8,
    /// TPDO1 mapping (0x1A00).
    pub tpdo1: PdoMapping,
    /// TPDO1 transmission type (0x1800:2).
    pub tpdo1_type: u8,
}

impl Default for FactoryPdo {
    fn default() -> Self {
        Self {
            rpdo1: PdoMapping::of(&[RxObject::Controlword.mapped()]),
            rpdo1_type: TRANSMISSION_EVENT_PROFILE,
            tpdo1: PdoMapping::of(&[
                TxObject::Statusword.mapped(),
                MappedObject::new(OD_MODES_OF_OPERATION_DISPLAY, 0, 8),
            ]),
            tpdo1_type: TRANSMISSION_EVENT_PROFILE,
        }
    }
}

impl FactoryPdo {
    /// A factory set-up that already is `layout`, synchronous (what the master would write).
    #[must_use]
    pub fn of(layout: &PdoLayout) -> Self {
        Self {
            rpdo1: layout.rpdo1_mapping(),
            rpdo1_type: TRANSMISSION_SYNC_EVERY,
            tpdo1: layout.tpdo1_mapping(),
            tpdo1_type: TRANSMISSION_SYNC_EVERY,
        }
    }
}

/// Default SYNC supervision tolerance of the emulated drives (periods).
pub const DEFAULT_SYNC_LOSS_PERIODS: f64 = 20.0;

/// One PDO's communication parameters and mapping, as the object dictionary holds them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PdoObjects {
    /// COB-ID (bit 31: invalid).
    cob: u32,
    /// Transmission type.
    kind: u8,
    /// Inhibit time (100 µs; TPDO).
    inhibit: u16,
    /// Event timer (ms; TPDO).
    event_ms: u16,
    mapping: PdoMapping,
}

impl PdoObjects {
    fn factory(base: u16, node: NodeId, mapping: PdoMapping, kind: u8) -> Self {
        Self { cob: node.cob(base).raw(), kind, inhibit: 0, event_ms: 0, mapping }
    }

    const fn valid(&self) -> bool {
        self.cob & COB_ID_INVALID == 0
    }

    fn id(&self) -> CanId {
        CanId::standard_masked((self.cob & 0x7FF) as u16)
    }
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            lag_tau_s: 0.01,
            fd: false,
            initial_position_counts: 0,
            fault_reaction_s: DEFAULT_FAULT_REACTION_S,
            identity: EMULATED_IDENTITY,
            factory: FactoryPdo::default(),
            sync_loss_periods: DEFAULT_SYNC_LOSS_PERIODS,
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
    /// The heartbeat 0x1016:1 names, supervised from its first one.
    consumed: Watchdog,
    /// When the fault reaction under way started.
    fault_reaction_since: Option<f64>,
    /// When the quick stop for a lost master started (it ends in Switch on disabled).
    lost_stop_since: Option<f64>,
    rpdo: PdoObjects,
    tpdo: PdoObjects,
    /// What the last TPDO1 carried and when it went out (event-driven transmission).
    last_tpdo: Option<([u8; 8], f64)>,
    /// SYNCs since the last TPDO1 of a cyclic type.
    syncs_since_tpdo: u8,
    /// 0x60C2:1, :2.
    interpolation: (u8, i8),
    /// 0x1006 (µs; 0: SYNC not supervised).
    cycle_us: u32,
    /// The SYNC, supervised (with 0x1006 set, while operational) from the first one.
    sync: Watchdog,
    /// 0x607A as last written (counts).
    target_od: i32,
    /// The mapping objects are read-only (a drive with a fixed mapping).
    fixed_mapping: bool,
    /// The RPDO1 length error last reported by EMCY (until a frame of the right length).
    rpdo_length_error: Option<u16>,
}

/// What an RPDO1 carried, per its mapping: the objects it does not map keep their values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Received {
    controlword: Option<u16>,
    target: Option<i32>,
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
            consumed: Watchdog::default(),
            fault_reaction_since: None,
            lost_stop_since: None,
            rpdo: PdoObjects::factory(COB_RPDO1, node, params.factory.rpdo1, params.factory.rpdo1_type),
            tpdo: PdoObjects::factory(COB_TPDO1, node, params.factory.tpdo1, params.factory.tpdo1_type),
            last_tpdo: None,
            syncs_since_tpdo: 0,
            interpolation: (1, -3),
            cycle_us: 0,
            sync: Watchdog::default(),
            target_od: params.initial_position_counts,
            fixed_mapping: false,
            rpdo_length_error: None,
        }
    }

    /// Makes the PDO mappings (0x1600, 0x1A00) read-only, as on a drive whose mapping is
    /// fixed: a write is refused with abort 0x0601_0002.
    pub fn set_fixed_mapping(&mut self, fixed: bool) {
        self.fixed_mapping = fixed;
    }

    /// RPDO1's mapping in force (0x1600).
    #[must_use]
    pub const fn rpdo1_mapping(&self) -> PdoMapping {
        self.rpdo.mapping
    }

    /// TPDO1's mapping in force (0x1A00).
    #[must_use]
    pub const fn tpdo1_mapping(&self) -> PdoMapping {
        self.tpdo.mapping
    }

    /// The transmission types of RPDO1 and TPDO1 (0x1400:2, 0x1800:2).
    #[must_use]
    pub const fn transmission_types(&self) -> (u8, u8) {
        (self.rpdo.kind, self.tpdo.kind)
    }

    /// The interpolation period (0x60C2:1, :2).
    #[must_use]
    pub const fn interpolation_period(&self) -> (u8, i8) {
        self.interpolation
    }

    /// The communication cycle period (0x1006, µs; 0: SYNC not supervised).
    #[must_use]
    pub const fn cycle_period_us(&self) -> u32 {
        self.cycle_us
    }

    /// The supervised SYNC stopped and the drive reacted (0x6007). Cleared by the next SYNC.
    #[must_use]
    pub const fn sync_lost(&self) -> bool {
        self.sync.lost
    }

    /// The monitored node's heartbeat timed out and the drive reacted (0x6007): its master is
    /// lost. Cleared when the node is heard again.
    #[must_use]
    pub const fn master_lost(&self) -> bool {
        self.consumed.lost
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
        *self = Self {
            position_counts: position,
            target_counts: position,
            fixed_mapping: self.fixed_mapping,
            ..Self::new(self.node, self.params)
        };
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
                self.consumed.heard = true;
            }
            _ if self.nmt == NmtState::Operational && self.rpdo.valid() && frame.id() == self.rpdo.id() => {
                self.rpdo1(frame, out);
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
        // The SYNC is supervised from the first one after each NMT state change.
        self.sync.rearm();
        self.syncs_since_tpdo = 0;
        match command {
            NmtCommand::Start => self.nmt = NmtState::Operational,
            NmtCommand::Stop => self.nmt = NmtState::Stopped,
            NmtCommand::EnterPreOperational => self.nmt = NmtState::PreOperational,
            NmtCommand::ResetNode => {
                self.power_cycle();
            }
            NmtCommand::ResetCommunication => {
                // The communication objects (0x1000..0x1FFF) back to their power-on values.
                let fresh = Self::new(self.node, self.params);
                self.heartbeat_ms = 0;
                self.consumer = 0;
                self.consumed = Watchdog::default();
                self.rpdo = fresh.rpdo;
                self.tpdo = fresh.tpdo;
                self.last_tpdo = None;
                self.cycle_us = 0;
                self.sync = Watchdog::default();
                self.pending_rpdo = None;
                self.nmt = NmtState::PreOperational;
                self.emit(out, encode_heartbeat(self.node, NmtState::BootUp));
            }
        }
    }

    /// An RPDO1 frame on its COB-ID: unpacked by the mapping in force, acted on at the next
    /// SYNC (synchronous types) or at once (event-driven). One shorter than the mapping is not
    /// processed (EMCY 0x8210); of a longer one the mapped bytes are used (EMCY 0x8220). The
    /// EMCY goes out when the error appears, not for every frame.
    fn rpdo1(&mut self, frame: &CanFrame, out: &mut dyn FnMut(CanFrame)) {
        let data = frame.data();
        let want = self.rpdo.mapping.len_bytes();
        let error = match data.len().cmp(&want) {
            std::cmp::Ordering::Less => Some(EMCY_PDO_LENGTH),
            std::cmp::Ordering::Greater => Some(EMCY_PDO_LENGTH_EXCEEDED),
            std::cmp::Ordering::Equal => None,
        };
        if let Some(code) = error
            && self.rpdo_length_error != Some(code)
        {
            let register = ERROR_REGISTER_GENERIC | ERROR_REGISTER_COMMUNICATION;
            self.emit(out, encode_emcy(self.node, &Emcy { code, register, manufacturer: [0; 5] }));
        }
        self.rpdo_length_error = error;
        if data.len() < want {
            return;
        }
        let mut received = Received { controlword: None, target: None };
        let mut offset = 0;
        for o in self.rpdo.mapping.objects() {
            let n = o.bytes();
            let mut b = [0u8; 4];
            if let (Some(dst), Some(src)) = (b.get_mut(..n), data.get(offset..offset + n)) {
                dst.copy_from_slice(src);
            }
            offset += n;
            match (o.index, o.sub) {
                (OD_CONTROLWORD, 0) => received.controlword = Some(u16::from_le_bytes([b[0], b[1]])),
                (OD_TARGET_POSITION, 0) => received.target = Some(i32::from_le_bytes(b)),
                _ => {}
            }
        }
        if let Some(t) = received.target {
            self.target_od = t;
        }
        let pdo = Rpdo1 {
            controlword: received.controlword.unwrap_or(self.last_controlword),
            target_position: self.target_od,
        };
        if self.rpdo.kind <= TRANSMISSION_SYNC_MAX {
            self.pending_rpdo = Some(pdo);
        } else {
            self.apply(pdo, out);
        }
    }

    fn apply(&mut self, pdo: Rpdo1, out: &mut dyn FnMut(CanFrame)) {
        let cw = pdo.controlword;
        let reset_edge =
            cw & CONTROLWORD_FAULT_RESET != 0 && self.last_controlword & CONTROLWORD_FAULT_RESET == 0;
        self.last_controlword = cw;
        let before = self.state;
        if reset_edge {
            self.state = self.state.after(Command::FaultReset);
            if before == DriveState::Fault && self.state != DriveState::Fault {
                // "Error reset / no error": the master clears what the last EMCY said.
                self.emit(out, encode_emcy(self.node, &Emcy { code: 0, register: 0, manufacturer: [0; 5] }));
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

    fn sync(&mut self, out: &mut dyn FnMut(CanFrame)) {
        self.syncs += 1;
        self.sync.heard = true;
        if let Some(pdo) = self.pending_rpdo.take() {
            self.apply(pdo, out);
        }
        let kind = self.tpdo.kind;
        if self.tpdo.valid() && kind <= TRANSMISSION_SYNC_MAX {
            self.syncs_since_tpdo = self.syncs_since_tpdo.saturating_add(1);
            let (data, len) = self.tpdo1_data();
            let due = match kind {
                // Acyclic synchronous: at a SYNC, when it changed.
                0 => self.last_tpdo.is_none_or(|(last, _)| last != data),
                n => self.syncs_since_tpdo >= n,
            };
            if due {
                self.syncs_since_tpdo = 0;
                let t = self.last_tick_s.unwrap_or(0.0);
                self.send_tpdo1(data, len, t, out);
            }
        }
    }

    /// The value of a mappable object, as the little-endian bytes a PDO carries.
    fn object_bytes(&self, index: u16, sub: u8) -> Option<[u8; 4]> {
        Some(match (index, sub) {
            (OD_STATUSWORD, 0) => u32::from(self.statusword()).to_le_bytes(),
            (OD_POSITION_ACTUAL, 0) => self.position_counts().to_le_bytes(),
            (OD_MODES_OF_OPERATION_DISPLAY, 0) => [self.mode.to_le_bytes()[0], 0, 0, 0],
            (OD_TARGET_POSITION, 0) => self.target_od.to_le_bytes(),
            (OD_CONTROLWORD, 0) => u32::from(self.last_controlword).to_le_bytes(),
            _ => return None,
        })
    }

    /// Whether `o` may be mapped into the RPDO (`rx`) or the TPDO.
    fn mappable(o: MappedObject, rx: bool) -> bool {
        let entry = (o.index, o.sub, o.bits);
        if rx {
            matches!(entry, (OD_CONTROLWORD, 0, 16) | (OD_TARGET_POSITION, 0, 32))
        } else {
            matches!(
                entry,
                (OD_STATUSWORD, 0, 16)
                    | (OD_POSITION_ACTUAL, 0, 32)
                    | (OD_MODES_OF_OPERATION_DISPLAY, 0, 8)
                    | (OD_TARGET_POSITION, 0, 32)
                    | (OD_CONTROLWORD, 0, 16)
            )
        }
    }

    /// TPDO1's data by the mapping in force (at most 8 bytes: every mappable object fits).
    fn tpdo1_data(&self) -> ([u8; 8], usize) {
        let mut data = [0u8; 8];
        let mut len = 0;
        for o in self.tpdo.mapping.objects() {
            let n = o.bytes();
            let Some(bytes) = self.object_bytes(o.index, o.sub) else { continue };
            if let (Some(dst), Some(src)) = (data.get_mut(len..len + n), bytes.get(..n)) {
                dst.copy_from_slice(src);
                len += n;
            }
        }
        (data, len)
    }

    fn send_tpdo1(&mut self, data: [u8; 8], len: usize, now_s: f64, out: &mut dyn FnMut(CanFrame)) {
        self.last_tpdo = Some((data, now_s));
        let id = self.tpdo.id();
        let bytes = data.get(..len).unwrap_or(&[]);
        let frame = CanFrame::new_kind(id, bytes, self.params.fd).unwrap_or(CanFrame::empty(id));
        self.emit(out, frame);
    }

    /// An event-driven TPDO1 (types 254, 255): on a change, no sooner than the inhibit time
    /// after the last, and when the event timer (if any) runs out.
    fn event_tpdo1(&mut self, now_s: f64, out: &mut dyn FnMut(CanFrame)) {
        if self.nmt != NmtState::Operational || !self.tpdo.valid() || self.tpdo.kind <= TRANSMISSION_SYNC_MAX
        {
            return;
        }
        let (data, len) = self.tpdo1_data();
        let due = match self.last_tpdo {
            None => true,
            Some((last, t)) => {
                let since = now_s - t;
                let inhibited = since < f64::from(self.tpdo.inhibit) * 1e-4;
                let timer = self.tpdo.event_ms > 0 && since >= f64::from(self.tpdo.event_ms) * 1e-3;
                (last != data && !inhibited) || timer
            }
        };
        if due {
            self.send_tpdo1(data, len, now_s, out);
        }
    }

    fn sdo(&mut self, request: &SdoRequest) -> Option<SdoResponse> {
        match *request {
            SdoRequest::Download { addr, data } => {
                if let Some(result) = self.comm_download(addr, data) {
                    return Some(match result {
                        Ok(()) => SdoResponse::DownloadAck { addr },
                        Err(code) => SdoResponse::Abort { addr, code },
                    });
                }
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
                        self.consumed = Watchdog::default();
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
                if let Some(result) = self.comm_upload(addr) {
                    return Some(match result {
                        Ok(data) => SdoResponse::Upload { addr, data },
                        Err(code) => SdoResponse::Abort { addr, code },
                    });
                }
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

    /// A write to a PDO's parameters or mapping, 0x60C2 or 0x1006 (`None`: another object),
    /// by CiA 301's rules: a mapping changes only while its PDO is invalid and its count is 0,
    /// the count only to entries that can be mapped and fit the frame, the CAN-ID and a TPDO's
    /// inhibit time only while the PDO is invalid.
    fn comm_download(&mut self, addr: OdAddress, data: SdoData) -> Option<Result<(), u32>> {
        let (index, sub, len) = (addr.index, addr.sub, data.len());
        let v = data.as_u32();
        let rx = matches!(index, OD_RPDO1_COMM | OD_RPDO1_MAPPING);
        // PDO1 at most 8 bytes, FD bus or not (all the mappable objects fit).
        let max_bytes = 8;
        let want = |n: u8| if len == n { Ok(()) } else { Err(SDO_ABORT_LENGTH) };
        let result = match index {
            OD_RPDO1_COMM | OD_TPDO1_COMM => {
                let pdo = if rx { &mut self.rpdo } else { &mut self.tpdo };
                match sub {
                    0 => Err(SDO_ABORT_READ_ONLY),
                    SUB_COB_ID => want(4).and_then(|()| {
                        let stays_valid = pdo.valid() && v & COB_ID_INVALID == 0;
                        if v & (1 << 29) != 0 {
                            Err(SDO_ABORT_RANGE)
                        } else if stays_valid && (v & 0x7FF) != (pdo.cob & 0x7FF) {
                            Err(SDO_ABORT_DEVICE_STATE)
                        } else {
                            pdo.cob = v;
                            Ok(())
                        }
                    }),
                    SUB_TRANSMISSION_TYPE => want(1).and_then(|()| match u8::try_from(v) {
                        Ok(
                            t @ (0..=TRANSMISSION_SYNC_MAX
                            | TRANSMISSION_EVENT_VENDOR
                            | TRANSMISSION_EVENT_PROFILE),
                        ) => {
                            pdo.kind = t;
                            Ok(())
                        }
                        _ => Err(SDO_ABORT_RANGE),
                    }),
                    SUB_INHIBIT_TIME if !rx => want(2).and_then(|()| {
                        if pdo.valid() {
                            Err(SDO_ABORT_DEVICE_STATE)
                        } else {
                            pdo.inhibit = u16::try_from(v).unwrap_or(u16::MAX);
                            Ok(())
                        }
                    }),
                    SUB_EVENT_TIMER if !rx => {
                        want(2).map(|()| pdo.event_ms = u16::try_from(v).unwrap_or(u16::MAX))
                    }
                    _ => Err(SDO_ABORT_NO_SUB),
                }
            }
            OD_RPDO1_MAPPING | OD_TPDO1_MAPPING if self.fixed_mapping => Err(SDO_ABORT_READ_ONLY),
            OD_RPDO1_MAPPING | OD_TPDO1_MAPPING => {
                let pdo = if rx { &mut self.rpdo } else { &mut self.tpdo };
                match sub {
                    0 => want(1).and_then(|()| {
                        let count = u8::try_from(v).unwrap_or(u8::MAX);
                        let mut m = pdo.mapping;
                        m.set_count(count);
                        if pdo.valid() {
                            Err(SDO_ABORT_DEVICE_STATE)
                        } else if usize::from(count) > crate::pdo::MAX_ENTRIES {
                            Err(SDO_ABORT_PDO_LENGTH)
                        } else if !m.objects().all(|o| Self::mappable(o, rx)) {
                            Err(SDO_ABORT_NOT_MAPPABLE)
                        } else if m.len_bytes() > max_bytes {
                            Err(SDO_ABORT_PDO_LENGTH)
                        } else {
                            pdo.mapping = m;
                            Ok(())
                        }
                    }),
                    1..=8 => want(4).and_then(|()| {
                        if pdo.valid() || pdo.mapping.count() != 0 {
                            Err(SDO_ABORT_DEVICE_STATE)
                        } else if v != 0 && !Self::mappable(MappedObject::from_entry(v), rx) {
                            Err(SDO_ABORT_NOT_MAPPABLE)
                        } else {
                            pdo.mapping.set_entry(sub, v);
                            Ok(())
                        }
                    }),
                    _ => Err(SDO_ABORT_NO_SUB),
                }
            }
            OD_INTERPOLATION_PERIOD => match sub {
                0 => Err(SDO_ABORT_READ_ONLY),
                1 => want(1).map(|()| self.interpolation.0 = data.bytes().first().copied().unwrap_or(0)),
                2 => want(1).map(|()| {
                    self.interpolation.1 = i8::from_le_bytes([data.bytes().first().copied().unwrap_or(0)]);
                }),
                _ => Err(SDO_ABORT_NO_SUB),
            },
            OD_COMM_CYCLE_PERIOD => match sub {
                0 => want(4).map(|()| {
                    self.cycle_us = v;
                    self.sync = Watchdog::default();
                }),
                _ => Err(SDO_ABORT_NO_SUB),
            },
            _ => return None,
        };
        Some(result)
    }

    /// A read of a PDO's parameters or mapping, 0x60C2 or 0x1006 (`None`: another object).
    fn comm_upload(&self, addr: OdAddress) -> Option<Result<SdoData, u32>> {
        let rx = matches!(addr.index, OD_RPDO1_COMM | OD_RPDO1_MAPPING);
        let pdo = if rx { &self.rpdo } else { &self.tpdo };
        let result = match (addr.index, addr.sub) {
            (OD_RPDO1_COMM, 0) => Ok(SdoData::u8(SUB_TRANSMISSION_TYPE)),
            (OD_TPDO1_COMM, 0) => Ok(SdoData::u8(SUB_EVENT_TIMER)),
            (OD_RPDO1_COMM | OD_TPDO1_COMM, SUB_COB_ID) => Ok(SdoData::u32(pdo.cob)),
            (OD_RPDO1_COMM | OD_TPDO1_COMM, SUB_TRANSMISSION_TYPE) => Ok(SdoData::u8(pdo.kind)),
            (OD_TPDO1_COMM, SUB_INHIBIT_TIME) => Ok(SdoData::u16(pdo.inhibit)),
            (OD_TPDO1_COMM, SUB_EVENT_TIMER) => Ok(SdoData::u16(pdo.event_ms)),
            (OD_RPDO1_MAPPING | OD_TPDO1_MAPPING, 0) => Ok(SdoData::u8(pdo.mapping.count())),
            (OD_RPDO1_MAPPING | OD_TPDO1_MAPPING, sub @ 1..=8) => {
                Ok(SdoData::u32(pdo.mapping.entry(sub).unwrap_or(0)))
            }
            (OD_INTERPOLATION_PERIOD, 0) => Ok(SdoData::u8(2)),
            (OD_INTERPOLATION_PERIOD, 1) => Ok(SdoData::u8(self.interpolation.0)),
            (OD_INTERPOLATION_PERIOD, 2) => Ok(SdoData::i8(self.interpolation.1)),
            (OD_COMM_CYCLE_PERIOD, 0) => Ok(SdoData::u32(self.cycle_us)),
            (OD_RPDO1_COMM | OD_TPDO1_COMM | OD_RPDO1_MAPPING | OD_TPDO1_MAPPING, _)
            | (OD_INTERPOLATION_PERIOD | OD_COMM_CYCLE_PERIOD, _) => Err(SDO_ABORT_NO_SUB),
            _ => return None,
        };
        Some(result)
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
        self.watch_sync(now_s, out);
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
        self.event_tpdo1(now_s, out);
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
        let timeout_s = self.consumed_heartbeat().map(|(_, ms)| f64::from(ms) / 1000.0);
        if self.consumed.lost_at(now_s, timeout_s) {
            self.connection_lost(now_s, EMCY_HEARTBEAT_ERROR, out);
        }
    }

    /// SYNC supervision (0x1006 written, operational, from the first SYNC on): no SYNC for
    /// `sync_loss_periods` periods is EMCY 0x8700 and the reaction of 0x6007.
    fn watch_sync(&mut self, now_s: f64, out: &mut dyn FnMut(CanFrame)) {
        let supervised = self.cycle_us > 0 && self.nmt == NmtState::Operational;
        let timeout_s = supervised.then(|| f64::from(self.cycle_us) * 1e-6 * self.params.sync_loss_periods);
        if self.sync.lost_at(now_s, timeout_s) {
            self.connection_lost(now_s, EMCY_SYNC_LOST, out);
        }
    }

    /// The master is lost (its heartbeat or its SYNC stopped): EMCY `code` with the
    /// communication bit, and the reaction 0x6007 sets (none in Fault).
    fn connection_lost(&mut self, now_s: f64, code: u16, out: &mut dyn FnMut(CanFrame)) {
        let register = ERROR_REGISTER_GENERIC | ERROR_REGISTER_COMMUNICATION;
        self.emit(out, encode_emcy(self.node, &Emcy { code, register, manufacturer: [0; 5] }));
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
                // (Already braking for the other loss: the braking goes on as it was.)
                if after == DriveState::QuickStopActive && self.lost_stop_since.is_none() {
                    self.lost_stop_since = Some(now_s);
                }
                after
            }
            _ => self.state,
        };
    }
}

/// Supervision of something that must keep coming (a consumed heartbeat, the SYNC): from the
/// first time it is heard, silence longer than the timeout is a loss, reported once, until it
/// is heard again.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Watchdog {
    /// Heard since the last tick.
    heard: bool,
    /// When it was last heard, at a tick.
    last_s: Option<f64>,
    /// It fell silent and the drive reacted (until it is heard again).
    lost: bool,
}

impl Watchdog {
    /// Supervised again from the next time it is heard (a loss stays reported until then).
    fn rearm(&mut self) {
        self.heard = false;
        self.last_s = None;
    }

    /// At a tick: whether it was lost just now, silent longer than `timeout_s` (`None`: not
    /// supervised now).
    fn lost_at(&mut self, now_s: f64, timeout_s: Option<f64>) -> bool {
        if std::mem::take(&mut self.heard) {
            self.last_s = Some(now_s);
            self.lost = false;
            return false;
        }
        let (Some(timeout_s), Some(last)) = (timeout_s, self.last_s) else { return false };
        if self.lost || now_s - last <= timeout_s {
            return false;
        }
        self.lost = true;
        true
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
                    DriveParams { fd, initial_position_counts: initial_counts(i), ..params },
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
        // Mapped as the master would have mapped it (the factory mapping has its own test).
        let params = DriveParams { factory: FactoryPdo::of(&PdoLayout::default()), ..DriveParams::default() };
        let mut d = EmulatedDrive::new(n(3), params);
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

    fn sdo(d: &mut EmulatedDrive, request: SdoRequest) -> SdoResponse {
        let mut replies = Vec::new();
        d.handle(&encode_sdo_request(n(3), &request), &mut |f| replies.push(f));
        crate::cia301::decode_sdo_response(replies.last().expect("a reply")).expect("sdo").1
    }

    fn write(d: &mut EmulatedDrive, index: u16, sub: u8, data: SdoData) -> SdoResponse {
        sdo(d, SdoRequest::Download { addr: OdAddress::new(index, sub), data })
    }

    fn ack(index: u16, sub: u8) -> SdoResponse {
        SdoResponse::DownloadAck { addr: OdAddress::new(index, sub) }
    }

    fn abort(index: u16, sub: u8, code: u32) -> SdoResponse {
        SdoResponse::Abort { addr: OdAddress::new(index, sub), code }
    }

    /// The factory set-up: RPDO1 is the controlword alone and acts on arrival, TPDO1 the
    /// statusword and the mode display, sent on change at the drive's tick, not at the SYNC; an
    /// RPDO1 of another length is refused with EMCY 0x8210.
    #[test]
    fn the_factory_mapping_is_what_the_drive_runs_until_it_is_rewritten() {
        let mut d = EmulatedDrive::new(n(3), DriveParams::default());
        let mut out = Vec::new();
        d.tick(0.0, &mut |f| out.push(f));
        d.handle(&encode_nmt(NmtCommand::Start, Some(n(3))), &mut |f| out.push(f));
        out.clear();
        d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
        assert!(out.is_empty(), "no TPDO1 at a SYNC with the event-driven factory type: {out:?}");
        d.tick(0.01, &mut |f| out.push(f));
        let tpdo: Vec<_> = out.iter().filter(|f| f.id().raw() == 0x183).collect();
        assert_eq!(tpdo.len(), 1, "{out:?}");
        // Switch on disabled (0x40 | remote 0x200), mode 0.
        assert_eq!(tpdo[0].data(), &[0x40, 0x02, 0x00]);
        out.clear();
        d.tick(0.02, &mut |f| out.push(f));
        assert!(out.is_empty(), "unchanged: nothing sent: {out:?}");
        // The controlword alone, acted on at once: shutdown -> Ready to switch on.
        let rpdo = |data: &[u8]| CanFrame::new(crate::cia402::rpdo1_id(n(3)), data).expect("frame");
        d.handle(&rpdo(&[0x06, 0x00]), &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::ReadyToSwitchOn);
        // LOCH's 6-byte RPDO1 is longer than this mapping: its first two bytes are taken for
        // the controlword (switch on), the target is not, EMCY 0x8220 once.
        d.handle(&rpdo(&[0x07, 0x00, 1, 2, 3, 4]), &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::SwitchedOn);
        d.handle(&rpdo(&[0x07, 0x00, 1, 2, 3, 4]), &mut |f| out.push(f));
        // A shorter one is not processed: EMCY 0x8210.
        d.handle(&rpdo(&[0x0F]), &mut |f| out.push(f));
        assert_eq!(d.state(), DriveState::SwitchedOn);
        let codes = emcys(&out).iter().map(|e| (e.code, e.register)).collect::<Vec<_>>();
        assert_eq!(codes, [(0x8220, 0x11), (0x8210, 0x11)]);
    }

    /// CiA 301's mapping procedure, and its refusals; a reset communication restores the
    /// factory set-up.
    #[test]
    fn a_mapping_changes_only_by_the_procedure() {
        let mut d = EmulatedDrive::new(n(3), DriveParams::default());
        d.tick(0.0, &mut |_| {});
        let (comm, map) = (OD_TPDO1_COMM, OD_TPDO1_MAPPING);
        let sw = TxObject::Statusword.mapped().entry();
        let pos = TxObject::PositionActual.mapped().entry();
        // While the PDO is valid, neither the count nor an entry nor the inhibit time.
        assert_eq!(write(&mut d, map, 0, SdoData::u8(0)), abort(map, 0, SDO_ABORT_DEVICE_STATE));
        assert_eq!(write(&mut d, map, 1, SdoData::u32(pos)), abort(map, 1, SDO_ABORT_DEVICE_STATE));
        assert_eq!(write(&mut d, comm, 3, SdoData::u16(10)), abort(comm, 3, SDO_ABORT_DEVICE_STATE));
        // Nor another CAN-ID while valid; a 29-bit one never.
        assert_eq!(write(&mut d, comm, 1, SdoData::u32(0x190)), abort(comm, 1, SDO_ABORT_DEVICE_STATE));
        assert_eq!(
            write(&mut d, comm, 1, SdoData::u32(COB_ID_INVALID | (1 << 29))),
            abort(comm, 1, SDO_ABORT_RANGE)
        );
        // Destroyed, count 0: entries may change; the count is checked.
        assert_eq!(write(&mut d, comm, 1, SdoData::u32(COB_ID_INVALID | 0x183)), ack(comm, 1));
        assert_eq!(
            write(&mut d, map, 1, SdoData::u32(pos)),
            abort(map, 1, SDO_ABORT_DEVICE_STATE),
            "count not 0"
        );
        assert_eq!(write(&mut d, map, 0, SdoData::u8(0)), ack(map, 0));
        assert_eq!(write(&mut d, map, 1, SdoData::u32(0x2000_0020)), abort(map, 1, SDO_ABORT_NOT_MAPPABLE));
        assert_eq!(write(&mut d, map, 1, SdoData::u32(pos)), ack(map, 1));
        assert_eq!(write(&mut d, map, 2, SdoData::u32(sw)), ack(map, 2));
        assert_eq!(write(&mut d, map, 3, SdoData::u32(pos)), ack(map, 3));
        assert_eq!(write(&mut d, map, 9, SdoData::u32(pos)), abort(map, 9, SDO_ABORT_NO_SUB));
        assert_eq!(write(&mut d, map, 4, SdoData::u32(0)), ack(map, 4));
        assert_eq!(write(&mut d, map, 4, SdoData::u8(4)), abort(map, 4, SDO_ABORT_LENGTH));
        assert_eq!(
            write(&mut d, map, 0, SdoData::u8(4)),
            abort(map, 0, SDO_ABORT_NOT_MAPPABLE),
            "entry 4 is empty"
        );
        assert_eq!(write(&mut d, map, 0, SdoData::u8(3)), abort(map, 0, SDO_ABORT_PDO_LENGTH), "10 bytes");
        assert_eq!(write(&mut d, map, 0, SdoData::u8(2)), ack(map, 0));
        assert_eq!(write(&mut d, comm, 2, SdoData::u8(245)), abort(comm, 2, SDO_ABORT_RANGE));
        assert_eq!(write(&mut d, comm, 2, SdoData::u8(1)), ack(comm, 2));
        assert_eq!(write(&mut d, comm, 1, SdoData::u32(0x183)), ack(comm, 1));
        assert_eq!(
            d.tpdo1_mapping(),
            PdoMapping::of(&[TxObject::PositionActual.mapped(), TxObject::Statusword.mapped()])
        );
        assert_eq!(
            sdo(&mut d, SdoRequest::Upload { addr: OdAddress::new(map, 2) }),
            SdoResponse::Upload { addr: OdAddress::new(map, 2), data: SdoData::u32(sw) }
        );
        // Synchronous now: TPDO1 at the SYNC, position first.
        let mut out = Vec::new();
        d.handle(&encode_nmt(NmtCommand::Start, Some(n(3))), &mut |f| out.push(f));
        d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].data().len(), 6);
        // A drive with a fixed mapping refuses the write.
        d.set_fixed_mapping(true);
        assert_eq!(write(&mut d, map, 0, SdoData::u8(0)), abort(map, 0, SDO_ABORT_READ_ONLY));
        // Reset communication: back to the factory's.
        d.handle(&encode_nmt(NmtCommand::ResetCommunication, Some(n(3))), &mut |f| out.push(f));
        assert_eq!(d.tpdo1_mapping(), FactoryPdo::default().tpdo1);
        assert_eq!(d.transmission_types(), (TRANSMISSION_EVENT_PROFILE, TRANSMISSION_EVENT_PROFILE));
    }

    /// With 0x1006 written, a drive that sees no SYNC for `sync_loss_periods` reports EMCY
    /// 0x8700 and reacts as 0x6007 says; without it, it does not supervise the SYNC.
    #[test]
    fn a_supervised_sync_that_stops_is_a_lost_master() {
        for cycle_us in [5000u32, 0] {
            let (mut d, _) = drive(ABORT_CONNECTION_QUICK_STOP);
            assert_eq!(
                write(&mut d, OD_COMM_CYCLE_PERIOD, 0, SdoData::u32(cycle_us)),
                ack(OD_COMM_CYCLE_PERIOD, 0)
            );
            let mut out = Vec::new();
            let mut t = 1.0;
            // SYNC every 5 ms for 0.1 s, heartbeat every 50 ms.
            for k in 0..20 {
                d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
                if k % 10 == 0 {
                    d.handle(&encode_heartbeat(n(127), NmtState::Operational), &mut |f| out.push(f));
                }
                d.tick(t, &mut |f| out.push(f));
                t += 0.005;
            }
            assert_eq!(d.state(), DriveState::OperationEnabled);
            // The SYNC stops; the heartbeat goes on.
            let last_sync = t - 0.005;
            while t < last_sync + 0.2 {
                if ((t - 1.0) / 0.005).round() as i64 % 10 == 0 {
                    d.handle(&encode_heartbeat(n(127), NmtState::Operational), &mut |f| out.push(f));
                }
                d.tick(t, &mut |f| out.push(f));
                if d.sync_lost() {
                    break;
                }
                t += 0.005;
            }
            if cycle_us == 0 {
                assert!(!d.sync_lost());
                assert_eq!(d.state(), DriveState::OperationEnabled, "not supervised");
                continue;
            }
            assert!(d.sync_lost());
            let after = t - last_sync;
            assert!((0.1..0.1 + 0.006).contains(&after), "noticed {after} s after the last SYNC");
            assert_eq!(d.state(), DriveState::QuickStopActive);
            assert!(!d.master_lost(), "the heartbeat is fine");
            let e = emcys(&out);
            assert_eq!(e.iter().map(|e| (e.code, e.register)).collect::<Vec<_>>(), [(0x8700, 0x11)]);
            // A SYNC again clears the loss.
            d.handle(&crate::cia301::encode_sync(None, false), &mut |f| out.push(f));
            d.tick(t + 0.005, &mut |f| out.push(f));
            assert!(!d.sync_lost());
        }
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
