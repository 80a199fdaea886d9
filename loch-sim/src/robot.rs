//! The simulated robot: emulated drives that track their commands with a lag, the pose by
//! forward kinematics with the base foot fixed on the floor (no slip), base switching at
//! touchdown, contact at the four sole pressure points, synthesised sensors, and falls.

use crate::floor::Floor;
use loch_control::{JointFeedback, SensorSample};
use loch_gait::support::{PlanarPose, Sole, SupportPolygon};
use loch_gait::zmp::STANDARD_GRAVITY_M_S2;
use loch_model::{JOINT_COUNT, JointVector, RobotModel, Side, leg_angles, rpy_from_rot};
use nalgebra::{Isometry3, Point3, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// `[sim]`: the simulated robot's imperfections and the fall criteria.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Time constant of the drives' position tracking (s), [0, 0.2].
    pub drive_lag_s: f64,
    /// Model mismatch: the true centre of mass is this far from the model's, in the pelvis
    /// frame (m), each in [-0.05, 0.05].
    pub com_offset_m: [f64; 3],
    /// Standard deviation of the force noise (N), [0, 50].
    pub force_noise_n: f64,
    /// Standard deviation of the torque noise (N m), [0, 5].
    pub torque_noise_nm: f64,
    /// Standard deviation of the gyro angle noise (rad), [0, 0.05].
    pub gyro_noise_rad: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Floor stiffness under each sole sensor (N/m), [1e4, 1e7].
    pub floor_stiffness_n_per_m: f64,
    /// A ZMP outside the support polygon for longer than this is a fall (s), [0, 2].
    pub fall_zmp_outside_s: f64,
    /// A foot deeper than this in the floor is a fall (m), [0.001, 0.05].
    pub max_penetration_m: f64,
    /// Bandwidth of the simulated force sensing (Hz), [0, 100]; 0: none. The centre of mass
    /// whose cart-table ZMP the ankle sensors see passes a critically damped second-order
    /// filter of this bandwidth: the robot's structure and the sensors' filters. A simulation
    /// whose joint positions arrive in bursts (a process scheduled late) needs it, or each
    /// burst is an acceleration spike.
    pub force_bandwidth_hz: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            drive_lag_s: 0.01,
            com_offset_m: [0.0; 3],
            force_noise_n: 0.0,
            torque_noise_nm: 0.0,
            gyro_noise_rad: 0.0,
            seed: 1,
            floor_stiffness_n_per_m: 1.0e5,
            fall_zmp_outside_s: 0.2,
            max_penetration_m: 0.005,
            force_bandwidth_hz: 0.0,
        }
    }
}

impl SimConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), crate::SimError> {
        let c = &self.com_offset_m;
        let checks = [
            ("drive_lag_s", self.drive_lag_s, 0.0, 0.2),
            ("com_offset_m[0]", c[0], -0.05, 0.05),
            ("com_offset_m[1]", c[1], -0.05, 0.05),
            ("com_offset_m[2]", c[2], -0.05, 0.05),
            ("force_noise_n", self.force_noise_n, 0.0, 50.0),
            ("torque_noise_nm", self.torque_noise_nm, 0.0, 5.0),
            ("gyro_noise_rad", self.gyro_noise_rad, 0.0, 0.05),
            ("floor_stiffness_n_per_m", self.floor_stiffness_n_per_m, 1e4, 1e7),
            ("fall_zmp_outside_s", self.fall_zmp_outside_s, 0.0, 2.0),
            ("max_penetration_m", self.max_penetration_m, 0.001, 0.05),
            ("force_bandwidth_hz", self.force_bandwidth_hz, 0.0, 100.0),
        ];
        for (name, value, min, max) in checks {
            if !(min..=max).contains(&value) {
                return Err(crate::SimError::OutOfRange { name, value, min, max });
            }
        }
        Ok(())
    }
}

