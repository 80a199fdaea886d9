//! Actuator space <-> joint space: [`Transmission`] (radians <-> encoder counts) and the
//! joint position limits enforced again at the bus edge ([`JointLimit`], [`check_target`]).
//!
//! ```text
//! counts = round(sign * counts_per_rad * q_rad) + zero_offset_counts
//! q_rad  = sign * (counts - zero_offset_counts) / counts_per_rad
//! ```

use serde::{Deserialize, Serialize};

/// One joint's transmission between joint angle and drive position counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transmission {
    /// Encoder counts per radian of joint angle (> 0, finite).
    pub counts_per_rad: f64,
    /// +1 when counts grow with the joint angle, -1 when they fall.
    pub sign: i8,
    /// Counts at joint angle zero.
    pub zero_offset_counts: i32,
}

/// Why a joint target was refused at the bus edge. `Copy`: made and reported per cycle.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TargetError {
    /// NaN or infinite.
    #[error("target {0} rad is not finite")]
    NotFinite(f64),
    /// Below the joint's lower limit.
    #[error("target {value} rad is below the lower limit {limit} rad")]
    BelowLower {
        /// The target (rad).
        value: f64,
        /// The limit (rad).
        limit: f64,
    },
    /// Above the joint's upper limit.
    #[error("target {value} rad is above the upper limit {limit} rad")]
    AboveUpper {
        /// The target (rad).
        value: f64,
        /// The limit (rad).
        limit: f64,
    },
    /// The count value does not fit an i32.
    #[error("target {0} rad does not fit the drive's i32 position counts")]
    CountsOverflow(f64),
}

impl Transmission {
    /// An identity-signed transmission with no offset.
    #[must_use]
    pub const fn new(counts_per_rad: f64) -> Self {
        Self { counts_per_rad, sign: 1, zero_offset_counts: 0 }
    }

    /// Whether the parameters are usable: `counts_per_rad` finite and > 0, `sign` ±1.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.counts_per_rad.is_finite() && self.counts_per_rad > 0.0 && (self.sign == 1 || self.sign == -1)
    }

    /// Drive counts of joint angle `q_rad`.
    ///
    /// # Errors
    /// [`TargetError::NotFinite`], [`TargetError::CountsOverflow`].
    pub fn to_counts(&self, q_rad: f64) -> Result<i32, TargetError> {
        if !q_rad.is_finite() {
            return Err(TargetError::NotFinite(q_rad));
        }
        let counts =
            (f64::from(self.sign) * self.counts_per_rad * q_rad).round() + f64::from(self.zero_offset_counts);
        if !(counts >= f64::from(i32::MIN) && counts <= f64::from(i32::MAX)) {
            return Err(TargetError::CountsOverflow(q_rad));
        }
        // In range and integral (round() of a finite value plus an integer): exact.
        #[allow(clippy::cast_possible_truncation)]
        Ok(counts as i32)
    }

    /// Joint angle (rad) of drive counts. Finite for a valid transmission.
    #[must_use]
    pub fn to_rad(&self, counts: i32) -> f64 {
        f64::from(self.sign) * (f64::from(counts) - f64::from(self.zero_offset_counts)) / self.counts_per_rad
    }
}

/// A joint's position limits (rad), `lower <= upper`, e.g. from the URDF.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimit {
    /// Lowest angle (rad).
    pub lower_rad: f64,
    /// Highest angle (rad).
    pub upper_rad: f64,
}

impl From<loch_model::JointLimits> for JointLimit {
    /// The position range of a model's joint.
    fn from(l: loch_model::JointLimits) -> Self {
        Self::new(l.lower_rad, l.upper_rad)
    }
}

impl JointLimit {
    /// `[lower, upper]`.
    #[must_use]
    pub const fn new(lower_rad: f64, upper_rad: f64) -> Self {
        Self { lower_rad, upper_rad }
    }

    /// Whether both ends are finite and `lower <= upper`.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.lower_rad.is_finite() && self.upper_rad.is_finite() && self.lower_rad <= self.upper_rad
    }

    /// Whether `q_rad` lies in `[lower, upper]` (false for NaN).
    #[must_use]
    pub fn contains(&self, q_rad: f64) -> bool {
        q_rad >= self.lower_rad && q_rad <= self.upper_rad
    }
}

impl From<(f64, f64)> for JointLimit {
    fn from((lower_rad, upper_rad): (f64, f64)) -> Self {
        Self { lower_rad, upper_rad }
    }
}

/// The bus-edge check of one joint target: finite, inside the limits, representable in
/// counts. Returns the counts to send.
///
/// # Errors
/// The first failed check, as a [`TargetError`].
pub fn check_target(q_rad: f64, limit: &JointLimit, transmission: &Transmission) -> Result<i32, TargetError> {
    if !q_rad.is_finite() {
        return Err(TargetError::NotFinite(q_rad));
    }
    if q_rad < limit.lower_rad {
        return Err(TargetError::BelowLower { value: q_rad, limit: limit.lower_rad });
    }
    if q_rad > limit.upper_rad {
        return Err(TargetError::AboveUpper { value: q_rad, limit: limit.upper_rad });
    }
    transmission.to_counts(q_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_radians() {
        let t = Transmission { counts_per_rad: 1000.0, sign: -1, zero_offset_counts: 500 };
        assert_eq!(t.to_counts(0.0), Ok(500));
        assert_eq!(t.to_counts(1.0), Ok(-500));
        assert_eq!(t.to_counts(-0.0015), Ok(502)); // 1.5 rounds away from zero
        assert!((t.to_rad(-500) - 1.0).abs() < 1e-12);
        assert!(matches!(t.to_counts(f64::NAN), Err(TargetError::NotFinite(_))));
        assert!(matches!(t.to_counts(f64::INFINITY), Err(TargetError::NotFinite(_))));
        assert!(matches!(t.to_counts(3e6), Err(TargetError::CountsOverflow(_))));
        let big = Transmission::new(1.0);
        assert_eq!(big.to_counts(2_147_483_647.0), Ok(i32::MAX));
        assert!(big.to_counts(2_147_483_648.0).is_err());
        assert_eq!(big.to_counts(-2_147_483_648.0), Ok(i32::MIN));
        assert!(!Transmission { sign: 0, ..big }.is_valid());
        assert!(!Transmission::new(0.0).is_valid());
        assert!(!Transmission::new(f64::NAN).is_valid());
    }

    #[test]
    fn limits_are_checked_before_conversion() {
        let t = Transmission::new(1000.0);
        let l = JointLimit::new(-1.0, 1.0);
        assert_eq!(check_target(0.5, &l, &t), Ok(500));
        assert_eq!(check_target(1.0, &l, &t), Ok(1000));
        assert_eq!(check_target(1.01, &l, &t), Err(TargetError::AboveUpper { value: 1.01, limit: 1.0 }));
        assert_eq!(check_target(-2.0, &l, &t), Err(TargetError::BelowLower { value: -2.0, limit: -1.0 }));
        assert!(matches!(check_target(f64::NAN, &l, &t), Err(TargetError::NotFinite(_))));
        assert!(!JointLimit::new(1.0, -1.0).is_valid());
        assert!(!JointLimit::new(f64::NEG_INFINITY, 1.0).is_valid());
    }
}
