//! Errors: [`ControlError`] for set-up, and the `Copy` [`Fault`] that ends in a safe stop.

use loch_model::{IkError, joint_name};

/// Why the controller could not be set up, or a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A `[control]` or `[landing]` value out of its range.
    #[error("[{section}] {name} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// The section.
        section: &'static str,
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
    },
    /// A period that is not a positive finite number.
    #[error("control period {period_s} s must be positive and finite")]
    BadPeriod {
        /// The period (s).
        period_s: f64,
    },
    /// The planner refused (parameters out of range, not standing, ...).
    #[error(transparent)]
    Gait(#[from] loch_gait::GaitError),
    /// A walk was asked for while the controller holds a safe stop.
    #[error("refused: in safe stop ({0}); clear the fault first")]
    InFault(Fault),
}

/// Why the controller went to its safe stop: it holds the last valid posture and reports
/// this. `Copy`, so the tick hands it on without allocating.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Fault {
    /// No sensor frame newer than the allowed age.
    #[error("sensor data stale: {age_s} s old, limit {limit_s} s")]
    StaleSensor {
        /// Age of the newest frame (s).
        age_s: f64,
        /// Limit (s).
        limit_s: f64,
    },
    /// A sensor value that is NaN, infinite or outside its physical range.
    #[error("sensor value invalid: {field} = {value}")]
    InvalidSensor {
        /// Which value.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The joint state is stale or invalid.
    #[error("joint state invalid or stale: {field} = {value}")]
    InvalidJointState {
        /// Which value.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// A drive reported a fault (heartbeat lost, EMCY, drive fault, bus-off).
    #[error("drive fault on joint `{}` (code {code:#06x})", joint_name(*.joint))]
    DriveFault {
        /// The joint index.
        joint: usize,
        /// The fault code.
        code: u16,
    },
    /// The inverse kinematics found no solution for the commanded poses.
    #[error("inverse kinematics: {0}")]
    Ik(IkError),
    /// The trunk tilted beyond the limit.
    #[error("trunk tilt {tilt_rad} rad exceeds {limit_rad} rad")]
    Tilt {
        /// Tilt from vertical (rad).
        tilt_rad: f64,
        /// Limit (rad).
        limit_rad: f64,
    },
    /// The swing foot found no floor within its continued descent.
    #[error("no floor contact {overdue_s} s after the planned landing")]
    NoContact {
        /// How long past the planned landing (s).
        overdue_s: f64,
    },
    /// The operator asked for an emergency stop.
    #[error("stop requested by the operator")]
    Operator,
}
