//! [`CanConfig`]: the buses, the joints (node ID, bus, transmission), the PDO layout and the
//! supervision times, as a typed serde struct; validated into [`CanSetup`] (fixed arrays,
//! indices resolved) before anything goes on a bus.

use crate::MAX_BUSES;
use crate::cia301::NodeId;
use crate::cia402::PdoLayout;
use crate::transmission::Transmission;
use loch_model::{JOINT_COUNT, JOINT_NAMES};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Encoder counts per radian of the default transmission: a 19-bit absolute encoder on the
/// joint output, 2^19 counts per turn.
pub const DEFAULT_COUNTS_PER_RAD: f64 = 524_288.0 / std::f64::consts::TAU;
/// Default worst-case bus load limit (fraction of the bitrate).
pub const DEFAULT_MAX_LOAD: f64 = 0.8;
/// Default heartbeat producer time written to every drive's 0x1017 (ms).
pub const DEFAULT_HEARTBEAT_PRODUCER_MS: u16 = 100;
/// Default heartbeat consumer timeout (s): three producer periods.
pub const DEFAULT_HEARTBEAT_TIMEOUT_S: f64 = 0.3;
/// Default node ID of the master: the heartbeat it produces and the drives consume.
pub const DEFAULT_MASTER_NODE_ID: u8 = 127;
/// Default period of the master's heartbeat (ms).
pub const DEFAULT_MASTER_HEARTBEAT_MS: u16 = 50;
/// Default consumer time of the master's heartbeat in every drive (0x1016, ms): silent this
/// long, the master is lost and each drive quick-stops (0x6007 = 3).
pub const DEFAULT_MASTER_TIMEOUT_MS: u16 = 250;
/// Default time to hold the last target without fresh commands before quick stop (s).
pub const DEFAULT_HOLD_TIMEOUT_S: f64 = 0.1;
/// Default wait for a drive's boot-up message (or any heartbeat) before the master asks for
/// one with an NMT reset communication, and flags the drive (s).
pub const DEFAULT_BOOT_TIMEOUT_S: f64 = 1.0;
/// Default SDO reply timeout (s).
pub const DEFAULT_SDO_TIMEOUT_S: f64 = 0.05;
/// Default SDO retries after the first try.
pub const DEFAULT_SDO_RETRIES: u8 = 3;
/// Default time without a TPDO1 before a joint is flagged stale (s).
pub const DEFAULT_PDO_TIMEOUT_S: f64 = 0.05;
/// Default lower edge of the adaptive buffer's fill band between the planner and the bus
/// cycle (commands).
pub const DEFAULT_BUFFER_LOW_FILL: usize = 1;
/// Default upper edge of that band (commands): the actuation steers to the middle, 2.5
/// commands, 12.5 ms at 200 Hz.
pub const DEFAULT_BUFFER_HIGH_FILL: usize = 4;
/// Default age past which a joint command is not sent but dropped (s): its moment has passed.
pub const DEFAULT_MAX_COMMAND_AGE_S: f64 = 0.1;
/// Slots of the adaptive buffer between the planner's commands and the bus cycle (the upper
/// bound of `buffer_high_fill`).
pub const BUFFER_CAPACITY: usize = 32;
/// Default CAN FD data-phase bitrate of the built-in FD configurations (bit/s).
pub const DEFAULT_FD_DATA_BITRATE_BPS: u32 = 5_000_000;

/// One CAN bus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// Interface name (`can0`), also the name joints refer to.
    pub name: String,
    /// Nominal (arbitration) bitrate, bit/s; 10 000..=1 000 000.
    pub bitrate_bps: u32,
    /// CAN FD: SYNC and PDOs go as FD frames with bit rate switch.
    #[serde(default)]
    pub fd: bool,
    /// CAN FD data-phase bitrate, bit/s; required when `fd`, bitrate_bps..=8 000 000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data_bitrate_bps: Option<u32>,
}

/// One joint's place on the bus and its transmission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Joint name; the joints are listed in the DESIGN.md joint order.
    pub name: String,
    /// CANopen node ID of its drive, 1..=127, unique on its bus.
    pub node_id: u8,
    /// Name of the bus the drive is on.
    pub bus: String,
    /// Counts per radian (> 0).
    pub counts_per_rad: f64,
    /// +1 or -1.
    #[serde(default = "one")]
    pub sign: i8,
    /// Counts at joint angle zero.
    #[serde(default)]
    pub zero_offset_counts: i32,
}

