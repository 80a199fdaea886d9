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

/// How the simulated robot stands on the floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// The controller's support foot is the base, fixed where it is when the controller
    /// switches to it, and the load follows the controller's phase: both feet in double
    /// support, the base alone in single support. Right when the robot moves in step with the
    /// controller (the lockstep simulation).
    #[default]
    Planned,
    /// The robot rests on the floor under its own weight, whatever the controller thinks: its
    /// height is where the floor's springs under the eight sole points carry the weight, each
    /// foot carries what its points carry, and the base (the foot that does not slip) is the
    /// foot carrying more, switching when the other carries [`BASE_SWITCH_FRACTION`] of the
    /// weight more and stands on at least [`BASE_MIN_POINTS`] sole points. A foot touching on
    /// an edge or a corner pivots there: its sensor reads its springs alone. Right when the
    /// robot's motion lags the controller's view of it (the simulated robot process, behind
    /// the actuation buffer).
    Settled,
}

/// [`ContactModel::Settled`]: the base switches to the other foot when that foot carries this
/// fraction of the weight more than the base.
pub const BASE_SWITCH_FRACTION: f64 = 0.02;

/// [`ContactModel::Settled`]: a foot becomes the base only with at least this many of its four
/// sole points in contact. A foot landing on an edge or a
/// corner of a tilted floor pivots there until its sole lies on the floor; held as the base it
/// would turn the whole robot about that edge as its ankle conformed.
pub const BASE_MIN_POINTS: usize = 3;

/// [`ContactModel::Settled`]: a foot whose lowest sole point is within this of the floor (m) is
/// part of the support polygon. The springs share the weight by the feet's heights alone, not
/// by where the ZMP is: the kinematic robot does not tilt on the floor's compliance. A real
/// one would, by less than 0.3 degrees, onto a foot this close to the floor as soon as the
/// ZMP moved over it; a foot merely touching may carry almost nothing here while the ZMP is
/// over it.
pub const SUPPORT_GAP_M: f64 = 0.001;

/// [`ContactModel::Settled`]: a sole point of a foot that is not the base which goes deeper
/// than this into the floor across the face of an obstacle is a swing collision (m). The
/// lockstep simulation's check ([`ContactModel::Planned`]) uses the same depth.
pub const FACE_HIT_DEPTH_M: f64 = 0.001;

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
    /// How the robot stands on the floor: `planned` or `settled` ([`ContactModel`]); the
    /// kinematic engine's.
    pub contact: ContactModel,
    /// `[sim.mujoco]`: the physics engine's model of the robot and the floor.
    pub mujoco: crate::mjcf::MujocoConfig,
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
            contact: ContactModel::Planned,
            mujoco: crate::mjcf::MujocoConfig::default(),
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
        crate::error::check_ranges(&checks)?;
        self.mujoco.validate()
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
    /// Physics: the trunk tilted past the limit (`[sim.mujoco] fall_tilt_deg`).
    Tilt {
        /// Its tilt from vertical (degrees).
        tilt_deg: f64,
    },
    /// Physics: the pelvis came lower than the limit above the floor
    /// (`[sim.mujoco] fall_pelvis_height_m`).
    PelvisLow {
        /// Its height (m).
        height_m: f64,
    },
    /// Physics: a body other than a sole touched the floor.
    BodyOnFloor {
        /// The link.
        body: &'static str,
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
            Fall::Tilt { tilt_deg } => write!(f, "trunk tilted {tilt_deg:.1} degrees from vertical"),
            Fall::PelvisLow { height_m } => write!(f, "pelvis {height_m:.3} m above the floor"),
            Fall::BodyOnFloor { body } => write!(f, "`{body}` touched the floor"),
        }
    }
}

/// A small deterministic noise source (splitmix64 and Box-Muller).
#[derive(Debug, Clone)]
pub(crate) struct Noise(u64);

impl Noise {
    /// A source from a seed.
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// `[sim]`'s force and torque noise on the ankle wrenches.
    pub(crate) fn on_wrenches(&mut self, config: &SimConfig, ft: &mut [Vector6<f64>; 2]) {
        for w in ft {
            for k in 0..6 {
                let s = if k < 3 { config.force_noise_n } else { config.torque_noise_nm };
                w[k] += self.gauss(s);
            }
        }
    }

