#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

mod adapt;
mod buffer;
mod error;
mod fifo;

pub use adapt::{AdaptiveConfig, DEAD_BAND_SLOTS, MAX_GAIN, PeriodAdapter};
pub use buffer::{AdaptiveBuffer, BufferStatus, FillStats, Take};
pub use error::{ConfigError, ConfigField, Interval};
pub use fifo::{Counters, Fifo};
