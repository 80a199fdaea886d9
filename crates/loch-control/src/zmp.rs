//! The measured ZMP from the two ankle force/torque sensors (Section IV).
//!
//! Each sensor gives the wrench the floor exerts on the foot, `(f_x, f_y, f_z, τ_x, τ_y, τ_z)`
//! in the foot frame at the sensor's origin, `d` above the sole. The centre of pressure of one
//! foot on its sole plane is `p_x = (-τ_y - f_x d) / f_z`, `p_y = (τ_x - f_y d) / f_z`; the
//! ZMP of both feet is the average of the two, weighted by the vertical forces, in the base
//! foot's frame.

use loch_model::Side;
use nalgebra::{Isometry3, Point3, Vector2, Vector6};

/// A measured ZMP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredZmp {
    /// In the base frame, on the floor (m).
    pub zmp_m: Vector2<f64>,
    /// Total vertical load (N).
    pub load_n: f64,
    /// Which feet carry load (left, right).
    pub loaded: [bool; 2],
}

/// Centre of pressure of one foot on its sole plane, in the foot frame (x, y), or `None`
/// when the foot carries less than `min_load_n`.
#[must_use]
pub fn foot_cop(wrench: &Vector6<f64>, ft_height_m: f64, min_load_n: f64) -> Option<Vector2<f64>> {
    let (fx, fy, fz, tx, ty) = (wrench[0], wrench[1], wrench[2], wrench[3], wrench[4]);
    if fz.is_nan() || fz < min_load_n {
        return None;
    }
    Some(Vector2::new((-ty - fx * ft_height_m) / fz, (tx - fy * ft_height_m) / fz))
}

/// The ZMP of both feet in the base frame. `base_from_foot` places each foot (left, right) in
/// the base frame; `ankle_height_m` is the sole plane's depth below the ankle. `None` when no
/// foot carries load (the robot is in the air: a fault upstream).
#[must_use]
pub fn measured_zmp(
    wrenches: [&Vector6<f64>; 2],
    base_from_foot: [&Isometry3<f64>; 2],
    ft_height_m: f64,
    ankle_height_m: f64,
    min_load_n: f64,
) -> Option<MeasuredZmp> {
    let mut sum = Vector2::zeros();
    let mut load = 0.0;
    let mut loaded = [false; 2];
    for side in Side::BOTH {
        let k = side.index();
        if let Some(cop) = foot_cop(wrenches[k], ft_height_m, min_load_n) {
            let p = base_from_foot[k] * Point3::new(cop.x, cop.y, -ankle_height_m);
            let fz = wrenches[k][2];
            sum += Vector2::new(p.x, p.y) * fz;
            load += fz;
            loaded[k] = true;
        }
    }
    (load > 0.0).then(|| MeasuredZmp { zmp_m: sum / load, load_n: load, loaded })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cop_of_a_point_load() {
        // 400 N pressing at (0.05, -0.02) on the sole, sensor 0.1 m above: the torque at the
        // sensor is r × f with r = (0.05, -0.02, -0.1).
        let f = nalgebra::Vector3::new(0.0, 0.0, 400.0);
        let r = nalgebra::Vector3::new(0.05, -0.02, -0.1);
        let t = r.cross(&f);
        let w = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
        let cop = foot_cop(&w, 0.1, 10.0).expect("loaded");
        assert!((cop - Vector2::new(0.05, -0.02)).norm() < 1e-12, "{cop:?}");
        // A shear force at the sole does not move the centre of pressure.
        let f = nalgebra::Vector3::new(30.0, -20.0, 400.0);
        let t = r.cross(&f);
        let w = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
        let cop = foot_cop(&w, 0.1, 10.0).expect("loaded");
        assert!((cop - Vector2::new(0.05, -0.02)).norm() < 1e-12, "{cop:?}");
        assert!(foot_cop(&Vector6::new(0.0, 0.0, 5.0, 0.0, 0.0, 0.0), 0.1, 10.0).is_none());
        assert!(foot_cop(&Vector6::new(0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0), 0.1, 10.0).is_none());
    }

    #[test]
    fn two_feet_weighted_by_load() {
        let w_l = Vector6::new(0.0, 0.0, 300.0, 0.0, 0.0, 0.0);
        let w_r = Vector6::new(0.0, 0.0, 100.0, 0.0, 0.0, 0.0);
        let left = Isometry3::translation(0.2, 0.18, 0.0);
        let right = Isometry3::identity();
        let z = measured_zmp([&w_l, &w_r], [&left, &right], 0.1, 0.1, 10.0).expect("loaded");
        assert!((z.zmp_m - Vector2::new(0.15, 0.135)).norm() < 1e-12, "{z:?}");
        assert_eq!(z.loaded, [true, true]);
        assert!((z.load_n - 400.0).abs() < 1e-12);
        let none = Vector6::zeros();
        assert!(measured_zmp([&none, &none], [&left, &right], 0.1, 0.1, 10.0).is_none());
    }
}
