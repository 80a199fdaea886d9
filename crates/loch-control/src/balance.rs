//! The balance controller (Section IV, Eqs 12-15): a PI on the ZMP error, applied as an
//! offset of the pelvis in the base frame before the inverse kinematics.
//!
//! Signs. The error is `e = zmp_desired - zmp_measured` (Eqs 12-15). The proportional term
//! keeps the paper's sign, `-k_p e`: a quick pelvis displacement moves the cart-table ZMP the
//! *opposite* way (`x_zmp = x - z_h/g ẍ`), which is how the hip force of Eq 12 acts. The
//! integral term removes the steady error of a model offset, where the ZMP follows the centre
//! of mass the *same* way; for that it must have the opposite sign, `+k_i ∫ e`. With the
//! paper's `-k_i ∫ e` the cart-table loop has a real positive root and a constant model offset
//! makes the pelvis run away. Through the cart-table model the loop
//! `Δp = -k_p e_f + k_i ∫ e_f`, with the measured ZMP low-pass filtered (time constant τ), has
//! the characteristic polynomial `(k_p/ω²) s³ + (τ - k_i/ω²) s² + (1 - k_p) s + k_i`: stable
//! for `k_p < 1`, `τ > k_i / ω²` and `(τ - k_i/ω²)(1 - k_p) > k_p k_i / ω²`, which the
//! configuration checks.
//!
//! The integrator resets when a walk starts from standing, when the robot has stopped, and on
//! a fault (safe stop): [`BalancePi::reset`]. At a base switch it is re-expressed in the new
//! base frame ([`BalancePi::rotate`]), not reset, so a constant correction carries on.
//! Anti-windup: the integral is clamped so that the output stays within its bound.

use nalgebra::{Rotation2, Vector2};

/// PI on the ZMP error, output a pelvis offset (m) in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalancePi {
    /// Proportional gain (m/m).
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki_per_s: f64,
    /// Time constant of the filter on the measured ZMP (s); 0 for none.
    pub filter_s: f64,
    /// Bound on each output component (m).
    pub max_offset_m: f64,
    /// The integral term's contribution, `k_i ∫ e_f dt` (m).
    pub integral_m: Vector2<f64>,
    /// The filtered ZMP error (m).
    pub error_filtered_m: Vector2<f64>,
    /// Whether the filter has a value yet.
    pub primed: bool,
    /// The last output (m).
    pub offset_m: Vector2<f64>,
}

impl BalancePi {
    /// A controller at rest.
    #[must_use]
    pub fn new(kp: f64, ki_per_s: f64, filter_s: f64, max_offset_m: f64) -> Self {
        Self {
            kp,
            ki_per_s,
            filter_s,
            max_offset_m,
            integral_m: Vector2::zeros(),
            error_filtered_m: Vector2::zeros(),
            primed: false,
            offset_m: Vector2::zeros(),
        }
    }

    /// Forgets the integral and the filter: output zero.
    pub fn reset(&mut self) {
        self.integral_m = Vector2::zeros();
        self.error_filtered_m = Vector2::zeros();
        self.primed = false;
        self.offset_m = Vector2::zeros();
    }

    /// Re-expresses the state in a frame turned by `yaw_rad` from the old one (new <- old).
    pub fn rotate(&mut self, new_from_old_yaw_rad: f64) {
        let r = Rotation2::new(new_from_old_yaw_rad);
        self.integral_m = r * self.integral_m;
        self.error_filtered_m = r * self.error_filtered_m;
        self.offset_m = r * self.offset_m;
    }

    /// One step: the pelvis offset for this tick. Non-finite inputs hold the last output.
    pub fn update(
        &mut self,
        zmp_desired_m: Vector2<f64>,
        zmp_measured_m: Vector2<f64>,
        dt_s: f64,
    ) -> Vector2<f64> {
        let e = zmp_desired_m - zmp_measured_m;
        if !(e.iter().all(|v| v.is_finite()) && dt_s.is_finite() && dt_s > 0.0) {
            return self.offset_m;
        }
        if !self.primed || self.filter_s <= 0.0 {
            self.error_filtered_m = e;
            self.primed = true;
        } else {
            let a = dt_s / (self.filter_s + dt_s);
            self.error_filtered_m += (e - self.error_filtered_m) * a;
        }
        let ef = self.error_filtered_m;
        let p = -ef * self.kp;
        let bound = self.max_offset_m;
        for k in 0..2 {
            let next = self.integral_m[k] + self.ki_per_s * ef[k] * dt_s;
            // Anti-windup: integrate only while the output is not pushed further past its bound.
            let out = p[k] + next;
            if out.abs() <= bound || out.abs() < (p[k] + self.integral_m[k]).abs() {
                self.integral_m[k] = next.clamp(-bound, bound);
            }
            self.offset_m[k] = (p[k] + self.integral_m[k]).clamp(-bound, bound);
        }
        self.offset_m
    }
}
