//! The CiA 402 master: a plain struct stepped with injected time, once per control cycle.
//!
//! [`Master::cycle`] per bus: reads every pending frame (TPDO1, heartbeat, EMCY, SDO replies),
//! supervises (heartbeat timeout, stale TPDO1, bus-off), steps each drive's start-up and
//! CiA 402 state machine, checks the targets at the bus edge, then sends NMT / SDO where a
//! drive is starting, one RPDO1 per operational drive and, always, SYNC.
//!
//! Start-up per drive, by the book: no SDO before its boot-up message (or, for a drive already
//! up, a heartbeat; asked for with an NMT reset communication every `boot_timeout_s`); then its
//! identity read and compared, its PDOs mapped as configured and read back, its interpolation
//! and cycle periods, CSP, its heartbeats and the reaction to a lost master written and
//! checked (the crate README lists them in order), NMT start; then, once [`Master::request_enable`] was
//! called and its position is known: shutdown -> switch on -> enable operation, the target
//! equal to its position actual (bumpless).
//!
//! Without fresh targets the master holds the last accepted ones; `hold_timeout_s` after the
//! last (once targets have come since `request_enable`) it requests quick stop (latched until the next `request_enable`). A
//! target vector with a NaN, an out-of-limit or an unrepresentable value is refused whole:
//! the master holds and flags the joint. SYNC goes out every cycle, whatever happens.
//!
//! Nothing here allocates or blocks: the state and the report are fixed-size arrays.

use crate::MAX_BUSES;
use crate::bus::{BusError, CanBus, CanFrame, SendStatus};
use crate::cia301::{
    COB_RPDO1, COB_TPDO1, Cob, Emcy, IDENTITY_PRODUCT, IDENTITY_VENDOR, NmtCommand, NmtState, NodeId,
    OD_DEVICE_TYPE, OD_HEARTBEAT_CONSUMER, OD_HEARTBEAT_PRODUCER, OD_IDENTITY, OdAddress,
    SDO_ABORT_NO_OBJECT, SDO_ABORT_NO_SUB, SDO_ABORT_TIMEOUT, SdoData, SdoRequest, SdoResponse, decode_emcy,
    decode_heartbeat, decode_sdo_response, encode_heartbeat, encode_nmt, encode_sdo_request, encode_sync,
};
use crate::cia402::{
    ABORT_CONNECTION_QUICK_STOP, CONTROLWORD_FAULT_RESET, Command, DEVICE_TYPE_PROFILE_MASK,
    DEVICE_TYPE_SERVO, DriveState, Goal, MODE_CSP, OD_ABORT_CONNECTION, OD_INTERPOLATION_PERIOD,
    OD_MODES_OF_OPERATION, OD_MODES_OF_OPERATION_DISPLAY, Rpdo1, decode_tpdo1, encode_rpdo1, next_command,
};
use crate::config::CanSetup;
use crate::pdo::{
    COB_ID_INVALID, COB_ID_NO_RTR, OD_COMM_CYCLE_PERIOD, OD_RPDO1_COMM, OD_RPDO1_MAPPING, OD_TPDO1_COMM,
    OD_TPDO1_MAPPING, SUB_COB_ID, SUB_EVENT_TIMER, SUB_INHIBIT_TIME, SUB_TRANSMISSION_TYPE,
    TRANSMISSION_SYNC_EVERY,
};
use crate::transmission::{JointLimit, TargetError, check_target};
use loch_model::JOINT_COUNT;

/// Frames read per bus per cycle at most (a babbling bus cannot stall the cycle).
pub const RX_BUDGET_PER_BUS: usize = 256;

/// Where a drive is in the master's start-up sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NodePhase {
    /// Waiting for the node's boot-up message, or any heartbeat of a node already up, before
    /// the first SDO; asked for with an NMT reset communication after `boot_timeout_s` (its
    /// boot-up may have gone out before the master listened), flagged after another.
    Booting,
    /// Reading and writing the start-up SDOs ([`Master`]'s docs).
    Configuring,
    /// NMT started: PDOs flow, CiA 402 state machine driven by RPDO1.
    Operational,
    /// Start-up failed (SDO timeout or abort); restarted by [`Master::request_fault_reset`].
    Failed,
}

/// Why an SDO of the start-up failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoFailure {
    /// The object.
    pub addr: OdAddress,
    /// The abort code (the drive's, or 0x0504_0000 "SDO protocol timed out").
    pub abort_code: u32,
}

/// An object that read at start-up otherwise than the master expects: the device type (its
/// CiA 402 profile), the configured identity, or a value it wrote itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Readback {
    /// The object.
    pub addr: OdAddress,
    /// What it should be.
    pub expected: u32,
    /// What it read.
    pub read: u32,
}

/// Per-joint fault and warning flags for the planner's safe stop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFlags {
    /// No heartbeat within `heartbeat_timeout_s`.
    pub heartbeat_lost: bool,
    /// The last EMCY since the last "error reset" EMCY (code 0) or fault reset.
    pub emcy: Option<Emcy>,
    /// The drive reports Fault or Fault reaction active.
    pub drive_fault: bool,
    /// The joint's bus is bus-off (or broken: I/O error, disconnected).
    pub bus_off: bool,
    /// The joint's bus reported error-passive this cycle.
    pub bus_error_passive: bool,
    /// The target of this cycle was refused (the whole vector was held).
    pub target_rejected: Option<TargetError>,
    /// A start-up SDO failed.
    pub sdo_failed: Option<SdoFailure>,
    /// An object read at start-up with another value than expected (the drive is refused).
    pub readback: Option<Readback>,
    /// Operational but no TPDO1 within `pdo_timeout_s`.
    pub pdo_stale: bool,
    /// The drive sent a boot-up message after start-up (it reset); it is being set up again.
    pub rebooted: bool,
    /// Neither a boot-up message nor a heartbeat within `boot_timeout_s`, nor within the same
    /// time after an NMT reset communication asked for one (absent, unpowered or mute); still
    /// asked, once per timeout.
    pub no_boot_up: bool,
    /// The reported position lies outside the joint's limits.
    pub position_out_of_limits: bool,
    /// The last statusword matched no CiA 402 state.
    pub statusword_invalid: bool,
}

