//! The period adapter: a PI law on the buffer fill that sets the consumer's next period.

use crate::error::{ConfigError, ConfigField, Interval};

/// Largest accepted [`AdaptiveConfig::gain`].
pub const MAX_GAIN: f64 = 0.01;

/// Half-width, in slots, of the dead band around the target fill: errors within it count as
/// zero and larger ones are reduced by it.
///
/// The fill is a whole number and flickers by a slot when the producer's and the consumer's
/// phases cross; taking half a slot off keeps the period from dithering on that quantisation
/// (with a half-integer target the two middle fills need no action at all).
pub const DEAD_BAND_SLOTS: f64 = 0.5;

/// Settings of the period adapter. See the crate docs for the law.
///
/// `Default` suits a 200 Hz actuation loop behind a 16-slot buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveConfig {
    /// Consumer period with no adjustment, in seconds. Finite, `> 0`. Default `0.005` (200 Hz).
    pub nominal_period_s: f64,
    /// Lower edge of the fill band, in items. `0 <= low_fill < high_fill`. Default `4`.
    pub low_fill: usize,
    /// Upper edge of the fill band, in items. `low_fill < high_fill <= capacity`. Default `12`.
    pub high_fill: usize,
    /// Integral gain `k_i`: fractional period change per consumer period per slot of fill error
    /// (beyond the dead band). The proportional gain follows as `k_p = 2 sqrt(k_i) - k_i`
    /// (critical damping). `(0, 0.01]`. Default `1e-4` (settling time constant about
    /// `1 / sqrt(k_i)` = 100 periods = 0.5 s at 200 Hz).
    pub gain: f64,
    /// Bound on the fractional deviation of the period from nominal: the period stays within
    /// `nominal_period_s * (1 ± max_adjust)`. `(0, 0.5)`. Default `0.05` (±5 %).
    pub max_adjust: f64,
    /// Whether to adapt at all; when `false` the period is always `nominal_period_s`.
    /// Default `true`.
    pub enabled: bool,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        Self {
            nominal_period_s: 0.005,
            low_fill: 4,
            high_fill: 12,
            gain: 1e-4,
            max_adjust: 0.05,
            enabled: true,
        }
    }
}

impl AdaptiveConfig {
    /// Checks every field against its range for a buffer of `capacity` items.
    ///
    /// The fields are checked in declaration order, `high_fill` before `low_fill` (whose range
    /// depends on it), and the first failure is returned.
    ///
    /// # Errors
    ///
    /// [`ConfigError::OutOfRange`] naming the field, its value and the allowed range.
    pub fn validate(&self, capacity: usize) -> Result<(), ConfigError> {
        check(ConfigField::NominalPeriodS, self.nominal_period_s, Interval::open(0.0, f64::INFINITY))?;
        check(ConfigField::HighFill, self.high_fill as f64, Interval::closed(1.0, capacity as f64))?;
        check(
            ConfigField::LowFill,
            self.low_fill as f64,
            Interval::closed(0.0, self.high_fill as f64 - 1.0),
        )?;
        check(ConfigField::Gain, self.gain, Interval::open_closed(0.0, MAX_GAIN))?;
        check(ConfigField::MaxAdjust, self.max_adjust, Interval::open(0.0, 0.5))?;
        Ok(())
    }

    /// The fill the law steers to: the middle of `[low_fill, high_fill]`, in items.
    #[must_use]
    pub fn target_fill(&self) -> f64 {
        (self.low_fill as f64 + self.high_fill as f64) / 2.0
    }

    /// Proportional gain `k_p = 2 sqrt(k_i) - k_i` derived from [`gain`](Self::gain), in
    /// fractional period change per slot of fill error.
    #[must_use]
    pub fn proportional_gain(&self) -> f64 {
        let ki = self.gain.max(0.0);
        2.0 * ki.sqrt() - ki
    }
}

fn check(field: ConfigField, value: f64, allowed: Interval) -> Result<(), ConfigError> {
    if allowed.contains(value) { Ok(()) } else { Err(ConfigError::OutOfRange { field, value, allowed }) }
}

/// Sets the consumer's next period from the buffer fill, once per consumer period.
///
/// Holds a validated [`AdaptiveConfig`] and the integrator state. Time is never read here: the
/// caller samples the fill, calls [`next_period_s`](Self::next_period_s) and waits the returned
/// period on its own clock.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodAdapter {
    config: AdaptiveConfig,
    /// Proportional gain, derived from `config.gain`.
    kp: f64,
    /// Integrator state, a fractional adjustment, kept within `±max_adjust`.
    integral: f64,
    /// Last fractional adjustment returned, within `±max_adjust`.
    adjust: f64,
}

impl PeriodAdapter {
    /// An adapter for a buffer of `capacity` items, with zero adjustment.
    ///
    /// # Errors
    ///
    /// The first field of `config` that [`AdaptiveConfig::validate`] refuses.
    pub fn new(config: AdaptiveConfig, capacity: usize) -> Result<Self, ConfigError> {
        config.validate(capacity)?;
        Ok(Self { config, kp: config.proportional_gain(), integral: 0.0, adjust: 0.0 })
    }

