//! The messages: `#[repr(C)]`, `Copy`, fixed-size, no heap, laid out without implicit padding
//! (explicit `reserved` bytes, always zero).
//!
//! Each carries `seq` (its publisher's sequence number) and `t_ns` (nanoseconds on the
//! publisher's monotonic clock, set by the caller: no type here reads a clock).

use iceoryx2::prelude::ZeroCopySend;

use crate::codes::{
    Daemon, DriveStateCode, LogLevel, MAX_PHASE, PlannerState, SensorSource, Side, SimCommandKind, WalkKind,
    bus_flags, can_flags, command_flags, sensor_flags, status_known,
};
use crate::error::{MsgError, Problem};
use crate::text;
use crate::validate::{
    Checker, MAX_ANGLE_RAD, MAX_FORCE_N, MAX_JOINT_RAD, MAX_MARGIN_M, MAX_PERIOD_S, MAX_POSITION_M,
    MAX_RATE_RAD_S, MAX_TORQUE_NM, index,
};
use loch_model::JOINT_COUNT;

/// Capacity of `PlannerStatus::last_fault` in bytes: a refusal names the phase, the margin,
/// the limit and the parameters to try instead.
pub const FAULT_TEXT_LEN: usize = 384;
/// Capacity of `SimState::fall` in bytes.
pub const FALL_TEXT_LEN: usize = 64;
/// Largest data length of a CAN FD frame.
pub const CAN_MAX_DATA: usize = 64;
/// Largest data length of a classic CAN frame.
pub const CAN_MAX_CLASSIC_DATA: usize = 8;
/// Largest 11-bit CAN identifier.
pub const CAN_MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest 29-bit CAN identifier.
pub const CAN_MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// How a service of one message type is set up in iceoryx2. Every process opens the service
/// with its type's [`Message::QOS`], so they always agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a publisher keeps for subscribers that connect later (0: none; the newest
    /// `history` samples are delivered on the publisher's next send).
    pub history: usize,
    /// Capacity of each subscriber's queue. When it is full the publisher overwrites the
    /// oldest unread sample (iceoryx2 "safe overflow"); it never blocks.
    pub buffer: usize,
    /// Most publishers the service admits.
    pub max_publishers: usize,
    /// Most subscribers the service admits.
    pub max_subscribers: usize,
    /// Most nodes (processes, roughly) that may open the service.
    pub max_nodes: usize,
}

/// What every LOCH message has: a wire name, service settings, `seq`, `t_ns`, `validate`.
pub trait Message: Copy + core::fmt::Debug + ZeroCopySend + Send + 'static {
    /// The type's name in logs, e.g. `"SensorFrame"`.
    const NAME: &'static str;
    /// The iceoryx2 type name (also set by `#[type_name]`): a process with another layout
    /// cannot open the service.
    const TYPE_NAME: &'static str;
    /// The service settings for this message type.
    const QOS: Qos;
    /// The publisher's sequence number.
    fn seq(&self) -> u64;
    /// The publisher's monotonic timestamp (ns).
    fn t_ns(&self) -> u64;
    /// Checks what arrives from another process: see each type's `validate`.
    ///
    /// # Errors
    /// A [`MsgError`] naming the first bad field and its value.
    fn validate(&self) -> Result<(), MsgError>;
}

macro_rules! impl_message {
    ($ty:ident, $type_name:literal, $qos:expr) => {
        impl Message for $ty {
            const NAME: &'static str = stringify!($ty);
            const TYPE_NAME: &'static str = $type_name;
            const QOS: Qos = $qos;
            fn seq(&self) -> u64 {
                self.seq
            }
            fn t_ns(&self) -> u64 {
                self.t_ns
            }
            fn validate(&self) -> Result<(), MsgError> {
                $ty::validate(self)
            }
        }
    };
}

// ---------------------------------------------------------------------------------------------
// SensorFrame
// ---------------------------------------------------------------------------------------------

/// One reading of all walking sensors, published by loch-sensor on `loch/sensor` (~1 kHz).
///
/// - `ft_left_lf`, `ft_right_rf`: the wrench of the floor on the foot, in the foot frame ({LF},
///   {RF}) at the sensor: `[fx, fy, fz]` (N), then `[tx, ty, tz]` (N m).
/// - `sole_left_n`, `sole_right_n`: the four sole pressure sensors of each foot (N), in the order
///   front-left, front-right, rear-left, rear-right.
/// - `gyro_rpy_w_rad`: roll, pitch, yaw of the pelvis {PV} in the world {W} (rad);
///   `gyro_rate_rad_s`: their rates (rad/s).
/// - `source`: a [`SensorSource`] code; `flags`: [`sensor_flags`] (which sensors were read).
///
/// 232 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::SensorFrame.v1")]
pub struct SensorFrame {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp of the reading (ns).
    pub t_ns: u64,
    /// Left ankle wrench in {LF}: fx, fy, fz (N), tx, ty, tz (N m).
    pub ft_left_lf: [f64; 6],
    /// Right ankle wrench in {RF}: fx, fy, fz (N), tx, ty, tz (N m).
    pub ft_right_rf: [f64; 6],
    /// Left sole: front-left, front-right, rear-left, rear-right (N).
    pub sole_left_n: [f64; 4],
    /// Right sole: front-left, front-right, rear-left, rear-right (N).
    pub sole_right_n: [f64; 4],
    /// Pelvis roll, pitch, yaw in {W} (rad).
    pub gyro_rpy_w_rad: [f64; 3],
    /// Pelvis roll, pitch, yaw rates (rad/s).
    pub gyro_rate_rad_s: [f64; 3],
    /// Where the frame comes from: a [`SensorSource`] code.
    pub source: u8,
    /// Always zero.
    pub reserved: [u8; 3],
    /// Which sensors were read: [`sensor_flags`].
    pub flags: u32,
}

impl_message!(
    SensorFrame,
    "loch::SensorFrame.v1",
    // Deep queues (here half a second at 1 kHz, elsewhere about as long at the control rate):
    // a reader woken late, such as the recorder on a loaded machine, loses nothing.
    Qos { history: 1, buffer: 512, max_publishers: 2, max_subscribers: 8, max_nodes: 16 }
);

impl Default for SensorFrame {
    /// All zero: not valid until `source` is set.
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            ft_left_lf: [0.0; 6],
            ft_right_rf: [0.0; 6],
            sole_left_n: [0.0; 4],
            sole_right_n: [0.0; 4],
            gyro_rpy_w_rad: [0.0; 3],
            gyro_rate_rad_s: [0.0; 3],
            source: 0,
            reserved: [0; 3],
            flags: 0,
        }
    }
}

impl SensorFrame {
    const CHECK: Checker = Checker { message: "SensorFrame" };

    /// The source, if its code is valid.
    ///
    /// # Errors
    /// [`crate::InvalidCode`] for an unknown byte.
    pub fn source(&self) -> Result<SensorSource, crate::InvalidCode> {
        SensorSource::try_from(self.source)
    }

    /// Whether every sensor bit in `mask` ([`sensor_flags`]) is set.
    #[must_use]
    pub const fn has(&self, mask: u32) -> bool {
        self.flags & mask == mask
    }

    /// Checks: every number finite and within the wire limits (forces within
    /// [`MAX_FORCE_N`], torques within [`MAX_TORQUE_NM`], angles within ±π, rates within
    /// [`MAX_RATE_RAD_S`]), `source` a valid code, no unknown flag bits, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        for (field, ft) in [("ft_left_lf", &self.ft_left_lf), ("ft_right_rf", &self.ft_right_rf)] {
            let (force, torque) = ft.split_at(3);
            c.all_within(field, force, MAX_FORCE_N)?;
            for (i, &v) in torque.iter().enumerate() {
                c.range(field, Some(index(3 + i)), v, -MAX_TORQUE_NM, MAX_TORQUE_NM)?;
            }
        }
        c.all_within("sole_left_n", &self.sole_left_n, MAX_FORCE_N)?;
        c.all_within("sole_right_n", &self.sole_right_n, MAX_FORCE_N)?;
        c.all_within("gyro_rpy_w_rad", &self.gyro_rpy_w_rad, MAX_ANGLE_RAD)?;
        c.all_within("gyro_rate_rad_s", &self.gyro_rate_rad_s, MAX_RATE_RAD_S)?;
        c.code::<SensorSource>("source", None, self.source)?;
        c.zeros("reserved", &self.reserved, 0)?;
        c.flags("flags", self.flags, sensor_flags::KNOWN)
    }
}