fn one() -> i8 {
    1
}

impl JointConfig {
    /// The joint's transmission.
    #[must_use]
    pub fn transmission(&self) -> Transmission {
        Transmission {
            counts_per_rad: self.counts_per_rad,
            sign: self.sign,
            zero_offset_counts: self.zero_offset_counts,
        }
    }
}

/// The CAN actuation configuration. See the crate README for every field's unit, default and
/// range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// Worst-case bus load limit, fraction of the bitrate, (0, 1].
    #[serde(default = "d_max_load")]
    pub max_load: f64,
    /// Heartbeat producer time written to every drive's object 0x1017 (ms), 1..=65535.
    #[serde(default = "d_hb_ms")]
    pub heartbeat_producer_ms: u16,
    /// A drive whose heartbeat is older than this is flagged (s); above the producer time.
    #[serde(default = "d_hb_timeout")]
    pub heartbeat_timeout_s: f64,
    /// The master's node ID (1..=127, no joint's): the heartbeat it produces on every bus.
    #[serde(default = "d_master_node")]
    pub master_node_id: u8,
    /// Period of the master's heartbeat (ms), 1..=65535.
    #[serde(default = "d_master_hb")]
    pub master_heartbeat_ms: u16,
    /// Consumer time of the master's heartbeat written to every drive (0x1016:1, ms), longer
    /// than `master_heartbeat_ms`: a master silent this long is lost, and each drive
    /// quick-stops, then switches off (0x6007 = 3, written and read back at start-up).
    #[serde(default = "d_master_timeout")]
    pub master_timeout_ms: u16,
    /// The drives' vendor ID (0x1018:1), compared at start-up when set; a drive of another
    /// vendor is refused.
    #[serde(default)]
    pub vendor_id: Option<u32>,
    /// The drives' product code (0x1018:2), compared at start-up when set.
    #[serde(default)]
    pub product_code: Option<u32>,
    /// Without fresh targets, hold the last one this long, then quick stop (s), >= 0.
    #[serde(default = "d_hold")]
    pub hold_timeout_s: f64,
    /// How long the master waits for a drive's boot-up message (or, for a drive already up, any
    /// heartbeat) before its first SDO (s), > 0. Past it the drive is flagged (`no_boot_up`)
    /// and asked again with an NMT reset communication, once per timeout.
    #[serde(default = "d_boot_timeout")]
    pub boot_timeout_s: f64,
    /// SDO reply timeout (s), > 0.
    #[serde(default = "d_sdo_timeout")]
    pub sdo_timeout_s: f64,
    /// SDO retries after the first try.
    #[serde(default = "d_sdo_retries")]
    pub sdo_retries: u8,
    /// An enabled drive whose last TPDO1 is older than this is flagged stale (s), > 0.
    #[serde(default = "d_pdo_timeout")]
    pub pdo_timeout_s: f64,
    /// Lower edge of the adaptive buffer's fill band (commands), below `buffer_high_fill`.
    #[serde(default = "d_low_fill")]
    pub buffer_low_fill: usize,
    /// Upper edge of the fill band (commands), at most the buffer's capacity
    /// ([`BUFFER_CAPACITY`]). The actuation steers the fill to the middle of
    /// the band: a deeper band rides out longer stalls of the planner, at the price of that
    /// many periods of latency.
    #[serde(default = "d_high_fill")]
    pub buffer_high_fill: usize,
    /// A command older than this when its period comes (by its timestamp, on the host's
    /// monotonic clock) is dropped unsent (s), > 0: after a stall of the actuation loop, or
    /// when a stalled planner's late commands arrive together, the drives go on from the
    /// commands that are still current instead of replaying the past, so the latency stays
    /// bounded. It should exceed the band's middle times the period.
    #[serde(default = "d_max_age")]
    pub max_command_age_s: f64,
    /// Object order in RPDO1 and TPDO1, written into every drive at start-up.
    #[serde(default)]
    pub pdo: PdoLayout,
    /// A candump log (`candump -l` format, with ` T` / ` R` for sent / received) of every
    /// frame `loch-can run` sends and receives on every bus; relative paths from the working
    /// directory. `loch-can run --candump FILE` overrides it. Off when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub candump: Option<PathBuf>,
    /// The buses, 1..=4 (`[[bus]]` tables).
    #[serde(rename = "bus")]
    pub buses: Vec<BusConfig>,
    /// The 14 joints in joint order (`[[joint]]` tables).
    #[serde(rename = "joint")]
    pub joints: Vec<JointConfig>,
}