    /// The gyro's roll, pitch and yaw of an attitude, `[sim]`'s noise on roll and pitch.
    pub(crate) fn on_attitude(&mut self, config: &SimConfig, rot: &nalgebra::Rotation3<f64>) -> [f64; 3] {
        let rpy = rpy_from_rot(rot);
        let g = config.gyro_noise_rad;
        [rpy.roll_rad + self.gauss(g), rpy.pitch_rad + self.gauss(g), rpy.yaw_rad]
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
    /// [`ContactModel::Settled`]: the sole points after the last step, for the swing
    /// collision check.
    sole_points_prev_w: Option<[Point3<f64>; 8]>,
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
        let mut robot = Self {
            noise: Noise::new(config.seed),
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
            sole_points_prev_w: None,
        };
        if robot.config.contact == ContactModel::Settled {
            robot.settle();
        }
        Ok(robot)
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
        match self.config.contact {
            ContactModel::Planned => {
                if support != self.base {
                    // Touchdown: the new base foot stays where it is.
                    let w_from_new = self.w_from_foot(support);
                    self.base = support;
                    self.w_from_base = w_from_new;
                }
            }
            ContactModel::Settled => {
                self.settle();
                self.check_face_hit();
            }
        }
    }

    /// [`ContactModel::Settled`]: a sole point of the foot that is not the base which went
    /// into the floor across a face steeper than 45 degrees (the floor under it rose by more
    /// than it moved sideways: the edge of a hump or a step) by more than
    /// [`FACE_HIT_DEPTH_M`] is a swing foot hitting an obstacle. A foot coming down onto the
    /// floor, or leaving it, never crosses such a face.
    fn check_face_hit(&mut self) {
        let now = self.sole_points_w();
        if let Some(prev) = self.sole_points_prev_w
            && self.fall.is_none()
        {
            for (k, (p1, p0)) in now.iter().zip(prev.iter()).enumerate() {
                let side = if k < 4 { Side::Left } else { Side::Right };
                if side == self.base {
                    continue;
                }
                let rise_m = self.floor.height_m(p1.x, p1.y) - self.floor.height_m(p0.x, p0.y);
                let sideways_m = (p1.coords.xy() - p0.coords.xy()).norm();
                let depth_m = self.floor.height_m(p1.x, p1.y) - p1.z;
                if rise_m > sideways_m && depth_m > FACE_HIT_DEPTH_M {
                    self.fall = Some(Fall::SwingCollision { foot: side.name(), depth_m });
                    break;
                }
            }
        }
        self.sole_points_prev_w = Some(now);
    }

    /// Each foot's four sole points in {W}, left foot first.
    fn sole_points_w(&self) -> [Point3<f64>; 8] {
        let mut points = [Point3::origin(); 8];
        for side in Side::BOTH {
            let w_from_foot = self.w_from_foot(side);
            for (k, p) in self.model.sole(side).sensors_in_foot_m.iter().enumerate() {
                points[4 * side.index() + k] = w_from_foot * Point3::from(*p);
            }
        }
        points
    }

    /// The depth of each foot's four sole points below the floor (m; negative: above), left
    /// foot first.
    fn sole_depths_m(&self) -> [f64; 8] {
        self.sole_points_w().map(|w| self.floor.height_m(w.x, w.y) - w.z)
    }

    /// [`ContactModel::Settled`]: moves the robot up or down until the floor's springs carry its
    /// weight, then makes the foot that carries clearly more the base.
    fn settle(&mut self) {
        let depth = self.sole_depths_m();
        if depth.iter().any(|d| !d.is_finite()) {
            return;
        }
        // Water filling: with the m deepest points in contact, the shift that makes their
        // springs carry the weight; the first m whose next point stays out of contact.
        let need_m = self.model.total_mass_kg * STANDARD_GRAVITY_M_S2 / self.config.floor_stiffness_n_per_m;
        let mut sorted = depth;
        sorted.sort_unstable_by(|a, b| b.total_cmp(a));
        let mut sum_m = 0.0;
        let mut shift_m = need_m - sorted[0];
        for m in 1..=sorted.len() {
            sum_m += sorted[m - 1];
            shift_m = (need_m - sum_m) / m as f64;
            if m == sorted.len() || sorted[m] + shift_m <= 0.0 {
                break;
            }
        }
        self.w_from_base.translation.vector.z -= shift_m;
        let contact = foot_contact(&depth.map(|d| d + shift_m));
        let ((base_m, _), (other_m, other_points)) =
            (contact[self.base.index()], contact[self.base.other().index()]);
        // A foot touching with an edge or a corner only pivots there: it cannot hold the robot.
        if other_m - base_m > BASE_SWITCH_FRACTION * need_m && other_points >= BASE_MIN_POINTS {
            let side = self.base.other();
            let w_from_new = self.w_from_foot(side);
            self.base = side;
            self.w_from_base = w_from_new;
        }
    }

