//! The crate's one error type: a rejected [`AdaptiveConfig`](crate::AdaptiveConfig).

use std::fmt;

/// A field of [`AdaptiveConfig`](crate::AdaptiveConfig), named in a [`ConfigError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ConfigField {
    /// `nominal_period_s`.
    NominalPeriodS,
    /// `low_fill`.
    LowFill,
    /// `high_fill`.
    HighFill,
    /// `gain`.
    Gain,
    /// `max_adjust`.
    MaxAdjust,
}

impl ConfigField {
    /// The field's name as written in the struct and in the config file.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::NominalPeriodS => "nominal_period_s",
            Self::LowFill => "low_fill",
            Self::HighFill => "high_fill",
            Self::Gain => "gain",
            Self::MaxAdjust => "max_adjust",
        }
    }
}

impl fmt::Display for ConfigField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An interval of allowed values, each end open or closed.
///
/// An open upper end at `f64::INFINITY` means "any finite value"; NaN lies in no interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Whether `min` itself is allowed.
    pub min_inclusive: bool,
    /// Upper end.
    pub max: f64,
    /// Whether `max` itself is allowed.
    pub max_inclusive: bool,
}

impl Interval {
    /// `[min, max]`.
    #[must_use]
    pub const fn closed(min: f64, max: f64) -> Self {
        Self { min, min_inclusive: true, max, max_inclusive: true }
    }

    /// `(min, max)`.
    #[must_use]
    pub const fn open(min: f64, max: f64) -> Self {
        Self { min, min_inclusive: false, max, max_inclusive: false }
    }

    /// `(min, max]`.
    #[must_use]
    pub const fn open_closed(min: f64, max: f64) -> Self {
        Self { min, min_inclusive: false, max, max_inclusive: true }
    }

    /// Whether `value` lies in the interval (never true for NaN).
    #[must_use]
    pub fn contains(&self, value: f64) -> bool {
        let above = if self.min_inclusive { value >= self.min } else { value > self.min };
        let below = if self.max_inclusive { value <= self.max } else { value < self.max };
        above && below
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let open = if self.min_inclusive { '[' } else { '(' };
        let close = if self.max_inclusive { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", self.min, self.max)
    }
}

/// Why an [`AdaptiveConfig`](crate::AdaptiveConfig) was refused.
///
/// Returned at set-up by [`AdaptiveConfig::validate`](crate::AdaptiveConfig::validate) and the
/// constructors; nothing in the per-period path returns an error.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A field lies outside its allowed range.
    ///
    /// For `low_fill` and `high_fill` the range depends on the other field and on the buffer
    /// capacity (`low_fill < high_fill <= capacity`); integer values are reported as `f64`.
    OutOfRange {
        /// The offending field.
        field: ConfigField,
        /// Its value.
        value: f64,
        /// The values it may take, given the rest of the config.
        allowed: Interval,
    },
}

impl ConfigError {
    /// The field the error is about.
    #[must_use]
    pub const fn field(&self) -> ConfigField {
        match self {
            Self::OutOfRange { field, .. } => *field,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutOfRange { field, value, allowed } => {
                write!(f, "adaptive buffer config: {field} = {value} is outside the allowed range {allowed}")
            }
        }
    }
}

impl std::error::Error for ConfigError {}
