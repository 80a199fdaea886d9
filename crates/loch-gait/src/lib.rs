#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod error;
pub mod spline;
pub mod support;
pub mod zmp;

pub use error::GaitError;

/// The linear algebra crate of this API (`Vector2`, `Vector3`, `Vector6`), re-exported so a user
/// gets the same version.
pub use nalgebra;