impl JointFlags {
    /// Whether the planner must bring the robot to a safe stop because of this joint.
    #[must_use]
    pub fn needs_safe_stop(&self) -> bool {
        self.heartbeat_lost
            || self.emcy.is_some()
            || self.drive_fault
            || self.bus_off
            || self.sdo_failed.is_some()
            || self.readback.is_some()
            || self.pdo_stale
            || self.rebooted
            || self.no_boot_up
            || self.statusword_invalid
    }

    /// What is wrong, for the log: the reasons for a safe stop, most telling first ("" if none).
    #[must_use]
    pub fn describe(&self) -> String {
        let mut why: Vec<String> = Vec::new();
        if self.heartbeat_lost {
            why.push("heartbeat lost".into());
        }
        if let Some(e) = self.emcy {
            why.push(format!("EMCY {:#06x}", e.code));
        }
        if self.drive_fault {
            why.push("drive in fault".into());
        }
        if self.bus_off {
            why.push("bus off".into());
        }
        if self.pdo_stale {
            why.push("no position report (stale TPDO)".into());
        }
        if let Some(f) = self.sdo_failed {
            why.push(if f.abort_code == SDO_ABORT_TIMEOUT {
                format!("start-up SDO to {} timed out", f.addr)
            } else {
                format!("start-up SDO to {} aborted with {:#010x}", f.addr, f.abort_code)
            });
        }
        if let Some(r) = self.readback {
            why.push(format!("object {} reads {:#x}, expected {:#x}", r.addr, r.read, r.expected));
        }
        if self.rebooted {
            why.push("drive rebooted".into());
        }
        if self.no_boot_up {
            why.push("no boot-up or heartbeat".into());
        }
        if self.statusword_invalid {
            why.push("invalid statusword".into());
        }
        why.join(", ")
    }
}

/// What the master knows of one joint after a cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointReport {
    /// Position actual (rad), once a TPDO1 was received.
    pub position_rad: Option<f64>,
    /// Position actual (counts).
    pub position_counts: Option<i32>,
    /// The target sent this cycle (rad), when the drive is enabled or being enabled.
    pub target_rad: Option<f64>,
    /// CiA 402 state from the last statusword.
    pub drive_state: Option<DriveState>,
    /// NMT state from the last heartbeat.
    pub nmt: Option<NmtState>,
    /// Start-up phase.
    pub phase: NodePhase,
    /// Faults and warnings.
    pub flags: JointFlags,
}

/// What happened to this cycle's targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CommandStatus {
    /// Fresh targets accepted.
    Applied,
    /// No fresh targets: holding the last accepted ones (or the positions), for `age_s` since
    /// the last fresh targets.
    Held {
        /// Time since the last accepted targets (s); since enabling if none yet.
        age_s: f64,
    },
    /// Targets refused (NaN, out of limits, overflow) at `joint`: holding.
    Rejected {
        /// The first refused joint.
        joint: usize,
        /// Why.
        error: TargetError,
    },
}

/// Why the master asked for quick stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QuickStopReason {
    /// No accepted targets for longer than `hold_timeout_s`.
    CommandTimeout,
    /// [`Master::request_quick_stop`].
    Requested,
}

/// One bus after a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BusStatus {
    /// Bus-off (or broken) since the last error until a frame is received again.
    pub bus_off: bool,
    /// Error-passive reported this cycle.
    pub error_passive: bool,
    /// The last error this cycle.
    pub last_error: Option<BusError>,
    /// Frames sent this cycle.
    pub tx_frames: u32,
    /// Frames refused this cycle because the transmit queue was full.
    pub tx_queue_full: u32,
    /// Send errors this cycle.
    pub tx_errors: u32,
    /// Whether this cycle's SYNC was queued.
    pub sync_sent: bool,
    /// Frames received this cycle.
    pub rx_frames: u32,
    /// Received frames that failed to decode this cycle.
    pub rx_malformed: u32,
    /// Received frames of another master (SYNC, NMT, RPDO, SDO requests) or unknown COB-IDs.
    pub rx_foreign: u32,
    /// The receive budget ran out (more frames pending).
    pub rx_budget_exhausted: bool,
    /// The caller passed no endpoint for this bus.
    pub missing: bool,
}

/// The outcome of one [`Master::cycle`]. Fixed-size, `Copy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleReport {
    /// The cycle's time (s).
    pub now_s: f64,
    /// Per joint, in joint order.
    pub joints: [JointReport; JOINT_COUNT],
    /// Per bus, the first `bus_count` in config order.
    pub buses: [BusStatus; MAX_BUSES],
    /// Number of buses.
    pub bus_count: usize,
    /// The targets of this cycle.
    pub command: CommandStatus,
    /// Quick stop requested by the master, and why.
    pub quick_stop: Option<QuickStopReason>,
    /// Every drive is in Operation enabled.
    pub all_enabled: bool,
    /// Some joint needs the planner's safe stop ([`JointFlags::needs_safe_stop`]).
    pub safe_stop_required: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingSdo {
    step: Step,
    sent_s: f64,
    tries: u8,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    phase: NodePhase,
    /// Since when it is awaited in [`NodePhase::Booting`] (or asked again).
    boot_wait_since: Option<f64>,
    /// NMT reset communications sent to it while it was awaited.
    boot_asks: u8,
    /// When the last of them went out: a boot-up within `boot_timeout_s` answers it.
    reset_sent_s: Option<f64>,
    /// It was found operational or stopped: NMT enter pre-operational is due before its set-up.
    preop_due: bool,
    /// Next start-up SDO (index into its [`StartupPlan`]).
    sdo_step: u8,
    sdo: Option<PendingSdo>,
    nmt_start_due: bool,
    nmt: Option<NmtState>,
    last_heartbeat_s: Option<f64>,
    heartbeat_supervised_since: Option<f64>,
    operational_since: Option<f64>,
    last_tpdo_s: Option<f64>,
    state: Option<DriveState>,
    position_counts: Option<i32>,
    last_controlword: u16,
    fault_reset: bool,
    hold_counts: Option<i32>,
    flags: JointFlags,
}

