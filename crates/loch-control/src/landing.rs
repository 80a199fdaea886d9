//! The landing controller (Section V, Eqs 16-18) and the sole contact that ends a landing.
//!
//! In the rear part of single support the swing ankle mimics a passive joint: its roll and
//! pitch give way to the torques the floor puts on the foot, `Δγ(t) = k^p τ_x + k^d dτ_x/dt`
//! (Eq 16) and `Δβ(t) = k^p τ_y + k^d dτ_y/dt` (Eq 17), in the swing foot's own frame, with a
//! first-order filter on the derivative. Δγ(t), Δβ(t) are taken as the rate at which the
//! correction changes, accumulated every period (`correction += (k^p τ + k^d τ̇) dt`): like a
//! passive joint, the foot turns until the floor's torque vanishes, flat on the floor.
//! Read as a plain offset proportional to the torque, the law would leave a residual tilt of
//! `slope / (1 + k^p K)` against a floor of rotational stiffness K, and a gain large enough to
//! make that small makes the sampled loop oscillate. The amended foot orientation relative to
//! the base foot is `R^m = R_LF R(Δγ, Δβ, 0)` (Eq 18). Positive gains comply: a floor higher
//! on the foot's left pushes its left edge (τ_x > 0) and the foot rolls left edge up (Δγ > 0).
//!
//! [`latency_gain_scale`] keeps the loop stable behind a command latency: the loop through the
//! floor's stiffness stays stable while its gain times its delay is small, so beyond a
//! reference latency both gains shrink in proportion.

use loch_model::{Rpy, rot_from_rpy};
use nalgebra::{Isometry3, UnitQuaternion};

/// PD on the swing-ankle torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingPd {
    /// k^p (rad/(N m s)), both axes.
    pub kp_rad_per_nm_s: f64,
    /// k^d (rad/(N m)), both axes.
    pub kd_rad_per_nm: f64,
    /// Time constant of the derivative filter (s).
    pub derivative_filter_s: f64,
    /// Bound on each correction (rad).
    pub max_rad: f64,
    /// Last torques (τ_x, τ_y) (N m).
    pub last_torque_nm: [f64; 2],
    /// Filtered torque derivatives (N m/s).
    pub torque_rate_nm_s: [f64; 2],
    /// The correction (Δγ, Δβ) (rad).
    pub correction_rad: [f64; 2],
    /// Whether the derivative has a previous sample.
    pub primed: bool,
}

impl LandingPd {
    /// A controller at rest.
    #[must_use]
    pub fn new(kp_rad_per_nm_s: f64, kd_rad_per_nm: f64, derivative_filter_s: f64, max_rad: f64) -> Self {
        Self {
            kp_rad_per_nm_s,
            kd_rad_per_nm,
            derivative_filter_s,
            max_rad,
            last_torque_nm: [0.0; 2],
            torque_rate_nm_s: [0.0; 2],
            correction_rad: [0.0; 2],
            primed: false,
        }
    }

    /// Zero correction, no history (at the start of each landing).
    pub fn reset(&mut self) {
        self.last_torque_nm = [0.0; 2];
        self.torque_rate_nm_s = [0.0; 2];
        self.correction_rad = [0.0; 2];
        self.primed = false;
    }

    /// One step with the swing ankle's torques (τ_x, τ_y) in its own frame; returns (Δγ, Δβ).
    /// Non-finite torques hold the last correction.
    pub fn update(&mut self, torque_nm: [f64; 2], dt_s: f64) -> [f64; 2] {
        if !(torque_nm.iter().all(|t| t.is_finite()) && dt_s > 0.0 && dt_s.is_finite()) {
            return self.correction_rad;
        }
        let a = dt_s / (self.derivative_filter_s + dt_s);
        for (k, &torque) in torque_nm.iter().enumerate() {
            let raw = if self.primed { (torque - self.last_torque_nm[k]) / dt_s } else { 0.0 };
            self.torque_rate_nm_s[k] += (raw - self.torque_rate_nm_s[k]) * a;
            let rate = self.kp_rad_per_nm_s * torque + self.kd_rad_per_nm * self.torque_rate_nm_s[k];
            self.correction_rad[k] =
                (self.correction_rad[k] + rate * dt_s).clamp(-self.max_rad, self.max_rad);
        }
        self.last_torque_nm = torque_nm;
        self.primed = true;
        self.correction_rad
    }
}

