//! Cart-table ZMP (paper Eqs 3-4) and the stability costs J1..J4 (Eqs 5-7).
//!
//! All positions are in the **sole frame** of the current base foot: the base-foot frame
//! ({RF} in phases 1-2, {LF} in phases 3-4) moved down from the ankle to the floor under it.
//! x and y are the base-foot frame's; z is the height above the sole plane, so the COM's z is
//! the cart-table height z_h (not the height above the ankle: add the ankle height to a COM
//! expressed in {RF} or {LF}).
//!
//! - [`cart_table_zmp`]: Eqs 3-4 for one sample with a known COM acceleration.
//! - [`second_differences`], [`ZmpSamples`]: a fixed-step differentiator for a sampled COM
//!   trajectory and the ZMP of every sample.
//! - [`PhaseCost`], [`CostAccumulator`], [`phase_cost`]: the integrands of J1..J4 and their
//!   trapezoid-rule integral over the samples of a phase.
//!
//! Nothing here allocates; the differentiator reads the caller's slice.

use nalgebra::{SVector, Vector2, Vector3};

use crate::error::GaitError;

/// Standard gravity g in m/s² (the conventional value, CGPM 1901), used in Eqs 3-4.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.806_65;

/// The fewest samples the differentiator accepts: one central second difference needs three.
pub const MIN_DIFFERENTIATOR_SAMPLES: usize = 3;

/// Cart-table ZMP (Eqs 3-4): `zmp_xy = com_xy - (z_h / g) * com_acc_xy`.
///
/// `com_xy_m` and `com_acc_xy_m_s2` are the horizontal COM position and acceleration, `z_h_m`
/// the COM height above the sole plane, all in the sole frame. The result is in the same frame.
/// No checks: NaN in, NaN out.
#[must_use]
pub fn cart_table_zmp(com_xy_m: Vector2<f64>, com_acc_xy_m_s2: Vector2<f64>, z_h_m: f64) -> Vector2<f64> {
    com_xy_m - com_acc_xy_m_s2 * (z_h_m / STANDARD_GRAVITY_M_S2)
}

/// Second time derivative of a trajectory sampled every `dt_s`, written to `out`.
///
/// Interior samples use the central second difference `(x[i-1] - 2 x[i] + x[i+1]) / dt²`. The
/// two end samples use the one-sided four-point formula
/// `(2 x[0] - 5 x[1] + 4 x[2] - x[3]) / dt²` (and its mirror at the end), which is second-order
/// accurate like the central one, so a phase is differentiated from its own samples only and an
/// acceleration jump at a phase boundary is not smeared into it. With exactly three samples all
/// three get the one central value. Error: about `dt²/12 x''''` inside, `11 dt²/12 x''''` at
/// the ends.
///
/// # Errors
///
/// [`GaitError::NonPositiveDuration`] for a bad `dt_s`; [`GaitError::TooFewSamples`] for fewer
/// than [`MIN_DIFFERENTIATOR_SAMPLES`]; [`GaitError::BufferLength`] unless
/// `out.len() == samples.len()`; [`GaitError::NonFiniteSample`] naming the first NaN or infinite
/// sample (`out` is then unspecified).
pub fn second_differences<const D: usize>(
    samples: &[SVector<f64, D>],
    dt_s: f64,
    out: &mut [SVector<f64, D>],
) -> Result<(), GaitError> {
    let inv_dt2 = check_step(dt_s)?;
    check_length(samples.len())?;
    if out.len() != samples.len() {
        return Err(GaitError::BufferLength { samples: samples.len(), capacity: out.len() });
    }
    for (index, (slot, sample)) in out.iter_mut().zip(samples).enumerate() {
        if !sample.iter().all(|x| x.is_finite()) {
            return Err(GaitError::NonFiniteSample { index });
        }
        *slot = second_difference_at(samples, index, inv_dt2)
            .ok_or(GaitError::TooFewSamples { samples: samples.len(), min: MIN_DIFFERENTIATOR_SAMPLES })?;
    }
    Ok(())
}

/// `1 / dt²` for a valid sample step.
fn check_step(dt_s: f64) -> Result<f64, GaitError> {
    if dt_s.is_finite() && dt_s > 0.0 {
        Ok(1.0 / (dt_s * dt_s))
    } else {
        Err(GaitError::NonPositiveDuration { name: "dt_s", value_s: dt_s })
    }
}