impl Node {
    const fn new() -> Self {
        Self {
            phase: NodePhase::Booting,
            boot_wait_since: None,
            boot_asks: 0,
            reset_sent_s: None,
            preop_due: false,
            sdo_step: 0,
            sdo: None,
            nmt_start_due: false,
            nmt: None,
            last_heartbeat_s: None,
            heartbeat_supervised_since: None,
            operational_since: None,
            last_tpdo_s: None,
            state: None,
            position_counts: None,
            last_controlword: 0,
            fault_reset: false,
            hold_counts: None,
            flags: JointFlags {
                heartbeat_lost: false,
                emcy: None,
                drive_fault: false,
                bus_off: false,
                bus_error_passive: false,
                target_rejected: None,
                sdo_failed: None,
                readback: None,
                pdo_stale: false,
                rebooted: false,
                no_boot_up: false,
                position_out_of_limits: false,
                statusword_invalid: false,
            },
        }
    }

    /// Back to the start of the start-up sequence, keeping what is known of the drive.
    fn restart(&mut self) {
        *self = Self { position_counts: self.position_counts, flags: self.flags, ..Self::new() };
    }
}

/// Why [`Master::new`] refused its inputs.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MasterError {
    /// A joint limit is not finite or has lower > upper.
    #[error("joint {joint}: limits [{lower_rad}, {upper_rad}] rad are not a finite interval")]
    InvalidLimit {
        /// Joint index.
        joint: usize,
        /// Lower limit (rad).
        lower_rad: f64,
        /// Upper limit (rad).
        upper_rad: f64,
    },
    /// A limit does not fit the drive's counts through the joint's transmission.
    #[error("joint {joint}: limit {limit_rad} rad does not fit i32 counts")]
    LimitOverflow {
        /// Joint index.
        joint: usize,
        /// The limit (rad).
        limit_rad: f64,
    },
}

/// The CiA 402 master for all joints on all buses. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Master {
    setup: CanSetup,
    limits: [JointLimit; JOINT_COUNT],
    nodes: [Node; JOINT_COUNT],
    /// Each drive's start-up SDOs.
    plans: [StartupPlan; JOINT_COUNT],
    /// `node_index[bus][node id]`: joint index + 1, 0 for none.
    node_index: [[u8; 128]; MAX_BUSES],
    bus_off: [bool; MAX_BUSES],
    enable_requested: bool,
    /// Targets were accepted since the last [`Master::request_enable`].
    commanded: bool,
    rearm: bool,
    quick_stop: Option<QuickStopReason>,
    last_fresh_s: Option<f64>,
    last_now_s: f64,
    /// When the master last sent its own heartbeat.
    last_own_heartbeat_s: Option<f64>,
}

impl Master {
    /// A master for a validated config and the joints' position limits (e.g. from the URDF).
    ///
    /// # Errors
    /// [`MasterError`] for limits that are not finite intervals or do not fit the counts.
    pub fn new(setup: CanSetup, limits: [JointLimit; JOINT_COUNT]) -> Result<Self, MasterError> {
        let mut node_index = [[0u8; 128]; MAX_BUSES];
        for (i, (joint, limit)) in setup.joints.iter().zip(limits.iter()).enumerate() {
            if !limit.is_valid() {
                return Err(MasterError::InvalidLimit {
                    joint: i,
                    lower_rad: limit.lower_rad,
                    upper_rad: limit.upper_rad,
                });
            }
            for l in [limit.lower_rad, limit.upper_rad] {
                if joint.transmission.to_counts(l).is_err() {
                    return Err(MasterError::LimitOverflow { joint: i, limit_rad: l });
                }
            }
            if let Some(slot) =
                node_index.get_mut(joint.bus).and_then(|b| b.get_mut(usize::from(joint.node.get())))
            {
                *slot = u8::try_from(i + 1).unwrap_or(0);
            }
        }
        Ok(Self {
            setup,
            limits,
            nodes: [Node::new(); JOINT_COUNT],
            plans: setup.joints.map(|j| startup_plan(&setup, j.node)),
            node_index,
            bus_off: [false; MAX_BUSES],
            enable_requested: false,
            commanded: false,
            rearm: false,
            quick_stop: None,
            last_fresh_s: None,
            last_now_s: 0.0,
            last_own_heartbeat_s: None,
        })
    }

    /// The fewest cycles a drive's start-up takes, from its boot-up to its NMT start, when it
    /// answers every SDO within the cycle: one per start-up SDO, and the NMT start.
    #[must_use]
    pub fn startup_cycles(&self) -> usize {
        self.plans.iter().map(|p| usize::from(p.len)).max().unwrap_or(0) + 2
    }

    /// The validated config the master runs.
    #[must_use]
    pub const fn setup(&self) -> &CanSetup {
        &self.setup
    }

    /// Asks every drive to be enabled and clears a quick stop. The drives go through the
    /// switch-on sequence as far as Switched on; Operation enabled (torque) follows only once
    /// targets have been accepted since this call: nothing enables a drive that nothing
    /// commands. The hold timer starts again at the next cycle.
    pub fn request_enable(&mut self) {
        self.enable_requested = true;
        self.commanded = false;
        self.rearm = true;
        self.quick_stop = None;
    }

    /// Asks every drive to disable voltage (no torque).
    pub fn request_disable(&mut self) {
        self.enable_requested = false;
    }

    /// Asks every enabled drive for quick stop (latched until [`request_enable`](Self::request_enable)).
    pub fn request_quick_stop(&mut self) {
        self.quick_stop = Some(QuickStopReason::Requested);
    }

