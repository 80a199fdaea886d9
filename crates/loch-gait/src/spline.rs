//! Clamped cubic splines of the 6-vector p(t) = (x, y, z, roll, pitch, yaw) (paper Eq 1).
//!
//! A [`CubicSpline<K>`] passes through `K` knots at strictly increasing times. Velocities are
//! given only at the first and the last knot ("clamped"); the velocities at the interior knots
//! follow from C2 continuity (equal acceleration left and right of each interior knot) and are
//! solved once, at construction, with the Thomas algorithm on fixed-size arrays. Each knot
//! interval is then a cubic Hermite segment ([`HermiteSegment`]).
//!
//! - Double support (DSP): 2 knots, start and target, both with velocities: [`DspSpline`].
//! - Single support (SSP): 3 knots, start, the via point at t2 and target: [`SspSpline`].
//!
//! Every component of p(t) is interpolated independently; the units are those of the knots
//! (metres for x, y, z; radians for roll, pitch, yaw), per second for velocities and per second
//! squared for accelerations.
//!
//! Nothing here allocates: construction and sampling work on `[_; K]` arrays and
//! [`Vector6<f64>`].

use nalgebra::Vector6;

use crate::error::GaitError;

/// A cubic spline through 2 knots: the trajectory of a double support phase.
pub type DspSpline = CubicSpline<2>;

/// A cubic spline through 3 knots (start, via point, target): the trajectory of a single
/// support phase.
pub type SspSpline = CubicSpline<3>;

/// Position, velocity and acceleration of p(t) at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineSample {
    /// p(t): metres for x, y, z; radians for roll, pitch, yaw.
    pub position: Vector6<f64>,
    /// dp/dt, per second.
    pub velocity: Vector6<f64>,
    /// d²p/dt², per second squared.
    pub acceleration: Vector6<f64>,
}

impl SplineSample {
    /// The state held outside a trajectory's time domain: the endpoint's position and velocity,
    /// zero acceleration.
    const fn held(position: Vector6<f64>, velocity: Vector6<f64>) -> Self {
        Self { position, velocity, acceleration: Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0) }
    }
}

/// One cubic Hermite segment on local time `[0, duration_s]`: position `p0` and velocity `v0` at
/// the start, `p1` and `v1` at the end, in closed form.
///
/// This is the building block of [`CubicSpline`] and also the quickest way to a DSP trajectory
/// when the time origin is the phase start (it equals a [`DspSpline`] with knot times
/// `[0, duration_s]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HermiteSegment {
    p0: Vector6<f64>,
    v0: Vector6<f64>,
    p1: Vector6<f64>,
    v1: Vector6<f64>,
    duration_s: f64,
}

impl HermiteSegment {
    /// The segment from `(p0, v0)` at local time 0 to `(p1, v1)` at `duration_s`.
    ///
    /// # Errors
    ///
    /// [`GaitError::NonPositiveDuration`] if `duration_s` is not finite and positive;
    /// [`GaitError::NonFiniteKnot`] (index 0 for `p0`/`v0`, 1 for `p1`/`v1`) if a vector has a
    /// NaN or infinite component.
    pub fn new(
        p0: Vector6<f64>,
        v0: Vector6<f64>,
        p1: Vector6<f64>,
        v1: Vector6<f64>,
        duration_s: f64,
    ) -> Result<Self, GaitError> {
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(GaitError::NonPositiveDuration { name: "duration_s", value_s: duration_s });
        }
        for (index, quantity, v) in
            [(0, "position", &p0), (0, "velocity", &v0), (1, "position", &p1), (1, "velocity", &v1)]
        {
            if !all_finite(v) {
                return Err(GaitError::NonFiniteKnot { index, quantity });
            }
        }
        Ok(Self { p0, v0, p1, v1, duration_s })
    }

    /// Position at local time 0.
    #[must_use]
    pub const fn start_position(&self) -> &Vector6<f64> {
        &self.p0
    }

    /// Velocity at local time 0.
    #[must_use]
    pub const fn start_velocity(&self) -> &Vector6<f64> {
        &self.v0
    }

    /// Position at local time `duration_s`.
    #[must_use]
    pub const fn end_position(&self) -> &Vector6<f64> {
        &self.p1
    }

    /// Velocity at local time `duration_s`.
    #[must_use]
    pub const fn end_velocity(&self) -> &Vector6<f64> {
        &self.v1
    }

    /// Length of the segment in seconds.
    #[must_use]
    pub const fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The state at local time `tau_s` (0 = segment start).
    ///
    /// `tau_s` is clamped to `[0, duration_s]`: before the start the result is the start
    /// position and velocity with zero acceleration, after the end the end position and
    /// velocity with zero acceleration (held, not extrapolated). At `tau_s = 0` and
    /// `tau_s = duration_s` the position and velocity are the given ones exactly. A NaN time
    /// gives a NaN sample.
    #[must_use]
    pub fn sample(&self, tau_s: f64) -> SplineSample {
        if tau_s < 0.0 {
            SplineSample::held(self.p0, self.v0)
        } else if tau_s > self.duration_s {
            SplineSample::held(self.p1, self.v1)
        } else {
            hermite(&self.p0, &self.v0, &self.p1, &self.v1, self.duration_s, tau_s)
        }
    }
}