fn check_length(samples: usize) -> Result<(), GaitError> {
    if samples < MIN_DIFFERENTIATOR_SAMPLES {
        Err(GaitError::TooFewSamples { samples, min: MIN_DIFFERENTIATOR_SAMPLES })
    } else {
        Ok(())
    }
}

/// The second difference at sample `i` (see [`second_differences`]); `None` if `i` is out of
/// range or there are fewer than 3 samples.
fn second_difference_at<const D: usize>(
    x: &[SVector<f64, D>],
    i: usize,
    inv_dt2: f64,
) -> Option<SVector<f64, D>> {
    let n = x.len();
    if n < MIN_DIFFERENTIATOR_SAMPLES || i >= n {
        return None;
    }
    // Written in first differences, so a constant trajectory gives exactly zero:
    // x0 - 2 x1 + x2 = (x0 - x1) - (x1 - x2),
    // 2 x0 - 5 x1 + 4 x2 - x3 = 2 (x0 - x1) - 3 (x1 - x2) + (x2 - x3).
    let central = |a: &SVector<f64, D>, b: &SVector<f64, D>, c: &SVector<f64, D>| (a - b) - (b - c);
    let one_sided = |a: &SVector<f64, D>, b: &SVector<f64, D>, c: &SVector<f64, D>, d: &SVector<f64, D>| {
        (a - b) * 2.0 - (b - c) * 3.0 + (c - d)
    };
    let d = if n == 3 {
        central(x.first()?, x.get(1)?, x.get(2)?)
    } else if i == 0 {
        one_sided(x.first()?, x.get(1)?, x.get(2)?, x.get(3)?)
    } else if i == n - 1 {
        one_sided(x.get(n - 1)?, x.get(n - 2)?, x.get(n - 3)?, x.get(n - 4)?)
    } else {
        central(x.get(i - 1)?, x.get(i)?, x.get(i + 1)?)
    };
    Some(d * inv_dt2)
}

/// The cart-table ZMP of every sample of a COM trajectory: an iterator that differentiates the
/// slice on the fly (no buffer).
///
/// The samples are COM positions in the sole frame (x, y, and z = z_h above the sole plane),
/// `dt_s` apart. Sample `i` yields [`cart_table_zmp`] of its x, y, the second difference of
/// [`second_differences`] and its own z as z_h (the paper's z_h is constant; a gait whose
/// pelvis height moves gets the instantaneous height, the vertical acceleration is ignored as in
/// Eqs 3-4).
#[derive(Debug, Clone)]
pub struct ZmpSamples<'a> {
    com_sole_m: &'a [Vector3<f64>],
    inv_dt2: f64,
    index: usize,
}

impl<'a> ZmpSamples<'a> {
    /// The ZMP trajectory of `com_sole_m` sampled every `dt_s`.
    ///
    /// Validates the whole slice once, so iteration cannot fail.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonPositiveDuration`] for a bad `dt_s`; [`GaitError::TooFewSamples`] for
    /// fewer than [`MIN_DIFFERENTIATOR_SAMPLES`]; [`GaitError::NonFiniteSample`] and
    /// [`GaitError::NonPositiveComHeight`] naming the first bad sample.
    pub fn new(com_sole_m: &'a [Vector3<f64>], dt_s: f64) -> Result<Self, GaitError> {
        let inv_dt2 = check_step(dt_s)?;
        check_length(com_sole_m.len())?;
        for (index, com) in com_sole_m.iter().enumerate() {
            if !com.iter().all(|x| x.is_finite()) {
                return Err(GaitError::NonFiniteSample { index });
            }
            if com.z <= 0.0 {
                return Err(GaitError::NonPositiveComHeight { index, z_h_m: com.z });
            }
        }
        Ok(Self { com_sole_m, inv_dt2, index: 0 })
    }
}

impl Iterator for ZmpSamples<'_> {
    type Item = Vector2<f64>;

    fn next(&mut self) -> Option<Vector2<f64>> {
        let com = self.com_sole_m.get(self.index)?;
        let acc = second_difference_at(self.com_sole_m, self.index, self.inv_dt2)?;
        self.index += 1;
        Some(cart_table_zmp(com.xy(), acc.xy(), com.z))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.com_sole_m.len().saturating_sub(self.index);
        (left, Some(left))
    }
}

impl ExactSizeIterator for ZmpSamples<'_> {}

