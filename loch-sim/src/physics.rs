//! The simulated robot in rigid-body physics (MuJoCo): the URDF's robot ([`crate::mjcf`]) on
//! a free joint, its drives as position servos behind the same first-order lag as the
//! kinematic engine's, the floor as geometry. The sensors are read from the physics: each
//! ankle's force/torque is the floor's reaction on that foot's sole spheres (in the foot frame,
//! about the ankle, as the kinematic engine reports it), each sole sensor the normal force on
//! its sphere, the gyro the pelvis's attitude and body rate. A fall is judged physically: the
//! trunk tilted past a limit, the pelvis too low, or a body other than a sole on the floor.

use crate::error::SimError;
use crate::floor::Floor;
use crate::mjcf::{FLOOR_GEOM, FLOOR_PART, ROOT_JOINT, mjcf, parse_urdf, sole_geom_name};
use crate::plant::{ControllerView, Engine, Plant, PlantSpec};
use crate::robot::{Fall, Noise, SimConfig, Truth};
use loch_control::{JointFeedback, SensorSample};
use loch_gait::support::SupportPolygon;
use loch_model::{JOINT_COUNT, JOINT_NAMES, JointVector, RobotModel, Side, leg_angles};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector2, Vector3, Vector6};
use std::sync::{Arc, Mutex, Once};

/// Installs this engine for [`crate::make_plant`] (the `-mujoco` binaries and the tests call
/// it first).
pub fn install() {
    crate::plant::install_physics(|spec| Ok(Box::new(MujocoRobot::new(spec)?)));
}

/// Routes MuJoCo's messages to the `log` crate (and so to the daemons' log) instead of a
/// MUJOCO_LOG.TXT in the working directory, once, before the first model is loaded.
fn route_mujoco_log() {
    static HOOK: Once = Once::new();
    // SAFETY: every use of MuJoCo in this crate goes through `MujocoRobot::new`, which calls
    // this first; the `Once` holds any other caller until the hook is in place.
    HOOK.call_once(|| unsafe { mujoco_rs::logging::install_logging_hook() });
}

/// A link's name as `'static` (the name in a [`Fall`] is, like the others): each name is kept
/// once per process, however many robots are made.
fn intern(name: &str) -> &'static str {
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_string().into_boxed_str());
    names.push(n);
    n
}

/// What a geom is to the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
enum GeomRole {
    Floor,
    /// Sensor `k` of a sole.
    Sole(Side, usize),
    /// Any other part of the robot: touching the floor is a fall.
    Body(&'static str),
}

/// The simulated robot in MuJoCo.
pub struct MujocoRobot {
    model: RobotModel,
    floor: Floor,
    config: SimConfig,
    data: MjData<Arc<MjModel>>,
    /// qpos and qvel addresses of the walking joints, by joint index.
    qpos_adr: [usize; JOINT_COUNT],
    roles: Vec<GeomRole>,
    pelvis_body: usize,
    foot_body: [usize; 2],
    target: JointVector,
    q: JointVector,
    noise: Noise,
    fall: Option<Fall>,
    max_penetration_m: f64,
    fault_code: [u16; JOINT_COUNT],
}

impl std::fmt::Debug for MujocoRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MujocoRobot")
            .field("floor", &self.floor.name())
            .field("q", &self.q)
            .finish_non_exhaustive()
    }
}