fn d_max_load() -> f64 {
    DEFAULT_MAX_LOAD
}
fn d_hb_ms() -> u16 {
    DEFAULT_HEARTBEAT_PRODUCER_MS
}
fn d_hb_timeout() -> f64 {
    DEFAULT_HEARTBEAT_TIMEOUT_S
}
fn d_master_node() -> u8 {
    DEFAULT_MASTER_NODE_ID
}
fn d_master_hb() -> u16 {
    DEFAULT_MASTER_HEARTBEAT_MS
}
fn d_master_timeout() -> u16 {
    DEFAULT_MASTER_TIMEOUT_MS
}
fn d_hold() -> f64 {
    DEFAULT_HOLD_TIMEOUT_S
}
fn d_boot_timeout() -> f64 {
    DEFAULT_BOOT_TIMEOUT_S
}
fn d_sdo_timeout() -> f64 {
    DEFAULT_SDO_TIMEOUT_S
}
fn d_sdo_retries() -> u8 {
    DEFAULT_SDO_RETRIES
}
fn d_pdo_timeout() -> f64 {
    DEFAULT_PDO_TIMEOUT_S
}
fn d_low_fill() -> usize {
    DEFAULT_BUFFER_LOW_FILL
}
fn d_high_fill() -> usize {
    DEFAULT_BUFFER_HIGH_FILL
}
fn d_max_age() -> f64 {
    DEFAULT_MAX_COMMAND_AGE_S
}

/// How the built-in LOCH configurations spread the joints over buses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BusSplit {
    /// All 14 joints on `can0`.
    OneBus,
    /// Left leg and waist yaw on `can0`, right leg and waist pitch on `can1` (7 + 7).
    TwoBuses,
}