/// The integrand of one phase's stability cost, in m² (the squared distance of the ZMP to its
/// expected place).
///
/// - Single support, J2 = J4 (Eq 5): the ZMP relative to the carry (= base) foot centre, which
///   is the sole frame's origin: `x² + y²`.
/// - Double support, J1 (Eq 6) and J3 (Eq 7): the squared distance of the ZMP to the line
///   through the base foot centre (the origin) and the other foot centre `(x_o, y_o)`:
///   `(x y_o - x_o y)² / (x_o² + y_o²)`. J1 has the left foot as the other foot (base right),
///   J3 the right (base left); the formula is the same.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseCost {
    /// Unit vector from the base foot centre to the other foot centre; `None` for single support
    /// and for coincident feet.
    line_direction: Option<Vector2<f64>>,
}

impl PhaseCost {
    /// J2 / J4 (Eq 5): distance to the base foot centre.
    #[must_use]
    pub const fn single_support() -> Self {
        Self { line_direction: None }
    }

    /// J1 / J3 (Eqs 6-7): distance to the line from the base foot centre (the origin) to
    /// `other_foot_xy_m`, the other foot's centre in the sole frame.
    ///
    /// If the two centres coincide (`x_o² + y_o² == 0`, tested as `hypot(x_o, y_o) == 0` so that
    /// tiny offsets do not underflow to it) no line is defined; the cost then falls back to the
    /// squared distance to that common point, i.e. the single-support integrand, which is the
    /// limit of "stay between the feet" as the feet merge.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonFiniteFootCentre`] if a coordinate is NaN or infinite.
    pub fn double_support(other_foot_xy_m: Vector2<f64>) -> Result<Self, GaitError> {
        let (x_m, y_m) = (other_foot_xy_m.x, other_foot_xy_m.y);
        if !(x_m.is_finite() && y_m.is_finite()) {
            return Err(GaitError::NonFiniteFootCentre { x_m, y_m });
        }
        let distance_m = x_m.hypot(y_m);
        let line_direction = (distance_m > 0.0).then(|| Vector2::new(x_m / distance_m, y_m / distance_m));
        Ok(Self { line_direction })
    }

    /// Unit vector along the double-support line, `None` for single support (or coincident
    /// feet, see [`PhaseCost::double_support`]).
    #[must_use]
    pub const fn line_direction(&self) -> Option<Vector2<f64>> {
        self.line_direction
    }

    /// The integrand at one ZMP sample, in m². NaN in, NaN out.
    #[must_use]
    pub fn integrand_m2(&self, zmp_xy_m: Vector2<f64>) -> f64 {
        match self.line_direction {
            None => zmp_xy_m.x * zmp_xy_m.x + zmp_xy_m.y * zmp_xy_m.y,
            Some(u) => {
                let d = zmp_xy_m.x * u.y - zmp_xy_m.y * u.x;
                d * d
            }
        }
    }
}

/// Trapezoid-rule integral of a [`PhaseCost`] over ZMP samples a fixed step apart.
///
/// Push the samples of a phase in order; [`value_m2_s`](Self::value_m2_s) is
/// `dt (f_0/2 + f_1 + ... + f_{n-2} + f_{n-1}/2)` in m²·s, where f is the integrand, so n
/// samples cover `(n - 1) dt` seconds. Plain data, `Copy`, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostAccumulator {
    cost: PhaseCost,
    dt_s: f64,
    sum_m2: f64,
    first_m2: f64,
    last_m2: f64,
    samples: usize,
}

impl CostAccumulator {
    /// An empty integral of `cost` with sample step `dt_s`.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonPositiveDuration`] unless `dt_s` is finite and positive.
    pub fn new(cost: PhaseCost, dt_s: f64) -> Result<Self, GaitError> {
        check_step(dt_s)?;
        Ok(Self { cost, dt_s, sum_m2: 0.0, first_m2: 0.0, last_m2: 0.0, samples: 0 })
    }

    /// Adds the next ZMP sample (sole frame). A NaN sample makes the value NaN.
    pub fn push(&mut self, zmp_xy_m: Vector2<f64>) {
        let f = self.cost.integrand_m2(zmp_xy_m);
        if self.samples == 0 {
            self.first_m2 = f;
        }
        self.last_m2 = f;
        self.sum_m2 += f;
        self.samples += 1;
    }