// ---------------------------------------------------------------------------------------------
// JointCommand
// ---------------------------------------------------------------------------------------------

/// The joint targets of one control tick, published by loch-planner on `loch/command`.
///
/// - `q_rad`: target angle of each joint (rad), in the joint order of DESIGN.md (0 l_hip_yaw ..
///   13 waist_pitch), already through the joint position and velocity limits.
/// - `sensor_seq`, `joint_seq`: the `seq` of the [`SensorFrame`] and of the [`JointState`]
///   the tick used; `walks_served`: how many [`WalkRequest`]s the planning core had served
///   before the tick, `walk_t_ns` the last one's `t_ns` (0: none); `core_t0_ns`: when the core
///   was made (its standing plan starts there).
///   With the tick time `t_ns` that is everything the tick read: a replay runs the same core
///   on the same inputs and compares the command bit for bit.
/// - `flags`: [`command_flags`].
///
/// 176 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::JointCommand.v2")]
pub struct JointCommand {
    /// The publisher's sequence number (one per control tick).
    pub seq: u64,
    /// The publisher's monotonic timestamp of the tick (ns).
    pub t_ns: u64,
    /// Joint targets (rad).
    pub q_rad: [f64; JOINT_COUNT],
    /// The `seq` of the sensor frame the tick used.
    pub sensor_seq: u64,
    /// The `seq` of the joint state the tick used.
    pub joint_seq: u64,
    /// Walk requests the planning core had served before the tick (each request on
    /// `loch/walk` that passed the boundary, accepted or refused).
    pub walks_served: u64,
    /// The `t_ns` of the last walk request served (0: none yet).
    pub walk_t_ns: u64,
    /// When the planning core was made, on the planner's clock (ns).
    pub core_t0_ns: u64,
    /// [`command_flags`].
    pub flags: u32,
    /// Always zero.
    pub reserved: [u8; 4],
}

impl_message!(
    JointCommand,
    "loch::JointCommand.v2",
    // No history: a restarted actuation must not act on a command from before. One publisher:
    // a second planner cannot command the drives.
    Qos { history: 0, buffer: 128, max_publishers: 1, max_subscribers: 4, max_nodes: 8 }
);

impl Default for JointCommand {
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            q_rad: [0.0; JOINT_COUNT],
            sensor_seq: 0,
            joint_seq: 0,
            walks_served: 0,
            walk_t_ns: 0,
            core_t0_ns: 0,
            flags: 0,
            reserved: [0; 4],
        }
    }
}

impl JointCommand {
    const CHECK: Checker = Checker { message: "JointCommand" };

    /// Checks: every `q_rad` finite and within ±2π, no unknown flag bits, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        c.all_within("q_rad", &self.q_rad, MAX_JOINT_RAD)?;
        c.flags("flags", self.flags, command_flags::KNOWN)?;
        c.zeros("reserved", &self.reserved, 0)
    }
}

// ---------------------------------------------------------------------------------------------
// JointState
// ---------------------------------------------------------------------------------------------

/// What the actuation reads back each period, published by loch-can on `loch/joint_state`.
///
/// - `q_rad`: actual angle of each joint (rad) (0 for a drive in `Unknown` state).
/// - `fault_code`: the last EMCY error code per drive (0: none).
/// - `state`: a [`DriveStateCode`] per drive.
/// - `bus_flags`: [`bus_flags`]; `buffer_fill`: commands in the adaptive buffer;
///   `buffer_underruns`: periods that found it empty, since start;
///   `actuation_period_s`: the current actuation period (s) (0 before the first period).
///
/// 192 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::JointState.v1")]
pub struct JointState {
    /// The publisher's sequence number (one per actuation period).
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// Actual joint angles (rad).
    pub q_rad: [f64; JOINT_COUNT],
    /// The current actuation period (s).
    pub actuation_period_s: f64,
    /// Periods that found the adaptive buffer empty, since start.
    pub buffer_underruns: u64,
    /// Last EMCY error code per drive (0: none).
    pub fault_code: [u16; JOINT_COUNT],
    /// CiA 402 state per drive: [`DriveStateCode`] codes.
    pub state: [u8; JOINT_COUNT],
    /// [`bus_flags`].
    pub bus_flags: u16,
    /// Commands waiting in the adaptive buffer.
    pub buffer_fill: u32,
}

impl_message!(
    JointState,
    "loch::JointState.v1",
    Qos { history: 1, buffer: 128, max_publishers: 2, max_subscribers: 8, max_nodes: 16 }
);

impl Default for JointState {
    /// Zero, every drive `Unknown`.
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            q_rad: [0.0; JOINT_COUNT],
            actuation_period_s: 0.0,
            buffer_underruns: 0,
            fault_code: [0; JOINT_COUNT],
            state: [DriveStateCode::Unknown.code(); JOINT_COUNT],
            bus_flags: 0,
            buffer_fill: 0,
        }
    }
}

impl JointState {
    const CHECK: Checker = Checker { message: "JointState" };

    /// The state of drive `joint` (0..14), if the index and the code are valid.
    #[must_use]
    pub fn drive_state(&self, joint: usize) -> Option<DriveStateCode> {
        self.state.get(joint).and_then(|&b| DriveStateCode::try_from(b).ok())
    }

    /// Checks: every `q_rad` finite and within ±2π, every `state` a valid code, no unknown bus
    /// flags, `actuation_period_s` within `[0, 1]` s.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        c.all_within("q_rad", &self.q_rad, MAX_JOINT_RAD)?;
        c.range("actuation_period_s", None, self.actuation_period_s, 0.0, MAX_PERIOD_S)?;
        for (i, &s) in self.state.iter().enumerate() {
            c.code::<DriveStateCode>("state", Some(index(i)), s)?;
        }
        c.flags("bus_flags", u32::from(self.bus_flags), u32::from(bus_flags::KNOWN))
    }
}

// ---------------------------------------------------------------------------------------------
// WalkRequest
// ---------------------------------------------------------------------------------------------

/// One walking parameter of [`WalkRequest::params`]: its index is the array index (the table
/// of the parameters is loch-params').
pub use loch_params::WalkParam;

/// New values for some walking parameters, each within its wire range (loch-params').
pub use loch_params::ParamChanges;

/// An operator's request, published by loch-ctrl on `loch/walk`, taken by loch-planner.
///
/// - `kind`: a [`WalkKind`] code; `steps`: for `walk`, the number of steps (0: until a stop).
/// - `params`: the walking parameters in [`WalkParam`] order; a number is a new value, NaN
///   keeps the configured one. Parameters take effect at the next phase boundary.
///
/// [`parse`](Self::parse) turns it into a [`Request`], the one check there is. An emergency
/// stop is never refused for its other fields: only `kind` is checked.
///
/// 88 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::WalkRequest.v2")]
pub struct WalkRequest {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// Walking parameters in [`WalkParam`] order; NaN: keep the configured value.
    pub params: [f64; loch_params::COUNT],
    /// Steps to walk, 0: until a stop (for `walk`).
    pub steps: u32,
    /// A [`WalkKind`] code.
    pub kind: u8,
    /// Always zero.
    pub reserved: [u8; 3],
}

impl_message!(
    WalkRequest,
    "loch::WalkRequest.v2",
    // No history: a restarted planner must not act on an old request. Several loch-ctrl
    // invocations may publish at once.
    Qos { history: 0, buffer: 16, max_publishers: 8, max_subscribers: 4, max_nodes: 16 }
);

/// A walk request as the planner takes it: made by [`WalkRequest::parse`] (or by a sender,
/// then carried by [`WalkRequest::from_request`]), it cannot hold an unknown kind or a
/// parameter outside its range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Start walking (or keep walking) with these changes: `steps` steps, 0 until a stop.
    Walk {
        /// Steps to walk; 0: until a stop request.
        steps: u32,
        /// The parameters to change.
        params: ParamChanges,
    },
    /// Change parameters while walking; they take effect at the next phase boundary.
    SetParams(ParamChanges),
    /// Finish the step and stop to standing.
    Stop,
    /// The safe stop now, on the operator's word.
    EmergencyStop,
    /// Leave the safe stop once its cause is gone.
    ClearFault,
}

