#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

/// One walking parameter. The discriminant is its index: in [`WalkParam::ALL`], in the wire's
/// parameter array, in every per-parameter array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum WalkParam {
    /// Step length l_s (m), forward: 0 steps in place. Walking backwards is not supported
    /// (the planner's range starts at 0), so a negative length is refused where a request
    /// enters, on the wire as in the planner.
    StepLengthM = 0,
    /// Step width w_s (m).
    StepWidthM = 1,
    /// Step height h_s (m).
    StepHeightM = 2,
    /// Pelvis height h_p (m).
    PelvisHeightM = 3,
    /// Lateral pelvis magnitude m_p (m).
    PelvisLateralM = 4,
    /// Single-support time (s).
    SspS = 5,
    /// Double-support time (s).
    DspS = 6,
    /// Turn per step (rad) (positive: to the left).
    TurnRad = 7,
}

/// The number of walking parameters.
pub const COUNT: usize = 8;

/// A row of the table.
struct Row {
    name: &'static str,
    unit: &'static str,
    flag: &'static str,
    description: &'static str,
    default: f64,
    wire_range: (f64, f64),
}

/// The table, in index order: the one place the parameters are written.
const TABLE: [Row; COUNT] = [
    Row {
        name: "step_length_m",
        unit: "m",
        flag: "step-length",
        description: "l_s: forward distance between the ankles in double support",
        default: 0.10,
        wire_range: (0.0, 1.0),
    },
    Row {
        name: "step_width_m",
        unit: "m",
        flag: "step-width",
        description: "w_s: lateral distance between the ankles",
        default: 0.18,
        wire_range: (0.0, 1.0),
    },
    Row {
        name: "step_height_m",
        unit: "m",
        flag: "step-height",
        description: "h_s: swing ankle height at mid-swing",
        default: 0.04,
        wire_range: (0.0, 0.5),
    },
    Row {
        name: "pelvis_height_m",
        unit: "m",
        flag: "pelvis-height",
        description: "h_p: pelvis height above the base ankle",
        default: 0.70,
        wire_range: (0.0, 2.0),
    },
    Row {
        name: "pelvis_lateral_m",
        unit: "m",
        flag: "pelvis-lateral",
        description: "m_p: lateral pelvis offset from the carry ankle at mid single support, towards the swing side",
        default: 0.017,
        wire_range: (0.0, 0.5),
    },
    Row {
        name: "ssp_s",
        unit: "s",
        flag: "ssp",
        description: "Single support time",
        default: 0.9,
        wire_range: (0.01, 10.0),
    },
    Row {
        name: "dsp_s",
        unit: "s",
        flag: "dsp",
        description: "Double support time",
        default: 0.7,
        wire_range: (0.01, 10.0),
    },
    Row {
        name: "turn_rad",
        unit: "rad",
        flag: "turn",
        description: "Change of heading per step, positive to the left",
        default: 0.0,
        wire_range: (-core::f64::consts::PI, core::f64::consts::PI),
    },
];

impl WalkParam {
    /// Every parameter in index order.
    pub const ALL: [Self; COUNT] = [
        Self::StepLengthM,
        Self::StepWidthM,
        Self::StepHeightM,
        Self::PelvisHeightM,
        Self::PelvisLateralM,
        Self::SspS,
        Self::DspS,
        Self::TurnRad,
    ];

    const fn row(self) -> &'static Row {
        &TABLE[self as usize]
    }

    /// The index (in [`ALL`](Self::ALL), on the wire, in per-parameter arrays).
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The configuration key and trace field, e.g. `"step_length_m"` (the unit in the name).
    #[must_use]
    pub const fn name(self) -> &'static str {
        self.row().name
    }

    /// The SI unit of the value.
    #[must_use]
    pub const fn unit(self) -> &'static str {
        self.row().unit
    }

    /// The command-line option without its dashes, e.g. `"ssp"` for `--ssp`.
    #[must_use]
    pub const fn flag(self) -> &'static str {
        self.row().flag
    }

    /// What the parameter is, in a line, the unit apart.
    #[must_use]
    pub const fn description(self) -> &'static str {
        self.row().description
    }

    /// The default (`configs/loch.toml` ships the same value).
    #[must_use]
    pub const fn default_value(self) -> f64 {
        self.row().default
    }

    /// The plausibility range `[min, max]` a request on the wire must meet (the robot's
    /// ranges, narrower, are loch-gait's).
    #[must_use]
    pub const fn wire_range(self) -> (f64, f64) {
        self.row().wire_range
    }

    /// `value` if it is finite and within [`wire_range`](Self::wire_range).
    ///
    /// # Errors
    /// [`ParamError::OutOfRange`], naming the parameter, the value and the range.
    pub fn check(self, value: f64) -> Result<f64, ParamError> {
        let (min, max) = self.wire_range();
        if value.is_finite() && (min..=max).contains(&value) {
            Ok(value)
        } else {
            Err(ParamError::OutOfRange { param: self, value })
        }
    }

    /// The parameter whose [`name`](Self::name) is `name`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The parameter whose [`flag`](Self::flag) is `flag`.
    #[must_use]
    pub fn from_flag(flag: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.flag() == flag)
    }
}