    /// The lowest sole point of each foot above the floor (m; negative: into the floor).
    #[must_use]
    pub fn clearance_m(&self) -> [f64; 2] {
        lowest_clearance_m(&self.sole_depths_m())
    }

    /// The foot fixed on the floor.
    #[must_use]
    pub fn base(&self) -> Side {
        self.base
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
        let feet = [self.w_from_foot(Side::Left), self.w_from_foot(Side::Right)];
        let mut ft = [Vector6::zeros(); 2];
        let mut sole = [[0.0; 4]; 2];
        let mut penetration = [0.0; 2];
        let in_contact = match self.config.contact {
            ContactModel::Planned => {
                self.planned_sensors(&feet, zmp, both_loaded, &mut ft, &mut sole, &mut penetration)
            }
            ContactModel::Settled => self.settled_sensors(&feet, zmp, &mut ft, &mut sole, &mut penetration),
        };
        for side in Side::BOTH {
            let deepest = penetration[side.index()];
            self.max_penetration_m = self.max_penetration_m.max(deepest);
            // A swing foot touching the floor outside the window the controller allows.
            let swinging = match self.config.contact {
                ContactModel::Planned => !in_contact[side.index()],
                ContactModel::Settled => side != self.base,
            };
            if swinging && deepest > FACE_HIT_DEPTH_M && !contact_allowed && self.fall.is_none() {
                self.fall = Some(Fall::SwingCollision { foot: side.name(), depth_m: deepest });
            }
            if deepest > self.config.max_penetration_m && self.fall.is_none() {
                self.fall = Some(Fall::Penetration { foot: side.name(), depth_m: deepest });
            }
        }
        // Noise on what the sensors report.
        self.noise.on_wrenches(&self.config, &mut ft);
        let margin = self.support_margin(&feet, in_contact, zmp);
        if margin < 0.0 {
            self.zmp_outside_s += dt_s;
            if self.zmp_outside_s > self.config.fall_zmp_outside_s && self.fall.is_none() {
                self.fall = Some(Fall::ZmpOutside { for_s: self.zmp_outside_s });
            }
        } else {
            self.zmp_outside_s = 0.0;
        }
        let gyro = self.noise.on_attitude(&self.config, &w_from_pv.rotation.to_rotation_matrix());
        (
            SensorSample { t_s, ft, sole_n: sole, gyro_rpy_rad: gyro, gyro_rate_rad_s: [0.0; 3] },
            JointFeedback { t_s, q: self.q, fault_code: self.swing_fault_code, command_latency_s: 0.0 },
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

    /// [`ContactModel::Planned`]: the loaded feet (both in double support, the base in single
    /// support) share the weight, its centre of pressure at the cart-table ZMP; a foot not
    /// loaded reads the springs under its sole points. Returns the loaded feet.
    fn planned_sensors(
        &self,
        feet: &[Isometry3<f64>; 2],
        zmp: Vector2<f64>,
        both_loaded: bool,
        ft: &mut [Vector6<f64>; 2],
        sole: &mut [[f64; 4]; 2],
        penetration: &mut [f64; 2],
    ) -> [bool; 2] {
        let weight = self.model.total_mass_kg * STANDARD_GRAVITY_M_S2;
        let share = if both_loaded { weight / 2.0 } else { weight };
        let mut loaded = [false; 2];
        for side in Side::BOTH {
            let i = side.index();
            let (p, w, deepest) = self.corners(side, &feet[i]);
            penetration[i] = deepest;
            loaded[i] = both_loaded || side == self.base;
            if loaded[i] {
                let ankle = self.model.sole(side).ankle_height_m();
                let cop = feet[i].inverse() * Point3::new(zmp.x, zmp.y, feet[i].translation.z - ankle);
                let f = feet[i].rotation.inverse() * Vector3::new(0.0, 0.0, share);
                let t = Vector3::new(cop.x, cop.y, -ankle).cross(&f);
                ft[i] = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z);
                sole[i] = [share / 4.0; 4];
            } else {
                ft[i] = w;
                sole[i] = p;
            }
        }
        loaded
    }

    /// [`ContactModel::Settled`]: each foot's wrench is what its sole points' springs push,
    /// plus its share (by load) of the moment that moves the centre of pressure of the whole
    /// floor reaction to the cart-table ZMP; the sole sensors read the springs. Returns the
    /// feet in support (within [`SUPPORT_GAP_M`] of the floor).
    fn settled_sensors(
        &self,
        feet: &[Isometry3<f64>; 2],
        zmp: Vector2<f64>,
        ft: &mut [Vector6<f64>; 2],
        sole: &mut [[f64; 4]; 2],
        penetration: &mut [f64; 2],
    ) -> [bool; 2] {
        for side in Side::BOTH {
            let i = side.index();
            (sole[i], ft[i], penetration[i]) = self.corners(side, &feet[i]);
        }
        let points_w = self.sole_points_w();
        let depth = points_w.map(|w| self.floor.height_m(w.x, w.y) - w.z);
        let contact = foot_contact(&depth);
        let load_n = contact.map(|(depth_m, _)| self.config.floor_stiffness_n_per_m * depth_m);
        let mut moment_w = Vector3::zeros();
        for (at, d) in points_w.iter().zip(depth) {
            if d > 0.0 {
                let f = self.config.floor_stiffness_n_per_m * d;
                moment_w += Vector3::new(at.x, at.y, 0.0).cross(&Vector3::new(0.0, 0.0, f));
            }
        }
        let total_n = load_n[0] + load_n[1];
        // A foot on an edge or a corner pivots there and takes no share of the moment: its
        // sensor reads its springs, which is what its landing controller acts on.
        let firm = contact.map(|(_, n)| n >= BASE_MIN_POINTS);
        let share_n =
            if firm[0] || firm[1] { [0, 1].map(|i| if firm[i] { load_n[i] } else { 0.0 }) } else { load_n };
        let share_total_n = share_n[0] + share_n[1];
        if total_n > 0.0 && share_total_n > 0.0 {
            // The whole reaction at the ZMP, less what the springs give, shared by load.
            let wanted = Vector3::new(zmp.x, zmp.y, 0.0).cross(&Vector3::new(0.0, 0.0, total_n));
            let extra_w = wanted - moment_w;
            for i in 0..2 {
                let t = feet[i].rotation.inverse() * (extra_w * (share_n[i] / share_total_n));
                ft[i] += Vector6::new(0.0, 0.0, 0.0, t.x, t.y, t.z);
            }
        }
        lowest_clearance_m(&depth).map(|c| c < SUPPORT_GAP_M)
    }

    fn support_margin(&self, feet: &[Isometry3<f64>; 2], in_contact: [bool; 2], zmp: Vector2<f64>) -> f64 {
        let sole = self.model.sole(Side::Left);
        let Ok(s) = Sole::new(sole.length_m, sole.width_m) else { return f64::NAN };
        let pose = |iso: &Isometry3<f64>| {
            let yaw = rpy_from_rot(&iso.rotation.to_rotation_matrix()).yaw_rad;
            PlanarPose::new(iso.translation.x, iso.translation.y, yaw)
        };
        let base = &feet[self.base.index()];
        let other = &feet[self.base.other().index()];
        let poly = if in_contact[0] && in_contact[1] {
            SupportPolygon::double_support(&s, &pose(base), &s, &pose(other))
        } else if in_contact[self.base.other().index()] {
            SupportPolygon::single_support(&s, &pose(other))
        } else {
            SupportPolygon::single_support(&s, &pose(base))
        };
        poly.and_then(|p| p.signed_distance_m(zmp)).unwrap_or(f64::NAN)
    }
}

/// Per foot (left first), for the depths of its four sole points (`depth_m`, m, negative above
/// the floor): how deep the points in contact go in all (m; times the floor's stiffness, the
/// load they carry) and how many are in contact.
fn foot_contact(depth_m: &[f64; 8]) -> [(f64, usize); 2] {
    [0, 1].map(|i| {
        depth_m[4 * i..4 * i + 4]
            .iter()
            .filter(|d| **d > 0.0)
            .fold((0.0, 0), |(sum_m, n), d| (sum_m + d, n + 1))
    })
}

/// Per foot (left first): its lowest sole point's height above the floor (m; negative: into
/// it), for the depths of the sole points (`depth_m`).
fn lowest_clearance_m(depth_m: &[f64; 8]) -> [f64; 2] {
    [0, 1].map(|i| -depth_m[4 * i..4 * i + 4].iter().copied().fold(f64::NEG_INFINITY, f64::max))
}