/// Why a run ended as a fall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Fall {
    /// The ZMP stayed outside the support polygon too long.
    ZmpOutside {
        /// How long (s).
        for_s: f64,
    },
    /// A foot went too deep into the floor.
    Penetration {
        /// Which foot.
        foot: &'static str,
        /// How deep (m).
        depth_m: f64,
    },
    /// The swing foot hit the floor or an obstacle before its landing.
    SwingCollision {
        /// Which foot.
        foot: &'static str,
        /// How deep (m).
        depth_m: f64,
    },
}

impl std::fmt::Display for Fall {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fall::ZmpOutside { for_s } => write!(f, "ZMP outside the support polygon for {for_s:.3} s"),
            Fall::Penetration { foot, depth_m } => {
                write!(f, "{foot} foot {:.1} mm into the floor", depth_m * 1e3)
            }
            Fall::SwingCollision { foot, depth_m } => {
                write!(f, "{foot} swing foot hit the floor or an obstacle ({:.1} mm deep)", depth_m * 1e3)
            }
        }
    }
}

/// A small deterministic noise source (splitmix64 and Box-Muller).
#[derive(Debug, Clone)]
struct Noise(u64);

impl Noise {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma <= 0.0 {
            return 0.0;
        }
        let u1 = ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
        let u2 = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// What the simulated robot measured at one instant, besides the sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// True centre of mass in {W} (m).
    pub com_w_m: Vector3<f64>,
    /// True cart-table ZMP in {W} (m).
    pub zmp_w_m: Vector2<f64>,
    /// Its margin to the support polygon of the feet in contact (m).
    pub zmp_margin_m: f64,
    /// The pelvis in {W}.
    pub w_from_pv: Isometry3<f64>,
    /// The feet in {W}.
    pub w_from_foot: [Isometry3<f64>; 2],
    /// Deepest sole point below the floor, per foot (m).
    pub penetration_m: [f64; 2],
}

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct SimRobot {
    model: RobotModel,
    floor: Floor,
    config: SimConfig,
    q: JointVector,
    base: Side,
    w_from_base: Isometry3<f64>,
    com_history: [Vector3<f64>; 2],
    samples: u64,
    noise: Noise,
    zmp_outside_s: f64,
    fall: Option<Fall>,
    max_penetration_m: f64,
    swing_fault_code: [u16; JOINT_COUNT],
    /// The filtered centre of mass and its rate, for `force_bandwidth_hz`.
    com_filter: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl SimRobot {
    /// The robot standing at `q` with the right foot at `(0, -step_width/2)`, {W} midway
    /// between the feet.
    pub fn new(
        model: RobotModel,
        floor: Floor,
        config: SimConfig,
        q: JointVector,
        step_width_m: f64,
    ) -> Result<Self, crate::SimError> {
        config.validate()?;
        let ankle = model.sole(Side::Right).ankle_height_m();
        let floor_z = floor.height_m(0.0, -step_width_m / 2.0);
        Ok(Self {
            noise: Noise(config.seed),
            w_from_base: Isometry3::translation(0.0, -step_width_m / 2.0, ankle + floor_z),
            model,
            floor,
            config,
            q,
            base: Side::Right,
            com_history: [Vector3::zeros(); 2],
            samples: 0,
            zmp_outside_s: 0.0,
            fall: None,
            max_penetration_m: 0.0,
            swing_fault_code: [0; JOINT_COUNT],
            com_filter: None,
        })
    }

    /// The floor.
    #[must_use]
    pub fn floor(&self) -> &Floor {
        &self.floor
    }

    /// The fall that ended the run, if any.
    #[must_use]
    pub fn fall(&self) -> Option<Fall> {
        self.fall
    }

    /// The deepest any foot went into the floor (m).
    #[must_use]
    pub fn max_penetration_m(&self) -> f64 {
        self.max_penetration_m
    }

    /// The drives' positions (rad).
    #[must_use]
    pub fn q(&self) -> &JointVector {
        &self.q
    }

    /// Makes a drive report a fault code from now on (0 clears it).
    pub fn set_drive_fault(&mut self, joint: usize, code: u16) {
        if let Some(c) = self.swing_fault_code.get_mut(joint) {
            *c = code;
        }
    }

    /// The pelvis in {W}.
    #[must_use]
    pub fn w_from_pv(&self) -> Isometry3<f64> {
        let pv_from_base = self.model.leg_fk(self.base, &leg_angles(&self.q, self.base));
        self.w_from_base * pv_from_base.inverse()
    }

    /// A foot in {W}.
    #[must_use]
    pub fn w_from_foot(&self, side: Side) -> Isometry3<f64> {
        self.w_from_pv() * self.model.leg_fk(side, &leg_angles(&self.q, side))
    }

    /// Moves the drives towards the command over `dt_s`; `support` is the foot the controller
    /// stands on: the base switches when that foot has touched down.
    pub fn step(&mut self, command: &JointVector, support: Side, dt_s: f64) {
        let a = if self.config.drive_lag_s > 0.0 { dt_s / (self.config.drive_lag_s + dt_s) } else { 1.0 };
        for k in 0..JOINT_COUNT {
            let c = command[k];
            if c.is_finite() {
                let lim = &self.model.limits[k];
                self.q[k] = (self.q[k] + (c - self.q[k]) * a).clamp(lim.lower_rad, lim.upper_rad);
            }
        }
        if support != self.base {
            // Touchdown: the new base foot stays where it is.
            let w_from_new = self.w_from_foot(support);
            self.base = support;
            self.w_from_base = w_from_new;
        }
    }

    fn corners(&self, side: Side, w_from_foot: &Isometry3<f64>) -> ([f64; 4], Vector6<f64>, f64) {
        let sole = self.model.sole(side);
        let mut pressures = [0.0; 4];
        let mut wrench = Vector6::zeros();
        let mut deepest = 0.0f64;
        for (k, p) in sole.sensors_in_foot_m.iter().enumerate() {
            let w = w_from_foot * Point3::from(*p);
            let pen = self.floor.height_m(w.x, w.y) - w.z;
            deepest = deepest.max(pen);
            if pen > 0.0 {
                let f = w_from_foot.rotation.inverse()
                    * Vector3::new(0.0, 0.0, self.config.floor_stiffness_n_per_m * pen);
                let t = p.cross(&f);
                pressures[k] = f.z;
                wrench += Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
            }
        }
        (pressures, wrench, deepest)
    }

    /// The sensors at `t_s`. `both_loaded`: double support, the weight shared by the feet.
    /// `contact_allowed`: the swing foot may touch the floor now: it is lifting off or landing
    /// (else touching the floor is a collision).
    pub fn sense(
        &mut self,
        t_s: f64,
        dt_s: f64,
        both_loaded: bool,
        contact_allowed: bool,
    ) -> (SensorSample, JointFeedback, Truth) {
        let body = self.model.body_fk(&self.q);
        let w_from_pv = self.w_from_pv();
        let offset = w_from_pv.rotation * Vector3::from(self.config.com_offset_m);
        let com = (w_from_pv * Point3::from(body.com_pv_m)).coords + offset;
        let (com, acc) = if self.config.force_bandwidth_hz > 0.0 {
            // Critically damped: ẍ_f = ω² (x - x_f) - 2 ω ẋ_f, integrated semi-implicitly.
            let w = std::f64::consts::TAU * self.config.force_bandwidth_hz;
            let (x, v) = self.com_filter.get_or_insert((com, Vector3::zeros()));
            let a = (com - *x) * (w * w) - *v * (2.0 * w);
            *v += a * dt_s;
            *x += *v * dt_s;
            (*x, a)
        } else {
            let acc = if self.samples >= 2 {
                (com - 2.0 * self.com_history[0] + self.com_history[1]) / (dt_s * dt_s)
            } else {
                Vector3::zeros()
            };
            (com, acc)
        };
        self.com_history[1] = self.com_history[0];
        self.com_history[0] = com;
        self.samples += 1;
        let base_foot = self.w_from_base;
        let floor_z = self.floor.height_m(base_foot.translation.x, base_foot.translation.y);
        let z_h = (com.z - floor_z).max(0.1);
        let zmp = Vector2::new(com.x, com.y) - Vector2::new(acc.x, acc.y) * (z_h / STANDARD_GRAVITY_M_S2);
        let weight = self.model.total_mass_kg * STANDARD_GRAVITY_M_S2;
        let share = if both_loaded { weight / 2.0 } else { weight };
        let feet = [self.w_from_foot(Side::Left), self.w_from_foot(Side::Right)];
        let mut ft = [Vector6::zeros(); 2];
        let mut sole = [[0.0; 4]; 2];
        let mut penetration = [0.0; 2];
        for side in Side::BOTH {
            let i = side.index();
            let (p, w, deepest) = self.corners(side, &feet[i]);
            penetration[i] = deepest;
            self.max_penetration_m = self.max_penetration_m.max(deepest);
            let loaded = both_loaded || side == self.base;
            if loaded {
                let ankle = self.model.sole(side).ankle_height_m();
                let cop = feet[i].inverse() * Point3::new(zmp.x, zmp.y, feet[i].translation.z - ankle);
                let f = feet[i].rotation.inverse() * Vector3::new(0.0, 0.0, share);
                let t = Vector3::new(cop.x, cop.y, -ankle).cross(&f);
                ft[i] = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
                sole[i] = [share / 4.0; 4];
            } else {
                ft[i] = w;
                sole[i] = p;
                if deepest > 0.001 && !contact_allowed && self.fall.is_none() {
                    self.fall = Some(Fall::SwingCollision { foot: side.name(), depth_m: deepest });
                }
            }
            if deepest > self.config.max_penetration_m && self.fall.is_none() {
                self.fall = Some(Fall::Penetration { foot: side.name(), depth_m: deepest });
            }
        }
        // Noise on what the sensors report.
        for w in &mut ft {
            for k in 0..6 {
                let s = if k < 3 { self.config.force_noise_n } else { self.config.torque_noise_nm };
                w[k] += self.noise.gauss(s);
            }
        }
        let margin = self.support_margin(&feet, both_loaded, zmp);
        if margin < 0.0 {
            self.zmp_outside_s += dt_s;
            if self.zmp_outside_s > self.config.fall_zmp_outside_s && self.fall.is_none() {
                self.fall = Some(Fall::ZmpOutside { for_s: self.zmp_outside_s });
            }
        } else {
            self.zmp_outside_s = 0.0;
        }
        let rpy = rpy_from_rot(&w_from_pv.rotation.to_rotation_matrix());
        let g = self.config.gyro_noise_rad;
        let gyro = [rpy.roll_rad + self.noise.gauss(g), rpy.pitch_rad + self.noise.gauss(g), rpy.yaw_rad];
        (
            SensorSample { t_s, ft, sole_n: sole, gyro_rpy_rad: gyro, gyro_rate_rad_s: [0.0; 3] },
            JointFeedback { t_s, q: self.q, fault_code: self.swing_fault_code },
            Truth {
                com_w_m: com,
                zmp_w_m: zmp,
                zmp_margin_m: margin,
                w_from_pv,
                w_from_foot: feet,
                penetration_m: penetration,
            },
        )
    }

    fn support_margin(&self, feet: &[Isometry3<f64>; 2], both: bool, zmp: Vector2<f64>) -> f64 {
        let sole = self.model.sole(Side::Left);
        let Ok(s) = Sole::new(sole.length_m, sole.width_m) else { return f64::NAN };
        let pose = |iso: &Isometry3<f64>| {
            let yaw = rpy_from_rot(&iso.rotation.to_rotation_matrix()).yaw_rad;
            PlanarPose::new(iso.translation.x, iso.translation.y, yaw)
        };
        let base = &feet[self.base.index()];
        let other = &feet[self.base.other().index()];
        let poly = if both {
            SupportPolygon::double_support(&s, &pose(base), &s, &pose(other))
        } else {
            SupportPolygon::single_support(&s, &pose(base))
        };
        poly.and_then(|p| p.signed_distance_m(zmp)).unwrap_or(f64::NAN)
    }
}