    /// Fault reset: every drive in Fault gets the fault-reset edge, drives whose start-up
    /// failed start it again, and the EMCY, reboot and rejection flags are cleared. Drives
    /// re-enable afterwards if enabling is requested.
    pub fn request_fault_reset(&mut self) {
        for n in &mut self.nodes {
            n.fault_reset = true;
            n.flags.emcy = None;
            n.flags.rebooted = false;
            n.flags.target_rejected = None;
            n.flags.statusword_invalid = false;
            if n.phase == NodePhase::Failed {
                n.flags.sdo_failed = None;
                n.flags.readback = None;
                n.restart();
            }
        }
    }

    fn joint_of(&self, bus: usize, node: NodeId) -> Option<usize> {
        let v = self.node_index.get(bus)?.get(usize::from(node.get())).copied()?;
        usize::from(v).checked_sub(1)
    }

    fn goal(&self) -> Goal {
        match (self.quick_stop, self.enable_requested) {
            (Some(_), _) => Goal::QuickStop,
            (None, true) => Goal::Enabled,
            (None, false) => Goal::Disabled,
        }
    }

    /// One control cycle at time `now_s` (s, monotonic): `targets` are this cycle's joint
    /// targets (rad, joint order), `None` when no fresh ones came. `buses` are the endpoints
    /// in config order.
    pub fn cycle<B: CanBus>(
        &mut self,
        now_s: f64,
        targets: Option<&[f64; JOINT_COUNT]>,
        buses: &mut [B],
    ) -> CycleReport {
        let now_s = if now_s.is_finite() { now_s } else { self.last_now_s };
        self.last_now_s = now_s;
        let bus_count = self.setup.bus_count.min(MAX_BUSES);
        let mut status = [BusStatus::default(); MAX_BUSES];

        // 1. Receive.
        for (b, st) in status.iter_mut().enumerate().take(bus_count) {
            match buses.get_mut(b) {
                Some(bus) => self.receive(now_s, b, bus, st),
                None => {
                    st.missing = true;
                    self.bus_off[b] = true;
                }
            }
            st.bus_off = self.bus_off.get(b).copied().unwrap_or(true);
        }

        // 2. Targets.
        if self.rearm {
            self.rearm = false;
            self.last_fresh_s = Some(now_s);
        }
        let command = self.accept_targets(now_s, targets);

        // 3. Supervision.
        // The hold timer runs once targets have come since `request_enable` (no drive is
        // enabled before): a start-up that takes long is no command timeout.
        let goal_before = self.goal();
        if goal_before == Goal::Enabled
            && self.commanded
            && let Some(t) = self.last_fresh_s
            && now_s - t > self.setup.hold_timeout_s
        {
            self.quick_stop = Some(QuickStopReason::CommandTimeout);
        }
        self.supervise(now_s, &status);

        // 4. Transmit: start-up frames and RPDO1 per node, then SYNC per bus.
        let goal = self.goal();
        let mut target_rad = [None; JOINT_COUNT];
        for (j, target) in target_rad.iter_mut().enumerate() {
            let joint = self.setup.joints[j];
            let Some(bus) = buses.get_mut(joint.bus) else { continue };
            let Some(st) = status.get_mut(joint.bus) else { continue };
            if let Some((frame, sent_target)) = self.node_frame(now_s, j, goal) {
                send(bus, st, &frame);
                *target = sent_target.map(|c| joint.transmission.to_rad(c));
            }
        }
        // The master's own heartbeat, which every drive consumes (0x1016).
        let heartbeat = self
            .last_own_heartbeat_s
            .is_none_or(|t| now_s - t >= f64::from(self.setup.master_heartbeat_ms) / 1000.0 || now_s < t);
        if heartbeat {
            self.last_own_heartbeat_s = Some(now_s);
        }
        for (b, st) in status.iter_mut().enumerate().take(bus_count) {
            if let Some(bus) = buses.get_mut(b) {
                if heartbeat {
                    send(bus, st, &encode_heartbeat(self.setup.master, NmtState::Operational));
                }
                let fd = self.setup.buses.get(b).is_some_and(|s| s.fd);
                st.sync_sent = send(bus, st, &encode_sync(None, fd));
            }
            if matches!(st.last_error, Some(BusError::BusOff | BusError::Io { .. } | BusError::Disconnected))
                && st.tx_errors > 0
                && let Some(off) = self.bus_off.get_mut(b)
            {
                *off = true;
                st.bus_off = true;
            }
        }

        // 5. Report.
        let mut joints = [JointReport {
            position_rad: None,
            position_counts: None,
            target_rad: None,
            drive_state: None,
            nmt: None,
            phase: NodePhase::Configuring,
            flags: JointFlags::default(),
        }; JOINT_COUNT];
        let mut all_enabled = true;
        let mut safe_stop_required = false;
        for (j, js) in joints.iter_mut().enumerate() {
            let n = &self.nodes[j];
            let joint = &self.setup.joints[j];
            let position_rad = n.position_counts.map(|c| joint.transmission.to_rad(c));
            let mut flags = n.flags;
            flags.bus_off = status.get(joint.bus).is_none_or(|st| st.bus_off);
            *js = JointReport {
                position_rad,
                position_counts: n.position_counts,
                target_rad: target_rad[j],
                drive_state: n.state,
                nmt: n.nmt,
                phase: n.phase,
                flags,
            };
            all_enabled &= n.state == Some(DriveState::OperationEnabled);
            safe_stop_required |= flags.needs_safe_stop();
        }
        CycleReport {
            now_s,
            joints,
            buses: status,
            bus_count,
            command,
            quick_stop: self.quick_stop,
            all_enabled,
            safe_stop_required,
        }
    }