impl Request {
    /// The request's kind.
    #[must_use]
    pub const fn kind(&self) -> WalkKind {
        match self {
            Self::Walk { .. } => WalkKind::Walk,
            Self::SetParams(_) => WalkKind::SetParams,
            Self::Stop => WalkKind::Stop,
            Self::EmergencyStop => WalkKind::EmergencyStop,
            Self::ClearFault => WalkKind::ClearFault,
        }
    }

    /// The parameters it changes (none for a stop or a clear-fault).
    #[must_use]
    pub const fn params(&self) -> ParamChanges {
        match self {
            Self::Walk { params, .. } | Self::SetParams(params) => *params,
            Self::Stop | Self::EmergencyStop | Self::ClearFault => ParamChanges::NONE,
        }
    }
}

impl WalkRequest {
    const CHECK: Checker = Checker { message: "WalkRequest" };

    /// A request of `kind` with no parameters (all NaN) and `steps` 0.
    #[must_use]
    pub const fn new(seq: u64, t_ns: u64, kind: WalkKind) -> Self {
        Self {
            seq,
            t_ns,
            params: [f64::NAN; loch_params::COUNT],
            steps: 0,
            kind: kind as u8,
            reserved: [0; 3],
        }
    }

    /// Walk `steps` steps (0: until a stop).
    #[must_use]
    pub const fn walk(seq: u64, t_ns: u64, steps: u32) -> Self {
        let mut r = Self::new(seq, t_ns, WalkKind::Walk);
        r.steps = steps;
        r
    }

    /// The message that carries `request`.
    #[must_use]
    pub fn from_request(seq: u64, t_ns: u64, request: &Request) -> Self {
        let mut r = Self::new(seq, t_ns, request.kind());
        if let Request::Walk { steps, .. } = request {
            r.steps = *steps;
        }
        r.params = request.params().to_array();
        r
    }

    /// Sets one parameter's array slot, unchecked (a test's way to build any message;
    /// [`from_request`](Self::from_request) carries only checked values).
    #[must_use]
    pub const fn with_param(mut self, param: WalkParam, value: f64) -> Self {
        self.params[param.index()] = value;
        self
    }

    /// The request kind, if its code is valid.
    ///
    /// # Errors
    /// [`crate::InvalidCode`] for an unknown byte.
    pub fn kind(&self) -> Result<WalkKind, crate::InvalidCode> {
        WalkKind::try_from(self.kind)
    }

    /// The request it carries: `kind` a valid code; for `walk` and `set-params` every
    /// parameter NaN (keep) or finite and within [`WalkParam::wire_range`], reserved bytes
    /// zero. For `stop`, `emergency-stop` and `clear-fault` only `kind` is checked.
    ///
    /// # Errors
    /// The first bad field.
    pub fn parse(&self) -> Result<Request, MsgError> {
        let c = Self::CHECK;
        let kind = c.code::<WalkKind>("kind", None, self.kind)?;
        let params = || {
            let params = ParamChanges::from_array(&self.params).map_err(|e| {
                let loch_params::ParamError::OutOfRange { param, value } = e;
                let (min, max) = param.wire_range();
                let problem = if value.is_finite() {
                    Problem::OutOfRange { value, min, max }
                } else {
                    Problem::NotFinite(value)
                };
                c.err("params", Some(index(param.index())), problem)
            })?;
            c.zeros("reserved", &self.reserved, 0)?;
            Ok(params)
        };
        Ok(match kind {
            WalkKind::Walk => Request::Walk { steps: self.steps, params: params()? },
            WalkKind::SetParams => Request::SetParams(params()?),
            WalkKind::Stop => Request::Stop,
            WalkKind::EmergencyStop => Request::EmergencyStop,
            WalkKind::ClearFault => Request::ClearFault,
        })
    }

    /// The new value of `param`, or `None` (NaN) to keep the configured one.
    #[must_use]
    pub fn param(&self, param: WalkParam) -> Option<f64> {
        self.params.get(param.index()).copied().filter(|v| !v.is_nan())
    }

    /// Checks what [`parse`](Self::parse) checks.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        self.parse().map(drop)
    }
}

// ---------------------------------------------------------------------------------------------
// PlannerStatus
// ---------------------------------------------------------------------------------------------

/// The planner's state for operators and traces, published by loch-planner on `loch/status`.
///
/// - `state`: a [`PlannerState`] code; `phase`: 0 (standing, start, stop) or 1..=4 (Table I);
///   `base_foot`: the base foot, a [`Side`] code; `steps_done`: steps since the walk started.
/// - `zmp_ref_w_m`, `zmp_meas_w_m`: desired and measured ZMP, x, y in {W} (m); `com_w_m`: the planned
///   centre of mass in {W} (m); `zmp_margin_m`: distance of the measured ZMP to the support
///   polygon's edge (m), positive inside. `known`: [`status_known`] bits, which of these four
///   could be computed; one that could not is 0 with its bit clear.
/// - `buffer_fill`, `actuation_period_s`: the actuation as last seen in `loch/joint_state`.
/// - `last_fault`: the last fault as UTF-8 text, NUL-padded ([`set_last_fault`](Self::set_last_fault),
///   [`last_fault`](Self::last_fault)).
/// - `period_jitter_s`: largest deviation of the control period from nominal over the last
///   second (s); `deadline_misses`: ticks that ran late, since start; `sensor_seq_used`: the
///   `seq` of the sensor frame the last tick used.
/// - `request_t_ns`: the `t_ns` of the last walk request served (0: none yet), so that the
///   sender knows its request was read; `request_refused`: 1 when it was refused, the reason
///   in `last_fault`.
/// - `base_foot_w_m`, `base_foot_w_rpy_rad`: where the plan has the base foot (its ankle frame)
///   in {W}, from which the pelvis follows by the measured joint angles (the 3D view of the
///   robot without a simulator); `other_foot_w_m`: the other foot's planned ankle in {W} (its
///   height is the swing foot's); `target_foot_w_m`, `target_foot_w_rpy_rad`: where the plan
///   lands the other foot (in single support the step's target, else where it stands), the
///   footprint ahead of the robot; `balance_offset_m`: the balance controller's pelvis offset
///   x, y (m); `landing_rad`: the landing controller's ankle corrections (Δγ, Δβ) (rad).
///
/// 672 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::PlannerStatus.v5")]
pub struct PlannerStatus {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// Reference ZMP x, y in {W} (m).
    pub zmp_ref_w_m: [f64; 2],
    /// Measured ZMP x, y in {W} (m).
    pub zmp_meas_w_m: [f64; 2],
    /// Centre of mass x, y, z in {W} (m).
    pub com_w_m: [f64; 3],
    /// Measured ZMP to the support polygon's edge (m), positive inside.
    pub zmp_margin_m: f64,
    /// The actuation period (s).
    pub actuation_period_s: f64,
    /// Control period jitter (s).
    pub period_jitter_s: f64,
    /// Late ticks since start.
    pub deadline_misses: u64,
    /// The `seq` of the sensor frame the last tick used.
    pub sensor_seq_used: u64,
    /// The base foot's ankle in {W}, as planned (m).
    pub base_foot_w_m: [f64; 3],
    /// The base foot's orientation in {W}, as planned: roll, pitch, yaw (rad).
    pub base_foot_w_rpy_rad: [f64; 3],
    /// The other foot's ankle in {W}, as planned (m).
    pub other_foot_w_m: [f64; 3],
    /// Where the plan lands the other foot's ankle, in {W} (m).
    pub target_foot_w_m: [f64; 3],
    /// The landed other foot's orientation in {W}, as planned: roll, pitch, yaw (rad).
    pub target_foot_w_rpy_rad: [f64; 3],
    /// The balance controller's pelvis offset x, y (m).
    pub balance_offset_m: [f64; 2],
    /// The landing controller's ankle corrections (Δγ roll, Δβ pitch) (rad).
    pub landing_rad: [f64; 2],
    /// Steps since the walk started.
    pub steps_done: u32,
    /// Commands in the actuation's adaptive buffer.
    pub buffer_fill: u32,
    /// A [`PlannerState`] code.
    pub state: u8,
    /// Walking phase 0..=4.
    pub phase: u8,
    /// The base foot: a [`Side`] code.
    pub base_foot: u8,
    /// 1 when the last walk request served was refused, else 0.
    pub request_refused: u8,
    /// [`status_known`] bits: which of the ZMPs, the centre of mass and the margin are known.
    pub known: u8,
    /// Always zero.
    pub reserved: [u8; 3],
    /// The `t_ns` of the last walk request served; 0 for none.
    pub request_t_ns: u64,
    /// The last fault, UTF-8, NUL-padded.
    pub last_fault: [u8; FAULT_TEXT_LEN],
}

