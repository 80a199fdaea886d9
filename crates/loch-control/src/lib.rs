#![doc = include_str!("../README.md")]

pub mod balance;
pub mod config;
pub mod error;
pub mod landing;
pub mod supervisor;
pub mod tick;
pub mod zmp;

pub use balance::BalancePi;
pub use config::{ControlConfig, LandingConfig};
pub use error::{ControlError, Fault};
pub use landing::{
    ContactDetector, LandingControl, LandingPd, LandingState, LandingStep, SwingReading, latency_gain_scale,
};
pub use supervisor::{JointFeedback, SensorSample};
pub use tick::{ControlOutput, ControlState, ControlStatus, Controller};