    fn receive<B: CanBus>(&mut self, now_s: f64, b: usize, bus: &mut B, st: &mut BusStatus) {
        let mut received_any = false;
        let mut exhausted = true;
        for _ in 0..RX_BUDGET_PER_BUS {
            match bus.try_recv() {
                Ok(Some(frame)) => {
                    received_any = true;
                    st.rx_frames += 1;
                    self.handle_frame(now_s, b, &frame, st);
                }
                Ok(None) => {
                    exhausted = false;
                    break;
                }
                Err(e) => {
                    st.last_error = Some(e);
                    match e {
                        BusError::ErrorPassive => st.error_passive = true,
                        BusError::InvalidFrame => st.rx_malformed += 1,
                        BusError::BusOff
                        | BusError::Io { .. }
                        | BusError::Disconnected
                        | BusError::FdNotSupported => {
                            received_any = false;
                            if let Some(off) = self.bus_off.get_mut(b) {
                                *off = true;
                            }
                            exhausted = false;
                            break;
                        }
                    }
                }
            }
        }
        st.rx_budget_exhausted = exhausted;
        if received_any && let Some(off) = self.bus_off.get_mut(b) {
            *off = false;
        }
    }

    fn handle_frame(&mut self, now_s: f64, b: usize, frame: &CanFrame, st: &mut BusStatus) {
        let cob = Cob::of(frame.id());
        let node = match cob {
            Cob::Tpdo1(n) | Cob::Heartbeat(n) | Cob::Emcy(n) | Cob::SdoTx(n) => n,
            _ => {
                st.rx_foreign += 1;
                return;
            }
        };
        let Some(j) = self.joint_of(b, node) else {
            st.rx_foreign += 1;
            return;
        };
        let pdo = self.setup.pdo;
        let boot_timeout_s = self.setup.boot_timeout_s;
        let limit = self.limits[j];
        let transmission = self.setup.joints[j].transmission;
        let n = &mut self.nodes[j];
        match cob {
            // Before its set-up the drive's TPDO1 need not be mapped as configured: not read.
            Cob::Tpdo1(_) if n.phase != NodePhase::Operational => {}
            Cob::Tpdo1(_) => match decode_tpdo1(frame, &pdo) {
                Ok((_, t)) => {
                    n.last_tpdo_s = Some(now_s);
                    n.position_counts = Some(t.position_actual);
                    n.flags.position_out_of_limits = !limit.contains(transmission.to_rad(t.position_actual));
                    match DriveState::from_statusword(t.statusword) {
                        Ok(s) => {
                            n.state = Some(s);
                            n.flags.statusword_invalid = false;
                        }
                        Err(_) => n.flags.statusword_invalid = true,
                    }
                }
                Err(_) => st.rx_malformed += 1,
            },
            Cob::Heartbeat(_) => match decode_heartbeat(frame) {
                Ok((_, state)) => {
                    n.last_heartbeat_s = Some(now_s);
                    n.nmt = Some(state);
                    n.flags.no_boot_up = false;
                    match state {
                        NmtState::BootUp => {
                            // A boot-up after start-up began: the drive reset and lost its
                            // settings. Set it up again. (Not when it answers the master's
                            // own reset communication.)
                            let asked =
                                n.reset_sent_s.is_some_and(|t| (0.0..=boot_timeout_s).contains(&(now_s - t)));
                            let expected = asked
                                || n.phase == NodePhase::Booting
                                || (n.phase == NodePhase::Configuring && n.sdo_step == 0 && n.sdo.is_none());
                            if !expected {
                                n.flags.rebooted = true;
                            }
                            n.restart();
                            n.phase = NodePhase::Configuring;
                        }
                        // A node already up (the master restarted under it): no boot-up will
                        // come; pre-operational, it is set up as it is.
                        NmtState::PreOperational if n.phase == NodePhase::Booting => {
                            n.phase = NodePhase::Configuring;
                        }
                        // Found running or stopped: no SDO in Stopped, and many drives take
                        // their mapping only in pre-operational. There first.
                        NmtState::Operational | NmtState::Stopped if n.phase == NodePhase::Booting => {
                            n.preop_due = true;
                        }
                        NmtState::PreOperational | NmtState::Stopped if n.phase == NodePhase::Operational => {
                            n.nmt_start_due = true;
                        }
                        _ => {}
                    }
                }
                Err(_) => st.rx_malformed += 1,
            },
            Cob::Emcy(_) => match decode_emcy(frame) {
                Ok((_, e)) => n.flags.emcy = if e.is_reset() { None } else { Some(e) },
                Err(_) => st.rx_malformed += 1,
            },
            Cob::SdoTx(_) => match decode_sdo_response(frame) {
                Ok((_, response)) => sdo_reply(now_s, n, &response),
                Err(_) => st.rx_malformed += 1,
            },
            _ => {}
        }
    }

    fn accept_targets(&mut self, now_s: f64, targets: Option<&[f64; JOINT_COUNT]>) -> CommandStatus {
        for n in &mut self.nodes {
            n.flags.target_rejected = None;
        }
        let age = |last: Option<f64>| last.map_or(0.0, |t| (now_s - t).max(0.0));
        let Some(targets) = targets else {
            return CommandStatus::Held { age_s: age(self.last_fresh_s) };
        };
        let mut counts = [0i32; JOINT_COUNT];
        let mut first_error = None;
        for (j, (&q, c)) in targets.iter().zip(counts.iter_mut()).enumerate() {
            match check_target(q, &self.limits[j], &self.setup.joints[j].transmission) {
                Ok(v) => *c = v,
                Err(e) => {
                    self.nodes[j].flags.target_rejected = Some(e);
                    first_error.get_or_insert((j, e));
                }
            }
        }
        if let Some((joint, error)) = first_error {
            return CommandStatus::Rejected { joint, error };
        }
        for (n, c) in self.nodes.iter_mut().zip(counts) {
            n.hold_counts = Some(c);
        }
        self.last_fresh_s = Some(now_s);
        self.commanded = true;
        CommandStatus::Applied
    }