impl CanConfig {
    /// The built-in LOCH configuration: node ID = joint index + 1, 1 Mbit/s, the default
    /// transmission (19-bit output encoder, sign +1, offset 0: calibrate per robot), classic
    /// CAN or CAN FD at [`DEFAULT_FD_DATA_BITRATE_BPS`].
    #[must_use]
    pub fn loch(split: BusSplit, fd: bool) -> Self {
        let bus = |name: &str| BusConfig {
            name: name.to_owned(),
            bitrate_bps: 1_000_000,
            fd,
            data_bitrate_bps: fd.then_some(DEFAULT_FD_DATA_BITRATE_BPS),
        };
        let buses = match split {
            BusSplit::OneBus => vec![bus("can0")],
            BusSplit::TwoBuses => vec![bus("can0"), bus("can1")],
        };
        let joints = JOINT_NAMES
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let on_can1 =
                    split == BusSplit::TwoBuses && (name.starts_with("r_") || *name == "waist_pitch");
                JointConfig {
                    name: (*name).to_owned(),
                    node_id: u8::try_from(i + 1).unwrap_or(u8::MAX),
                    bus: if on_can1 { "can1" } else { "can0" }.to_owned(),
                    counts_per_rad: DEFAULT_COUNTS_PER_RAD,
                    sign: 1,
                    zero_offset_counts: 0,
                }
            })
            .collect();
        Self {
            max_load: DEFAULT_MAX_LOAD,
            heartbeat_producer_ms: DEFAULT_HEARTBEAT_PRODUCER_MS,
            heartbeat_timeout_s: DEFAULT_HEARTBEAT_TIMEOUT_S,
            master_node_id: DEFAULT_MASTER_NODE_ID,
            master_heartbeat_ms: DEFAULT_MASTER_HEARTBEAT_MS,
            master_timeout_ms: DEFAULT_MASTER_TIMEOUT_MS,
            vendor_id: None,
            product_code: None,
            hold_timeout_s: DEFAULT_HOLD_TIMEOUT_S,
            boot_timeout_s: DEFAULT_BOOT_TIMEOUT_S,
            sdo_timeout_s: DEFAULT_SDO_TIMEOUT_S,
            sdo_retries: DEFAULT_SDO_RETRIES,
            pdo_timeout_s: DEFAULT_PDO_TIMEOUT_S,
            buffer_low_fill: DEFAULT_BUFFER_LOW_FILL,
            buffer_high_fill: DEFAULT_BUFFER_HIGH_FILL,
            max_command_age_s: DEFAULT_MAX_COMMAND_AGE_S,
            pdo: PdoLayout::default(),
            candump: None,
            buses,
            joints,
        }
    }

    /// Parses TOML text: the config at the top level, or in a `[can]` table (so that the
    /// whole `loch.toml` can be given). `file` is only used in error messages. Unknown keys
    /// are errors that name the key. The result is not validated yet: see
    /// [`validate`](Self::validate).
    ///
    /// # Errors
    /// [`ConfigError::Parse`].
    pub fn from_toml_str(text: &str, file: Option<&Path>) -> Result<Self, ConfigError> {
        let parse_err = |message: String| ConfigError::Parse { file: file.map(Path::to_path_buf), message };
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        let table = match table.get("can") {
            Some(toml::Value::Table(can)) => can.clone(),
            _ => table,
        };
        table.try_into().map_err(|e: toml::de::Error| parse_err(e.to_string()))
    }

    /// Reads, parses and validates a config file.
    ///
    /// # Errors
    /// [`ConfigError::Read`], [`ConfigError::Parse`], [`ConfigError::Invalid`].
    pub fn from_file(path: &Path) -> Result<(Self, CanSetup), ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::Read { file: path.to_path_buf(), message: e.to_string() })?;
        let config = Self::from_toml_str(&text, Some(path))?;
        let setup = config.validate().map_err(|e| e.in_file(path))?;
        Ok((config, setup))
    }

    /// The config of `path`, or the built-in one ([`CanConfig::default`]) for `None`, read and
    /// validated.
    ///
    /// # Errors
    /// As [`from_file`](Self::from_file).
    pub fn load(path: Option<&Path>) -> Result<(Self, CanSetup), ConfigError> {
        match path {
            Some(p) => Self::from_file(p),
            None => {
                let config = Self::default();
                let setup = config.validate()?;
                Ok((config, setup))
            }
        }
    }

    /// The config as TOML text.
    ///
    /// # Errors
    /// Never for a config built by this crate; a serializer error otherwise.
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Checks every field and resolves names into indices.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first bad field and its value.
    pub fn validate(&self) -> Result<CanSetup, ConfigError> {
        let invalid = |field: String, value: String, reason: &str| ConfigError::Invalid {
            file: None,
            field,
            value,
            reason: reason.to_owned(),
        };
        let positive_finite = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(name.into(), v.to_string(), "must be finite and > 0"))
            }
        };
        if !(self.max_load > 0.0 && self.max_load <= 1.0) {
            return Err(invalid("max_load".into(), self.max_load.to_string(), "must be in (0, 1]"));
        }
        if self.heartbeat_producer_ms == 0 {
            return Err(invalid(
                "heartbeat_producer_ms".into(),
                "0".into(),
                "must be >= 1: heartbeats are supervised",
            ));
        }
        positive_finite("heartbeat_timeout_s", self.heartbeat_timeout_s)?;
        if self.heartbeat_timeout_s <= f64::from(self.heartbeat_producer_ms) / 1000.0 {
            return Err(invalid(
                "heartbeat_timeout_s".into(),
                self.heartbeat_timeout_s.to_string(),
                "must be longer than heartbeat_producer_ms",
            ));
        }
        let Some(master) = NodeId::new(self.master_node_id) else {
            return Err(invalid("master_node_id".into(), self.master_node_id.to_string(), "must be 1..=127"));
        };
        if let Some(j) = self.joints.iter().find(|j| j.node_id == self.master_node_id) {
            return Err(invalid(
                "master_node_id".into(),
                self.master_node_id.to_string(),
                &format!("is the node ID of joint {}", j.name),
            ));
        }
        if self.master_heartbeat_ms == 0 {
            return Err(invalid(
                "master_heartbeat_ms".into(),
                "0".into(),
                "must be >= 1: the drives supervise it",
            ));
        }
        if self.master_timeout_ms <= self.master_heartbeat_ms {
            return Err(invalid(
                "master_timeout_ms".into(),
                self.master_timeout_ms.to_string(),
                "must be longer than master_heartbeat_ms",
            ));
        }
        if !(self.hold_timeout_s.is_finite() && self.hold_timeout_s >= 0.0) {
            return Err(invalid(
                "hold_timeout_s".into(),
                self.hold_timeout_s.to_string(),
                "must be finite and >= 0",
            ));
        }
        positive_finite("boot_timeout_s", self.boot_timeout_s)?;
        positive_finite("sdo_timeout_s", self.sdo_timeout_s)?;
        positive_finite("pdo_timeout_s", self.pdo_timeout_s)?;
        positive_finite("max_command_age_s", self.max_command_age_s)?;
        let capacity = BUFFER_CAPACITY;
        if !(1..=capacity).contains(&self.buffer_high_fill) {
            return Err(invalid(
                "buffer_high_fill".into(),
                self.buffer_high_fill.to_string(),
                "must be in 1..=32 (the buffer's capacity)",
            ));
        }
        if self.buffer_low_fill >= self.buffer_high_fill {
            return Err(invalid(
                "buffer_low_fill".into(),
                self.buffer_low_fill.to_string(),
                "must be below buffer_high_fill",
            ));
        }
        if !self.pdo.is_valid() {
            return Err(invalid(
                "pdo".into(),
                format!("{:?}", self.pdo),
                "each PDO must map each object once",
            ));
        }
        if self.buses.is_empty() || self.buses.len() > MAX_BUSES {
            return Err(invalid("bus".into(), self.buses.len().to_string(), "need 1..=4 buses"));
        }
        let mut buses = [BusSetup::default(); MAX_BUSES];
        for (i, b) in self.buses.iter().enumerate() {
            let field = |f: &str| format!("bus[{i}] ({}).{f}", b.name);
            if b.name.is_empty() || self.buses.iter().take(i).any(|o| o.name == b.name) {
                return Err(invalid(
                    format!("bus[{i}].name"),
                    b.name.clone(),
                    "must be non-empty and unique",
                ));
            }
            if !(10_000..=1_000_000).contains(&b.bitrate_bps) {
                return Err(invalid(
                    field("bitrate_bps"),
                    b.bitrate_bps.to_string(),
                    "must be 10000..=1000000",
                ));
            }
            let data_bitrate_bps = match (b.fd, b.data_bitrate_bps) {
                (false, None) => b.bitrate_bps,
                (false, Some(d)) => {
                    return Err(invalid(
                        field("data_bitrate_bps"),
                        d.to_string(),
                        "only for a CAN FD bus (fd = true)",
                    ));
                }
                (true, None) => {
                    return Err(invalid(
                        field("data_bitrate_bps"),
                        "missing".into(),
                        "required when fd = true",
                    ));
                }
                (true, Some(d)) if d < b.bitrate_bps || d > 8_000_000 => {
                    return Err(invalid(
                        field("data_bitrate_bps"),
                        d.to_string(),
                        "must be bitrate_bps..=8000000",
                    ));
                }
                (true, Some(d)) => d,
            };
            if let Some(slot) = buses.get_mut(i) {
                *slot = BusSetup { bitrate_bps: b.bitrate_bps, fd: b.fd, data_bitrate_bps, nodes: 0 };
            }
        }
        if self.joints.len() != JOINT_COUNT {
            return Err(invalid(
                "joint".into(),
                self.joints.len().to_string(),
                "need exactly 14 joints, in joint order",
            ));
        }
        let mut joints = [JointSetup::default(); JOINT_COUNT];
        for (i, j) in self.joints.iter().enumerate() {
            let field = |f: &str| format!("joint[{i}] ({}).{f}", j.name);
            let expected = JOINT_NAMES.get(i).copied().unwrap_or("?");
            if j.name != expected {
                return Err(invalid(field("name"), j.name.clone(), &format!("joint {i} must be {expected}")));
            }
            let Some(node) = NodeId::new(j.node_id) else {
                return Err(invalid(field("node_id"), j.node_id.to_string(), "must be 1..=127"));
            };
            let Some(bus) = self.buses.iter().position(|b| b.name == j.bus) else {
                return Err(invalid(field("bus"), j.bus.clone(), "names no [[bus]]"));
            };
            if self.joints.iter().take(i).any(|o| o.bus == j.bus && o.node_id == j.node_id) {
                return Err(invalid(field("node_id"), j.node_id.to_string(), "used twice on the same bus"));
            }
            let transmission = j.transmission();
            if !transmission.is_valid() {
                return Err(invalid(
                    field("counts_per_rad/sign"),
                    format!("{} / {}", j.counts_per_rad, j.sign),
                    "counts_per_rad must be finite and > 0, sign +1 or -1",
                ));
            }
            if let Some(b) = buses.get_mut(bus) {
                b.nodes += 1;
            }
            if let Some(slot) = joints.get_mut(i) {
                *slot = JointSetup { node, bus, transmission };
            }
        }
        if let Some((i, b)) =
            self.buses.iter().enumerate().find(|(i, _)| buses.get(*i).is_some_and(|s| s.nodes == 0))
        {
            return Err(invalid(format!("bus[{i}]"), b.name.clone(), "has no joints"));
        }
        Ok(CanSetup {
            bus_count: self.buses.len(),
            buses,
            joints,
            pdo: self.pdo,
            heartbeat_producer_ms: self.heartbeat_producer_ms,
            heartbeat_timeout_s: self.heartbeat_timeout_s,
            master,
            master_heartbeat_ms: self.master_heartbeat_ms,
            master_timeout_ms: self.master_timeout_ms,
            vendor_id: self.vendor_id,
            product_code: self.product_code,
            hold_timeout_s: self.hold_timeout_s,
            boot_timeout_s: self.boot_timeout_s,
            cycle_period_s: 1.0 / crate::busload::DEFAULT_RATE_HZ,
            sdo_timeout_s: self.sdo_timeout_s,
            sdo_retries: self.sdo_retries,
            pdo_timeout_s: self.pdo_timeout_s,
            max_load: self.max_load,
        })
    }
}