    /// The integral so far, in m²·s; 0 for fewer than two samples.
    #[must_use]
    pub fn value_m2_s(&self) -> f64 {
        if self.samples < 2 { 0.0 } else { self.dt_s * (self.sum_m2 - 0.5 * (self.first_m2 + self.last_m2)) }
    }

    /// Samples pushed since construction or the last [`reset`](Self::reset).
    #[must_use]
    pub const fn samples(&self) -> usize {
        self.samples
    }

    /// Time covered so far, `(samples - 1) dt`, in seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        // Sample counts stay far below 2^53, so the conversion is exact.
        #[allow(clippy::cast_precision_loss)]
        let intervals = self.samples.saturating_sub(1) as f64;
        intervals * self.dt_s
    }

    /// The cost being integrated.
    #[must_use]
    pub const fn cost(&self) -> PhaseCost {
        self.cost
    }

    /// Empties the integral, keeping the cost and the step.
    pub fn reset(&mut self) {
        self.sum_m2 = 0.0;
        self.first_m2 = 0.0;
        self.last_m2 = 0.0;
        self.samples = 0;
    }
}

/// The stability cost (J1..J4, in m²·s) of one phase from its sampled COM trajectory: the ZMP of
/// every sample ([`ZmpSamples`]) integrated with the trapezoid rule ([`CostAccumulator`]).
///
/// `com_sole_m` holds the phase's COM positions in the sole frame (z = z_h), from the phase
/// start to its end inclusive, `dt_s` apart.
///
/// # Errors
///
/// As [`ZmpSamples::new`].
pub fn phase_cost(com_sole_m: &[Vector3<f64>], dt_s: f64, cost: PhaseCost) -> Result<f64, GaitError> {
    let mut acc = CostAccumulator::new(cost, dt_s)?;
    for zmp in ZmpSamples::new(com_sole_m, dt_s)? {
        acc.push(zmp);
    }
    Ok(acc.value_m2_s())
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f64 = 1e-3;

    /// 701 samples (0.7 s at 1 kHz) of a COM at rest at `(x, y, z_h)`.
    fn at_rest(x: f64, y: f64, z_h: f64) -> [Vector3<f64>; 701] {
        [Vector3::new(x, y, z_h); 701]
    }

    #[test]
    fn zmp_of_com_at_rest_is_the_com() {
        let com = at_rest(0.03, -0.02, 0.85);
        let zmps = ZmpSamples::new(&com, DT_S).expect("valid samples");
        assert_eq!(zmps.len(), com.len());
        for zmp in zmps {
            assert_eq!(zmp, Vector2::new(0.03, -0.02));
        }
        assert_eq!(cart_table_zmp(Vector2::new(1.0, 2.0), Vector2::zeros(), 0.8), Vector2::new(1.0, 2.0));
    }

    #[test]
    fn cart_table_formula() {
        // A COM accelerating forward at g / 2 from z_h = 0.8 m puts the ZMP 0.4 m behind it.
        let zmp = cart_table_zmp(
            Vector2::new(0.1, 0.0),
            Vector2::new(STANDARD_GRAVITY_M_S2 / 2.0, -STANDARD_GRAVITY_M_S2),
            0.8,
        );
        assert!((zmp - Vector2::new(-0.3, 0.8)).amax() < 1e-15, "{zmp:?}");
    }

    /// Sway amplitudes (m), COM height (m) and angular frequency (rad/s) of the test sinusoid.
    const SWAY_A_M: f64 = 0.04;
    const SWAY_B_M: f64 = 0.09;
    const SWAY_Z_H_M: f64 = 0.85;
    const SWAY_OMEGA: f64 = std::f64::consts::TAU / 1.6;

    /// A sway x = A sin(ωt), y = B cos(ωt) at constant height: the analytic ZMP is
    /// (1 + z_h ω² / g) times the COM.
    fn sway(n: usize, dt_s: f64) -> ([Vector3<f64>; 1601], [Vector2<f64>; 1601]) {
        let w = SWAY_OMEGA;
        let gain = 1.0 + SWAY_Z_H_M * w * w / STANDARD_GRAVITY_M_S2;
        let mut com = [Vector3::zeros(); 1601];
        let mut zmp = [Vector2::zeros(); 1601];
        for i in 0..n {
            let t = 0.3 + dt_s * i as f64;
            com[i] = Vector3::new(SWAY_A_M * (w * t).sin(), SWAY_B_M * (w * t).cos(), SWAY_Z_H_M);
            zmp[i] = com[i].xy() * gain;
        }
        (com, zmp)
    }

    /// Largest ZMP error (m) of the differentiated sway, interior samples and the two ends.
    fn max_zmp_error(n: usize, dt_s: f64) -> (f64, f64) {
        let (com, exact) = sway(n, dt_s);
        let zmps = ZmpSamples::new(&com[..n], dt_s).expect("valid samples");
        let mut interior: f64 = 0.0;
        let mut ends: f64 = 0.0;
        for (i, (z, e)) in zmps.zip(&exact[..n]).enumerate() {
            let err = (z - e).amax();
            if i == 0 || i == n - 1 {
                ends = ends.max(err);
            } else {
                interior = interior.max(err);
            }
        }
        (interior, ends)
    }

    #[test]
    fn sinusoid_zmp_matches_analytic_to_stated_tolerance() {
        // 1 kHz over 1.6 s. Truncation error of the acceleration: dt²/12 max|x''''| inside,
        // 11 dt²/12 max|x''''| at the one-sided ends, with max|x''''| = B ω⁴; the ZMP error is
        // z_h / g times that: 1.5e-7 m inside, 1.7e-6 m at the ends. Allowed: 10 % above the
        // bound plus 1e-10 m of rounding.
        let dt_s = 1e-3;
        let x4 = SWAY_B_M * SWAY_OMEGA.powi(4);
        let scale = SWAY_Z_H_M / STANDARD_GRAVITY_M_S2 * dt_s * dt_s / 12.0 * x4;
        let (interior, ends) = max_zmp_error(1601, dt_s);
        assert!(interior <= 1.1 * scale + 1e-10, "interior ZMP error {interior:e} m > {scale:e}");
        assert!(ends <= 1.1 * 11.0 * scale + 1e-10, "end ZMP error {ends:e} m");
        // And the bound is not vacuous: the error is of its order.
        assert!(interior > 0.5 * scale, "interior ZMP error {interior:e} m suspiciously small");
    }

    #[test]
    fn differentiator_is_second_order_inside_and_at_the_ends() {
        // Halving the step over the same 1.6 s quarters the error, interior and ends alike.
        let (interior_coarse, ends_coarse) = max_zmp_error(161, 1e-2);
        let (interior_fine, ends_fine) = max_zmp_error(321, 5e-3);
        let r_in = interior_coarse / interior_fine;
        let r_end = ends_coarse / ends_fine;
        assert!((3.5..4.5).contains(&r_in), "interior ratio {r_in}");
        assert!((3.5..4.5).contains(&r_end), "end ratio {r_end}");
    }

    #[test]
    fn second_differences_of_a_parabola_are_exact() {
        // x = 3 t² - t: x'' = 6 everywhere, including the one-sided ends.
        let mut x = [SVector::<f64, 1>::zeros(); 10];
        for (i, xi) in x.iter_mut().enumerate() {
            let t = 0.1 * i as f64;
            xi[0] = 3.0 * t * t - t;
        }
        let mut out = [SVector::<f64, 1>::zeros(); 10];
        second_differences(&x, 0.1, &mut out).expect("valid");
        for a in out {
            assert!((a[0] - 6.0).abs() < 1e-9, "{a}");
        }
        let mut three = [SVector::<f64, 1>::zeros(); 3];
        second_differences(&x[..3], 0.1, &mut three).expect("valid");
        assert!(three.iter().all(|a| (a[0] - 6.0).abs() < 1e-9));
    }

    #[test]
    fn constant_offset_costs_offset_squared_times_duration() {
        // 701 samples at 1 kHz = 0.7 s with the ZMP 3 cm forward, 4 cm left: J = 0.05² * 0.7.
        let com = at_rest(0.03, 0.04, 0.85);
        let j = phase_cost(&com, DT_S, PhaseCost::single_support()).expect("valid");
        assert!((j - 0.0025 * 0.7).abs() < 1e-15, "J = {j}");
    }

    #[test]
    fn trapezoid_weights_the_end_samples_by_half() {
        // ZMP x = t on [0, 1]: the trapezoid rule gives 1/3 + dt²/6 for ∫ t² dt exactly.
        let mut acc = CostAccumulator::new(PhaseCost::single_support(), 0.01).expect("valid");
        for i in 0..=100 {
            acc.push(Vector2::new(0.01 * f64::from(i), 0.0));
        }
        assert_eq!(acc.samples(), 101);
        assert!((acc.duration_s() - 1.0).abs() < 1e-15);
        let expected = 1.0 / 3.0 + 1e-4 / 6.0;
        assert!((acc.value_m2_s() - expected).abs() < 1e-14, "{}", acc.value_m2_s());
        acc.reset();
        assert_eq!(acc.value_m2_s(), 0.0);
        acc.push(Vector2::new(1.0, 0.0));
        assert_eq!(acc.value_m2_s(), 0.0, "a single sample spans no time");
    }

    #[test]
    fn dsp_cost_on_the_line_is_zero() {
        // Left foot 0.1 m ahead and 0.18 m left of the right (base) foot; the COM rests at 40 %
        // of the way, so the ZMP lies on the line between the foot centres.
        let other = Vector2::new(0.1, 0.18);
        let cost = PhaseCost::double_support(other).expect("valid foot");
        let com = at_rest(0.04, 0.072, 0.85);
        let j = phase_cost(&com, DT_S, cost).expect("valid");
        assert!(j.abs() < 1e-20, "J1 = {j}");
        // Off the line, a hand-computed value: foot at (0.3, 0.3), ZMP at (0.1, 0):
        // |0.1 * 0.3 - 0.3 * 0| / hypot(0.3, 0.3) = 0.03 / 0.42426 = 0.070711 m.
        let cost = PhaseCost::double_support(Vector2::new(0.3, 0.3)).expect("valid foot");
        let com = at_rest(0.1, 0.0, 0.85);
        let j = phase_cost(&com, DT_S, cost).expect("valid");
        assert!((j - 0.005 * 0.7).abs() < 1e-15, "J3 = {j}");
        // Left foot straight left: the distance is |x|.
        let cost = PhaseCost::double_support(Vector2::new(0.0, 0.2)).expect("valid foot");
        assert!((cost.integrand_m2(Vector2::new(0.03, 0.1)) - 0.0009).abs() < 1e-18);
    }

    #[test]
    fn dsp_cost_with_coincident_feet_falls_back_to_the_point() {
        let cost = PhaseCost::double_support(Vector2::zeros()).expect("valid foot");
        assert_eq!(cost, PhaseCost::single_support());
        assert!((cost.integrand_m2(Vector2::new(0.03, 0.04)) - 0.0025).abs() < 1e-18);
        // A tiny but non-zero offset still defines the line (hypot does not underflow).
        let tiny = PhaseCost::double_support(Vector2::new(0.0, 1e-200)).expect("valid foot");
        assert!((tiny.integrand_m2(Vector2::new(0.03, 0.04)) - 0.0009).abs() < 1e-18);
    }

    #[test]
    fn rejects_bad_input() {
        let com = at_rest(0.0, 0.0, 0.85);
        assert_eq!(
            ZmpSamples::new(&com[..2], DT_S).err(),
            Some(GaitError::TooFewSamples { samples: 2, min: 3 })
        );
        assert_eq!(
            ZmpSamples::new(&com, 0.0).err(),
            Some(GaitError::NonPositiveDuration { name: "dt_s", value_s: 0.0 })
        );
        assert!(matches!(
            ZmpSamples::new(&com, f64::NAN),
            Err(GaitError::NonPositiveDuration { name: "dt_s", .. })
        ));
        let mut bad = com;
        bad[7].y = f64::NAN;
        assert_eq!(ZmpSamples::new(&bad, DT_S).err(), Some(GaitError::NonFiniteSample { index: 7 }));
        let mut low = com;
        low[9].z = 0.0;
        assert_eq!(
            phase_cost(&low, DT_S, PhaseCost::single_support()),
            Err(GaitError::NonPositiveComHeight { index: 9, z_h_m: 0.0 })
        );
        assert!(matches!(
            PhaseCost::double_support(Vector2::new(f64::INFINITY, 0.0)),
            Err(GaitError::NonFiniteFootCentre { .. })
        ));
        let mut out = [Vector3::zeros(); 5];
        assert_eq!(
            second_differences(&com[..6], DT_S, &mut out),
            Err(GaitError::BufferLength { samples: 6, capacity: 5 })
        );
        assert_eq!(
            CostAccumulator::new(PhaseCost::single_support(), -1.0).err(),
            Some(GaitError::NonPositiveDuration { name: "dt_s", value_s: -1.0 })
        );
    }
}