/// A clamped cubic spline of p(t) through `K >= 2` knots.
///
/// Positions are given at every knot, velocities only at the first and the last; the interior
/// velocities make the spline C2 (continuous acceleration). See the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CubicSpline<const K: usize> {
    times_s: [f64; K],
    positions: [Vector6<f64>; K],
    velocities: [Vector6<f64>; K],
}

impl<const K: usize> CubicSpline<K> {
    /// The clamped spline through `positions` at `times_s`, with `start_velocity` at the first
    /// knot and `end_velocity` at the last.
    ///
    /// Times are absolute (e.g. phase time, with the SSP from t1 to t3 and the via point at t2);
    /// they need not start at 0.
    ///
    /// # Errors
    ///
    /// - [`GaitError::TooFewKnots`] if `K < 2`;
    /// - [`GaitError::NonFiniteKnot`] naming the first knot with a NaN or infinite time, position
    ///   or velocity;
    /// - [`GaitError::KnotTimesNotIncreasing`] naming the first knot whose time does not exceed
    ///   the previous one;
    /// - [`GaitError::SplineNotFinite`] if the derived interior velocities overflow (knot
    ///   intervals near the smallest `f64`, or positions near the largest).
    pub fn new(
        times_s: [f64; K],
        positions: [Vector6<f64>; K],
        start_velocity: Vector6<f64>,
        end_velocity: Vector6<f64>,
    ) -> Result<Self, GaitError> {
        if K < 2 {
            return Err(GaitError::TooFewKnots { knots: K, min: 2 });
        }
        for (index, (t_s, p)) in times_s.iter().zip(positions.iter()).enumerate() {
            if !t_s.is_finite() {
                return Err(GaitError::NonFiniteKnot { index, quantity: "time" });
            }
            if !all_finite(p) {
                return Err(GaitError::NonFiniteKnot { index, quantity: "position" });
            }
        }
        if !all_finite(&start_velocity) {
            return Err(GaitError::NonFiniteKnot { index: 0, quantity: "velocity" });
        }
        if !all_finite(&end_velocity) {
            return Err(GaitError::NonFiniteKnot { index: K.saturating_sub(1), quantity: "velocity" });
        }
        for (index, pair) in times_s.windows(2).enumerate() {
            if let [previous_t_s, t_s] = *pair
                && t_s <= previous_t_s
            {
                return Err(GaitError::KnotTimesNotIncreasing { index: index + 1, t_s, previous_t_s });
            }
        }

        let velocities = c2_velocities(&times_s, &positions, start_velocity, end_velocity);
        if let Some(index) = velocities.iter().position(|v| !all_finite(v)) {
            return Err(GaitError::SplineNotFinite { index });
        }
        Ok(Self { times_s, positions, velocities })
    }

    /// Knot times, strictly increasing.
    #[must_use]
    pub const fn times_s(&self) -> &[f64; K] {
        &self.times_s
    }

    /// Knot positions, as given.
    #[must_use]
    pub const fn positions(&self) -> &[Vector6<f64>; K] {
        &self.positions
    }

    /// Knot velocities: the given ones at the first and the last knot, the C2 solution between.
    #[must_use]
    pub const fn velocities(&self) -> &[Vector6<f64>; K] {
        &self.velocities
    }