impl MujocoRobot {
    /// The robot of `spec.urdf` (whose validated model is `spec.model`) standing at `spec.q`
    /// with the right foot at `(0, -step_width/2)` on the floor, {W} midway between the feet.
    pub fn new(spec: &PlantSpec<'_>) -> Result<Self, SimError> {
        let PlantSpec { urdf: urdf_text, model, floor, config, q, step_width_m } = spec.clone();
        let (model, floor) = (model.clone(), floor.clone());
        config.validate()?;
        let urdf = parse_urdf(urdf_text, &model.source.display().to_string())?;
        // The right sole on the floor under its ankle, the robot posed by its joints.
        let ankle = model.sole(Side::Right).ankle_height_m();
        let floor_z = floor.height_m(0.0, -step_width_m / 2.0);
        let w_from_base = Isometry3::translation(0.0, -step_width_m / 2.0, ankle + floor_z);
        let w_from_pv = w_from_base * model.leg_fk(Side::Right, &leg_angles(&q, Side::Right)).inverse();
        let text = mjcf(&urdf, &model, &floor, &config.mujoco, &w_from_pv)?;
        route_mujoco_log();
        let mj = MjModel::from_xml_string(&text)
            .map_err(|e| SimError::Setup(format!("MuJoCo refused the robot's model: {e}")))?;
        let mj = Arc::new(mj);
        let id = |kind: MjtObjBase, name: &str| {
            mj.name_to_id(kind, name)
                .ok_or_else(|| SimError::Setup(format!("no `{name}` in the MuJoCo model")))
        };
        let mut qpos_adr = [0; JOINT_COUNT];
        for (k, name) in JOINT_NAMES.iter().enumerate() {
            let j = id(MjtObjBase::mjOBJ_JOINT, name)?;
            qpos_adr[k] = usize::try_from(mj.jnt_qposadr()[j]).unwrap_or(0);
            let a = id(MjtObjBase::mjOBJ_ACTUATOR, name)?;
            if a != k {
                return Err(SimError::Setup(format!("actuator `{name}` is number {a}, not {k}")));
            }
        }
        let root = id(MjtObjBase::mjOBJ_JOINT, ROOT_JOINT)?;
        let pelvis_body = usize::try_from(mj.jnt_bodyid()[root]).unwrap_or(0);
        let foot_body = [
            usize::try_from(mj.geom_bodyid()[id(MjtObjBase::mjOBJ_GEOM, &sole_geom_name(Side::Left, 0))?])
                .unwrap_or(0),
            usize::try_from(mj.geom_bodyid()[id(MjtObjBase::mjOBJ_GEOM, &sole_geom_name(Side::Right, 0))?])
                .unwrap_or(0),
        ];
        let sole_names: Vec<(String, Side, usize)> = Side::BOTH
            .iter()
            .flat_map(|&side| (0..4).map(move |k| (sole_geom_name(side, k), side, k)))
            .collect();
        let mut roles = Vec::with_capacity(mj.geom_bodyid().len());
        for (g, body) in mj.geom_bodyid().iter().enumerate() {
            let name = mj.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("");
            roles.push(if name == FLOOR_GEOM || name.starts_with(FLOOR_PART) {
                GeomRole::Floor
            } else if let Some((_, side, k)) = sole_names.iter().find(|(n, _, _)| n == name) {
                GeomRole::Sole(*side, *k)
            } else {
                let b = usize::try_from(*body).unwrap_or(0);
                GeomRole::Body(intern(mj.id_to_name(MjtObjBase::mjOBJ_BODY, b).unwrap_or("a body")))
            });
        }
        let mut data = MjData::new(mj.clone());
        // The robot's pose: the free joint (position, then the quaternion w x y z), the joints.
        let t = w_from_pv.translation.vector;
        let r = w_from_pv.rotation.quaternion();
        data.qpos_mut()[..7].copy_from_slice(&[t.x, t.y, t.z, r.w, r.i, r.j, r.k]);
        for k in 0..JOINT_COUNT {
            data.qpos_mut()[qpos_adr[k]] = q[k];
            data.ctrl_mut()[k] = q[k];
        }
        data.forward();
        Ok(Self {
            noise: Noise::new(config.seed),
            model,
            floor,
            config,
            data,
            qpos_adr,
            roles,
            pelvis_body,
            foot_body,
            target: q,
            q,
            fall: None,
            max_penetration_m: 0.0,
            fault_code: [0; JOINT_COUNT],
        })
    }

    fn body_pose(&self, body: usize) -> Isometry3<f64> {
        let p = self.data.xpos()[body];
        let q = self.data.xquat()[body];
        Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
        )
    }
}

/// What the contacts of one instant add up to.
#[derive(Debug, Default)]
struct Contacts {
    ft: [Vector6<f64>; 2],
    sole_n: [[f64; 4]; 2],
    penetration_m: [f64; 2],
    /// Sum of the vertical forces and of their moments (for the centre of pressure).
    fz_n: f64,
    moment: Vector2<f64>,
    points: [Vector2<f64>; 8],
    n_points: usize,
    body: Option<&'static str>,
}

impl MujocoRobot {
    /// The floor's contacts with the robot, the feet at `feet` (left, right).
    fn contacts(&self, feet: &[Isometry3<f64>; 2]) -> Contacts {
        let mut c = Contacts::default();
        for (i, contact) in self.data.contact().iter().enumerate() {
            let (g1, g2) = (contact.geom[0], contact.geom[1]);
            let role = |g: i32| usize::try_from(g).ok().and_then(|g| self.roles.get(g)).copied();
            let (floor_first, other) = match (role(g1), role(g2)) {
                (Some(GeomRole::Floor), Some(o)) => (true, o),
                (Some(o), Some(GeomRole::Floor)) => (false, o),
                _ => continue,
            };
            let (side, k) = match other {
                GeomRole::Sole(side, k) => (side, k),
                GeomRole::Body(name) => {
                    c.body.get_or_insert(name);
                    continue;
                }
                GeomRole::Floor => continue,
            };
            let Ok(f) = self.data.try_contact_force(i) else { continue };
            // The contact frame's rows: the normal (from geom 1 to geom 2), two tangents; the
            // force is geom 1's on geom 2.
            let fr = &contact.frame;
            let axis = |r: usize| Vector3::new(fr[3 * r], fr[3 * r + 1], fr[3 * r + 2]);
            let mut f_w = axis(0) * f[0] + axis(1) * f[1] + axis(2) * f[2];
            if !floor_first {
                f_w = -f_w;
            }
            let p_w = Vector3::new(contact.pos[0], contact.pos[1], contact.pos[2]);
            let foot = &feet[side.index()];
            let f_foot = foot.rotation.inverse() * f_w;
            let r_foot = foot.inverse_transform_point(&p_w.into()).coords;
            let t_foot = r_foot.cross(&f_foot);
            c.ft[side.index()] += Vector6::new(f_foot.x, f_foot.y, f_foot.z, t_foot.x, t_foot.y, t_foot.z);
            c.sole_n[side.index()][k] += f[0].max(0.0);
            c.penetration_m[side.index()] = c.penetration_m[side.index()].max(-contact.dist);
            c.fz_n += f_w.z;
            c.moment += p_w.xy() * f_w.z;
            if c.n_points < c.points.len() && f[0] > 0.0 {
                c.points[c.n_points] = p_w.xy();
                c.n_points += 1;
            }
        }
        c
    }
}

