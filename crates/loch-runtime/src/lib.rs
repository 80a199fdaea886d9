#![doc = include_str!("../README.md")]
#![deny(unsafe_code)]

mod daemon;
mod lateness;
mod pace;
pub mod realtime;
pub mod service;

pub use daemon::{init_logging, start_daemon};
pub use lateness::{HEALTH_PERIOD_NS, Lateness, LoopReport};
pub use pace::{CountLog, Pacer, next_on_grid, spaced_on_grid};
pub use service::Notifier;
