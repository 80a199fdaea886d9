//! Walking parameters and their feasible ranges, derived from the robot model.

use crate::error::GaitError;
use crate::zmp::STANDARD_GRAVITY_M_S2;
use loch_model::{RobotModel, Side};
pub use loch_params::WalkParam;
use serde::{Deserialize, Serialize};

/// The walking parameters of Section III.B that the user sets, also while walking (a change
/// takes effect at the next phase boundary).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WalkParams {
    /// l_s: forward distance between the ankles in double support (m). Each full step moves
    /// the swing foot by twice this; the robot advances this much per step.
    pub step_length_m: f64,
    /// w_s: lateral distance between the ankles (m).
    pub step_width_m: f64,
    /// h_s: height of the swing ankle at mid-swing (m), Eq 2.
    pub step_height_m: f64,
    /// h_p: pelvis height above the base ankle (m), Eq 2.
    pub pelvis_height_m: f64,
    /// m_p: lateral offset of the pelvis from the carry ankle at mid single support, towards
    /// the swing side (m), Eq 2. Smaller means more sway over the carry foot.
    pub pelvis_lateral_m: f64,
    /// Single support time t3 - t1 (s).
    pub ssp_s: f64,
    /// Double support time t1 (s).
    pub dsp_s: f64,
    /// Change of heading per step (rad), positive to the left: curved paths.
    pub turn_rad: f64,
}

impl Default for WalkParams {
    /// Each parameter's [`WalkParam::default_value`].
    fn default() -> Self {
        let mut p = Self {
            step_length_m: 0.0,
            step_width_m: 0.0,
            step_height_m: 0.0,
            pelvis_height_m: 0.0,
            pelvis_lateral_m: 0.0,
            ssp_s: 0.0,
            dsp_s: 0.0,
            turn_rad: 0.0,
        };
        for param in WalkParam::ALL {
            *p.get_mut(param) = param.default_value();
        }
        p
    }
}

/// One parameter's feasible range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParamRange {
    /// The parameter's name.
    pub name: &'static str,
    /// Lowest value.
    pub min: f64,
    /// Highest value.
    pub max: f64,
    /// Unit.
    pub unit: &'static str,
}

/// What the model allows: leg reach, hip spacing, sole size, hip yaw limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitLimits {
    /// Hip centre to ankle, fully stretched (m).
    pub leg_reach_m: f64,
    /// How far the hip centre sits below the pelvis origin (m).
    pub hip_drop_m: f64,
    /// Lateral distance between the hip centres (m).
    pub hip_spacing_m: f64,
    /// Ankle height above the sole plane (m).
    pub ankle_height_m: f64,
    /// Sole length (m).
    pub sole_length_m: f64,
    /// Sole width (m).
    pub sole_width_m: f64,
    /// Largest turn per step the hip yaw joints allow (rad).
    pub max_turn_rad: f64,
}

/// Fraction of the leg reach the planner uses at most (keeps the knee off the singular
/// straight pose).
pub const MAX_REACH_FRACTION: f64 = 0.97;
/// Fraction of the leg reach the planner uses at least (keeps the knee inside its limit).
pub const MIN_REACH_FRACTION: f64 = 0.55;
/// Clearance between the soles in the narrowest stance (m).
pub const SOLE_CLEARANCE_M: f64 = 0.02;

impl GaitLimits {
    /// The limits of a robot model.
    #[must_use]
    pub fn from_model(model: &RobotModel) -> Self {
        let l = model.leg(Side::Left);
        let r = model.leg(Side::Right);
        let sole = model.sole(Side::Left);
        let yaw_span = |k: usize| model.limits[k].upper_rad.min(-model.limits[k].lower_rad);
        Self {
            leg_reach_m: (l.thigh_m + l.shank_m).min(r.thigh_m + r.shank_m),
            hip_drop_m: -l.hip_pv_m.z,
            hip_spacing_m: l.hip_pv_m.y - r.hip_pv_m.y,
            ankle_height_m: sole.ankle_height_m(),
            sole_length_m: sole.length_m,
            sole_width_m: sole.width_m,
            // Each hip yaw takes half of the turn; keep a quarter of its span in reserve.
            max_turn_rad: (1.5 * yaw_span(0).min(yaw_span(6))).clamp(0.0, 0.5),
        }
    }
}

impl WalkParams {
    /// The value of `param`.
    #[must_use]
    pub fn get(&self, param: WalkParam) -> f64 {
        match param {
            WalkParam::StepLengthM => self.step_length_m,
            WalkParam::StepWidthM => self.step_width_m,
            WalkParam::StepHeightM => self.step_height_m,
            WalkParam::PelvisHeightM => self.pelvis_height_m,
            WalkParam::PelvisLateralM => self.pelvis_lateral_m,
            WalkParam::SspS => self.ssp_s,
            WalkParam::DspS => self.dsp_s,
            WalkParam::TurnRad => self.turn_rad,
        }
    }