    fn supervise(&mut self, now_s: f64, status: &[BusStatus; MAX_BUSES]) {
        let hb_timeout = self.setup.heartbeat_timeout_s;
        let pdo_timeout = self.setup.pdo_timeout_s;
        let sdo_timeout = self.setup.sdo_timeout_s;
        let retries = self.setup.sdo_retries;
        for (j, n) in self.nodes.iter_mut().enumerate() {
            let bus = self.setup.joints[j].bus;
            let st = status.get(bus).copied().unwrap_or_default();
            n.flags.bus_off = st.bus_off;
            n.flags.bus_error_passive = st.error_passive;
            n.flags.heartbeat_lost = n.heartbeat_supervised_since.is_some_and(|since| {
                let last = n.last_heartbeat_s.map_or(since, |h| h.max(since));
                now_s - last > hb_timeout
            });
            n.flags.pdo_stale = n.phase == NodePhase::Operational
                && n.operational_since.is_some_and(|since| {
                    let last = n.last_tpdo_s.map_or(since, |t| t.max(since));
                    now_s - last > pdo_timeout
                });
            n.flags.drive_fault = n.state.is_some_and(DriveState::is_fault);
            if !n.state.is_some_and(DriveState::is_fault) {
                n.fault_reset = false;
            }
            if let Some(p) = n.sdo
                && now_s - p.sent_s > sdo_timeout
            {
                if p.tries >= retries.saturating_add(1) {
                    n.sdo = None;
                    n.phase = NodePhase::Failed;
                    n.flags.sdo_failed =
                        Some(SdoFailure { addr: sdo_addr(&p.step.request), abort_code: SDO_ABORT_TIMEOUT });
                } else {
                    // Resent by `node_frame`.
                    n.sdo = Some(PendingSdo { sent_s: f64::NEG_INFINITY, ..p });
                }
            }
            // Only an enabled drive holds a commanded target; any other (including one that
            // quick-stopped along its own ramp) starts again from where it stands.
            if n.state != Some(DriveState::OperationEnabled) {
                n.hold_counts = None;
            }
        }
    }

    /// The one frame this node needs this cycle, and the target counts it carries (RPDO1).
    fn node_frame(&mut self, now_s: f64, j: usize, goal: Goal) -> Option<(CanFrame, Option<i32>)> {
        let commanded = self.commanded;
        let joint = self.setup.joints[j];
        let node = joint.node;
        let pdo = self.setup.pdo;
        let fd = self.setup.buses.get(joint.bus).is_some_and(|b| b.fd);
        let n = &mut self.nodes[j];
        match n.phase {
            NodePhase::Failed => None,
            NodePhase::Booting => {
                if std::mem::take(&mut n.preop_due) {
                    return Some((encode_nmt(NmtCommand::EnterPreOperational, Some(node)), None));
                }
                // No SDO before the node said it is there; ask again once per timeout.
                let since = *n.boot_wait_since.get_or_insert(now_s);
                if now_s < since {
                    n.boot_wait_since = Some(now_s);
                    return None;
                }
                if now_s - since < self.setup.boot_timeout_s {
                    return None;
                }
                // Its boot-up may have gone out before the master listened (a drive that
                // produces no heartbeat yet is then silent): ask once; silent after that too,
                // it is flagged, and asked again.
                n.boot_wait_since = Some(now_s);
                n.flags.no_boot_up = n.boot_asks > 0;
                n.boot_asks = n.boot_asks.saturating_add(1);
                n.reset_sent_s = Some(now_s);
                Some((encode_nmt(NmtCommand::ResetCommunication, Some(node)), None))
            }
            NodePhase::Configuring => {
                if let Some(p) = n.sdo {
                    if p.sent_s == f64::NEG_INFINITY {
                        n.sdo = Some(PendingSdo { sent_s: now_s, tries: p.tries.saturating_add(1), ..p });
                        return Some((encode_sdo_request(node, &p.step.request), None));
                    }
                    return None;
                }
                let Some(step) = self.plans[j].get(n.sdo_step) else {
                    n.phase = NodePhase::Operational;
                    n.operational_since = Some(now_s);
                    n.nmt_start_due = false;
                    return Some((encode_nmt(NmtCommand::Start, Some(node)), None));
                };
                n.sdo = Some(PendingSdo { step, sent_s: now_s, tries: 1 });
                Some((encode_sdo_request(node, &step.request), None))
            }
            NodePhase::Operational => {
                if n.nmt_start_due {
                    n.nmt_start_due = false;
                    n.operational_since = Some(now_s);
                    return Some((encode_nmt(NmtCommand::Start, Some(node)), None));
                }
                let (state, actual) = (n.state?, n.position_counts?);
                let command = match (next_command(state, goal), state) {
                    // No torque before the first targets: wait in Switched on (or hold a
                    // quick stop) until something commands the drive.
                    (Command::EnableOperation, DriveState::SwitchedOn) if !commanded => Command::SwitchOn,
                    (Command::EnableOperation, DriveState::QuickStopActive) if !commanded => {
                        Command::QuickStop
                    }
                    (c, _) => c,
                };
                let controlword = if state == DriveState::Fault && n.fault_reset {
                    // A rising edge of bit 7: low, then high, until the drive leaves Fault.
                    if n.last_controlword & CONTROLWORD_FAULT_RESET == 0 {
                        Command::FaultReset.controlword()
                    } else {
                        Command::DisableVoltage.controlword()
                    }
                } else {
                    if command == Command::EnableOperation && n.hold_counts.is_none() {
                        n.hold_counts = Some(actual);
                    }
                    command.controlword()
                };
                n.last_controlword = controlword;
                let enabling = matches!(
                    Command::from_controlword(controlword),
                    Command::EnableOperation | Command::QuickStop
                ) && matches!(
                    state,
                    DriveState::SwitchedOn | DriveState::OperationEnabled | DriveState::QuickStopActive
                );
                let target = if enabling { n.hold_counts.unwrap_or(actual) } else { actual };
                let frame = encode_rpdo1(node, &pdo, &Rpdo1 { controlword, target_position: target }, fd);
                Some((frame, enabling.then_some(target)))
            }
        }
    }
}