impl Default for CanConfig {
    /// [`CanConfig::loch`] with one classic bus.
    fn default() -> Self {
        Self::loch(BusSplit::OneBus, false)
    }
}

/// A bus of a validated config.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BusSetup {
    /// Nominal bitrate (bit/s).
    pub bitrate_bps: u32,
    /// CAN FD.
    pub fd: bool,
    /// Data-phase bitrate (bit/s); the nominal one for classic buses.
    pub data_bitrate_bps: u32,
    /// Number of joints on the bus.
    pub nodes: usize,
}

/// A joint of a validated config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSetup {
    /// Node ID of its drive.
    pub node: NodeId,
    /// Index of its bus in [`CanConfig::buses`].
    pub bus: usize,
    /// Its transmission.
    pub transmission: Transmission,
}

impl Default for JointSetup {
    fn default() -> Self {
        Self { node: NodeId::MIN, bus: 0, transmission: Transmission::new(1.0) }
    }
}

/// A validated [`CanConfig`]: fixed-size, `Copy`, indices resolved. What the master runs on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanSetup {
    /// Number of buses in use (the first `bus_count` of `buses`).
    pub bus_count: usize,
    /// The buses, in config order.
    pub buses: [BusSetup; MAX_BUSES],
    /// The joints, in joint order.
    pub joints: [JointSetup; JOINT_COUNT],
    /// PDO layout.
    pub pdo: PdoLayout,
    /// See [`CanConfig::heartbeat_producer_ms`].
    pub heartbeat_producer_ms: u16,
    /// See [`CanConfig::heartbeat_timeout_s`].
    pub heartbeat_timeout_s: f64,
    /// See [`CanConfig::master_node_id`].
    pub master: NodeId,
    /// See [`CanConfig::master_heartbeat_ms`].
    pub master_heartbeat_ms: u16,
    /// See [`CanConfig::master_timeout_ms`].
    pub master_timeout_ms: u16,
    /// See [`CanConfig::vendor_id`].
    pub vendor_id: Option<u32>,
    /// See [`CanConfig::product_code`].
    pub product_code: Option<u32>,
    /// See [`CanConfig::hold_timeout_s`].
    pub hold_timeout_s: f64,
    /// See [`CanConfig::boot_timeout_s`].
    pub boot_timeout_s: f64,
    /// The control cycle (s): the SYNC period, written into every drive as its interpolation
    /// period (0x60C2) and communication cycle period (0x1006). The default control rate's
    /// until [`with_cycle_period_s`](Self::with_cycle_period_s) sets the configured one.
    pub cycle_period_s: f64,
    /// See [`CanConfig::sdo_timeout_s`].
    pub sdo_timeout_s: f64,
    /// See [`CanConfig::sdo_retries`].
    pub sdo_retries: u8,
    /// See [`CanConfig::pdo_timeout_s`].
    pub pdo_timeout_s: f64,
    /// See [`CanConfig::max_load`].
    pub max_load: f64,
}

