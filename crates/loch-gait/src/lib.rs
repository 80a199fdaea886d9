#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod error;
pub mod evaluate;
pub mod imaginary;
pub mod params;
pub mod phase;
pub mod planner;
pub mod sets;
pub mod spline;
pub mod support;
pub mod zmp;

pub use error::GaitError;
pub use evaluate::{CheckReport, PhaseReport, TickRecord, WalkCheck, WalkEvaluation, evaluate_walk};
pub use params::{GaitLimits, ParamRange, PlannerConfig, SwingLanding, WalkParam, WalkParams};
pub use phase::{Phase, PhaseKind, Role};
pub use planner::{GaitPlanner, GaitSample, Landing, WalkState};
pub use sets::{ParamSet, ParamSets};

/// The linear algebra crate of this API (`Vector2`, `Vector3`, `Vector6`), re-exported so a user
/// gets the same version.
pub use nalgebra;
