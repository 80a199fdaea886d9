#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod bus;
pub mod busload;
pub mod candump;
pub mod cia301;
pub mod cia402;
pub mod config;
pub mod conformance;
pub mod daemon;
pub mod drive;
pub mod ipc_bus;
pub mod loopback;
pub mod master;
pub mod run;
#[cfg(target_os = "linux")]
pub mod socketcan_bus;
pub mod transmission;

pub use bus::{BusError, CanBus, CanFrame, CanId, FrameError, SendStatus};
pub use busload::{LoadError, LoadReport, check};
pub use config::{BusSplit, CanConfig, CanSetup, ConfigError};
pub use drive::{DriveBank, DriveParams, EmulatedDrive};
pub use ipc_bus::IpcCanBus;
pub use loopback::Loopback;
pub use master::{CycleReport, JointFlags, JointState, Master};
#[cfg(target_os = "linux")]
pub use socketcan_bus::SocketCanBus;
pub use transmission::{JointLimit, TargetError, Transmission};

/// Number of walking joints (mirrors `loch_model::JOINT_COUNT`, checked in the tests).
pub const JOINTS: usize = 14;

/// Most buses a configuration may use.
pub const MAX_BUSES: usize = 4;

/// Joint names by index, the DESIGN.md joint order (mirrors `loch_model::JOINT_NAMES`).
pub const JOINT_NAMES: [&str; JOINTS] = [
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
    "waist_yaw",
    "waist_pitch",
];