/// Every [`WalkParam::name`], in index order (for "expected one of" messages).
pub const NAMES: [&str; COUNT] = {
    let mut names = [""; COUNT];
    let mut i = 0;
    while i < COUNT {
        names[i] = TABLE[i].name;
        i += 1;
    }
    names
};

/// Why a value for a walking parameter was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// Not finite, or outside the parameter's [`WalkParam::wire_range`].
    #[error(
        "{param} = {value} {unit} is outside [{min}, {max}] {unit}",
        unit = param.unit(),
        min = param.wire_range().0,
        max = param.wire_range().1
    )]
    OutOfRange {
        /// The parameter.
        param: WalkParam,
        /// The value given.
        value: f64,
    },
}

/// New values for some of the walking parameters; the others keep theirs. Every value it
/// holds is finite and within its parameter's [`WalkParam::wire_range`]: it is made by
/// [`with`](Self::with) or [`from_array`](Self::from_array), which refuse any other.
///
/// On the wire and in traces "not given" is NaN ([`to_array`](Self::to_array)); here it is
/// `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParamChanges([Option<f64>; COUNT]);

impl ParamChanges {
    /// No change.
    pub const NONE: Self = Self([None; COUNT]);

    /// These changes and `param` set to `value`.
    ///
    /// # Errors
    /// [`ParamError::OutOfRange`] for a value outside the parameter's wire range.
    pub fn with(mut self, param: WalkParam, value: f64) -> Result<Self, ParamError> {
        self.0[param.index()] = Some(param.check(value)?);
        Ok(self)
    }

    /// The new value of `param`, or `None` to keep the current one.
    #[must_use]
    pub const fn get(&self, param: WalkParam) -> Option<f64> {
        self.0[param.index()]
    }

    /// The parameters given, with their values, in index order.
    pub fn given(&self) -> impl Iterator<Item = (WalkParam, f64)> + '_ {
        WalkParam::ALL.into_iter().filter_map(|p| self.get(p).map(|v| (p, v)))
    }

    /// The wire and trace form: each value in index order, NaN where none is given.
    #[must_use]
    pub fn to_array(&self) -> [f64; COUNT] {
        self.0.map(|v| v.unwrap_or(f64::NAN))
    }

    /// From the wire and trace form: NaN is "not given".
    ///
    /// # Errors
    /// [`ParamError::OutOfRange`] for the first other value that is not finite or outside
    /// its parameter's wire range.
    pub fn from_array(values: &[f64; COUNT]) -> Result<Self, ParamError> {
        WalkParam::ALL
            .into_iter()
            .zip(values)
            .filter(|(_, v)| !v.is_nan())
            .try_fold(Self::NONE, |changes, (p, &v)| changes.with(p, v))
    }
}

impl core::fmt::Display for WalkParam {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_is_the_position_and_names_flags_are_unique() {
        for (i, p) in WalkParam::ALL.into_iter().enumerate() {
            assert_eq!(p.index(), i);
            assert_eq!(WalkParam::from_name(p.name()), Some(p));
            assert_eq!(WalkParam::from_flag(p.flag()), Some(p));
            assert!(p.name().ends_with(&format!("_{}", p.unit())), "{p}: the unit in the name");
            let (lo, hi) = p.wire_range();
            assert!(lo <= p.default_value() && p.default_value() <= hi, "{p}: default in range");
        }
        assert_eq!(NAMES.len(), COUNT);
        assert_eq!(WalkParam::from_name("step_length"), None);
    }

    #[test]
    fn changes_hold_only_values_within_their_range() {
        let c = ParamChanges::NONE.with(WalkParam::SspS, 0.8).unwrap();
        assert_eq!((c.get(WalkParam::SspS), c.get(WalkParam::DspS)), (Some(0.8), None));
        assert_eq!(c.given().collect::<Vec<_>>(), vec![(WalkParam::SspS, 0.8)]);
        let wire = c.to_array();
        assert!(wire[WalkParam::DspS.index()].is_nan());
        assert_eq!(ParamChanges::from_array(&wire), Ok(c));
        // Outside the range, or not finite: refused, naming the parameter, value and range.
        let e = ParamChanges::NONE.with(WalkParam::StepLengthM, -0.1).unwrap_err();
        assert_eq!(e.to_string(), "step_length_m = -0.1 m is outside [0, 1] m");
        for bad in [f64::INFINITY, f64::NEG_INFINITY, 10.5] {
            let mut wire = [f64::NAN; COUNT];
            wire[WalkParam::SspS.index()] = bad;
            let e = ParamChanges::from_array(&wire).unwrap_err();
            assert_eq!(e, ParamError::OutOfRange { param: WalkParam::SspS, value: bad });
        }
    }
}
