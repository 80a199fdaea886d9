//! Small checks shared by the messages' `validate` functions, and the plausibility limits.
//!
//! The limits are wire sanity bounds, orders of magnitude beyond what the robot can do: they
//! catch corrupt or garbage data at the process boundary. The robot's real limits (joint
//! ranges, sensor ranges, walking parameter bounds) come from the config and are checked by the
//! daemons.

use crate::error::{MsgError, Problem};

/// Largest accepted force magnitude component (N) (force/torque and sole sensors).
pub const MAX_FORCE_N: f64 = 1.0e5;
/// Largest accepted torque component (N m).
pub const MAX_TORQUE_NM: f64 = 1.0e4;
/// Largest accepted roll, pitch or yaw magnitude (rad).
pub const MAX_ANGLE_RAD: f64 = core::f64::consts::PI;
/// Largest accepted angular rate magnitude (rad/s).
pub const MAX_RATE_RAD_S: f64 = 100.0;
/// Largest accepted joint angle magnitude (rad) (one turn).
pub const MAX_JOINT_RAD: f64 = core::f64::consts::TAU;
/// Largest accepted period or jitter (s).
pub const MAX_PERIOD_S: f64 = 1.0;
/// The largest lateness a [`LoopHealth`](crate::LoopHealth) carries (s); a longer one is
/// reported as this.
pub const MAX_LATENESS_S: f64 = 3600.0;
/// Largest accepted position magnitude in {W} (m) (ZMP, centre of mass).
pub const MAX_POSITION_M: f64 = 1.0e4;
/// Largest accepted ZMP margin magnitude (m).
pub const MAX_MARGIN_M: f64 = 10.0;

#[derive(Clone, Copy)]
pub(crate) struct Checker {
    pub(crate) message: &'static str,
}

impl Checker {
    pub(crate) const fn err(self, field: &'static str, index: Option<u8>, problem: Problem) -> MsgError {
        MsgError { message: self.message, field, index, problem }
    }

    /// Finite and within `[min, max]`.
    pub(crate) fn range(
        self,
        field: &'static str,
        index: Option<u8>,
        value: f64,
        min: f64,
        max: f64,
    ) -> Result<(), MsgError> {
        if !value.is_finite() {
            return Err(self.err(field, index, Problem::NotFinite(value)));
        }
        if value < min || value > max {
            return Err(self.err(field, index, Problem::OutOfRange { value, min, max }));
        }
        Ok(())
    }

    /// Every element finite and within `[-max_abs, max_abs]`.
    pub(crate) fn all_within(
        self,
        field: &'static str,
        values: &[f64],
        max_abs: f64,
    ) -> Result<(), MsgError> {
        for (i, &v) in values.iter().enumerate() {
            self.range(field, Some(index(i)), v, -max_abs, max_abs)?;
        }
        Ok(())
    }

    /// A valid enum code.
    pub(crate) fn code<T: TryFrom<u8>>(
        self,
        field: &'static str,
        index: Option<u8>,
        value: u8,
    ) -> Result<T, MsgError> {
        T::try_from(value).map_err(|_| self.err(field, index, Problem::InvalidCode(value)))
    }

    /// No flag bits outside `known`.
    pub(crate) fn flags(self, field: &'static str, value: u32, known: u32) -> Result<(), MsgError> {
        if value & !known != 0 {
            return Err(self.err(field, None, Problem::UnknownFlags { value, known }));
        }
        Ok(())
    }

    /// Every byte zero.
    pub(crate) fn zeros(self, field: &'static str, bytes: &[u8], first_index: usize) -> Result<(), MsgError> {
        match bytes.iter().position(|&b| b != 0) {
            Some(i) => Err(self.err(
                field,
                Some(index(first_index + i)),
                Problem::NotZero(bytes.get(i).copied().unwrap_or(0)),
            )),
            None => Ok(()),
        }
    }
}

/// Array indices in messages are below 256 (the largest array has 64 elements).
pub(crate) fn index(i: usize) -> u8 {
    u8::try_from(i).unwrap_or(u8::MAX)
}
