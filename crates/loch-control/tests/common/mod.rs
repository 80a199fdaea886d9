//! A small kinematic plant for the controller tests: the joints follow the command exactly,
//! the base foot stays where it landed, the ankle sensors see the cart-table ZMP of the
//! (possibly offset) centre of mass, and the sole sensors see a floor made of springs.

#![allow(dead_code)]

use loch_control::{ControlOutput, JointFeedback, SensorSample};
use loch_gait::zmp::STANDARD_GRAVITY_M_S2;
use loch_model::{JOINT_COUNT, JointVector, RobotModel, Side, rpy_from_rot};
use nalgebra::{Isometry3, Point3, Vector2, Vector3, Vector6};

/// Floor stiffness under each sole sensor (N/m).
pub const FLOOR_N_PER_M: f64 = 1.0e5;

/// The floor: flat (z = 0), except on the left (y > 0) beyond `from_x_m`, where it is the
/// plane `z = slope · (p - origin)`.
#[derive(Debug, Clone, Copy)]
pub struct Floor {
    /// Where the inclined part starts (x in {W}).
    pub from_x_m: f64,
    /// A point of the plane at floor height 0.
    pub origin_m: Vector2<f64>,
    /// Rise per metre along x and along y.
    pub slope: Vector2<f64>,
}

impl Floor {
    pub fn flat() -> Self {
        Self { from_x_m: f64::INFINITY, origin_m: Vector2::zeros(), slope: Vector2::zeros() }
    }

    pub fn height_m(&self, x: f64, y: f64) -> f64 {
        if x < self.from_x_m || y <= 0.0 {
            0.0
        } else {
            self.slope.dot(&(Vector2::new(x, y) - self.origin_m))
        }
    }
}

pub struct Plant {
    pub model: RobotModel,
    pub floor: Floor,
    /// Model mismatch: the true COM is this far from the model's, in {W} (m).
    pub com_offset_m: Vector3<f64>,
    pub base: Side,
    pub w_from_base: Isometry3<f64>,
    pub q: JointVector,
    com_history: [Vector3<f64>; 2],
    ticks: u64,
    pub max_penetration_m: f64,
}

impl Plant {
    pub fn new(model: RobotModel, q: JointVector, step_width_m: f64) -> Self {
        let ankle = model.sole(Side::Right).ankle_height_m();
        Self {
            model,
            floor: Floor::flat(),
            com_offset_m: Vector3::zeros(),
            base: Side::Right,
            w_from_base: Isometry3::translation(0.0, -step_width_m / 2.0, ankle),
            q,
            com_history: [Vector3::zeros(); 2],
            ticks: 0,
            max_penetration_m: 0.0,
        }
    }

    pub fn w_from_pv(&self) -> Isometry3<f64> {
        let pv_from_base = self.model.leg_fk(self.base, &loch_model::leg_angles(&self.q, self.base));
        self.w_from_base * pv_from_base.inverse()
    }

    pub fn w_from_foot(&self, side: Side) -> Isometry3<f64> {
        self.w_from_pv() * self.model.leg_fk(side, &loch_model::leg_angles(&self.q, side))
    }

    /// Applies a command; the base switches to `base` (the controller's) at once.
    pub fn apply(&mut self, out: &ControlOutput) {
        let new_base = out.status.phase.base();
        if new_base != self.base {
            let w_from_new = self.w_from_foot(new_base);
            self.base = new_base;
            self.w_from_base = w_from_new;
        }
        self.q = out.q;
    }

    fn corner_forces(&mut self, side: Side) -> ([f64; 4], Vector6<f64>) {
        let w_from_foot = self.w_from_foot(side);
        let sole = *self.model.sole(side);
        let mut pressures = [0.0; 4];
        let mut wrench = Vector6::zeros();
        for (k, p) in sole.sensors_in_foot_m.iter().enumerate() {
            let w = w_from_foot * Point3::from(*p);
            let pen = self.floor.height_m(w.x, w.y) - w.z;
            if pen > 0.0 {
                self.max_penetration_m = self.max_penetration_m.max(pen);
                let f_w = Vector3::new(0.0, 0.0, FLOOR_N_PER_M * pen);
                let f = w_from_foot.rotation.inverse() * f_w;
                let t = p.cross(&f);
                pressures[k] = f.z;
                wrench += Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
            }
        }
        (pressures, wrench)
    }

    /// The sensors at time `t_s` for the current posture.
    pub fn sense(&mut self, t_s: f64, dt_s: f64, both_feet_loaded: bool) -> (SensorSample, JointFeedback) {
        let body = self.model.body_fk(&self.q);
        let w_from_pv = self.w_from_pv();
        let com = (w_from_pv * Point3::from(body.com_pv_m)).coords + self.com_offset_m;
        let acc = if self.ticks >= 2 {
            (com - 2.0 * self.com_history[0] + self.com_history[1]) / (dt_s * dt_s)
        } else {
            Vector3::zeros()
        };
        self.com_history[1] = self.com_history[0];
        self.com_history[0] = com;
        self.ticks += 1;
        let floor_z = self.w_from_base.translation.z - self.model.sole(self.base).ankle_height_m();
        let z_h = com.z - floor_z;
        let zmp = Vector2::new(com.x, com.y) - Vector2::new(acc.x, acc.y) * (z_h / STANDARD_GRAVITY_M_S2);
        let weight = self.model.total_mass_kg * STANDARD_GRAVITY_M_S2;
        let base = self.base;
        let is_loaded = |side: Side| both_feet_loaded || side == base;
        let share = if both_feet_loaded { weight / 2.0 } else { weight };
        let mut ft = [Vector6::zeros(); 2];
        let mut sole = [[0.0; 4]; 2];
        for side in Side::BOTH {
            let (p, w) = self.corner_forces(side);
            if is_loaded(side) {
                // The body's weight, with its centre of pressure at the ZMP, in this foot's frame.
                let foot = self.w_from_foot(side);
                let ankle = self.model.sole(side).ankle_height_m();
                let cop = foot.inverse() * Point3::new(zmp.x, zmp.y, foot.translation.z - ankle);
                let f = foot.rotation.inverse() * Vector3::new(0.0, 0.0, share);
                let r = Vector3::new(cop.x, cop.y, -ankle);
                let t = r.cross(&f);
                ft[side.index()] = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
                sole[side.index()] = [share / 4.0; 4];
            } else {
                ft[side.index()] = w;
                sole[side.index()] = p;
            }
        }
        let rpy = rpy_from_rot(&w_from_pv.rotation.to_rotation_matrix());
        (
            SensorSample { t_s, ft, sole_n: sole, gyro_rpy_rad: rpy.to_array(), gyro_rate_rad_s: [0.0; 3] },
            JointFeedback { t_s, q: self.q, fault_code: [0; JOINT_COUNT], command_latency_s: 0.0 },
        )
    }
}
