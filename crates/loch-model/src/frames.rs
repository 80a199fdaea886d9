//! Frames, RPY angles and pose conversions.
//!
//! Conventions (DESIGN.md): {W} world, x forward, y left, z up; {PV} at the pelvis centre;
//! {LF}, {RF} at the ankles with the same axis directions. RPY `(γ, β, α)` is roll about x,
//! pitch about y and yaw about z, and `R(γ, β, α) = Rz(α) Ry(β) Rx(γ)`.
//!
//! Names say which frame a transform maps from and to: `pv_from_lf` maps coordinates in {LF}
//! into {PV}, so `p_pv = pv_from_lf * p_lf`.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

/// A side of the robot: which leg, which foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The left leg, foot frame {LF}.
    Left,
    /// The right leg, foot frame {RF}.
    Right,
}

impl Side {
    /// Both sides, left first (the order of the joint vector).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// The other side.
    #[must_use]
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// 0 for the left side, 1 for the right side.
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// +1 for the left side (positive y), -1 for the right side.
    #[must_use]
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    /// "left" or "right".
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Roll, pitch and yaw angles in radians, `R = Rz(yaw) Ry(pitch) Rx(roll)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rpy {
    /// γ, rotation about x (rad).
    pub roll_rad: f64,
    /// β, rotation about y (rad).
    pub pitch_rad: f64,
    /// α, rotation about z (rad).
    pub yaw_rad: f64,
}

impl Rpy {
    /// Angles from their three values (rad).
    #[must_use]
    pub const fn new(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Self {
        Self { roll_rad, pitch_rad, yaw_rad }
    }

    /// `[roll, pitch, yaw]` (rad).
    #[must_use]
    pub fn to_array(self) -> [f64; 3] {
        [self.roll_rad, self.pitch_rad, self.yaw_rad]
    }
}

/// `R(γ, β, α) = Rz(α) Ry(β) Rx(γ)`, the paper's `R(·)`.
#[must_use]
pub fn rot_from_rpy(rpy: Rpy) -> Rotation3<f64> {
    let (sr, cr) = rpy.roll_rad.sin_cos();
    let (sp, cp) = rpy.pitch_rad.sin_cos();
    let (sy, cy) = rpy.yaw_rad.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ))
}

/// The paper's `RPY(·)`: the angles of a rotation, pitch in `[-π/2, π/2]`.
///
/// At the gimbal-lock pitch of ±π/2 the roll is reported as 0 and the whole rotation about
/// z goes into the yaw, so `rot_from_rpy(rpy_from_rot(r)) == r` holds everywhere.
#[must_use]
pub fn rpy_from_rot(rot: &Rotation3<f64>) -> Rpy {
    let m = rot.matrix();
    let sp = (-m[(2, 0)]).clamp(-1.0, 1.0);
    let cp = m[(0, 0)].hypot(m[(1, 0)]);
    if cp < 1e-12 {
        // Gimbal lock: only yaw - sign(pitch) * roll is defined; put it all in the yaw.
        let yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
        return Rpy::new(0.0, sp.asin(), yaw);
    }
    Rpy::new(m[(2, 1)].atan2(m[(2, 2)]), sp.atan2(cp), m[(1, 0)].atan2(m[(0, 0)]))
}

/// A pose from a position (m) and RPY angles (rad).
#[must_use]
pub fn iso_from_xyz_rpy(xyz: Vector3<f64>, rpy: Rpy) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(xyz), UnitQuaternion::from_rotation_matrix(&rot_from_rpy(rpy)))
}

/// The paper's 6-vector `p = (x, y, z, γ, β, α)` (Eq 1) of a pose.
#[must_use]
pub fn vec6_from_iso(iso: &Isometry3<f64>) -> Vector6<f64> {
    let t = iso.translation.vector;
    let rpy = rpy_from_rot(&iso.rotation.to_rotation_matrix());
    Vector6::new(t.x, t.y, t.z, rpy.roll_rad, rpy.pitch_rad, rpy.yaw_rad)
}

/// The pose of a 6-vector `p = (x, y, z, γ, β, α)` (Eq 1).
#[must_use]
pub fn iso_from_vec6(p: &Vector6<f64>) -> Isometry3<f64> {
    iso_from_xyz_rpy(Vector3::new(p[0], p[1], p[2]), Rpy::new(p[3], p[4], p[5]))
}

/// Rotation about x by `angle_rad`.
#[must_use]
pub fn rot_x(angle_rad: f64) -> Rotation3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c))
}

/// Rotation about y by `angle_rad`.
#[must_use]
pub fn rot_y(angle_rad: f64) -> Rotation3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c))
}

/// Rotation about z by `angle_rad`.
#[must_use]
pub fn rot_z(angle_rad: f64) -> Rotation3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
}

/// Wraps an angle into `(-π, π]`.
#[must_use]
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let a = angle_rad.rem_euclid(two_pi);
    if a > std::f64::consts::PI { a - two_pi } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: &Rotation3<f64>, b: &Rotation3<f64>, tol: f64) -> bool {
        (a.matrix() - b.matrix()).abs().max() < tol
    }

    #[test]
    fn rpy_is_rz_ry_rx() {
        let rpy = Rpy::new(0.3, -0.4, 1.2);
        let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), 1.2)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), -0.4)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3);
        assert!(close(&rot_from_rpy(rpy), &expected, 1e-15));
    }

    #[test]
    fn rpy_round_trip_and_gimbal_lock() {
        for &(r, p, y) in &[(0.1, 0.2, 0.3), (-3.0, 1.5, 3.1), (2.0, -1.2, -2.9), (0.0, 0.0, 0.0)] {
            let rpy = rpy_from_rot(&rot_from_rpy(Rpy::new(r, p, y)));
            assert!((rpy.roll_rad - r).abs() < 1e-12, "{rpy:?}");
            assert!((rpy.pitch_rad - p).abs() < 1e-12, "{rpy:?}");
            assert!((rpy.yaw_rad - y).abs() < 1e-12, "{rpy:?}");
        }
        let locked = rot_from_rpy(Rpy::new(0.4, FRAC_PI_2, 0.1));
        let rpy = rpy_from_rot(&locked);
        assert!(close(&rot_from_rpy(rpy), &locked, 1e-12));
        assert_eq!(rpy.roll_rad, 0.0);
    }

    #[test]
    fn vec6_round_trip() {
        let p = Vector6::new(0.1, -0.2, 0.8, 0.05, -0.1, 0.7);
        let back = vec6_from_iso(&iso_from_vec6(&p));
        assert!((back - p).abs().max() < 1e-12);
    }

    #[test]
    fn elementary_rotations_match_rpy() {
        for a in [-2.0, -0.3, 0.0, 0.7, 3.0] {
            assert!(close(&rot_x(a), &rot_from_rpy(Rpy::new(a, 0.0, 0.0)), 1e-15));
            assert!(close(&rot_y(a), &rot_from_rpy(Rpy::new(0.0, a, 0.0)), 1e-15));
            assert!(close(&rot_z(a), &rot_from_rpy(Rpy::new(0.0, 0.0, a)), 1e-15));
        }
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_angle(7.0) - (7.0 - std::f64::consts::TAU)).abs() < 1e-12);
    }
}