    /// Feeds the fill the consumer sees now (items held before it takes one) and returns the
    /// period to wait until the next take, in seconds.
    ///
    /// Always within `nominal_period_s * (1 ± max_adjust)`; exactly nominal when disabled.
    pub fn next_period_s(&mut self, fill: usize) -> f64 {
        if !self.config.enabled {
            self.integral = 0.0;
            self.adjust = 0.0;
            return self.config.nominal_period_s;
        }
        let max = self.config.max_adjust;
        let error = dead_band(fill as f64 - self.config.target_fill(), DEAD_BAND_SLOTS);
        // Too full (error > 0): shorten the period, i.e. take faster.
        let integrated = (self.integral - self.config.gain * error).max(-max).min(max);
        let raw = integrated - self.kp * error;
        // Anti-windup: do not integrate further into a saturated output.
        let winding_up =
            (raw > max && integrated > self.integral) || (raw < -max && integrated < self.integral);
        if !winding_up {
            self.integral = integrated;
        }
        self.adjust = (self.integral - self.kp * error).max(-max).min(max);
        self.period_s()
    }

    /// Current fractional adjustment: the period is `nominal_period_s * (1 + adjust)`.
    /// Negative means the consumer runs faster than nominal.
    #[must_use]
    pub const fn adjust(&self) -> f64 {
        self.adjust
    }

    /// Current actuation period in seconds, as last returned by
    /// [`next_period_s`](Self::next_period_s) (nominal before the first call).
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.config.nominal_period_s * (1.0 + self.adjust)
    }

    /// Current actuation frequency in hertz, `1 / period_s`.
    #[must_use]
    pub fn frequency_hz(&self) -> f64 {
        1.0 / self.period_s()
    }

    /// Integrator state, a fractional adjustment within `±max_adjust`.
    #[must_use]
    pub const fn integral(&self) -> f64 {
        self.integral
    }

    /// The validated config.
    #[must_use]
    pub const fn config(&self) -> &AdaptiveConfig {
        &self.config
    }

    /// Turns adaptation on or off; turning it off also drops the integrator state.
    pub fn set_enabled(&mut self, enabled: bool) {
        self.config.enabled = enabled;
        if !enabled {
            self.reset();
        }
    }

    /// Back to zero adjustment and an empty integrator.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.adjust = 0.0;
    }
}