impl CanSetup {
    /// The setup with the control cycle `period_s` (from the LOCH configuration's control
    /// rate).
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for a period that is not finite or outside 0.1..=100 ms.
    pub fn with_cycle_period_s(self, period_s: f64) -> Result<Self, ConfigError> {
        if !(period_s.is_finite() && (1e-4..=0.1).contains(&period_s)) {
            return Err(ConfigError::Invalid {
                file: None,
                field: "control period (1 / [timing] control_rate_hz)".into(),
                value: format!("{period_s} s"),
                reason: "must be 0.1..=100 ms for the drives' 0x60C2 and 0x1006".into(),
            });
        }
        Ok(Self { cycle_period_s: period_s, ..self })
    }

    /// The cycle in microseconds, to the nearest, as 0x1006 holds it.
    #[must_use]
    pub fn cycle_period_us(&self) -> u32 {
        // In range by construction (at most 100 ms).
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let us = (self.cycle_period_s * 1e6).round().clamp(0.0, f64::from(u32::MAX)) as u32;
        us
    }

    /// The cycle as 0x60C2 holds it, `(value, index)` with `value * 10^index` s: of the
    /// representable ones (value 1..=255, index -1..=-6) the nearest, the coarsest unit among
    /// equals (5 ms: `(5, -3)`; 1/300 s: `(33, -4)`, 3.3 ms, the nearest there is).
    #[must_use]
    pub fn interpolation_period(&self) -> (u8, i8) {
        let mut best = (1u8, -3i8, f64::INFINITY);
        for index in (-6i8..=-1).rev() {
            let unit = 10f64.powi(i32::from(index));
            let value = (self.cycle_period_s / unit).round().clamp(1.0, 255.0);
            let error = (value * unit - self.cycle_period_s).abs();
            if error < best.2 - 1e-12 {
                // In 1..=255 by the clamp.
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let v = value as u8;
                best = (v, index, error);
            }
        }
        (best.0, best.1)
    }
}