    /// Time of the first knot.
    #[must_use]
    pub fn start_time_s(&self) -> f64 {
        self.times_s.first().copied().unwrap_or(0.0)
    }

    /// Time of the last knot.
    #[must_use]
    pub fn end_time_s(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }

    /// Time from the first to the last knot.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.end_time_s() - self.start_time_s()
    }

    /// The Hermite segment from knot `index` to knot `index + 1`, on local time
    /// `[0, t[index + 1] - t[index]]`; `None` unless `index < K - 1`.
    #[must_use]
    pub fn segment(&self, index: usize) -> Option<HermiteSegment> {
        let next = index.checked_add(1)?;
        Some(HermiteSegment {
            p0: *self.positions.get(index)?,
            v0: *self.velocities.get(index)?,
            p1: *self.positions.get(next)?,
            v1: *self.velocities.get(next)?,
            duration_s: self.times_s.get(next)? - self.times_s.get(index)?,
        })
    }

    /// The state at time `t_s` (the knots' time base).
    ///
    /// `t_s` is clamped to the spline's domain `[start_time_s, end_time_s]`: before the start
    /// the result is the first knot's position and (clamped) velocity with zero acceleration,
    /// after the end the last knot's position and velocity with zero acceleration. The state is
    /// held, not extrapolated, so a trajectory sampled past its end stops where it was planned to,
    /// and position and velocity are continuous across the domain ends (the acceleration is not,
    /// unless the spline ends with zero acceleration). At a knot time the sample is the right-hand
    /// segment's start, so position and velocity are the knot's exactly; at the end time it is
    /// the last segment's end. A NaN time gives a NaN sample. Interval lookup is a binary search
    /// over the interior knots.
    #[must_use]
    pub fn sample(&self, t_s: f64) -> SplineSample {
        let (Some(&t_first), Some(&t_last), Some(first), Some(last)) = (
            self.times_s.first(),
            self.times_s.last(),
            self.positions.first().zip(self.velocities.first()),
            self.positions.last().zip(self.velocities.last()),
        ) else {
            // No knots: unreachable, `new` refuses K < 2.
            return SplineSample::held(Vector6::zeros(), Vector6::zeros());
        };
        if t_s < t_first {
            return SplineSample::held(*first.0, *first.1);
        }
        if t_s > t_last {
            return SplineSample::held(*last.0, *last.1);
        }
        // Segment j covers [t_j, t_{j+1}); the last one also takes t_last. For NaN, j = 0.
        let interior = self.times_s.get(1..K.saturating_sub(1)).unwrap_or(&[]);
        let j = interior.partition_point(|&t_k| t_k <= t_s);
        match (
            self.times_s.get(j),
            self.times_s.get(j + 1),
            self.positions.get(j),
            self.positions.get(j + 1),
            self.velocities.get(j),
            self.velocities.get(j + 1),
        ) {
            (Some(&t0), Some(&t1), Some(p0), Some(p1), Some(v0), Some(v1)) => {
                hermite(p0, v0, p1, v1, t1 - t0, t_s - t0)
            }
            // Unreachable: j <= K - 2.
            _ => SplineSample::held(*last.0, *last.1),
        }
    }
}