    /// The field of `param`, to set.
    pub fn get_mut(&mut self, param: WalkParam) -> &mut f64 {
        match param {
            WalkParam::StepLengthM => &mut self.step_length_m,
            WalkParam::StepWidthM => &mut self.step_width_m,
            WalkParam::StepHeightM => &mut self.step_height_m,
            WalkParam::PelvisHeightM => &mut self.pelvis_height_m,
            WalkParam::PelvisLateralM => &mut self.pelvis_lateral_m,
            WalkParam::SspS => &mut self.ssp_s,
            WalkParam::DspS => &mut self.dsp_s,
            WalkParam::TurnRad => &mut self.turn_rad,
        }
    }

    /// ω = sqrt(g / z_c) of the cart-table model, with z_c the pelvis height above the floor.
    #[must_use]
    pub fn omega_rad_s(&self, limits: &GaitLimits) -> f64 {
        (STANDARD_GRAVITY_M_S2 / (self.pelvis_height_m + limits.ankle_height_m).max(0.05)).sqrt()
    }

    /// The largest lateral offset m_p that still lets the pelvis cross over in double support.
    #[must_use]
    pub fn max_pelvis_lateral_m(&self, limits: &GaitLimits) -> f64 {
        let c = (self.omega_rad_s(limits) * self.ssp_s / 2.0).cosh();
        0.9 * self.step_width_m / (2.0 * c)
    }

    /// The feasible range of every parameter, given the others (the ranges of step length,
    /// step height and pelvis offset depend on the pelvis height, step width and SSP time).
    #[must_use]
    pub fn ranges(&self, limits: &GaitLimits) -> [ParamRange; loch_params::COUNT] {
        let reach_max = MAX_REACH_FRACTION * limits.leg_reach_m;
        let reach_min = MIN_REACH_FRACTION * limits.leg_reach_m;
        let hip_height = (self.pelvis_height_m - limits.hip_drop_m).max(0.0);
        let lateral = ((self.step_width_m - limits.hip_spacing_m) / 2.0).abs();
        let horizontal =
            (reach_max * reach_max - hip_height * hip_height - lateral * lateral).max(0.0).sqrt();
        let width_min = limits.sole_width_m + SOLE_CLEARANCE_M;
        let range =
            |p: WalkParam, min: f64, max: f64| ParamRange { name: p.name(), min, max, unit: p.unit() };
        [
            range(WalkParam::StepLengthM, 0.0, horizontal),
            range(WalkParam::StepWidthM, width_min, limits.hip_spacing_m + 0.3 * limits.leg_reach_m),
            range(WalkParam::StepHeightM, 0.0, (hip_height - reach_min).clamp(0.0, 0.2)),
            range(WalkParam::PelvisHeightM, limits.hip_drop_m + reach_min, limits.hip_drop_m + reach_max),
            range(WalkParam::PelvisLateralM, 0.0, self.max_pelvis_lateral_m(limits)),
            range(WalkParam::SspS, 0.3, 5.0),
            range(WalkParam::DspS, 0.1, 5.0),
            range(WalkParam::TurnRad, -limits.max_turn_rad, limits.max_turn_rad),
        ]
    }

    /// The values in [`WalkParam`] order (that of [`WalkParams::ranges`]).
    #[must_use]
    pub fn values(&self) -> [f64; loch_params::COUNT] {
        WalkParam::ALL.map(|p| self.get(p))
    }

    /// Refuses a parameter set with any value outside its feasible range (or not finite),
    /// naming the parameter, its value and the range. The independent parameters (pelvis
    /// height, step width, times) are checked before the ones whose range they set.
    pub fn validate(&self, limits: &GaitLimits) -> Result<(), GaitError> {
        let values = self.values();
        for (k, v) in values.iter().enumerate() {
            if !v.is_finite() {
                let r = self.ranges(limits)[k];
                return Err(GaitError::ParamOutOfRange {
                    name: r.name,
                    value: *v,
                    min: r.min,
                    max: r.max,
                    unit: r.unit,
                });
            }
        }
        let ranges = self.ranges(limits);
        for k in [3usize, 1, 5, 6, 0, 2, 4, 7] {
            let (r, v) = (ranges[k], values[k]);
            if !(v >= r.min && v <= r.max) {
                return Err(GaitError::ParamOutOfRange {
                    name: r.name,
                    value: v,
                    min: r.min,
                    max: r.max,
                    unit: r.unit,
                });
            }
        }
        Ok(())
    }
}

/// Planner settings that are not walking parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Duration of the start phase, from standing to the first single support (s).
    pub start_s: f64,
    /// Duration of the stop phase, from the closing step to standing (s).
    pub stop_s: f64,
    /// Plan relative to the imaginary foot (Section III.D) after each landing.
    pub imaginary_foot: bool,
    /// Fraction of the swing in which the swing foot only rises, before it moves forward,
    /// sideways or turns: its toe clears a step's riser before it moves toward it. The
    /// horizontal motion then follows the swing spline in the rest of the swing.
    pub swing_lift_fraction: f64,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self { start_s: 1.2, stop_s: 1.2, imaginary_foot: true, swing_lift_fraction: 0.1 }
    }
}