impl_message!(
    PlannerStatus,
    "loch::PlannerStatus.v5",
    Qos { history: 1, buffer: 128, max_publishers: 2, max_subscribers: 8, max_nodes: 16 }
);

impl Default for PlannerStatus {
    /// Zero: not valid until `state` and `base_foot` are set.
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            zmp_ref_w_m: [0.0; 2],
            zmp_meas_w_m: [0.0; 2],
            com_w_m: [0.0; 3],
            zmp_margin_m: 0.0,
            actuation_period_s: 0.0,
            period_jitter_s: 0.0,
            deadline_misses: 0,
            sensor_seq_used: 0,
            base_foot_w_m: [0.0; 3],
            base_foot_w_rpy_rad: [0.0; 3],
            other_foot_w_m: [0.0; 3],
            target_foot_w_m: [0.0; 3],
            target_foot_w_rpy_rad: [0.0; 3],
            balance_offset_m: [0.0; 2],
            landing_rad: [0.0; 2],
            steps_done: 0,
            buffer_fill: 0,
            state: 0,
            phase: 0,
            base_foot: 0,
            request_refused: 0,
            known: 0,
            reserved: [0; 3],
            request_t_ns: 0,
            last_fault: [0; FAULT_TEXT_LEN],
        }
    }
}

impl PlannerStatus {
    /// The desired ZMP in {W} (m), if known.
    #[must_use]
    pub fn zmp_ref_w(&self) -> Option<[f64; 2]> {
        (self.known & status_known::ZMP_REF != 0).then_some(self.zmp_ref_w_m)
    }

    /// The measured ZMP in {W} (m), if known (not while no foot carries load).
    #[must_use]
    pub fn zmp_meas_w(&self) -> Option<[f64; 2]> {
        (self.known & status_known::ZMP_MEAS != 0).then_some(self.zmp_meas_w_m)
    }

    /// The planned centre of mass in {W} (m), if known.
    #[must_use]
    pub fn com_w(&self) -> Option<[f64; 3]> {
        (self.known & status_known::COM != 0).then_some(self.com_w_m)
    }

    /// The measured ZMP's margin to the support polygon's edge (m), if known.
    #[must_use]
    pub fn zmp_margin(&self) -> Option<f64> {
        (self.known & status_known::ZMP_MARGIN != 0).then_some(self.zmp_margin_m)
    }

    const CHECK: Checker = Checker { message: "PlannerStatus" };

    /// Stores `text` in `last_fault` (cut at a character boundary to [`FAULT_TEXT_LEN`] bytes, NUL-padded).
    /// Returns the number of bytes stored.
    pub fn set_last_fault(&mut self, text: &str) -> usize {
        text::write_text(&mut self.last_fault, text)
    }

    /// The last fault text ("" for none); for a field that fails validation, its longest
    /// valid prefix.
    #[must_use]
    pub fn last_fault(&self) -> &str {
        text::read_text_lossy(&self.last_fault)
    }

    /// The planner state, if its code is valid.
    ///
    /// # Errors
    /// [`crate::InvalidCode`] for an unknown byte.
    pub fn state(&self) -> Result<PlannerState, crate::InvalidCode> {
        PlannerState::try_from(self.state)
    }

    /// Checks: `state`, `base_foot` valid codes, `phase` at most 4, every number finite and
    /// within the wire limits, `last_fault` NUL-padded UTF-8, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        c.code::<PlannerState>("state", None, self.state)?;
        if self.phase > MAX_PHASE {
            return Err(c.err("phase", None, Problem::InvalidCode(self.phase)));
        }
        c.code::<Side>("base_foot", None, self.base_foot)?;
        c.all_within("zmp_ref_w_m", &self.zmp_ref_w_m, MAX_POSITION_M)?;
        c.all_within("zmp_meas_w_m", &self.zmp_meas_w_m, MAX_POSITION_M)?;
        c.all_within("com_w_m", &self.com_w_m, MAX_POSITION_M)?;
        c.range("zmp_margin_m", None, self.zmp_margin_m, -MAX_MARGIN_M, MAX_MARGIN_M)?;
        c.range("actuation_period_s", None, self.actuation_period_s, 0.0, MAX_PERIOD_S)?;
        c.range("period_jitter_s", None, self.period_jitter_s, 0.0, MAX_PERIOD_S)?;
        c.all_within("base_foot_w_m", &self.base_foot_w_m, MAX_POSITION_M)?;
        c.all_within("base_foot_w_rpy_rad", &self.base_foot_w_rpy_rad, MAX_ANGLE_RAD)?;
        c.all_within("other_foot_w_m", &self.other_foot_w_m, MAX_POSITION_M)?;
        c.all_within("target_foot_w_m", &self.target_foot_w_m, MAX_POSITION_M)?;
        c.all_within("target_foot_w_rpy_rad", &self.target_foot_w_rpy_rad, MAX_ANGLE_RAD)?;
        c.all_within("balance_offset_m", &self.balance_offset_m, MAX_POSITION_M)?;
        c.all_within("landing_rad", &self.landing_rad, MAX_ANGLE_RAD)?;
        if self.request_refused > 1 {
            return Err(c.err("request_refused", None, Problem::InvalidCode(self.request_refused)));
        }
        c.flags("known", u32::from(self.known), u32::from(status_known::KNOWN))?;
        if let Err(at) = text::read_text(&self.last_fault) {
            return Err(c.err("last_fault", None, Problem::BadText { at: index(at) }));
        }
        c.zeros("reserved", &self.reserved, 0)
    }
}

// ---------------------------------------------------------------------------------------------
// CanFrameMsg
// ---------------------------------------------------------------------------------------------

/// One CAN frame on the simulator's bus `loch/can/<bus>` (see [`crate::can_service_name`]).
///
/// - `id`: 11-bit, or 29-bit with [`can_flags::EXTENDED`]; for [`can_flags::ERROR`] frames the
///   error class.
/// - `flags`: [`can_flags`]; `len`: data bytes (classic 0..=8; FD 0..=8, 12, 16, 20, 24, 32, 48,
///   64; for RTR the requested length, with no data); `data`: zero past `len`.
///
/// 88 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::CanFrameMsg.v1")]
pub struct CanFrameMsg {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// The identifier.
    pub id: u32,
    /// [`can_flags`].
    pub flags: u8,
    /// Number of data bytes.
    pub len: u8,
    /// Always zero.
    pub reserved: [u8; 2],
    /// The data, zero past `len`.
    pub data: [u8; CAN_MAX_DATA],
}

impl_message!(
    CanFrameMsg,
    "loch::CanFrameMsg.v1",
    // No history: a frame is an event, not a state. A deep buffer: one actuation cycle puts a
    // SYNC, 14 RPDOs, 14 TPDOs and heartbeats on the bus.
    Qos { history: 0, buffer: 256, max_publishers: 4, max_subscribers: 4, max_nodes: 8 }
);

/// The CAN FD data lengths above 8.
const FD_LONG_LENGTHS: [usize; 7] = [12, 16, 20, 24, 32, 48, 64];

impl Default for CanFrameMsg {
    fn default() -> Self {
        Self { seq: 0, t_ns: 0, id: 0, flags: 0, len: 0, reserved: [0; 2], data: [0; CAN_MAX_DATA] }
    }
}

impl CanFrameMsg {
    const CHECK: Checker = Checker { message: "CanFrameMsg" };

    /// A data frame with `flags` ([`can_flags`]) and `data`, checked with
    /// [`validate`](Self::validate).
    ///
    /// # Errors
    /// As `validate`; more than 64 bytes is a [`Problem::BadLength`] on `len`.
    pub fn new(seq: u64, t_ns: u64, id: u32, flags: u8, data: &[u8]) -> Result<Self, MsgError> {
        let Ok(len) = u8::try_from(data.len())
            .map_err(|_| ())
            .and_then(|l| if usize::from(l) <= CAN_MAX_DATA { Ok(l) } else { Err(()) })
        else {
            return Err(Self::CHECK.err(
                "len",
                None,
                Problem::BadLength {
                    len: u32::try_from(data.len()).unwrap_or(u32::MAX),
                    max: CAN_MAX_DATA as u32,
                },
            ));
        };
        let mut frame = Self { seq, t_ns, id, flags, len, reserved: [0; 2], data: [0; CAN_MAX_DATA] };
        for (d, s) in frame.data.iter_mut().zip(data) {
            *d = *s;
        }
        frame.validate()?;
        Ok(frame)
    }