/// Eq 18: the swing foot's pose with the landing correction applied in its own frame.
#[must_use]
pub fn amend(base_from_foot: &Isometry3<f64>, correction_rad: [f64; 2]) -> Isometry3<f64> {
    let r = rot_from_rpy(Rpy::new(correction_rad[0], correction_rad[1], 0.0));
    Isometry3::from_parts(
        base_from_foot.translation,
        base_from_foot.rotation * UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The factor on the landing gains behind a command latency of `latency_s`: 1 up to
/// `reference_s`, `reference_s / latency_s` beyond (so the gains times the delay stay as they
/// are at the reference). A latency that is not a finite number counts as none.
#[must_use]
pub fn latency_gain_scale(latency_s: f64, reference_s: f64) -> f64 {
    if latency_s.is_finite() && latency_s > reference_s && reference_s > 0.0 {
        reference_s / latency_s
    } else {
        1.0
    }
}

/// Firm foot-floor contact from the sole pressure sensors: at least `sensors` of the four
/// above `threshold_n` for `ticks` consecutive ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    /// Reading that counts as contact (N).
    pub threshold_n: f64,
    /// Sensors needed.
    pub sensors: u8,
    /// Consecutive ticks needed.
    pub ticks: u16,
    /// Consecutive ticks seen so far.
    pub count: u16,
}

impl ContactDetector {
    /// A detector with nothing seen.
    #[must_use]
    pub fn new(threshold_n: f64, sensors: u8, ticks: u16) -> Self {
        Self { threshold_n, sensors, ticks, count: 0 }
    }

    /// Forgets what it has seen.
    pub fn reset(&mut self) {
        self.count = 0;
    }

    /// Sensors of one foot that read contact now.
    #[must_use]
    pub fn pressed(&self, sole_n: &[f64; 4]) -> u8 {
        sole_n.iter().map(|&p| u8::from(p >= self.threshold_n)).sum()
    }

    /// One tick's readings; true once contact has been firm long enough.
    pub fn update(&mut self, sole_n: &[f64; 4]) -> bool {
        if self.pressed(sole_n) >= self.sensors {
            self.count = self.count.saturating_add(1);
        } else {
            self.count = 0;
        }
        self.count >= self.ticks
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_scales_the_gains_beyond_the_reference_only() {
        assert_eq!(latency_gain_scale(0.0, 0.008), 1.0);
        assert_eq!(latency_gain_scale(0.008, 0.008), 1.0);
        assert!((latency_gain_scale(0.08, 0.008) - 0.1).abs() < 1e-15);
        // Gain times delay stays what it is at the reference.
        for latency in [0.01, 0.05, 0.2, 1.0] {
            assert!((latency_gain_scale(latency, 0.008) * latency - 0.008).abs() < 1e-15);
        }
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            assert_eq!(latency_gain_scale(bad, 0.008), 1.0, "{bad}");
        }
    }

    #[test]
    fn pd_complies_in_the_right_direction() {
        let mut pd = LandingPd::new(0.8, 0.0, 0.02, 0.2);
        let c = pd.update([10.0, -5.0], 0.005);
        assert!((c[0] - 0.04).abs() < 1e-12 && (c[1] + 0.02).abs() < 1e-12, "{c:?}");
        // It accumulates while the torque lasts, like a passive joint giving way.
        let c = pd.update([10.0, -5.0], 0.005);
        assert!((c[0] - 0.08).abs() < 1e-12 && (c[1] + 0.04).abs() < 1e-12, "{c:?}");
        let c = pd.update([1000.0, -1000.0], 0.005);
        assert_eq!(c, [0.2, -0.2], "bounded");
        let held = pd.update([f64::NAN, 0.0], 0.005);
        assert_eq!(held, c);
        pd.reset();
        assert_eq!(pd.correction_rad, [0.0, 0.0]);
    }

    #[test]
    fn derivative_term_is_filtered() {
        let mut pd = LandingPd::new(0.0, 0.01, 0.02, 0.2);
        pd.update([0.0, 0.0], 0.005);
        let c = pd.update([10.0, 0.0], 0.005);
        // Raw rate 2000 N m/s, filtered by a = 0.005 / 0.025 = 0.2, for one period.
        assert!((c[0] - 0.01 * 2000.0 * 0.2 * 0.005).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn contact_needs_sensors_and_ticks() {
        let mut d = ContactDetector::new(20.0, 3, 2);
        assert!(!d.update(&[30.0, 30.0, 0.0, 0.0]));
        assert!(!d.update(&[30.0, 30.0, 25.0, 0.0]));
        assert!(d.update(&[30.0, 30.0, 25.0, 0.0]));
        assert!(!d.update(&[30.0, 0.0, 0.0, 0.0]), "broken contact starts over");
    }

    #[test]
    fn eq18_in_the_foot_frame() {
        let foot = Isometry3::from_parts(
            nalgebra::Translation3::new(0.1, 0.18, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let m = amend(&foot, [0.1, 0.0]);
        // Rolled about the foot's own x axis, which is turned by the yaw.
        let x_axis = m.rotation * nalgebra::Vector3::x();
        let expected = foot.rotation * nalgebra::Vector3::x();
        assert!((x_axis - expected).norm() < 1e-12);
        assert_eq!(m.translation, foot.translation);
        assert!(((foot.rotation.inverse() * m.rotation).angle() - 0.1).abs() < 1e-12);
    }
}