/// Whether every component is finite.
fn all_finite(v: &Vector6<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The cubic Hermite segment from `(p0, v0)` to `(p1, v1)` over `h` seconds, at local time `tau`.
///
/// Uses the factored basis h00 = (1 + 2s)(1 - s)², h01 = s²(3 - 2s), h10 = s(1 - s)²,
/// h11 = s²(s - 1) with s = tau / h, so at s = 0 and s = 1 the position and velocity are the
/// endpoint values exactly (every other basis term is an exact zero).
fn hermite(
    p0: &Vector6<f64>,
    v0: &Vector6<f64>,
    p1: &Vector6<f64>,
    v1: &Vector6<f64>,
    h: f64,
    tau: f64,
) -> SplineSample {
    let s = tau / h;
    let r = 1.0 - s;
    let inv_h = 1.0 / h;

    let h00 = (1.0 + 2.0 * s) * r * r;
    let h01 = s * s * (3.0 - 2.0 * s);
    let h10 = s * r * r * h;
    let h11 = s * s * (s - 1.0) * h;
    let position = p0 * h00 + p1 * h01 + v0 * h10 + v1 * h11;

    // d/dt = (1/h) d/ds: (6s(s-1)/h)(p0 - p1) + (1-s)(1-3s) v0 + s(3s-2) v1.
    let dp = p0 - p1;
    let g0 = 6.0 * s * (s - 1.0) * inv_h;
    let g10 = r * (1.0 - 3.0 * s);
    let g11 = s * (3.0 * s - 2.0);
    let velocity = dp * g0 + v0 * g10 + v1 * g11;

    // d²/dt² = ((12s - 6)/h²)(p0 - p1) + ((6s - 4) v0 + (6s - 2) v1)/h.
    let a0 = (12.0 * s - 6.0) * inv_h * inv_h;
    let a10 = (6.0 * s - 4.0) * inv_h;
    let a11 = (6.0 * s - 2.0) * inv_h;
    let acceleration = dp * a0 + v0 * a10 + v1 * a11;

    SplineSample { position, velocity, acceleration }
}

/// Knot velocities of the C2 clamped spline: `v[0]` and `v[K-1]` as given, the interior ones
/// from the tridiagonal system, solved with the Thomas algorithm.
///
/// With h_i = t_{i+1} - t_i and Δ_i = p_{i+1} - p_i, equal accelerations left and right of
/// interior knot i (1 <= i <= K-2) read
///
/// v_{i-1}/h_{i-1} + 2 (1/h_{i-1} + 1/h_i) v_i + v_{i+1}/h_i = 3 (Δ_{i-1}/h_{i-1}² + Δ_i/h_i²),
///
/// which is strictly diagonally dominant, so the elimination needs no pivoting and every pivot
/// is positive. Row 0 is the identity row `v_0 = start_velocity`, which folds the known start
/// velocity into the forward sweep; the known end velocity enters the back substitution.
///
/// Preconditions (checked by the caller): `K >= 2`, finite data, strictly increasing times.
fn c2_velocities<const K: usize>(
    times_s: &[f64; K],
    positions: &[Vector6<f64>; K],
    start_velocity: Vector6<f64>,
    end_velocity: Vector6<f64>,
) -> [Vector6<f64>; K] {
    let mut velocities = [Vector6::zeros(); K];
    if let Some(first) = velocities.first_mut() {
        *first = start_velocity;
    }
    if let Some(last) = velocities.last_mut() {
        *last = end_velocity;
    }
    if K < 3 {
        return velocities;
    }

    // Forward sweep: c'_i (scalar) and d'_i (vector) for rows 0..=K-2; row 0 is the identity row.
    // K >= 3 here and 1 <= i <= K - 2, so every index below (i - 1 to i + 1) is in bounds.
    let mut c_prime = [0.0_f64; K];
    let mut d_prime = [Vector6::zeros(); K];
    d_prime[0] = start_velocity;
    for i in 1..K - 1 {
        let inv_h_left = 1.0 / (times_s[i] - times_s[i - 1]);
        let inv_h_right = 1.0 / (times_s[i + 1] - times_s[i]);
        let sub = inv_h_left;
        let diag = 2.0 * (inv_h_left + inv_h_right);
        let sup = inv_h_right;
        let rhs = ((positions[i] - positions[i - 1]) * (inv_h_left * inv_h_left)
            + (positions[i + 1] - positions[i]) * (inv_h_right * inv_h_right))
            * 3.0;
        let pivot = diag - sub * c_prime[i - 1];
        c_prime[i] = sup / pivot;
        d_prime[i] = (rhs - d_prime[i - 1] * sub) / pivot;
    }

    // Back substitution from the known end velocity.
    for i in (1..K - 1).rev() {
        velocities[i] = d_prime[i] - velocities[i + 1] * c_prime[i];
    }
    velocities
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v6(a: [f64; 6]) -> Vector6<f64> {
        Vector6::from_column_slice(&a)
    }

    fn assert_close(a: &Vector6<f64>, b: &Vector6<f64>, tol: f64, what: &str) {
        let err = (a - b).amax();
        assert!(err <= tol, "{what}: |{a:?} - {b:?}|_max = {err:e} > {tol:e}");
    }

    /// Left and right acceleration at interior knot `k`.
    fn accelerations_at_knot<const K: usize>(s: &CubicSpline<K>, k: usize) -> (Vector6<f64>, Vector6<f64>) {
        let left = s.segment(k - 1).expect("left segment");
        let right = s.segment(k).expect("right segment");
        (left.sample(left.duration_s()).acceleration, right.sample(0.0).acceleration)
    }

    /// Phase 2 of the paper: the swing foot from behind, over the via point at t2, to in front.
    fn ssp_example() -> SspSpline {
        CubicSpline::new(
            [0.7, 1.15, 1.6],
            [
                v6([-0.3, 0.18, 0.0, 0.0, 0.0, 0.0]),
                v6([0.0, 0.18, 0.05, 0.0, 0.0, 0.1]),
                v6([0.3, 0.18, 0.0, 0.0, 0.0, 0.2]),
            ],
            v6([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]),
            v6([0.0, 0.0, -0.05, 0.0, 0.0, 0.0]),
        )
        .expect("valid SSP spline")
    }

    #[test]
    fn end_conditions_hold_to_1e_12() {
        let s = ssp_example();
        let start = s.sample(0.7);
        let end = s.sample(1.6);
        assert_close(&start.position, &s.positions()[0], 1e-12, "start position");
        assert_close(&start.velocity, &v6([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), 1e-12, "start velocity");
        assert_close(&end.position, &s.positions()[2], 1e-12, "end position");
        assert_close(&end.velocity, &v6([0.0, 0.0, -0.05, 0.0, 0.0, 0.0]), 1e-12, "end velocity");
    }

    #[test]
    fn passes_through_via_point() {
        let s = ssp_example();
        assert_close(&s.sample(1.15).position, &s.positions()[1], 1e-12, "via point");
        // Approached from the left segment, too.
        let left = s.segment(0).expect("segment 0");
        assert_close(&left.sample(0.45).position, &s.positions()[1], 1e-12, "via from left");
        assert_close(&left.sample(0.45).velocity, &s.velocities()[1], 1e-12, "via vel from left");
    }

    #[test]
    fn c2_at_interior_knots() {
        let s = CubicSpline::new(
            [0.0, 0.3, 0.5, 1.2, 1.25],
            [
                v6([0.0, 0.0, 0.8, 0.0, 0.0, 0.0]),
                v6([0.1, 0.05, 0.82, 0.01, -0.02, 0.1]),
                v6([0.15, 0.08, 0.81, 0.02, 0.0, 0.15]),
                v6([0.4, 0.0, 0.8, 0.0, 0.03, 0.2]),
                v6([0.41, -0.01, 0.8, 0.0, 0.03, 0.2]),
            ],
            v6([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]),
            v6([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]),
        )
        .expect("valid spline");
        for k in 1..4 {
            let (left, right) = accelerations_at_knot(&s, k);
            let tol = 1e-9 * left.amax().max(1.0);
            assert_close(&left, &right, tol, "acceleration continuity");
        }
        // The C2 property is not automatic: a Catmull-Rom-like choice of interior velocities
        // through the same knots would break it.
        let mut naive = s;
        naive.velocities[2] = (s.positions[3] - s.positions[1]) / (s.times_s[3] - s.times_s[1]);
        let (left, right) = accelerations_at_knot(&naive, 2);
        assert!((left - right).amax() > 1e-3, "naive velocities should not be C2");
    }

    #[test]
    fn thomas_matches_closed_form_for_three_knots() {
        let t = [0.7, 1.15, 1.6];
        let s = ssp_example();
        let (h0, h1) = (t[1] - t[0], t[2] - t[1]);
        let p = s.positions();
        let (v0, v2) = (s.velocities()[0], s.velocities()[2]);
        // 2 (1/h0 + 1/h1) v1 = 3 (Δ0/h0² + Δ1/h1²) - v0/h0 - v2/h1
        let closed =
            ((p[1] - p[0]) * (3.0 / (h0 * h0)) + (p[2] - p[1]) * (3.0 / (h1 * h1)) - v0 / h0 - v2 / h1)
                / (2.0 * (1.0 / h0 + 1.0 / h1));
        assert_close(&s.velocities()[1], &closed, 1e-12, "via velocity");
        // Unequal intervals, non-zero end velocities: the closed form still agrees.
        let u = CubicSpline::new(
            [0.0, 0.2, 1.0],
            [v6([0.0; 6]), v6([1.0, -1.0, 0.5, 0.1, 0.2, 0.3]), v6([2.0, 0.0, 0.0, 0.0, 0.0, 1.0])],
            v6([1.0, 2.0, 3.0, 0.0, 0.0, 0.0]),
            v6([-1.0, 0.0, 0.5, 0.0, 1.0, 0.0]),
        )
        .expect("valid spline");
        let p = u.positions();
        let (v0, v2) = (u.velocities()[0], u.velocities()[2]);
        let closed = ((p[1] - p[0]) * (3.0 / 0.04) + (p[2] - p[1]) * (3.0 / 0.64) - v0 / 0.2 - v2 / 0.8)
            / (2.0 * (1.0 / 0.2 + 1.0 / 0.8));
        assert_close(&u.velocities()[1], &closed, 1e-12, "via velocity, unequal intervals");
    }

    #[test]
    fn two_knots_equal_the_hermite_segment() {
        let (p0, v0) = (v6([0.0, -0.09, 0.85, 0.0, 0.0, 0.0]), v6([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]));
        let (p1, v1) = (v6([0.05, 0.0, 0.85, 0.0, 0.0, 0.0]), v6([0.2, 0.1, 0.0, 0.0, 0.0, 0.0]));
        let dsp = DspSpline::new([2.0, 2.7], [p0, p1], v0, v1).expect("valid DSP");
        let seg = HermiteSegment::new(p0, v0, p1, v1, 0.7).expect("valid segment");
        for i in 0..=14 {
            let tau = 0.7 * f64::from(i) / 14.0;
            let a = dsp.sample(2.0 + tau);
            let b = seg.sample(tau);
            assert_close(&a.position, &b.position, 1e-12, "position");
            assert_close(&a.velocity, &b.velocity, 1e-12, "velocity");
            assert_close(&a.acceleration, &b.acceleration, 1e-9, "acceleration");
        }
    }

    #[test]
    fn hermite_derivatives_match_finite_differences() {
        let seg = HermiteSegment::new(
            v6([0.0, 1.0, 2.0, 0.0, 0.0, 0.0]),
            v6([1.0, -1.0, 0.0, 0.5, 0.0, 0.0]),
            v6([1.0, 0.0, 2.5, 0.0, 0.3, 0.0]),
            v6([0.0, 0.0, 0.0, 0.0, 0.0, -2.0]),
            0.9,
        )
        .expect("valid segment");
        let eps = 1e-6;
        for tau in [0.1, 0.3, 0.45, 0.8] {
            let (m, c, p) = (seg.sample(tau - eps), seg.sample(tau), seg.sample(tau + eps));
            let dv = (p.position - m.position) / (2.0 * eps);
            let da = (p.velocity - m.velocity) / (2.0 * eps);
            assert_close(&c.velocity, &dv, 1e-7, "velocity vs d(position)/dt");
            assert_close(&c.acceleration, &da, 1e-6, "acceleration vs d(velocity)/dt");
        }
    }

    #[test]
    fn outside_domain_holds_endpoint_state() {
        let s = ssp_example();
        let before = s.sample(0.0);
        assert_eq!(before.position, s.positions()[0]);
        assert_eq!(before.velocity, s.velocities()[0]);
        assert_eq!(before.acceleration, Vector6::zeros());
        let after = s.sample(f64::INFINITY);
        assert_eq!(after.position, s.positions()[2]);
        assert_eq!(after.velocity, s.velocities()[2]);
        assert_eq!(after.acceleration, Vector6::zeros());
        let nan = s.sample(f64::NAN);
        assert!(nan.position.iter().all(|x| x.is_nan()));
    }

    #[test]
    fn rejects_bad_knots() {
        let p = [Vector6::zeros(); 3];
        let z = Vector6::zeros();
        assert_eq!(
            CubicSpline::new([0.0, 0.5, 0.5], p, z, z),
            Err(GaitError::KnotTimesNotIncreasing { index: 2, t_s: 0.5, previous_t_s: 0.5 })
        );
        assert_eq!(
            CubicSpline::new([0.0, -0.1, 0.5], p, z, z),
            Err(GaitError::KnotTimesNotIncreasing { index: 1, t_s: -0.1, previous_t_s: 0.0 })
        );
        assert_eq!(
            CubicSpline::new([0.0, f64::NAN, 0.5], p, z, z),
            Err(GaitError::NonFiniteKnot { index: 1, quantity: "time" })
        );
        let mut bad = p;
        bad[2][4] = f64::INFINITY;
        assert_eq!(
            CubicSpline::new([0.0, 0.1, 0.5], bad, z, z),
            Err(GaitError::NonFiniteKnot { index: 2, quantity: "position" })
        );
        let nan_v = v6([0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]);
        assert_eq!(
            CubicSpline::new([0.0, 0.1, 0.5], p, z, nan_v),
            Err(GaitError::NonFiniteKnot { index: 2, quantity: "velocity" })
        );
        assert_eq!(CubicSpline::<1>::new([0.0], [z], z, z), Err(GaitError::TooFewKnots { knots: 1, min: 2 }));
        assert_eq!(CubicSpline::<0>::new([], [], z, z), Err(GaitError::TooFewKnots { knots: 0, min: 2 }));
        // Finite but subnormal interval: the C2 velocities overflow.
        let big = [z, v6([1e300; 6]), z];
        assert!(matches!(
            CubicSpline::new([0.0, 1e-300, 1.0], big, z, z),
            Err(GaitError::SplineNotFinite { .. })
        ));
        assert_eq!(
            HermiteSegment::new(z, z, z, z, 0.0),
            Err(GaitError::NonPositiveDuration { name: "duration_s", value_s: 0.0 })
        );
        assert!(matches!(
            HermiteSegment::new(z, z, z, nan_v, 1.0),
            Err(GaitError::NonFiniteKnot { index: 1, quantity: "velocity" })
        ));
    }

    /// Knot times from positive increments, positions and end velocities in ranges typical of a
    /// gait (metres, radians, their rates).
    fn knots_strategy() -> impl Strategy<Value = ([f64; 6], [Vector6<f64>; 6], Vector6<f64>, Vector6<f64>)> {
        let vec6 = |r: f64| prop::array::uniform6(-r..r).prop_map(|a| Vector6::from_column_slice(&a));
        (
            -5.0..5.0_f64,
            prop::array::uniform5(0.02..1.5_f64),
            prop::array::uniform6(vec6(1.0)),
            vec6(2.0),
            vec6(2.0),
        )
            .prop_map(|(t0, dts, positions, v0, v1)| {
                let mut times = [t0; 6];
                for i in 1..6 {
                    times[i] = times[i - 1] + dts[i - 1];
                }
                (times, positions, v0, v1)
            })
    }

    proptest! {
        #[test]
        fn random_knots_interpolate_clamp_and_are_c2(
            (times, positions, v0, v1) in knots_strategy()
        ) {
            let s = CubicSpline::new(times, positions, v0, v1).expect("valid spline");
            let start = s.sample(times[0]);
            let end = s.sample(times[5]);
            assert_close(&start.position, &positions[0], 1e-12, "start position");
            assert_close(&start.velocity, &v0, 1e-12, "start velocity");
            assert_close(&end.position, &positions[5], 1e-12, "end position");
            assert_close(&end.velocity, &v1, 1e-12, "end velocity");
            for k in 1..5 {
                assert_close(&s.sample(times[k]).position, &positions[k], 1e-12, "knot position");
                let (left, right) = accelerations_at_knot(&s, k);
                let tol = 1e-9 * left.amax().max(1.0);
                assert_close(&left, &right, tol, "acceleration continuity");
            }
        }

        #[test]
        fn random_samples_are_finite_and_continuous(
            (times, positions, v0, v1) in knots_strategy(),
            u in 0.0..1.0_f64,
        ) {
            let s = CubicSpline::new(times, positions, v0, v1).expect("valid spline");
            let t = times[0] + u * s.duration_s();
            let a = s.sample(t);
            let b = s.sample(t + 1e-9);
            prop_assert!(a.position.iter().chain(a.velocity.iter()).chain(a.acceleration.iter())
                .all(|x| x.is_finite()));
            // Position moves by about velocity * dt over a tiny step.
            assert_close(&(b.position - a.position), &(a.velocity * 1e-9), 1e-12, "C1 step");
        }
    }
}