    /// The data bytes (`len` of them; none for RTR frames).
    #[must_use]
    pub fn data(&self) -> &[u8] {
        if self.flags & can_flags::RTR != 0 {
            return &[];
        }
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }

    /// Whether every flag bit in `mask` ([`can_flags`]) is set.
    #[must_use]
    pub const fn has(&self, mask: u8) -> bool {
        self.flags & mask == mask
    }

    /// Checks: no unknown flags; the identifier fits its kind (11 bits, 29 with `EXTENDED` or
    /// `ERROR`); `BRS` only with `FD`; `RTR` and `ERROR` not with `FD`; `len` a valid length
    /// for the kind (classic, RTR and error frames at most 8, FD frames a CAN FD length);
    /// data bytes past `len` (all of them for RTR) zero; reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        let f = self.flags;
        c.flags("flags", u32::from(f), u32::from(can_flags::KNOWN))?;
        let fd = f & can_flags::FD != 0;
        if f & can_flags::BRS != 0 && !fd {
            return Err(c.err("flags", None, Problem::Inconsistent("BRS without FD")));
        }
        if fd && f & (can_flags::RTR | can_flags::ERROR) != 0 {
            return Err(c.err("flags", None, Problem::Inconsistent("RTR or ERROR with FD")));
        }
        let max_id = if f & (can_flags::EXTENDED | can_flags::ERROR) != 0 {
            CAN_MAX_EXTENDED_ID
        } else {
            CAN_MAX_STANDARD_ID
        };
        if self.id > max_id {
            return Err(c.err("id", None, Problem::IdTooLarge { id: self.id, max: max_id }));
        }
        let len = usize::from(self.len);
        let len_ok =
            if fd { len <= CAN_MAX_CLASSIC_DATA || FD_LONG_LENGTHS.contains(&len) } else { len <= 8 };
        if !len_ok {
            let max = if fd { CAN_MAX_DATA } else { CAN_MAX_CLASSIC_DATA };
            return Err(c.err("len", None, Problem::BadLength { len: u32::from(self.len), max: max as u32 }));
        }
        let data_end = if f & can_flags::RTR != 0 { 0 } else { len };
        c.zeros("data", self.data.get(data_end..).unwrap_or(&[]), data_end)?;
        c.zeros("reserved", &self.reserved, 0)
    }
}

// ---------------------------------------------------------------------------------------------
// SimState
// ---------------------------------------------------------------------------------------------

/// The simulated robot's ground truth, published by `loch-sim run` on `loch/sim/state` at the
/// control rate: what the sensors cannot tell, for the demo's summary and for traces.
///
/// - `zmp_w_m`: the true cart-table ZMP, x, y in {W} (m); `zmp_margin_m`: its distance to the
///   edge of the support polygon of the feet in contact (m), positive inside.
/// - `com_w_m`: the true centre of mass in {W} (m); `pelvis_w_m`: the origin of {PV} in {W} (m).
/// - `penetration_m`: the deepest sole point below the floor now, `max_penetration_m`: since
///   the start (m).
/// - `fallen`: 1 once the robot has fallen (the run is over), else 0; `fall`: why, UTF-8,
///   NUL-padded ([`fall`](Self::fall)).
///
/// 176 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::SimState.v1")]
pub struct SimState {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// True ZMP x, y in {W} (m).
    pub zmp_w_m: [f64; 2],
    /// True centre of mass x, y, z in {W} (m).
    pub com_w_m: [f64; 3],
    /// Pelvis x, y, z in {W} (m).
    pub pelvis_w_m: [f64; 3],
    /// True ZMP to the support polygon's edge (m), positive inside.
    pub zmp_margin_m: f64,
    /// Deepest sole point below the floor now (m).
    pub penetration_m: f64,
    /// Deepest since the start (m).
    pub max_penetration_m: f64,
    /// 1 once fallen, else 0.
    pub fallen: u8,
    /// Always zero.
    pub reserved: [u8; 7],
    /// Why it fell, UTF-8, NUL-padded ("" while standing).
    pub fall: [u8; FALL_TEXT_LEN],
}

impl_message!(
    SimState,
    "loch::SimState.v1",
    Qos { history: 1, buffer: 128, max_publishers: 2, max_subscribers: 8, max_nodes: 16 }
);

impl Default for SimState {
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            zmp_w_m: [0.0; 2],
            com_w_m: [0.0; 3],
            pelvis_w_m: [0.0; 3],
            zmp_margin_m: 0.0,
            penetration_m: 0.0,
            max_penetration_m: 0.0,
            fallen: 0,
            reserved: [0; 7],
            fall: [0; FALL_TEXT_LEN],
        }
    }
}

impl SimState {
    const CHECK: Checker = Checker { message: "SimState" };

    /// Sets the fall text (cut at a character boundary to fit); returns the bytes written.
    pub fn set_fall(&mut self, text: &str) -> usize {
        self.fallen = 1;
        text::write_text(&mut self.fall, text)
    }

    /// Why it fell ("" while standing).
    #[must_use]
    pub fn fall(&self) -> &str {
        text::read_text_lossy(&self.fall)
    }

    /// Checks: positions within [`MAX_POSITION_M`], the margin within [`MAX_MARGIN_M`],
    /// depths finite and within [0, [`MAX_POSITION_M`]], `fallen` 0 or 1, the fall text UTF-8,
    /// reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        c.all_within("zmp_w_m", &self.zmp_w_m, MAX_POSITION_M)?;
        c.all_within("com_w_m", &self.com_w_m, MAX_POSITION_M)?;
        c.all_within("pelvis_w_m", &self.pelvis_w_m, MAX_POSITION_M)?;
        c.range("zmp_margin_m", None, self.zmp_margin_m, -MAX_MARGIN_M, MAX_MARGIN_M)?;
        c.range("penetration_m", None, self.penetration_m, 0.0, MAX_POSITION_M)?;
        c.range("max_penetration_m", None, self.max_penetration_m, 0.0, MAX_POSITION_M)?;
        if self.fallen > 1 {
            return Err(c.err("fallen", None, Problem::InvalidCode(self.fallen)));
        }
        c.zeros("reserved", &self.reserved, 0)?;
        if let Err(at) = text::read_text(&self.fall) {
            return Err(c.err("fall", None, Problem::BadText { at: index(at) }));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// SimCommand
// ---------------------------------------------------------------------------------------------

/// A fault on demand for the simulated robot, from `loch-ctrl sim fault` on `loch/sim/control`.
///
/// - `kind`: a [`SimCommandKind`] code; `joint`: the joint (0..=13) for the drive commands;
///   `code`: the EMCY error code of a drive fault (e.g. 0x2310 over-current), else 0.
///
/// 24 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::SimCommand.v1")]
pub struct SimCommand {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// A [`SimCommandKind`] code.
    pub kind: u8,
    /// The joint, for the drive commands.
    pub joint: u8,
    /// The EMCY code of a drive fault.
    pub code: u16,
    /// Always zero.
    pub reserved: [u8; 4],
}

impl_message!(
    SimCommand,
    "loch::SimCommand.v1",
    // No history: a restarted simulator must not act on an old fault.
    Qos { history: 0, buffer: 16, max_publishers: 8, max_subscribers: 4, max_nodes: 16 }
);

impl SimCommand {
    const CHECK: Checker = Checker { message: "SimCommand" };

    /// A command of `kind` for `joint` (ignored by the sensor commands) with EMCY `code`.
    #[must_use]
    pub const fn new(seq: u64, t_ns: u64, kind: SimCommandKind, joint: u8, code: u16) -> Self {
        Self { seq, t_ns, kind: kind as u8, joint, code, reserved: [0; 4] }
    }

    /// The command kind, if its code is valid.
    ///
    /// # Errors
    /// [`crate::InvalidCode`] for an unknown byte.
    pub fn kind(&self) -> Result<SimCommandKind, crate::InvalidCode> {
        SimCommandKind::try_from(self.kind)
    }

    /// Checks: `kind` a valid code, `joint` below [`JOINT_COUNT`], a non-zero `code` for a drive
    /// fault, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        let kind = c.code::<SimCommandKind>("kind", None, self.kind)?;
        if usize::from(self.joint) >= JOINT_COUNT {
            return Err(c.err(
                "joint",
                None,
                Problem::OutOfRange { value: f64::from(self.joint), min: 0.0, max: (JOINT_COUNT - 1) as f64 },
            ));
        }
        if kind == SimCommandKind::DriveFault && self.code == 0 {
            return Err(c.err(
                "code",
                None,
                Problem::Inconsistent("a drive fault needs a non-zero EMCY code"),
            ));
        }
        c.zeros("reserved", &self.reserved, 0)
    }
}

// ---------------------------------------------------------------------------------------------
// LoopHealth
// ---------------------------------------------------------------------------------------------

/// How late a daemon's loop runs, since its start: published by each daemon on `loch/health`
/// ten times a second, read by `loch-ctrl status` and the benchmarks.
///
/// An iteration's lateness is how long after it was due it began: for a loop on its own
/// timer, its wake-up after the deadline; for a loop woken by a sensor frame (loch-planner,
/// `loch-sensor --source sim`), its start after the frame was sensed (`SensorFrame::t_ns`).
/// `late_p50_s`, `late_p99_s`, `late_p999_s`: the lateness that half, 99 % and 99.9 % of the
/// `iterations` stayed within (s, to within 1/8 of the value); `late_max_s`: the latest (s).
/// `daemon`: a [`Daemon`] code.
///
/// 64 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::LoopHealth.v1")]
pub struct LoopHealth {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The publisher's monotonic timestamp (ns).
    pub t_ns: u64,
    /// Iterations measured since the start.
    pub iterations: u64,
    /// Median lateness (s).
    pub late_p50_s: f64,
    /// 99th percentile of the lateness (s).
    pub late_p99_s: f64,
    /// 99.9th percentile of the lateness (s).
    pub late_p999_s: f64,
    /// Largest lateness (s).
    pub late_max_s: f64,
    /// A [`Daemon`] code.
    pub daemon: u8,
    /// Always zero.
    pub reserved: [u8; 7],
}

impl_message!(
    LoopHealth,
    "loch::LoopHealth.v1",
    // History 1: `loch-ctrl status` gets each daemon's latest at once. A publisher per daemon.
    Qos { history: 1, buffer: 16, max_publishers: 8, max_subscribers: 8, max_nodes: 16 }
);

impl Default for LoopHealth {
    fn default() -> Self {
        Self {
            seq: 0,
            t_ns: 0,
            iterations: 0,
            late_p50_s: 0.0,
            late_p99_s: 0.0,
            late_p999_s: 0.0,
            late_max_s: 0.0,
            daemon: 0,
            reserved: [0; 7],
        }
    }
}

impl LoopHealth {
    const CHECK: Checker = Checker { message: "LoopHealth" };