/// What an uploaded value must be: `value` in the bits of `mask`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Expect {
    value: u32,
    mask: u32,
}

/// One start-up SDO: the request, what an upload must read, and whether a drive may lack the
/// object (an abort "object / sub-index does not exist" then skips it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Step {
    request: SdoRequest,
    /// For an upload: what it must read.
    expect: Option<Expect>,
    optional: bool,
}

/// Most start-up SDOs of one drive (the longest plan has 56; a test keeps it below).
const MAX_STEPS: usize = 80;

/// The start-up SDOs of one drive, in order, fixed-size ([`startup_plan`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct StartupPlan {
    steps: [Option<Step>; MAX_STEPS],
    len: u8,
}

impl StartupPlan {
    fn push(&mut self, step: Step) {
        if let Some(slot) = self.steps.get_mut(usize::from(self.len)) {
            *slot = Some(step);
            self.len += 1;
        }
    }

    fn get(&self, i: u8) -> Option<Step> {
        self.steps.get(usize::from(i)).copied().flatten()
    }
}

/// The start-up SDOs of the drive at `node`, by the book (CiA 301 and 402), in order:
/// 1. the device type 0x1000 (a CiA 402 drive) and, when configured, the identity 0x1018:1, :2,
///    read and compared before anything is written;
/// 2. RPDO2..4 and TPDO2..4 destroyed where the drive has them; the PDOs of the configured
///    layout (whatever the drive's factory mapping): RPDO1 destroyed
///    (0x1400:1 bit 31), transmission type 1 (acts at the next SYNC), its mapping 0x1600
///    cleared, written and counted, created again; TPDO1 the same (0x1800:1 with bit 30, no
///    RTR; type 1: after every SYNC; no inhibit time, no event timer where the drive has them;
///    0x1A00); then every one of those objects read back;
/// 3. the interpolation period 0x60C2 (the control cycle) written and read back; the
///    communication cycle period 0x1006 (the SYNC period a drive may supervise) written and
///    read back, skipped by a drive without it;
/// 4. 0x6060 = 8 (CSP); 0x1017 = the heartbeat producer time; 0x1016:1 = the master's heartbeat
///    to consume; 0x6007 = 3 (quick stop when the master is lost); 0x1016:1 and 0x6007 read
///    back; last 0x6061, which must show CSP.
fn startup_plan(setup: &CanSetup, node: NodeId) -> StartupPlan {
    let mut plan = StartupPlan { steps: [None; MAX_STEPS], len: 0 };
    let upload = |addr: OdAddress, value: u32, mask: u32| Step {
        request: SdoRequest::Upload { addr },
        expect: Some(Expect { value, mask }),
        optional: false,
    };
    let download = |addr: OdAddress, data: SdoData| Step {
        request: SdoRequest::Download { addr, data },
        expect: None,
        optional: false,
    };
    let at = OdAddress::new;
    let byte = u32::from(u8::MAX);
    let word = u32::from(u16::MAX);
    plan.push(upload(at(OD_DEVICE_TYPE, 0), DEVICE_TYPE_SERVO, DEVICE_TYPE_PROFILE_MASK));
    if let Some(v) = setup.vendor_id {
        plan.push(upload(at(OD_IDENTITY, IDENTITY_VENDOR), v, u32::MAX));
    }
    if let Some(v) = setup.product_code {
        plan.push(upload(at(OD_IDENTITY, IDENTITY_PRODUCT), v, u32::MAX));
    }
    // The PDOs: (communication object, mapping object, COB-ID, mapping, TPDO).
    let rpdo_cob = node.cob(COB_RPDO1).raw();
    let tpdo_cob = node.cob(COB_TPDO1).raw();
    let pdos = [
        (OD_RPDO1_COMM, OD_RPDO1_MAPPING, rpdo_cob, setup.pdo.rpdo1_mapping(), false),
        (OD_TPDO1_COMM, OD_TPDO1_MAPPING, tpdo_cob, setup.pdo.tpdo1_mapping(), true),
    ];
    let optional = |step: Step| Step { optional: true, ..step };
    // The other PDOs a drive may ship valid (RPDO2..4, TPDO2..4 on their predefined COB-IDs)
    // would add traffic the bus-load check does not count: destroyed, where the drive has them.
    for k in 1..=3u16 {
        let rpdo = u32::from(COB_RPDO1) + 0x100 * u32::from(k) + u32::from(node.get());
        let tpdo = u32::from(COB_TPDO1) + 0x100 * u32::from(k) + u32::from(node.get());
        for (comm, cob) in [(OD_RPDO1_COMM + k, rpdo), (OD_TPDO1_COMM + k, tpdo)] {
            plan.push(optional(download(at(comm, SUB_COB_ID), SdoData::u32(COB_ID_INVALID | cob))));
            plan.push(optional(upload(at(comm, SUB_COB_ID), COB_ID_INVALID, COB_ID_INVALID)));
        }
    }
    for &(comm, mapping, cob, map, tpdo) in &pdos {
        // A TPDO is not asked for by RTR here: bit 30 set, for drives that do not support it.
        let cob = if tpdo { cob | COB_ID_NO_RTR } else { cob };
        plan.push(download(at(comm, SUB_COB_ID), SdoData::u32(COB_ID_INVALID | cob)));
        plan.push(download(at(comm, SUB_TRANSMISSION_TYPE), SdoData::u8(TRANSMISSION_SYNC_EVERY)));
        if tpdo {
            // Optional entries of 0x1800 (CiA 301): a drive without them has neither.
            plan.push(optional(download(at(comm, SUB_INHIBIT_TIME), SdoData::u16(0))));
            plan.push(optional(download(at(comm, SUB_EVENT_TIMER), SdoData::u16(0))));
        }
        plan.push(download(at(mapping, 0), SdoData::u8(0)));
        for sub in 1..=map.count() {
            plan.push(download(at(mapping, sub), SdoData::u32(map.entry(sub).unwrap_or(0))));
        }
        plan.push(download(at(mapping, 0), SdoData::u8(map.count())));
        plan.push(download(at(comm, SUB_COB_ID), SdoData::u32(cob)));
    }
    for &(comm, mapping, cob, map, tpdo) in &pdos {
        plan.push(upload(at(comm, SUB_COB_ID), cob, !COB_ID_NO_RTR));
        plan.push(upload(at(comm, SUB_TRANSMISSION_TYPE), u32::from(TRANSMISSION_SYNC_EVERY), byte));
        if tpdo {
            plan.push(optional(upload(at(comm, SUB_INHIBIT_TIME), 0, word)));
            plan.push(optional(upload(at(comm, SUB_EVENT_TIMER), 0, word)));
        }
        plan.push(upload(at(mapping, 0), u32::from(map.count()), byte));
        for sub in 1..=map.count() {
            plan.push(upload(at(mapping, sub), map.entry(sub).unwrap_or(0), u32::MAX));
        }
    }
    let (value, index) = setup.interpolation_period();
    let index_byte = u32::from(index.to_le_bytes()[0]);
    plan.push(download(at(OD_INTERPOLATION_PERIOD, 1), SdoData::u8(value)));
    plan.push(download(at(OD_INTERPOLATION_PERIOD, 2), SdoData::i8(index)));
    plan.push(upload(at(OD_INTERPOLATION_PERIOD, 1), u32::from(value), byte));
    plan.push(upload(at(OD_INTERPOLATION_PERIOD, 2), index_byte, byte));
    let cycle_us = setup.cycle_period_us();
    plan.push(optional(download(at(OD_COMM_CYCLE_PERIOD, 0), SdoData::u32(cycle_us))));
    plan.push(optional(upload(at(OD_COMM_CYCLE_PERIOD, 0), cycle_us, u32::MAX)));
    let consumer = (u32::from(setup.master.get()) << 16) | u32::from(setup.master_timeout_ms);
    let quick_stop = ABORT_CONNECTION_QUICK_STOP.cast_unsigned();
    plan.push(download(at(OD_MODES_OF_OPERATION, 0), SdoData::i8(MODE_CSP)));
    plan.push(download(at(OD_HEARTBEAT_PRODUCER, 0), SdoData::u16(setup.heartbeat_producer_ms)));
    plan.push(download(at(OD_HEARTBEAT_CONSUMER, 1), SdoData::u32(consumer)));
    plan.push(download(at(OD_ABORT_CONNECTION, 0), SdoData::u16(quick_stop)));
    plan.push(upload(at(OD_HEARTBEAT_CONSUMER, 1), consumer, u32::MAX));
    plan.push(upload(at(OD_ABORT_CONNECTION, 0), u32::from(quick_stop), word));
    plan.push(upload(at(OD_MODES_OF_OPERATION_DISPLAY, 0), u32::from(MODE_CSP.to_le_bytes()[0]), byte));
    plan
}

