//! The crate's one error type, [`GaitError`].
//!
//! Every variant is `Copy` and names the offending value and the limit it broke, so a caller can
//! log it once and move on. Set-up functions (spline, polygon and cost construction) return these;
//! the per-sample functions are infallible or return the same `Copy` variants.

use thiserror::Error;

/// Why a gait building block was refused.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[non_exhaustive]
pub enum GaitError {
    /// A spline was asked for with fewer knots than it needs.
    #[error("a spline needs at least {min} knots, got {knots}")]
    TooFewKnots {
        /// Knots given (the const generic `K`).
        knots: usize,
        /// The minimum, 2.
        min: usize,
    },

    /// A knot time, position or end velocity is NaN or infinite.
    #[error("knot {index}: {quantity} is not finite")]
    NonFiniteKnot {
        /// Index of the knot (0 = start).
        index: usize,
        /// `"time"`, `"position"` or `"velocity"`.
        quantity: &'static str,
    },

    /// Knot times do not strictly increase.
    #[error(
        "knot times must strictly increase: t[{index}] = {t_s} s is not after the previous \
         knot's {previous_t_s} s"
    )]
    KnotTimesNotIncreasing {
        /// Index of the later knot (at least 1).
        index: usize,
        /// Its time.
        t_s: f64,
        /// The time of knot `index - 1`, which `t_s` must exceed.
        previous_t_s: f64,
    },

    /// The knots are finite but the derived spline is not representable in `f64` (a knot
    /// interval so short, or positions so large, that the C2 velocities overflow).
    #[error("the C2 velocity of knot {index} is not finite (knot intervals too short?)")]
    SplineNotFinite {
        /// Index of the first knot whose derived velocity is not finite.
        index: usize,
    },

    /// A duration or sample step is NaN, infinite, zero or negative.
    #[error("{name} = {value_s} s must be finite and greater than 0 s")]
    NonPositiveDuration {
        /// The parameter's name, e.g. `"duration_s"` or `"dt_s"`.
        name: &'static str,
        /// Its value.
        value_s: f64,
    },

    /// A sampled trajectory is too short for the operation.
    #[error("{samples} samples given, at least {min} needed")]
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// The minimum.
        min: usize,
    },

    /// An output buffer does not have the length of the input.
    #[error("output buffer holds {capacity} samples, the input has {samples}")]
    BufferLength {
        /// Input samples.
        samples: usize,
        /// Output buffer length.
        capacity: usize,
    },

    /// A sample of a trajectory is NaN or infinite.
    #[error("sample {index} is not finite")]
    NonFiniteSample {
        /// Index of the sample.
        index: usize,
    },

    /// The centre-of-mass height above the sole plane is not positive.
    #[error("COM height z_h = {z_h_m} m at sample {index} must be finite and greater than 0 m")]
    NonPositiveComHeight {
        /// Index of the sample.
        index: usize,
        /// The height found.
        z_h_m: f64,
    },

    /// The other foot's centre given to a double-support cost is NaN or infinite.
    #[error("other foot centre ({x_m} m, {y_m} m) is not finite")]
    NonFiniteFootCentre {
        /// x in the base-foot frame.
        x_m: f64,
        /// y in the base-foot frame.
        y_m: f64,
    },

    /// A sole rectangle side is NaN, infinite, zero or negative.
    #[error("sole {length_m} m x {width_m} m: both sides must be finite and greater than 0 m")]
    InvalidSole {
        /// Length along the foot x axis.
        length_m: f64,
        /// Width along the foot y axis.
        width_m: f64,
    },

    /// More points were given than a polygon of this capacity can take.
    #[error("{points} points exceed the polygon capacity of {capacity}")]
    TooManyPoints {
        /// Points given.
        points: usize,
        /// The polygon's capacity (the const generic `N`).
        capacity: usize,
    },

    /// A point given to a polygon operation is NaN or infinite.
    #[error("point {index} ({x_m} m, {y_m} m) is not finite")]
    NonFinitePoint {
        /// Index of the point in the input (0 for a single query point).
        index: usize,
        /// Its x.
        x_m: f64,
        /// Its y.
        y_m: f64,
    },

    /// The points span no area: fewer than 3 distinct points, or all on one line.
    #[error("degenerate polygon: the hull has {vertices} vertices, at least {min} needed")]
    DegeneratePolygon {
        /// What the hull has instead: the number of distinct points (0, 1 or 2), or 2 when
        /// 3 or more distinct points lie on one line.
        vertices: usize,
        /// The minimum, 3.
        min: usize,
    },
    /// A walking parameter outside its feasible range (derived from the robot model and the
    /// other parameters).
    #[error("{name} = {value} is outside its feasible range [{min}, {max}] {unit}")]
    ParamOutOfRange {
        /// The parameter's name, with its unit suffix (e.g. `"step_length_m"`).
        name: &'static str,
        /// The value asked for.
        value: f64,
        /// Lowest feasible value.
        min: f64,
        /// Highest feasible value.
        max: f64,
        /// The unit, e.g. `"m"`, `"s"`, `"rad"`.
        unit: &'static str,
    },

    /// A planned pose the legs cannot take.
    #[error("at t = {t_s} s: {ik}")]
    Unreachable {
        /// When, in walk time.
        t_s: f64,
        /// What the inverse kinematics said.
        ik: loch_model::IkError,
    },

    /// A planned joint speed above the joint's velocity limit.
    #[error("at t = {t_s} s: joint `{}` would move at {speed_rad_s} rad/s, its limit is {limit_rad_s} rad/s", loch_model::joint_name(*.joint))]
    JointSpeed {
        /// When, in walk time.
        t_s: f64,
        /// The joint index.
        joint: usize,
        /// The planned speed (rad/s).
        speed_rad_s: f64,
        /// The limit (rad/s).
        limit_rad_s: f64,
    },

    /// A planned walk whose cart-table ZMP comes closer to the support polygon's edge than the
    /// configured margin (negative: outside the polygon): the planner refuses it.
    #[error(
        "ZMP margin {margin_m:.4} m is below [walk] min_zmp_margin_m = {limit_m} m in {phase}, {t0_s:.2}-{t1_s:.2} s into the plan"
    )]
    Unstable {
        /// The phase with the smallest margin.
        phase: crate::phase::Phase,
        /// Its start, from the start of the plan checked (s).
        t0_s: f64,
        /// Its end, from the start of the plan checked (s).
        t1_s: f64,
        /// Its smallest margin (m).
        margin_m: f64,
        /// The configured limit (m).
        limit_m: f64,
    },

    /// A walk request that does not fit the planner's state.
    #[error("cannot {action} while {state}")]
    BadState {
        /// What was asked ("start a walk", ...).
        action: &'static str,
        /// The planner's state ("walking", ...).
        state: &'static str,
    },
}