/// `error` with `width` taken off its magnitude, zero inside `±width`.
fn dead_band(error: f64, width: f64) -> f64 {
    if error > width {
        error - width
    } else if error < -width {
        error + width
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(config: AdaptiveConfig, capacity: usize) -> ConfigError {
        match config.validate(capacity) {
            Err(error) => error,
            Ok(()) => panic!("{config:?} accepted for capacity {capacity}"),
        }
    }

    /// The error names `field`, carries `value`, and its message shows both and the range.
    fn assert_names(error: ConfigError, field: ConfigField, value: f64) {
        assert_eq!(error.field(), field, "{error}");
        let ConfigError::OutOfRange { value: got, allowed, .. } = error;
        assert!(got == value || (got.is_nan() && value.is_nan()), "{error}");
        let message = error.to_string();
        assert!(message.contains(field.name()), "{message}");
        assert!(message.contains(&value.to_string()), "{message}");
        assert!(message.contains(&allowed.to_string()), "{message}");
    }

    #[test]
    fn default_is_valid_for_sixteen_slots_and_200_hz() {
        let config = AdaptiveConfig::default();
        assert_eq!(config.validate(16), Ok(()));
        assert!((1.0 / config.nominal_period_s - 200.0).abs() < 1e-9);
        assert!((config.target_fill() - 8.0).abs() < 1e-12);
        // 12 > 11: the default does not fit a smaller buffer.
        assert_names(refused(config, 11), ConfigField::HighFill, 12.0);
    }

    #[test]
    fn each_bad_field_is_named() {
        let ok = AdaptiveConfig::default();
        for bad in [0.0, -0.005, f64::NAN, f64::INFINITY] {
            let error = refused(AdaptiveConfig { nominal_period_s: bad, ..ok }, 16);
            assert_names(error, ConfigField::NominalPeriodS, bad);
        }
        for bad in [0, 17] {
            assert_names(
                refused(AdaptiveConfig { high_fill: bad, ..ok }, 16),
                ConfigField::HighFill,
                bad as f64,
            );
        }
        for bad in [12, 13] {
            let error = refused(AdaptiveConfig { low_fill: bad, ..ok }, 16);
            assert_names(error, ConfigField::LowFill, bad as f64);
            assert_eq!(
                error,
                ConfigError::OutOfRange {
                    field: ConfigField::LowFill,
                    value: bad as f64,
                    allowed: Interval::closed(0.0, 11.0)
                }
            );
        }
        for bad in [0.0, -1e-4, 0.011, f64::NAN] {
            assert_names(refused(AdaptiveConfig { gain: bad, ..ok }, 16), ConfigField::Gain, bad);
        }
        for bad in [0.0, 0.5, -0.05, f64::INFINITY] {
            assert_names(refused(AdaptiveConfig { max_adjust: bad, ..ok }, 16), ConfigField::MaxAdjust, bad);
        }
    }

    #[test]
    fn range_edges() {
        let ok = AdaptiveConfig::default();
        let edges = [
            AdaptiveConfig { low_fill: 0, high_fill: 1, ..ok },
            AdaptiveConfig { high_fill: 16, ..ok },
            AdaptiveConfig { low_fill: 11, ..ok },
            AdaptiveConfig { gain: MAX_GAIN, ..ok },
            AdaptiveConfig { max_adjust: 0.499, ..ok },
            AdaptiveConfig { nominal_period_s: 1e-6, ..ok },
        ];
        for config in edges {
            assert_eq!(config.validate(16), Ok(()), "{config:?}");
        }
    }

    #[test]
    fn message_reads_well() {
        let error = refused(AdaptiveConfig { max_adjust: 0.7, ..AdaptiveConfig::default() }, 16);
        assert_eq!(
            error.to_string(),
            "adaptive buffer config: max_adjust = 0.7 is outside the allowed range (0, 0.5)"
        );
    }

    #[test]
    fn full_buffer_shortens_and_empty_buffer_lengthens_the_period() {
        let mut adapter = PeriodAdapter::new(AdaptiveConfig::default(), 16).expect("default is valid");
        assert!((adapter.period_s() - 0.005).abs() < 1e-15);
        assert!(adapter.next_period_s(8) == 0.005, "on target: nominal");
        assert!(adapter.next_period_s(11) < 0.005);
        assert!(adapter.adjust() < 0.0);
        adapter.reset();
        assert!(adapter.next_period_s(5) > 0.005);
        assert!(adapter.frequency_hz() < 200.0);
    }

    #[test]
    fn one_step_matches_the_law() {
        let config = AdaptiveConfig::default();
        let mut adapter = PeriodAdapter::new(config, 16).expect("default is valid");
        // fill 10: error 2 - 0.5 dead band = 1.5 slots.
        let period_s = adapter.next_period_s(10);
        let ki = config.gain;
        let kp = 2.0 * ki.sqrt() - ki;
        let expected = -(ki + kp) * 1.5;
        assert!((adapter.adjust() - expected).abs() < 1e-15, "{} vs {expected}", adapter.adjust());
        assert!((adapter.integral() + ki * 1.5).abs() < 1e-15);
        assert!((period_s - 0.005 * (1.0 + expected)).abs() < 1e-15);
        // Inside the dead band the integral holds and the proportional part vanishes.
        adapter.next_period_s(8);
        assert!((adapter.adjust() + ki * 1.5).abs() < 1e-15);
    }

    #[test]
    fn output_is_bounded_for_any_fill() {
        let config = AdaptiveConfig::default();
        let mut adapter = PeriodAdapter::new(config, 16).expect("default is valid");
        let (low_s, high_s) = (0.005 * 0.95, 0.005 * 1.05);
        for fill in [0, 16, usize::MAX, 0, usize::MAX, 8] {
            for _ in 0..1000 {
                let period_s = adapter.next_period_s(fill);
                assert!((low_s - 1e-15..=high_s + 1e-15).contains(&period_s), "{period_s} at fill {fill}");
                assert!(adapter.integral().abs() <= config.max_adjust);
            }
        }
    }

    #[test]
    fn no_windup_while_saturated() {
        let config = AdaptiveConfig::default();
        let mut adapter = PeriodAdapter::new(config, 16).expect("default is valid");
        // Empty for 10 s: the output sits at +max_adjust the whole time ...
        for _ in 0..2000 {
            adapter.next_period_s(0);
            assert!((adapter.adjust() - config.max_adjust).abs() < 1e-15);
        }
        // ... but the integrator did not charge up, so back on target the period is nominal
        // at once instead of staying long for hundreds of periods.
        assert!(adapter.integral().abs() < 1e-12, "integral {}", adapter.integral());
        assert!((adapter.next_period_s(8) - 0.005).abs() < 1e-12);
    }

    #[test]
    fn disabled_is_nominal() {
        let config = AdaptiveConfig { enabled: false, ..AdaptiveConfig::default() };
        let mut adapter = PeriodAdapter::new(config, 16).expect("valid");
        for fill in [0, 4, 12, 16] {
            assert!(adapter.next_period_s(fill) == 0.005);
            assert!(adapter.adjust() == 0.0);
        }
        let mut adapter = PeriodAdapter::new(AdaptiveConfig::default(), 16).expect("valid");
        adapter.next_period_s(16);
        assert!(adapter.adjust() < 0.0);
        adapter.set_enabled(false);
        assert!(adapter.adjust() == 0.0 && adapter.integral() == 0.0);
        assert!(adapter.next_period_s(16) == 0.005);
    }

    #[test]
    fn dead_band_shape() {
        assert!(dead_band(0.4, 0.5) == 0.0);
        assert!(dead_band(-0.5, 0.5) == 0.0);
        assert!((dead_band(2.0, 0.5) - 1.5).abs() < 1e-15);
        assert!((dead_band(-2.0, 0.5) + 1.5).abs() < 1e-15);
    }
}