impl Plant for MujocoRobot {
    fn engine(&self) -> Engine {
        Engine::Mujoco
    }

    fn step(&mut self, command: &JointVector, _view: &ControllerView, dt_s: f64) {
        let lag = self.config.drive_lag_s;
        let a = if lag > 0.0 { dt_s / (lag + dt_s) } else { 1.0 };
        for k in 0..JOINT_COUNT {
            let c = command[k];
            if c.is_finite() {
                let lim = &self.model.limits[k];
                self.target[k] =
                    (self.target[k] + (c - self.target[k]) * a).clamp(lim.lower_rad, lim.upper_rad);
            }
        }
        for k in 0..JOINT_COUNT {
            self.data.ctrl_mut()[k] = self.target[k];
        }
        let h = self.config.mujoco.timestep_s;
        let n = ((dt_s / h).round() as u32).max(1);
        for _ in 0..n {
            self.data.step();
        }
    }

    fn sense(
        &mut self,
        t_s: f64,
        _dt_s: f64,
        _view: &ControllerView,
    ) -> (SensorSample, JointFeedback, Truth) {
        for k in 0..JOINT_COUNT {
            self.q[k] = self.data.qpos()[self.qpos_adr[k]];
        }
        let w_from_pv = self.body_pose(self.pelvis_body);
        let feet = [self.body_pose(self.foot_body[0]), self.body_pose(self.foot_body[1])];
        let c = self.contacts(&feet);
        let com = self.data.subtree_com()[self.pelvis_body];
        let com_w_m = Vector3::new(com[0], com[1], com[2]);
        let (zmp_w_m, zmp_margin_m) = if c.fz_n > 1.0 {
            let cop = c.moment / c.fz_n;
            let margin = SupportPolygon::hull(&c.points[..c.n_points])
                .and_then(|p| p.signed_distance_m(cop))
                .unwrap_or(f64::NAN);
            (cop, margin)
        } else {
            (com_w_m.xy(), f64::NAN)
        };
        // Falls: the trunk tilted, the pelvis low, a body other than a sole on the floor.
        let rot = w_from_pv.rotation.to_rotation_matrix();
        let tilt = rot[(2, 2)].clamp(-1.0, 1.0).acos();
        let m = &self.config.mujoco;
        let pv = w_from_pv.translation.vector;
        let pelvis_height_m = pv.z - self.floor.height_m(pv.x, pv.y);
        if self.fall.is_none() {
            self.fall = if tilt > m.fall_tilt_deg.to_radians() {
                Some(Fall::Tilt { tilt_deg: tilt.to_degrees() })
            } else if pelvis_height_m < m.fall_pelvis_height_m {
                Some(Fall::PelvisLow { height_m: pelvis_height_m })
            } else {
                c.body.map(|body| Fall::BodyOnFloor { body })
            };
        }
        for side in Side::BOTH {
            self.max_penetration_m = self.max_penetration_m.max(c.penetration_m[side.index()]);
        }
        let mut ft = c.ft;
        self.noise.on_wrenches(&self.config, &mut ft);
        let gyro = self.noise.on_attitude(&self.config, &rot);
        // The free joint's angular velocity is in the pelvis frame, as a gyro measures it.
        let w = &self.data.qvel()[3..6];
        (
            SensorSample {
                t_s,
                ft,
                sole_n: c.sole_n,
                gyro_rpy_rad: gyro,
                gyro_rate_rad_s: [w[0], w[1], w[2]],
            },
            JointFeedback { t_s, q: self.q, fault_code: self.fault_code, command_latency_s: 0.0 },
            Truth {
                com_w_m,
                zmp_w_m,
                zmp_margin_m,
                w_from_pv,
                w_from_foot: feet,
                penetration_m: c.penetration_m,
            },
        )
    }

    fn fall(&self) -> Option<Fall> {
        self.fall
    }

    fn max_penetration_m(&self) -> f64 {
        self.max_penetration_m
    }

    fn q(&self) -> &JointVector {
        &self.q
    }

    fn set_drive_fault(&mut self, joint: usize, code: u16) {
        if let Some(c) = self.fault_code.get_mut(joint) {
            *c = code;
        }
    }
}