impl PlannerConfig {
    /// Refuses non-finite or out-of-range durations, naming the field.
    pub fn validate(&self) -> Result<(), GaitError> {
        for (name, value) in [("start_s", self.start_s), ("stop_s", self.stop_s)] {
            if !(0.2..=10.0).contains(&value) {
                return Err(GaitError::ParamOutOfRange { name, value, min: 0.2, max: 10.0, unit: "s" });
            }
        }
        let lift = self.swing_lift_fraction;
        if !(0.0..=0.4).contains(&lift) {
            return Err(GaitError::ParamOutOfRange {
                name: "swing_lift_fraction",
                value: lift,
                min: 0.0,
                max: 0.4,
                unit: "",
            });
        }
        Ok(())
    }
}

/// How a swing foot comes down: the part of `[landing]` that shapes the plan (the whole
/// section is `loch_control::LandingConfig`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingLanding {
    /// Height above its planned landing from which the swing foot comes straight down at
    /// `descent_m_s` (m); 0: the swing spline lands the foot at rest. A foot that meets the
    /// floor early (a hump) then meets it slowly: what the actuation path still drives it down
    /// by after the contact is sensed is this speed times the path's latency. The approach
    /// takes at most half of single support (it is steeper when it would take longer).
    pub approach_m: f64,
    /// Speed of the approach, and of the descent past the planned landing while a landing
    /// waits for firm contact (m/s).
    pub descent_m_s: f64,
    /// How far below its planned landing a swing foot may descend (m).
    pub max_extra_m: f64,
    /// Single support ends on firm sole contact ([`crate::GaitPlanner::land`]), the foot
    /// descending past its planned landing until then; false: it ends on time at the planned
    /// landing.
    pub on_contact: bool,
}

impl Default for SwingLanding {
    fn default() -> Self {
        Self { approach_m: 0.0, descent_m_s: 0.05, max_extra_m: 0.03, on_contact: false }
    }
}

impl SwingLanding {
    /// Each number with its range and unit: (key, value, min, max, unit).
    #[must_use]
    pub fn ranges(&self) -> [(&'static str, f64, f64, f64, &'static str); 3] {
        [
            ("approach_m", self.approach_m, 0.0, 0.05, "m"),
            ("descent_m_s", self.descent_m_s, 0.01, 0.5, "m/s"),
            ("max_extra_m", self.max_extra_m, 0.0, 0.1, "m"),
        ]
    }

    /// Refuses a value outside its range (or not a number), naming it.
    pub fn validate(&self) -> Result<(), GaitError> {
        for (name, value, min, max, unit) in self.ranges() {
            if !(value >= min && value <= max) {
                return Err(GaitError::ParamOutOfRange { name, value, min, max, unit });
            }
        }
        Ok(())
    }

    /// The longest a landing may wait for contact past its planned end: the continued
    /// descent's depth over its speed (s).
    #[must_use]
    pub fn max_overdue_s(&self) -> f64 {
        self.max_extra_m / self.descent_m_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> GaitLimits {
        GaitLimits::from_model(&loch_model::nominal().expect("nominal"))
    }

    #[test]
    fn defaults_and_paper_runs_are_feasible() {
        let l = limits();
        WalkParams::default().validate(&l).expect("defaults");
        for step in [0.10, 0.30] {
            let p = WalkParams { step_length_m: step, ssp_s: 0.9, dsp_s: 0.7, ..WalkParams::default() };
            p.validate(&l).expect("paper run");
        }
    }

    #[test]
    fn refusals_name_value_and_range() {
        let l = limits();
        let p = WalkParams { step_length_m: 0.6, ..WalkParams::default() };
        match p.validate(&l) {
            Err(GaitError::ParamOutOfRange { name: "step_length_m", value, min, max, unit: "m" }) => {
                assert_eq!(value, 0.6);
                assert_eq!(min, 0.0);
                assert!(max > 0.3 && max < 0.45, "{max}");
            }
            other => panic!("{other:?}"),
        }
        let p = WalkParams { dsp_s: -0.1, ..WalkParams::default() };
        let msg = p.validate(&l).expect_err("negative time").to_string();
        assert!(msg.contains("dsp_s = -0.1"), "{msg}");
        let p = WalkParams { ssp_s: f64::NAN, ..WalkParams::default() };
        assert!(p.validate(&l).expect_err("NaN").to_string().contains("ssp_s = NaN"));
        let p = WalkParams { step_width_m: 0.10, ..WalkParams::default() };
        assert!(p.validate(&l).expect_err("feet overlap").to_string().contains("step_width_m"));
        let p = WalkParams { pelvis_lateral_m: 0.09, ..WalkParams::default() };
        assert!(p.validate(&l).expect_err("no crossing").to_string().contains("pelvis_lateral_m"));
    }
}