/// A config that could not be read, parsed or accepted. Set-up error: carries the file, the
/// field and the value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: cannot read: {message}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        message: String,
    },
    /// Not TOML, or not the config's shape (unknown key, wrong type): the message names it.
    #[error("{}: {message}", FileName(file))]
    Parse {
        /// The file, if any.
        file: Option<PathBuf>,
        /// The parser's message.
        message: String,
    },
    /// A field with a value out of range.
    #[error("{}: {field} = {value}: {reason}", FileName(file))]
    Invalid {
        /// The file, if any.
        file: Option<PathBuf>,
        /// The field, e.g. `joint[3] (l_knee).node_id`.
        field: String,
        /// Its value.
        value: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    fn in_file(self, path: &Path) -> Self {
        match self {
            Self::Invalid { field, value, reason, .. } => {
                Self::Invalid { file: Some(path.to_path_buf()), field, value, reason }
            }
            other => other,
        }
    }
}

struct FileName<'a>(&'a Option<PathBuf>);

impl fmt::Display for FileName<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(p) => write!(f, "{}", p.display()),
            None => f.write_str("CAN config"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_configs_validate() {
        for split in [BusSplit::OneBus, BusSplit::TwoBuses] {
            for fd in [false, true] {
                let setup = CanConfig::loch(split, fd).validate().unwrap();
                assert_eq!(setup.joints[3].node.get(), 4);
                let nodes: usize = setup.buses.iter().map(|b| b.nodes).sum();
                assert_eq!(nodes, JOINT_COUNT);
            }
        }
        let two = CanConfig::loch(BusSplit::TwoBuses, false).validate().unwrap();
        assert_eq!((two.buses[0].nodes, two.buses[1].nodes), (7, 7));
        assert_eq!(two.joints[12].bus, 0);
        assert_eq!(two.joints[13].bus, 1);
    }

    #[test]
    fn toml_round_trip_and_can_table() {
        let c = CanConfig::loch(BusSplit::TwoBuses, true);
        let text = c.to_toml_string().unwrap();
        assert_eq!(CanConfig::from_toml_str(&text, None).unwrap(), c);
        let wrapped = format!(
            "[other]\nx = 1\n\n[can]\n{}",
            text.replace("[[bus]]", "[[can.bus]]")
                .replace("[[joint]]", "[[can.joint]]")
                .replace("[pdo]", "[can.pdo]")
        );
        assert_eq!(CanConfig::from_toml_str(&wrapped, None).unwrap(), c);
    }

    #[test]
    fn the_cycle_as_the_drives_hold_it() {
        let setup = CanConfig::default().validate().expect("config");
        let at = |s: f64| setup.with_cycle_period_s(s).expect("period");
        assert_eq!((at(0.005).interpolation_period(), at(0.005).cycle_period_us()), ((5, -3), 5000));
        assert_eq!(at(0.001).interpolation_period(), (1, -3));
        assert_eq!(at(0.0025).interpolation_period(), (25, -4));
        assert_eq!(at(0.1).interpolation_period(), (1, -1));
        let third = at(1.0 / 300.0);
        assert_eq!((third.interpolation_period(), third.cycle_period_us()), ((33, -4), 3333));
        assert_eq!(at(1.0 / 160.0).interpolation_period(), (63, -4), "6.25 ms: 6.3 ms the nearest");
        assert!(setup.with_cycle_period_s(0.2).is_err());
        assert!(setup.with_cycle_period_s(f64::NAN).is_err());
    }

    #[test]
    fn shipped_example_files_equal_the_built_ins() {
        let files = [
            (include_str!("../../../configs/can/one-bus.toml"), CanConfig::loch(BusSplit::OneBus, false)),
            (include_str!("../../../configs/can/two-buses.toml"), CanConfig::loch(BusSplit::TwoBuses, false)),
            (
                include_str!("../../../configs/can/two-buses-fd.toml"),
                CanConfig::loch(BusSplit::TwoBuses, true),
            ),
        ];
        for (text, built_in) in files {
            assert_eq!(CanConfig::from_toml_str(text, None).unwrap(), built_in);
        }
    }

    #[test]
    fn the_simulator_file_is_the_one_bus_config_with_tolerant_timeouts_and_the_emulated_identity() {
        let sim = CanConfig::from_toml_str(include_str!("../../../configs/can/sim.toml"), None).unwrap();
        sim.validate().unwrap();
        let tolerant = CanConfig {
            heartbeat_timeout_s: 1.0,
            hold_timeout_s: 0.5,
            sdo_timeout_s: 0.5,
            pdo_timeout_s: 0.5,
            buffer_low_fill: 2,
            buffer_high_fill: 4,
            max_command_age_s: 0.08,
            boot_timeout_s: 0.5,
            vendor_id: Some(crate::drive::EMULATED_IDENTITY.0),
            product_code: Some(crate::drive::EMULATED_IDENTITY.1),
            ..CanConfig::loch(BusSplit::OneBus, false)
        };
        assert_eq!(sim, tolerant);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let text = CanConfig::default().to_toml_string().unwrap();
        let e = CanConfig::from_toml_str(&format!("max_lod = 0.5\n{text}"), Some(Path::new("x.toml")))
            .unwrap_err();
        assert!(e.to_string().contains("max_lod"), "{e}");
        assert!(e.to_string().starts_with("x.toml"), "{e}");

        let mut c = CanConfig::default();
        c.joints[3].node_id = 0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("joint[3] (l_knee).node_id = 0"), "{e}");

        let mut c = CanConfig::default();
        c.joints[4].node_id = 1;
        assert!(c.validate().unwrap_err().to_string().contains("used twice"));

        let mut c = CanConfig::default();
        c.joints[0].bus = "can7".into();
        assert!(c.validate().unwrap_err().to_string().contains("can7"));

        let mut c = CanConfig::default();
        c.buses[0].fd = true;
        assert!(c.validate().unwrap_err().to_string().contains("data_bitrate_bps"));

        let mut c = CanConfig::default();
        c.joints[2].counts_per_rad = f64::NAN;
        assert!(c.validate().is_err());

        let mut c = CanConfig::default();
        c.joints.swap(0, 1);
        assert!(c.validate().unwrap_err().to_string().contains("must be l_hip_yaw"));

        let c = CanConfig { max_load: 1.5, ..CanConfig::default() };
        assert!(c.validate().is_err());

        let c = CanConfig { heartbeat_timeout_s: 0.05, ..CanConfig::default() };
        assert!(c.validate().is_err());
    }
}
