//! The actuation core of the `loch-can` daemon: joint commands in through the adaptive buffer,
//! one master cycle per (adapted) period onto the buses, the drives' state out. A plain struct
//! stepped with injected time; the binary moves the messages and keeps the clock.

use loch_buffer::{AdaptiveBuffer, AdaptiveConfig, ConfigError as BufferConfigError};
use loch_canopen::cia402::DriveState;
use loch_canopen::config::CanSetup;
use loch_canopen::drive::{DriveBank, DriveParams};
use loch_canopen::master::{CycleReport, Master, MasterError};
use loch_canopen::transmission::JointLimit;
use loch_canopen::{CanBus, Loopback};
use loch_model::JOINT_COUNT;
use loch_msg::{DriveStateCode, JointCommand, JointState, MsgError};

use loch_canopen::config::BUFFER_CAPACITY;

/// A joint command waiting in the buffer: the targets and the planner's timestamp.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Timed {
    q: [f64; JOINT_COUNT],
    t_ns: u64,
}

/// Fault codes reported per joint in `JointState::fault_code` (CiA 301 emergency codes where
/// one fits): heartbeat lost.
pub const FAULT_HEARTBEAT: u16 = 0x8130;
/// The bus of the joint is off.
pub const FAULT_BUS_OFF: u16 = 0x8140;
/// The drive is in its CiA 402 fault state.
pub const FAULT_DRIVE: u16 = 0x1000;
/// Another reason for a safe stop (stale PDO, failed start-up SDO, reboot, statusword).
pub const FAULT_OTHER: u16 = 0xFF00;

