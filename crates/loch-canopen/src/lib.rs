#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod bus;
pub mod busload;
pub mod candump;
pub mod cia301;
pub mod cia402;
pub mod config;
pub mod conformance;
pub mod drive;
pub mod loopback;
pub mod master;
pub mod pdo;
#[cfg(target_os = "linux")]
pub mod socketcan_bus;
pub mod transmission;

pub use bus::{BusError, CanBus, CanFrame, CanId, FrameError, SendStatus};
pub use busload::{LoadError, LoadReport, check};
pub use config::{BusSplit, CanConfig, CanSetup, ConfigError};
pub use drive::{DriveBank, DriveParams, EmulatedDrive};
pub use loopback::Loopback;
pub use master::{CycleReport, JointFlags, JointReport, Master};
#[cfg(target_os = "linux")]
pub use socketcan_bus::SocketCanBus;
pub use transmission::{JointLimit, TargetError, Transmission};

/// Most buses a configuration may use.
pub const MAX_BUSES: usize = 4;