    /// Checks: every lateness finite, within 0..=1 h and in order (p50 <= p99 <= p99.9 <=
    /// max), a known daemon, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        const HOUR_S: f64 = crate::validate::MAX_LATENESS_S;
        c.range("late_p50_s", None, self.late_p50_s, 0.0, HOUR_S)?;
        c.range("late_p99_s", None, self.late_p99_s, self.late_p50_s, HOUR_S)?;
        c.range("late_p999_s", None, self.late_p999_s, self.late_p99_s, HOUR_S)?;
        c.range("late_max_s", None, self.late_max_s, self.late_p999_s, HOUR_S)?;
        c.code::<Daemon>("daemon", None, self.daemon)?;
        c.zeros("reserved", &self.reserved, 0)
    }

    /// The daemon it is from.
    ///
    /// # Errors
    /// An unknown code.
    pub fn daemon(&self) -> Result<Daemon, crate::InvalidCode> {
        Daemon::try_from(self.daemon)
    }
}

// ---------------------------------------------------------------------------------------------
// LogLine
// ---------------------------------------------------------------------------------------------

/// The longest log line a [`LogLine`] carries (bytes of UTF-8); a longer one is cut at a
/// character boundary.
pub const LOG_TEXT_LEN: usize = 240;

/// One log line of a daemon, published on `loch/log` as the daemon writes it to its log (its
/// main thread's lines, at the level `RUST_LOG` lets through), so that a trace and the live
/// view have them. `daemon`: a [`Daemon`] code; `level`: a [`LogLevel`] code; `text`: the
/// line (`target: message`), UTF-8, NUL-padded.
///
/// 264 bytes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("loch::LogLine.v1")]
pub struct LogLine {
    /// The publisher's sequence number.
    pub seq: u64,
    /// When the line was written, on the publisher's monotonic clock (ns).
    pub t_ns: u64,
    /// A [`Daemon`] code.
    pub daemon: u8,
    /// A [`LogLevel`] code.
    pub level: u8,
    /// Always zero.
    pub reserved: [u8; 6],
    /// The line, UTF-8, NUL-padded.
    pub text: [u8; LOG_TEXT_LEN],
}

impl_message!(
    LogLine,
    "loch::LogLine.v1",
    // A burst of lines (a start-up, a fault) waits for a recorder that reads every 1 ms.
    Qos { history: 0, buffer: 256, max_publishers: 8, max_subscribers: 8, max_nodes: 16 }
);

impl Default for LogLine {
    fn default() -> Self {
        Self { seq: 0, t_ns: 0, daemon: 0, level: 0, reserved: [0; 6], text: [0; LOG_TEXT_LEN] }
    }
}

impl LogLine {
    const CHECK: Checker = Checker { message: "LogLine" };

    /// A line of `daemon` at `level`, `text` cut to [`LOG_TEXT_LEN`] bytes.
    #[must_use]
    pub fn new(seq: u64, t_ns: u64, daemon: Daemon, level: LogLevel, text: &str) -> Self {
        let mut line = Self { seq, t_ns, daemon: daemon.code(), level: level.code(), ..Self::default() };
        text::write_text(&mut line.text, text);
        line
    }

    /// The line's text.
    #[must_use]
    pub fn text(&self) -> &str {
        text::read_text_lossy(&self.text)
    }

    /// The daemon it is from.
    ///
    /// # Errors
    /// An unknown code.
    pub fn daemon(&self) -> Result<Daemon, crate::InvalidCode> {
        Daemon::try_from(self.daemon)
    }

    /// How grave it is.
    ///
    /// # Errors
    /// An unknown code.
    pub fn level(&self) -> Result<LogLevel, crate::InvalidCode> {
        LogLevel::try_from(self.level)
    }