fn sdo_addr(request: &SdoRequest) -> OdAddress {
    match *request {
        SdoRequest::Download { addr, .. } | SdoRequest::Upload { addr } | SdoRequest::Abort { addr, .. } => {
            addr
        }
    }
}

fn sdo_reply(now_s: f64, n: &mut Node, response: &SdoResponse) {
    let Some(p) = n.sdo else { return };
    let expected = sdo_addr(&p.step.request);
    match *response {
        SdoResponse::DownloadAck { addr } if addr == expected => {
            n.sdo = None;
            n.sdo_step += 1;
            if addr.index == OD_HEARTBEAT_PRODUCER {
                n.heartbeat_supervised_since = Some(now_s);
            }
        }
        SdoResponse::Upload { addr, data } if addr == expected => {
            n.sdo = None;
            let read = data.as_u32();
            match p.step.expect {
                Some(e) if read & e.mask != e.value & e.mask => {
                    n.phase = NodePhase::Failed;
                    n.flags.readback = Some(Readback { addr, expected: e.value, read });
                }
                _ => n.sdo_step += 1,
            }
        }
        SdoResponse::Abort { addr, code }
            if addr == expected
                && p.step.optional
                && matches!(code, SDO_ABORT_NO_OBJECT | SDO_ABORT_NO_SUB) =>
        {
            // A drive without the object: it does without what it is for.
            n.sdo = None;
            n.sdo_step += 1;
        }
        SdoResponse::Abort { addr, code } if addr == expected => {
            n.sdo = None;
            n.phase = NodePhase::Failed;
            n.flags.sdo_failed = Some(SdoFailure { addr, abort_code: code });
        }
        _ => {}
    }
}

/// Sends one frame and counts the outcome; whether it was queued.
fn send<B: CanBus>(bus: &mut B, st: &mut BusStatus, frame: &CanFrame) -> bool {
    match bus.try_send(frame) {
        Ok(SendStatus::Sent) => {
            st.tx_frames += 1;
            true
        }
        Ok(SendStatus::QueueFull) => {
            st.tx_queue_full += 1;
            false
        }
        Err(e) => {
            st.tx_errors += 1;
            st.last_error = Some(e);
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_longest_start_up_plan_fits_and_ends_with_the_mode_check() {
        let config =
            crate::CanConfig { vendor_id: Some(1), product_code: Some(2), ..crate::CanConfig::default() };
        let setup = config.validate().expect("config");
        let plan = startup_plan(&setup, setup.joints[0].node);
        assert!(usize::from(plan.len) < MAX_STEPS, "{} steps", plan.len);
        let last = plan.get(plan.len - 1).expect("a last step");
        assert_eq!(
            last.request,
            SdoRequest::Upload { addr: OdAddress::new(OD_MODES_OF_OPERATION_DISPLAY, 0) }
        );
        assert!(plan.get(plan.len).is_none());
    }
}
