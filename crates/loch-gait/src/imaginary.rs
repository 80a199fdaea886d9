//! The imaginary foot of Section III.D (Eqs 8-11).
//!
//! After a swing foot lands on an uneven floor, its orientation in {W} follows from the trunk
//! gyro and the leg kinematics (Eq 8). The imaginary foot {LF'} (or {RF'}) shares the real
//! foot's origin and yaw but lies level (Eq 10); the next phases are planned relative to it as
//! if the floor were flat, and converted back into the real foot frame before the inverse
//! kinematics with the rotation of Eq 11.
//!
//! Notation: the paper's `^M_N R` (frame N relative to frame M) is written `m_rot_n` here, so
//! that `p_m = m_rot_n * p_n`.

use loch_model::{Rpy, rot_from_rpy, rpy_from_rot};
use nalgebra::Rotation3;

/// Eq 8: the orientation of the landed foot in {W}, `^W_LF R = ^W_PV R  ^PV_LF R`, from the
/// trunk attitude (gyro) and the foot's orientation relative to the pelvis (forward
/// kinematics).
#[must_use]
pub fn w_rot_foot(w_rot_pv: &Rotation3<f64>, pv_rot_foot: &Rotation3<f64>) -> Rotation3<f64> {
    w_rot_pv * pv_rot_foot
}

/// Eqs 9-10: the imaginary foot in {W}: the yaw α of the real foot, no roll, no pitch.
#[must_use]
pub fn w_rot_imaginary(w_rot_foot: &Rotation3<f64>) -> Rotation3<f64> {
    let rpy = rpy_from_rot(w_rot_foot);
    rot_from_rpy(Rpy::new(0.0, 0.0, rpy.yaw_rad))
}

/// Eq 11: the rotation that takes a trajectory planned relative to the imaginary foot into
/// the real foot's frame: `p_foot = foot_rot_imaginary * p_imaginary`, with
/// `foot_rot_imaginary = (^W_LF R)^-1 R(0, 0, α)`.
#[must_use]
pub fn foot_rot_imaginary(w_rot_foot: &Rotation3<f64>) -> Rotation3<f64> {
    w_rot_foot.inverse() * w_rot_imaginary(w_rot_foot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn flat_floor_is_identity() {
        let w_rot_lf = rot_from_rpy(Rpy::new(0.0, 0.0, 0.4));
        assert!(foot_rot_imaginary(&w_rot_lf).angle() < 1e-15);
    }

    #[test]
    fn foot_on_a_five_degree_slope_with_yaw() {
        // The floor rises 5 degrees towards the foot's front (the foot is pitched nose-up,
        // a negative pitch about y), and the robot has turned 30 degrees to the left.
        let yaw = 30.0 * DEG;
        let w_rot_lf = rot_from_rpy(Rpy::new(0.0, -5.0 * DEG, yaw));
        let lf_rot_imag = foot_rot_imaginary(&w_rot_lf);
        // The imaginary foot is level with the same heading.
        let w_rot_imag = w_rot_lf * lf_rot_imag;
        let rpy = rpy_from_rot(&w_rot_imag);
        assert!(rpy.roll_rad.abs() < 1e-12 && rpy.pitch_rad.abs() < 1e-12, "{rpy:?}");
        assert!((rpy.yaw_rad - yaw).abs() < 1e-12);
        // Seen from the real foot, the imaginary foot is tilted by the slope: 5 degrees
        // about the foot's own y axis.
        assert!((lf_rot_imag.angle() - 5.0 * DEG).abs() < 1e-12);
        let axis = lf_rot_imag.axis().expect("a rotation").into_inner();
        assert!((axis - Vector3::y()).norm() < 1e-12 || (axis + Vector3::y()).norm() < 1e-12, "{axis:?}");
        // A pelvis planned 0.7 m straight above the imaginary foot is vertical in {W}: in the
        // real foot frame it leans 5 degrees towards the foot's front, whose nose points up.
        let pv_in_imag = Vector3::new(0.0, 0.0, 0.7);
        let pv_in_lf = lf_rot_imag * pv_in_imag;
        let pv_in_w = w_rot_lf * pv_in_lf;
        assert!(pv_in_w.x.abs() < 1e-12 && pv_in_w.y.abs() < 1e-12, "{pv_in_w:?}");
        assert!((pv_in_lf.x - 0.7 * (5.0 * DEG).sin()).abs() < 1e-12, "{pv_in_lf:?}");
    }

    #[test]
    fn eq8_gyro_and_kinematics() {
        // The trunk rolled 3 degrees, the foot rolled -3 degrees relative to the pelvis and
        // pitched 4 degrees: in {W} the foot is pitched 4 degrees and rolled 0.
        let w_rot_pv = rot_from_rpy(Rpy::new(3.0 * DEG, 0.0, 0.2));
        let pv_rot_lf = w_rot_pv.inverse() * rot_from_rpy(Rpy::new(0.0, 4.0 * DEG, 0.2));
        let w_rot_lf = w_rot_foot(&w_rot_pv, &pv_rot_lf);
        let rpy = rpy_from_rot(&w_rot_lf);
        assert!((rpy.pitch_rad - 4.0 * DEG).abs() < 1e-12 && rpy.roll_rad.abs() < 1e-12, "{rpy:?}");
        let imag = w_rot_imaginary(&w_rot_lf);
        assert!((rpy_from_rot(&imag).yaw_rad - 0.2).abs() < 1e-12);
    }
}