    /// Checks: known daemon and level codes, `text` NUL-padded UTF-8, reserved bytes zero.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MsgError> {
        let c = Self::CHECK;
        c.code::<Daemon>("daemon", None, self.daemon)?;
        c.code::<LogLevel>("level", None, self.level)?;
        if let Err(at) = text::read_text(&self.text) {
            return Err(c.err("text", None, Problem::BadText { at: index(at) }));
        }
        c.zeros("reserved", &self.reserved, 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valid_sensor() -> SensorFrame {
        SensorFrame {
            seq: 7,
            t_ns: 1_000,
            ft_left_lf: [1.0, 2.0, -400.0, 0.1, -0.2, 0.0],
            ft_right_rf: [0.0, 0.0, -385.0, 0.0, 0.0, 0.0],
            sole_left_n: [100.0; 4],
            sole_right_n: [96.0; 4],
            gyro_rpy_w_rad: [0.01, -0.02, 3.0],
            gyro_rate_rad_s: [0.0, 0.1, 0.0],
            source: SensorSource::Sim.code(),
            flags: sensor_flags::ALL_VALID,
            ..SensorFrame::default()
        }
    }

    fn valid_status() -> PlannerStatus {
        let mut s = PlannerStatus {
            state: PlannerState::Walking.code(),
            phase: 2,
            base_foot: Side::Right.code(),
            zmp_margin_m: 0.03,
            actuation_period_s: 0.005,
            ..PlannerStatus::default()
        };
        s.set_last_fault("none");
        s
    }

    fn field_of(r: Result<(), MsgError>) -> (&'static str, Option<u8>) {
        let e = r.expect_err("should be refused");
        (e.field, e.index)
    }

    #[test]
    fn sizes_have_no_implicit_padding() {
        use core::mem::{align_of, size_of};
        assert_eq!(size_of::<SensorFrame>(), 232);
        assert_eq!(size_of::<JointCommand>(), 176);
        assert_eq!(size_of::<JointState>(), 192);
        assert_eq!(size_of::<WalkRequest>(), 88);
        assert_eq!(size_of::<PlannerStatus>(), 672);
        assert_eq!(size_of::<CanFrameMsg>(), 88);
        assert_eq!(size_of::<SimState>(), 8 + 8 + 16 + 24 + 24 + 8 * 3 + 1 + 7 + 64);
        assert_eq!(size_of::<SimState>(), 176);
        assert_eq!(size_of::<LoopHealth>(), 64);
        assert_eq!(size_of::<SimCommand>(), 8 + 8 + 1 + 1 + 2 + 4);
        assert_eq!(align_of::<SensorFrame>(), 8);
        assert_eq!(align_of::<CanFrameMsg>(), 8);
        // Sum of the field sizes equals the struct size: no hidden padding bytes.
        assert_eq!(8 + 8 + 6 * 8 * 2 + 4 * 8 * 2 + 3 * 8 * 2 + 1 + 3 + 4, 232);
        assert_eq!(8 + 8 + 14 * 8 + 8 + 8 + 14 * 2 + 14 + 2 + 4, 192);
        assert_eq!(8 + 8 + 16 + 16 + 24 + 8 * 5 + 8 * 19 + 4 + 4 + 3 + 1 + 4 + 8 + FAULT_TEXT_LEN, 672);
    }

    #[test]
    #[allow(unsafe_code)]
    fn type_names_match_the_derive() {
        // SAFETY: `type_name` is only unsafe to implement, calling it has no precondition.
        unsafe {
            assert_eq!(<SensorFrame as ZeroCopySend>::type_name(), SensorFrame::TYPE_NAME);
            assert_eq!(<JointCommand as ZeroCopySend>::type_name(), JointCommand::TYPE_NAME);
            assert_eq!(<JointState as ZeroCopySend>::type_name(), JointState::TYPE_NAME);
            assert_eq!(<WalkRequest as ZeroCopySend>::type_name(), WalkRequest::TYPE_NAME);
            assert_eq!(<PlannerStatus as ZeroCopySend>::type_name(), PlannerStatus::TYPE_NAME);
            assert_eq!(<CanFrameMsg as ZeroCopySend>::type_name(), CanFrameMsg::TYPE_NAME);
            assert_eq!(<SimState as ZeroCopySend>::type_name(), SimState::TYPE_NAME);
            assert_eq!(<SimCommand as ZeroCopySend>::type_name(), SimCommand::TYPE_NAME);
            assert_eq!(<LogLine as ZeroCopySend>::type_name(), LogLine::TYPE_NAME);
            assert_eq!(<LoopHealth as ZeroCopySend>::type_name(), LoopHealth::TYPE_NAME);
        }
    }

    #[test]
    fn log_lines_carry_their_daemon_level_and_text() {
        assert_eq!(core::mem::size_of::<LogLine>(), 8 + 8 + 1 + 1 + 6 + LOG_TEXT_LEN);
        let line = LogLine::new(
            3,
            7,
            Daemon::Planner,
            LogLevel::Warning,
            "loch_planner: safe stop: sensor data stale",
        );
        assert_eq!(line.validate(), Ok(()));
        assert_eq!(line.text(), "loch_planner: safe stop: sensor data stale");
        let long = LogLine::new(4, 8, Daemon::Can, LogLevel::Info, &"é".repeat(200));
        assert_eq!(long.validate(), Ok(()), "cut at a character boundary");
        assert_eq!(long.text().len(), LOG_TEXT_LEN);
        assert!(LogLine::default().validate().is_err(), "a zeroed line has no daemon");
        let mut bad = line;
        bad.level = 9;
        assert!(bad.validate().is_err());
    }

    #[test]
    fn sensor_frame_validation() {
        let ok = valid_sensor();
        assert_eq!(ok.validate(), Ok(()));
        assert!(SensorFrame::default().validate().is_err(), "a zeroed frame has no source");

        let mut f = ok;
        f.ft_left_lf[2] = f64::NAN;
        let e = f.validate().expect_err("NaN");
        assert_eq!((e.field, e.index), ("ft_left_lf", Some(2)));
        assert!(matches!(e.problem, Problem::NotFinite(v) if v.is_nan()));

        let mut f = ok;
        f.ft_right_rf[4] = 2.0e4;
        assert_eq!(field_of(f.validate()), ("ft_right_rf", Some(4)));
        let mut f = ok;
        f.sole_right_n[3] = f64::INFINITY;
        assert_eq!(field_of(f.validate()), ("sole_right_n", Some(3)));
        let mut f = ok;
        f.gyro_rpy_w_rad[0] = 3.5;
        assert_eq!(field_of(f.validate()), ("gyro_rpy_w_rad", Some(0)));
        let mut f = ok;
        f.gyro_rate_rad_s[1] = f64::NEG_INFINITY;
        assert_eq!(field_of(f.validate()), ("gyro_rate_rad_s", Some(1)));
        let mut f = ok;
        f.source = 9;
        let e = f.validate().expect_err("source");
        assert_eq!(e.problem, Problem::InvalidCode(9));
        let mut f = ok;
        f.flags |= 1 << 31;
        assert_eq!(field_of(f.validate()), ("flags", None));
        let mut f = ok;
        f.reserved[1] = 1;
        assert_eq!(field_of(f.validate()), ("reserved", Some(1)));
    }

    #[test]
    fn joint_command_validation() {
        let ok = JointCommand { seq: 1, q_rad: [0.1; JOINT_COUNT], sensor_seq: 5, ..JointCommand::default() };
        assert_eq!(ok.validate(), Ok(()));
        let mut c = ok;
        c.q_rad[13] = f64::NAN;
        assert_eq!(field_of(c.validate()), ("q_rad", Some(13)));
        let mut c = ok;
        c.q_rad[0] = 7.0;
        assert_eq!(field_of(c.validate()), ("q_rad", Some(0)));
        let mut c = ok;
        c.flags = 0x100;
        assert_eq!(field_of(c.validate()), ("flags", None));
        let mut c = ok;
        c.reserved[3] = 0xaa;
        assert_eq!(field_of(c.validate()), ("reserved", Some(3)));
    }

    #[test]
    fn joint_state_validation() {
        let ok = JointState {
            state: [DriveStateCode::OperationEnabled.code(); JOINT_COUNT],
            actuation_period_s: 0.005,
            bus_flags: bus_flags::ENABLED,
            ..JointState::default()
        };
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(JointState::default().validate(), Ok(()));
        assert_eq!(ok.drive_state(3), Some(DriveStateCode::OperationEnabled));
        assert_eq!(ok.drive_state(14), None);
        let mut s = ok;
        s.q_rad[5] = f64::INFINITY;
        assert_eq!(field_of(s.validate()), ("q_rad", Some(5)));
        let mut s = ok;
        s.state[7] = 0;
        assert_eq!(field_of(s.validate()), ("state", Some(7)));
        let mut s = ok;
        s.state[8] = 200;
        assert_eq!(field_of(s.validate()), ("state", Some(8)));
        let mut s = ok;
        s.actuation_period_s = -0.001;
        assert_eq!(field_of(s.validate()), ("actuation_period_s", None));
        let mut s = ok;
        s.actuation_period_s = f64::NAN;
        assert_eq!(field_of(s.validate()), ("actuation_period_s", None));
        let mut s = ok;
        s.bus_flags = 0x8000;
        assert_eq!(field_of(s.validate()), ("bus_flags", None));
    }

    #[test]
    fn walk_request_validation() {
        let ok = WalkRequest::walk(1, 2, 10)
            .with_param(WalkParam::StepLengthM, 0.3)
            .with_param(WalkParam::SspS, 0.9)
            .with_param(WalkParam::DspS, 0.7);
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.param(WalkParam::StepLengthM), Some(0.3));
        assert_eq!(ok.param(WalkParam::TurnRad), None);
        assert_eq!(ok.kind(), Ok(WalkKind::Walk));

        let mut r = ok;
        r.kind = 0;
        assert_eq!(field_of(r.validate()), ("kind", None));
        let mut r = ok;
        r.kind = 6;
        assert_eq!(field_of(r.validate()), ("kind", None));
        // A parameter that is infinite or out of range (NaN is "keep").
        let r = WalkRequest::walk(1, 2, 0).with_param(WalkParam::StepHeightM, f64::INFINITY);
        assert_eq!(field_of(r.validate()), ("params", Some(2)));
        let r = WalkRequest::walk(1, 2, 0).with_param(WalkParam::SspS, 0.0);
        assert_eq!(field_of(r.validate()), ("params", Some(5)));
        let r = WalkRequest::new(1, 2, WalkKind::SetParams).with_param(WalkParam::TurnRad, 4.0);
        assert_eq!(field_of(r.validate()), ("params", Some(7)));
        // A negative step length: no walking backwards, on the wire as in the planner.
        let r = WalkRequest::walk(1, 2, 0).with_param(WalkParam::StepLengthM, -0.1);
        let e = r.validate().expect_err("backwards");
        assert_eq!((e.field, e.index), ("params", Some(0)));
        assert!(e.to_string().contains("-0.1"), "{e}");
        let mut r = ok;
        r.reserved = [0, 1, 0];
        assert_eq!(field_of(r.validate()), ("reserved", Some(1)));
        // An emergency stop is never refused for its other fields.
        let mut e = WalkRequest::new(3, 4, WalkKind::EmergencyStop);
        e.params = [f64::INFINITY; 8];
        e.reserved = [1, 2, 3];
        assert_eq!(e.parse(), Ok(Request::EmergencyStop));
    }

