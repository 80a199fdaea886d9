#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod daemon;
pub mod ipc_bus;
pub mod run;

pub use ipc_bus::IpcCanBus;