/// Why the core could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The master refused the set-up.
    #[error(transparent)]
    Master(#[from] MasterError),
    /// The buffer's configuration is out of range.
    #[error("adaptive buffer: {0}")]
    Buffer(#[from] BufferConfigError),
    /// A start position that no transmission can encode.
    #[error("joint {joint}: start position {q_rad} rad does not convert to counts")]
    StartPosition {
        /// The joint.
        joint: usize,
        /// The position (rad).
        q_rad: f64,
    },
}

/// The actuation core over buses of type `B`, with optional emulated drives answering on
/// loopback buses (the simulated robot).
pub struct ActuationCore<B: CanBus> {
    master: Master,
    buses: Vec<B>,
    drives: Vec<(DriveBank, Loopback)>,
    buffer: AdaptiveBuffer<Timed, BUFFER_CAPACITY>,
    max_age_ns: Option<u64>,
    primed: bool,
    seq: u64,
    rejected: u64,
    last: Option<CycleReport>,
    last_q: [f64; JOINT_COUNT],
}

impl<B: CanBus> ActuationCore<B> {
    /// A core whose buses are loopbacks answered by 14 emulated CiA 402 drives that track their
    /// targets with the time constant `drive_lag_s`, starting at `start_q` (rad). The master's
    /// end of bus `b` is `wrap(b, end)` (e.g. a [`loch_canopen::candump::TapBus`]; `|_, end| end`
    /// for none).
    pub fn loopback(
        setup: CanSetup,
        limits: [JointLimit; JOINT_COUNT],
        start_q: [f64; JOINT_COUNT],
        drive_lag_s: f64,
        buffer: AdaptiveConfig,
        mut wrap: impl FnMut(usize, Loopback) -> B,
    ) -> Result<Self, DaemonError> {
        let mut buses = Vec::new();
        let mut drives = Vec::new();
        for (j, q) in start_q.iter().enumerate() {
            if setup.joints[j].transmission.to_counts(*q).is_err() {
                return Err(DaemonError::StartPosition { joint: j, q_rad: *q });
            }
        }
        for b in 0..setup.bus_count {
            let (m, d) = if setup.buses[b].fd { Loopback::pair(512) } else { Loopback::pair_classic(512) };
            buses.push(wrap(b, m));
            let params = DriveParams { lag_tau_s: drive_lag_s, ..DriveParams::default() };
            let bank = DriveBank::for_bus(&setup, b, params, |j| {
                setup.joints[j].transmission.to_counts(start_q[j]).unwrap_or(0)
            });
            drives.push((bank, d));
        }
        let mut core = Self::new(setup, limits, buses, buffer)?;
        core.drives = drives;
        core.last_q = start_q;
        Ok(core)
    }
}

impl<B: CanBus> ActuationCore<B> {
    /// A core on real buses (in config order).
    pub fn new(
        setup: CanSetup,
        limits: [JointLimit; JOINT_COUNT],
        buses: Vec<B>,
        buffer: AdaptiveConfig,
    ) -> Result<Self, DaemonError> {
        let mut master = Master::new(setup, limits)?;
        master.request_enable();
        Ok(Self {
            master,
            buses,
            drives: Vec::new(),
            buffer: AdaptiveBuffer::new(buffer)?,
            max_age_ns: None,
            primed: false,
            seq: 0,
            rejected: 0,
            last: None,
            last_q: [0.0; JOINT_COUNT],
        })
    }

    /// Drop commands older than `max_age_s` at their period instead of sending them (by
    /// their timestamps against the `now_s` of [`cycle`](Self::cycle), one clock); `None`
    /// (the default) sends every command. See [`loch_canopen::CanConfig::max_command_age_s`].
    pub fn set_max_command_age_s(&mut self, max_age_s: Option<f64>) {
        self.max_age_ns = max_age_s.filter(|a| a.is_finite() && *a > 0.0).map(loch_msg::nanos);
    }

    /// Commands dropped unsent because they were too old, so far.
    #[must_use]
    pub fn discarded(&self) -> u64 {
        self.buffer.discarded()
    }

    /// A joint command from the planner: validated, then into the buffer. An invalid one is
    /// refused (and counted); a full buffer hands it back (an overrun, counted by the buffer).
    pub fn push(&mut self, cmd: &JointCommand) -> Result<(), MsgError> {
        if let Err(e) = cmd.validate() {
            self.rejected += 1;
            return Err(e);
        }
        let _ = self.buffer.push(Timed { q: cmd.q_rad, t_ns: cmd.t_ns });
        Ok(())
    }

    /// Commands refused at the boundary so far.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The master.
    #[must_use]
    pub const fn master(&self) -> &Master {
        &self.master
    }

    /// The master (for requests: enable, quick stop, fault reset).
    pub fn master_mut(&mut self) -> &mut Master {
        &mut self.master
    }

    /// The last cycle's report.
    #[must_use]
    pub fn last_report(&self) -> Option<&CycleReport> {
        self.last.as_ref()
    }

    /// One actuation period at `now_s`: take one command from the buffer (none while it
    /// fills at start, or when it ran dry: the master then holds its last target and, past
    /// its timeout, quick-stops; it never stops sending SYNC), run the master cycle, let
    /// the emulated drives answer. Returns the joint state to publish and the period until
    /// the next cycle (s).
    pub fn cycle(&mut self, now_s: f64) -> (JointState, f64) {
        if let Some(max_age) = self.max_age_ns
            && self.primed
        {
            let now_ns = loch_msg::nanos(now_s);
            self.buffer.discard_while(|c| now_ns.saturating_sub(c.t_ns) > max_age);
        }
        let fill = self.buffer.len();
        if !self.primed && fill as f64 >= self.buffer.adapter().config().target_fill() {
            self.primed = true;
        }
        let (target, period_s) = if self.primed {
            let take = self.buffer.take();
            (take.item.map(|c| c.q), take.period_s)
        } else {
            (None, self.buffer.actuation_period_s())
        };
        let report = self.master.cycle(now_s, target.as_ref(), &mut self.buses);
        for (bank, end) in &mut self.drives {
            bank.step(now_s, end);
        }
        self.seq += 1;
        let status = self.buffer.status();
        let mut js = JointState {
            seq: self.seq,
            t_ns: loch_msg::nanos(now_s),
            actuation_period_s: period_s,
            buffer_underruns: status.counters.underruns,
            buffer_fill: u32::try_from(fill).unwrap_or(u32::MAX),
            ..JointState::default()
        };
        for (k, j) in report.joints.iter().enumerate() {
            if let Some(q) = j.position_rad {
                self.last_q[k] = q;
            }
            js.q_rad[k] = self.last_q[k];
            js.state[k] = j.drive_state.map_or(DriveStateCode::Unknown, state_code) as u8;
            let f = &j.flags;
            js.fault_code[k] = if f.heartbeat_lost {
                FAULT_HEARTBEAT
            } else if f.bus_off {
                FAULT_BUS_OFF
            } else if let Some(e) = f.emcy {
                if e.code == 0 { FAULT_OTHER } else { e.code }
            } else if f.drive_fault {
                FAULT_DRIVE
            } else if f.needs_safe_stop() {
                FAULT_OTHER
            } else {
                0
            };
        }
        self.last = Some(report);
        (js, period_s)
    }
}

fn state_code(s: DriveState) -> DriveStateCode {
    match s {
        DriveState::NotReadyToSwitchOn => DriveStateCode::NotReadyToSwitchOn,
        DriveState::SwitchOnDisabled => DriveStateCode::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn => DriveStateCode::ReadyToSwitchOn,
        DriveState::SwitchedOn => DriveStateCode::SwitchedOn,
        DriveState::OperationEnabled => DriveStateCode::OperationEnabled,
        DriveState::QuickStopActive => DriveStateCode::QuickStopActive,
        DriveState::FaultReactionActive => DriveStateCode::FaultReactionActive,
        DriveState::Fault => DriveStateCode::Fault,
    }
}