    #[test]
    fn a_request_parses_to_what_it_carries_and_back() {
        let changes = ParamChanges::NONE
            .with(WalkParam::StepLengthM, 0.2)
            .unwrap()
            .with(WalkParam::TurnRad, -0.1)
            .unwrap();
        let requests = [
            Request::Walk { steps: 4, params: changes },
            Request::Walk { steps: 0, params: ParamChanges::NONE },
            Request::SetParams(changes),
            Request::Stop,
            Request::EmergencyStop,
            Request::ClearFault,
        ];
        for r in requests {
            let msg = WalkRequest::from_request(7, 8, &r);
            assert_eq!(msg.parse(), Ok(r));
            assert_eq!(msg.kind(), Ok(r.kind()));
            for p in WalkParam::ALL {
                assert_eq!(msg.param(p), r.params().get(p));
            }
        }
    }

    #[test]
    fn planner_status_validation_and_text() {
        let ok = valid_status();
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.last_fault(), "none");
        assert!(PlannerStatus::default().validate().is_err());

        let mut s = ok;
        let long = "ik: target unreachable for the left ankle, distance 0.812 m > 0.760 m (ü)";
        let n = s.set_last_fault(long);
        assert!(n <= FAULT_TEXT_LEN);
        assert!(long.starts_with(s.last_fault()));
        assert_eq!(s.validate(), Ok(()));

        let mut s = ok;
        s.state = 5;
        assert_eq!(field_of(s.validate()), ("state", None));
        let mut s = ok;
        s.phase = 5;
        assert_eq!(field_of(s.validate()), ("phase", None));
        let mut s = ok;
        s.base_foot = 3;
        assert_eq!(field_of(s.validate()), ("base_foot", None));
        let mut s = ok;
        s.zmp_meas_w_m[1] = f64::NAN;
        assert_eq!(field_of(s.validate()), ("zmp_meas_w_m", Some(1)));
        let mut s = ok;
        s.com_w_m[2] = f64::INFINITY;
        assert_eq!(field_of(s.validate()), ("com_w_m", Some(2)));
        let mut s = ok;
        s.zmp_margin_m = 11.0;
        assert_eq!(field_of(s.validate()), ("zmp_margin_m", None));
        let mut s = ok;
        s.period_jitter_s = -1.0;
        assert_eq!(field_of(s.validate()), ("period_jitter_s", None));
        let mut s = ok;
        s.last_fault[0] = 0xff;
        assert_eq!(field_of(s.validate()), ("last_fault", None));
        assert_eq!(s.last_fault(), "");
        let mut s = ok;
        s.last_fault[FAULT_TEXT_LEN - 1] = b'x';
        assert_eq!(field_of(s.validate()), ("last_fault", None));
        assert_eq!(s.last_fault(), "none");
    }

    #[test]
    fn sim_messages_validation() {
        let mut st = SimState::default();
        assert_eq!(st.validate(), Ok(()));
        assert_eq!(st.set_fall("ZMP outside the support polygon for 0.21 s"), 42);
        assert_eq!(st.fall(), "ZMP outside the support polygon for 0.21 s");
        assert_eq!(st.validate(), Ok(()));
        let bad = SimState { fallen: 2, ..st };
        assert_eq!(field_of(bad.validate()), ("fallen", None));
        let bad = SimState { max_penetration_m: -0.001, ..st };
        assert_eq!(field_of(bad.validate()), ("max_penetration_m", None));
        let bad = SimState { com_w_m: [0.0, f64::NAN, 0.0], ..st };
        assert_eq!(field_of(bad.validate()), ("com_w_m", Some(1)));
        let bad = SimState { reserved: [0, 0, 3, 0, 0, 0, 0], ..st };
        assert_eq!(field_of(bad.validate()), ("reserved", Some(2)));

        let ok = SimCommand::new(1, 2, SimCommandKind::DriveFault, 3, 0x2310);
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.kind(), Ok(SimCommandKind::DriveFault));
        let no_code = SimCommand { code: 0, ..ok };
        assert_eq!(field_of(no_code.validate()), ("code", None));
        let joint = SimCommand { joint: 14, ..ok };
        assert_eq!(field_of(joint.validate()), ("joint", None));
        let kind = SimCommand { kind: 0, ..ok };
        assert_eq!(field_of(kind.validate()), ("kind", None));
        assert_eq!(SimCommand::new(1, 2, SimCommandKind::SensorsStop, 0, 0).validate(), Ok(()));
    }

    #[test]
    fn can_frame_validation() {
        let f = CanFrameMsg::new(1, 2, 0x181, 0, &[1, 2, 3]).expect("classic");
        assert_eq!(f.data(), &[1, 2, 3]);
        assert!(CanFrameMsg::new(1, 2, 0x181, can_flags::FD | can_flags::BRS, &[0; 64]).is_ok());
        assert!(CanFrameMsg::new(1, 2, 0x1FFF_FFFF, can_flags::EXTENDED, &[]).is_ok());
        let rtr = CanFrameMsg { id: 0x701, flags: can_flags::RTR, len: 1, ..CanFrameMsg::default() };
        assert_eq!(rtr.validate(), Ok(()));
        assert_eq!(rtr.data(), &[] as &[u8]);

        let e = CanFrameMsg::new(1, 2, 0x181, can_flags::FD, &[0; 65]).expect_err("65 bytes");
        assert_eq!(e.field, "len");
        assert_eq!(field_of(CanFrameMsg::new(1, 2, 0x181, 0, &[0; 9]).map(drop)), ("len", None));
        assert_eq!(field_of(CanFrameMsg::new(1, 2, 0x181, can_flags::FD, &[0; 13]).map(drop)), ("len", None));
        assert_eq!(field_of(CanFrameMsg::new(1, 2, 0x800, 0, &[]).map(drop)), ("id", None));
        assert_eq!(
            field_of(CanFrameMsg::new(1, 2, 0x2000_0000, can_flags::EXTENDED, &[]).map(drop)),
            ("id", None)
        );
        assert_eq!(field_of(CanFrameMsg::new(1, 2, 1, can_flags::BRS, &[]).map(drop)), ("flags", None));
        assert_eq!(field_of(CanFrameMsg::new(1, 2, 1, 0x80, &[]).map(drop)), ("flags", None));
        assert_eq!(
            field_of(CanFrameMsg::new(1, 2, 1, can_flags::FD | can_flags::RTR, &[]).map(drop)),
            ("flags", None)
        );

        let mut f = CanFrameMsg::new(1, 2, 0x181, 0, &[1, 2]).expect("classic");
        f.data[2] = 9;
        assert_eq!(field_of(f.validate()), ("data", Some(2)));
        let f = CanFrameMsg { len: 200, flags: can_flags::FD, ..CanFrameMsg::default() };
        assert_eq!(field_of(f.validate()), ("len", None));
        let f = CanFrameMsg { reserved: [1, 0], ..CanFrameMsg::default() };
        assert_eq!(field_of(f.validate()), ("reserved", Some(0)));
    }
}
