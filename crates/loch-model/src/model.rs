//! The robot model: the URDF loaded, validated and turned into precomputed chains.

use crate::error::ModelError;
use crate::{JOINT_COUNT, JOINT_NAMES, LEG_JOINTS, Side};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Position, velocity and effort limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest angle (rad).
    pub lower_rad: f64,
    /// Highest angle (rad).
    pub upper_rad: f64,
    /// Largest speed (rad/s).
    pub velocity_rad_s: f64,
    /// Largest torque (N m).
    pub effort_nm: f64,
}

impl JointLimits {
    /// Whether `q_rad` lies inside `[lower, upper]`.
    #[must_use]
    pub fn contains(&self, q_rad: f64) -> bool {
        q_rad >= self.lower_rad && q_rad <= self.upper_rad
    }

    /// `q_rad` clamped into `[lower, upper]`.
    #[must_use]
    pub fn clamp(&self, q_rad: f64) -> f64 {
        q_rad.clamp(self.lower_rad, self.upper_rad)
    }
}

/// One revolute joint of a chain: the fixed transform from the parent body, then a rotation
/// about `axis` (in the joint frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainJoint {
    /// parent body <- joint frame at zero angle.
    pub parent_from_joint: Isometry3<f64>,
    /// Unit rotation axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// The axis as an index: 0 = x, 1 = y, 2 = z (walking joints turn about one of the axes
    /// of {PV}, which the loader checks).
    pub axis_index: usize,
}

impl ChainJoint {
    /// parent body <- child body at angle `q_rad`.
    #[must_use]
    pub fn transform(&self, q_rad: f64) -> Isometry3<f64> {
        self.parent_from_joint * UnitQuaternion::from_axis_angle(&self.axis, q_rad)
    }
}

/// The mass of a moving body, with the masses of the links fixed to it lumped in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyMass {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the body frame (m).
    pub com_m: Vector3<f64>,
}

/// One leg: its chain from {PV} to the foot frame, and the geometry the analytic IK uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegModel {
    /// Which leg.
    pub side: Side,
    /// hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll.
    pub chain: [ChainJoint; LEG_JOINTS],
    /// The body that each joint moves (hip yaw link ... foot).
    pub bodies: [BodyMass; LEG_JOINTS],
    /// The hip centre (where the three hip axes meet) in {PV} (m).
    pub hip_pv_m: Vector3<f64>,
    /// Hip centre to knee axis (m).
    pub thigh_m: f64,
    /// Knee axis to ankle centre (m).
    pub shank_m: f64,
}

/// The sole of a foot: the sole plane under the ankle and the four pressure sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleModel {
    /// The sole frame's origin in the foot frame (m): the ankle is `-z` above the floor.
    pub sole_in_foot_m: Vector3<f64>,
    /// The pressure sensors in the foot frame: front left, front right, rear left, rear right.
    pub sensors_in_foot_m: [Vector3<f64>; 4],
    /// Sole length along the foot's x (m): the extent of the sensors.
    pub length_m: f64,
    /// Sole width along the foot's y (m).
    pub width_m: f64,
    /// The sole centre in the foot frame, x and y (m).
    pub centre_in_foot_m: [f64; 2],
}

impl SoleModel {
    /// Ankle height above the sole plane (m).
    #[must_use]
    pub fn ankle_height_m(&self) -> f64 {
        -self.sole_in_foot_m.z
    }
}

/// The validated robot: every walking joint, its limits, the chains and the masses. Plain
/// data of fixed size: copying it or using it allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// The robot's name in the URDF.
    pub name: String,
    /// The file it was loaded from (`<string>` when loaded from text).
    pub source: PathBuf,
    /// Limits by joint index.
    pub limits: [JointLimits; JOINT_COUNT],
    /// Left then right leg.
    pub legs: [LegModel; 2],
    /// Waist yaw, waist pitch.
    pub waist: [ChainJoint; 2],
    /// The waist yaw link and the trunk.
    pub waist_bodies: [BodyMass; 2],
    /// The pelvis.
    pub pelvis: BodyMass,
    /// The soles, left then right (same geometry on both, mirrored sensors allowed).
    pub soles: [SoleModel; 2],
    /// Sum of all link masses (kg).
    pub total_mass_kg: f64,
}

/// The links of the pressure sensors, per side prefix: front left, front right, rear left,
/// rear right.
pub const SENSOR_SUFFIXES: [&str; 4] = ["fsr_fl", "fsr_fr", "fsr_rl", "fsr_rr"];

/// The axis each walking joint must have, by position in the leg chain.
const LEG_AXES: [[f64; 3]; LEG_JOINTS] =
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
const WAIST_AXES: [[f64; 3]; 2] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]];
const GEOM_TOL: f64 = 1e-9;

impl RobotModel {
    /// Loads and validates a URDF file.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| ModelError::Read { file: path.to_path_buf(), source })?;
        Self::from_urdf_str(&text, path)
    }

    /// Loads and validates URDF text; `file` names it in errors.
    pub fn from_urdf_str(text: &str, file: impl AsRef<Path>) -> Result<Self, ModelError> {
        let file = file.as_ref().to_path_buf();
        let robot = parse_urdf(text, &file)?;
        Builder::new(&robot, file)?.build()
    }

    /// The model and the parsed URDF it was made from, from one parse (for [`crate::LinkTree`]).
    pub(crate) fn from_urdf_str_parsed(
        text: &str,
        file: &Path,
    ) -> Result<(Self, urdf_rs::Robot), ModelError> {
        let robot = parse_urdf(text, file)?;
        let model = Builder::new(&robot, file.to_path_buf())?.build()?;
        Ok((model, robot))
    }

    /// The leg of a side.
    #[must_use]
    pub fn leg(&self, side: Side) -> &LegModel {
        &self.legs[side.index()]
    }

    /// The sole of a side.
    #[must_use]
    pub fn sole(&self, side: Side) -> &SoleModel {
        &self.soles[side.index()]
    }
}

struct Builder<'a> {
    file: PathBuf,
    robot: &'a urdf_rs::Robot,
    joints: HashMap<&'a str, &'a urdf_rs::Joint>,
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    /// For each link, the joint whose child it is.
    parent_joint: HashMap<&'a str, &'a urdf_rs::Joint>,
}

/// URDF text parsed; the parser is third-party code: a panic inside it must not take the
/// daemon down.
fn parse_urdf(text: &str, file: &Path) -> Result<urdf_rs::Robot, ModelError> {
    match std::panic::catch_unwind(|| urdf_rs::read_from_string(text)) {
        Ok(Ok(robot)) => Ok(robot),
        Ok(Err(e)) => Err(ModelError::Parse { file: file.to_path_buf(), message: e.to_string() }),
        Err(_) => {
            Err(ModelError::Parse { file: file.to_path_buf(), message: "the URDF parser failed".into() })
        }
    }
}

fn iso_from_pose(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yw] = pose.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yw))
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl<'a> Builder<'a> {
    fn new(robot: &'a urdf_rs::Robot, file: PathBuf) -> Result<Self, ModelError> {
        let mut joints = HashMap::new();
        let mut parent_joint = HashMap::new();
        for j in &robot.joints {
            if joints.insert(j.name.as_str(), j).is_some() {
                return Err(ModelError::Duplicate { file, what: "joint", name: j.name.clone() });
            }
            if parent_joint.insert(j.child.link.as_str(), j).is_some() {
                return Err(ModelError::BadLink {
                    file,
                    link: j.child.link.clone(),
                    what: "is the child of more than one joint".into(),
                });
            }
        }
        let mut links = HashMap::new();
        for l in &robot.links {
            if links.insert(l.name.as_str(), l).is_some() {
                return Err(ModelError::Duplicate { file, what: "link", name: l.name.clone() });
            }
        }
        Ok(Self { file, robot, joints, links, parent_joint })
    }

    fn err_link(&self, link: &str, what: impl Into<String>) -> ModelError {
        ModelError::BadLink { file: self.file.clone(), link: link.to_string(), what: what.into() }
    }

    fn build(self) -> Result<RobotModel, ModelError> {
        let file = &self.file;
        // Every movable joint must be a walking joint; every walking joint must be there.
        for j in &self.robot.joints {
            let movable = j.joint_type != urdf_rs::JointType::Fixed;
            if movable && !JOINT_NAMES.contains(&j.name.as_str()) {
                return Err(ModelError::ExtraJoint { file: file.clone(), joint: j.name.clone() });
            }
        }
        for &name in &JOINT_NAMES {
            if !self.joints.contains_key(name) {
                return Err(ModelError::MissingJoint { file: file.clone(), joint: name });
            }
        }
        for j in &self.robot.joints {
            for link in [&j.parent.link, &j.child.link] {
                if !self.links.contains_key(link.as_str()) {
                    return Err(self.err_link(link, format!("named by joint `{}` but not defined", j.name)));
                }
            }
            if !all_finite(&j.origin.xyz.0) || !all_finite(&j.origin.rpy.0) {
                return Err(
                    self.err_link(&j.child.link, format!("joint `{}` has a non-finite origin", j.name))
                );
            }
        }
        for l in &self.robot.links {
            let m = l.inertial.mass.value;
            if !m.is_finite() || m < 0.0 {
                return Err(ModelError::BadMass {
                    file: file.clone(),
                    link: l.name.clone(),
                    mass_kg: m,
                    expected: "a finite mass >= 0",
                });
            }
            let o = &l.inertial.origin.xyz.0;
            if !all_finite(o) {
                return Err(self.err_link(&l.name, "inertial origin is not finite"));
            }
        }

        let mut limits = [JointLimits { lower_rad: 0.0, upper_rad: 0.0, velocity_rad_s: 0.0, effort_nm: 0.0 };
            JOINT_COUNT];
        for (i, &name) in JOINT_NAMES.iter().enumerate() {
            limits[i] = self.limits(name)?;
        }

        let root = "pelvis";
        if !self.links.contains_key(root) {
            return Err(self.err_link(root, "the root link `pelvis` ({PV}) is missing"));
        }
        if let Some(j) = self.parent_joint.get(root) {
            return Err(
                self.err_link(root, format!("must be the root link, but joint `{}` moves it", j.name))
            );
        }

        let legs = [self.leg(Side::Left)?, self.leg(Side::Right)?];
        let (waist, waist_bodies) = self.waist()?;
        let pelvis = self.body_mass(root, true)?;
        let soles = [self.sole(Side::Left)?, self.sole(Side::Right)?];
        let total_mass_kg: f64 = self.robot.links.iter().map(|l| l.inertial.mass.value).sum();
        if total_mass_kg <= 0.0 {
            return Err(ModelError::BadMass {
                file: file.clone(),
                link: "(all links)".into(),
                mass_kg: total_mass_kg,
                expected: "a total mass > 0",
            });
        }
        // Every link must hang from the pelvis, so that its mass is counted once.
        for l in &self.robot.links {
            let mut name = l.name.as_str();
            let mut hops = 0;
            while let Some(j) = self.parent_joint.get(name) {
                name = j.parent.link.as_str();
                hops += 1;
                if hops > self.robot.links.len() {
                    return Err(self.err_link(&l.name, "is part of a cycle of joints"));
                }
            }
            if name != root {
                return Err(self.err_link(
                    &l.name,
                    format!("is not connected to the root `pelvis` (its root is `{name}`)"),
                ));
            }
        }
        Ok(RobotModel {
            name: self.robot.name.clone(),
            source: self.file.clone(),
            limits,
            legs,
            waist,
            waist_bodies,
            pelvis,
            soles,
            total_mass_kg,
        })
    }

    fn joint(&self, name: &'static str) -> &'a urdf_rs::Joint {
        // Presence of all walking joints is checked first in `build`.
        self.joints[name]
    }

    fn limits(&self, name: &'static str) -> Result<JointLimits, ModelError> {
        let j = self.joint(name);
        if j.joint_type != urdf_rs::JointType::Revolute {
            return Err(ModelError::WrongJointType {
                file: self.file.clone(),
                joint: name,
                found: format!("{:?}", j.joint_type).to_lowercase(),
            });
        }
        let l = &j.limit;
        if !(l.lower.is_finite() && l.upper.is_finite()) || l.lower >= l.upper {
            return Err(ModelError::InvertedLimits {
                file: self.file.clone(),
                joint: name,
                lower: l.lower,
                upper: l.upper,
            });
        }
        for (field, value) in [("velocity", l.velocity), ("effort", l.effort)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModelError::BadLimit { file: self.file.clone(), joint: name, field, value });
            }
        }
        Ok(JointLimits {
            lower_rad: l.lower,
            upper_rad: l.upper,
            velocity_rad_s: l.velocity,
            effort_nm: l.effort,
        })
    }

    /// A walking joint as a chain element, checking its parent, axis and origin rotation.
    fn chain_joint(
        &self,
        name: &'static str,
        parent: &str,
        axis: [f64; 3],
    ) -> Result<ChainJoint, ModelError> {
        let j = self.joint(name);
        if j.parent.link != parent {
            return Err(ModelError::WrongParent {
                file: self.file.clone(),
                joint: name,
                expected: parent.to_string(),
                found: j.parent.link.clone(),
            });
        }
        let found = j.axis.xyz.0;
        let off = (0..3).map(|k| (found[k] - axis[k]).abs()).fold(0.0, f64::max);
        if off.is_nan() || off > GEOM_TOL {
            return Err(ModelError::WrongAxis {
                file: self.file.clone(),
                joint: name,
                expected: axis,
                found,
            });
        }
        let rpy = j.origin.rpy.0;
        if rpy.iter().any(|a| a.abs() > GEOM_TOL) {
            return Err(ModelError::UnsupportedGeometry {
                file: self.file.clone(),
                joint: name,
                what: format!("origin rpy {rpy:?}: walking joints must keep the axes of {{PV}} (rpy 0 0 0)"),
            });
        }
        Ok(ChainJoint {
            parent_from_joint: iso_from_pose(&j.origin),
            axis: Unit::new_normalize(Vector3::from(axis)),
            axis_index: axis.iter().position(|a| *a == 1.0).unwrap_or(2),
        })
    }

    /// The mass of a body and of every link fixed to it, in the body's frame.
    fn body_mass(&self, link: &str, allow_massless: bool) -> Result<BodyMass, ModelError> {
        let mut mass_kg = 0.0;
        let mut moment = Vector3::zeros();
        let mut stack: Vec<(&str, Isometry3<f64>)> = vec![(link, Isometry3::identity())];
        while let Some((name, body_from_link)) = stack.pop() {
            let l = self.links[name];
            let m = l.inertial.mass.value;
            let com = body_from_link * Point3::from(Vector3::from(l.inertial.origin.xyz.0));
            mass_kg += m;
            moment += com.coords * m;
            for j in &self.robot.joints {
                if j.parent.link == name && j.joint_type == urdf_rs::JointType::Fixed {
                    stack.push((j.child.link.as_str(), body_from_link * iso_from_pose(&j.origin)));
                }
            }
        }
        if mass_kg <= 0.0 && !allow_massless {
            return Err(ModelError::BadMass {
                file: self.file.clone(),
                link: link.to_string(),
                mass_kg,
                expected: "a mass > 0 for a link that a walking joint moves",
            });
        }
        let com_m = if mass_kg > 0.0 { moment / mass_kg } else { Vector3::zeros() };
        Ok(BodyMass { mass_kg, com_m })
    }

    fn leg(&self, side: Side) -> Result<LegModel, ModelError> {
        let base = side.index() * LEG_JOINTS;
        let mut chain =
            [ChainJoint { parent_from_joint: Isometry3::identity(), axis: Vector3::z_axis(), axis_index: 2 };
                LEG_JOINTS];
        let mut bodies = [BodyMass { mass_kg: 0.0, com_m: Vector3::zeros() }; LEG_JOINTS];
        let mut parent = "pelvis".to_string();
        for k in 0..LEG_JOINTS {
            let name = JOINT_NAMES[base + k];
            chain[k] = self.chain_joint(name, &parent, LEG_AXES[k])?;
            parent = self.joint(name).child.link.clone();
            bodies[k] = self.body_mass(&parent, false)?;
        }
        let offset = |k: usize| chain[k].parent_from_joint.translation.vector;
        // Hip yaw, roll and pitch axes must meet in one point: roll and pitch sit at the yaw
        // joint's origin. Likewise the two ankle axes.
        for (k, group) in [(1, "hip"), (2, "hip"), (5, "ankle")] {
            let o = offset(k);
            if o.norm() > GEOM_TOL {
                return Err(ModelError::AxesDoNotIntersect {
                    file: self.file.clone(),
                    joint: JOINT_NAMES[base + k],
                    group,
                    offset_m: [o.x, o.y, o.z],
                });
            }
        }
        let mut lengths = [0.0; 2];
        for (n, k) in [3usize, 4].into_iter().enumerate() {
            let o = offset(k);
            if o.x.abs() > GEOM_TOL || o.y.abs() > GEOM_TOL || o.z >= -GEOM_TOL {
                return Err(ModelError::UnsupportedGeometry {
                    file: self.file.clone(),
                    joint: JOINT_NAMES[base + k],
                    what: format!(
                        "origin xyz {:?}: the analytic leg IK needs the knee and ankle straight below the previous joint (0 0 -length)",
                        [o.x, o.y, o.z]
                    ),
                });
            }
            lengths[n] = -o.z;
        }
        Ok(LegModel { side, chain, bodies, hip_pv_m: offset(0), thigh_m: lengths[0], shank_m: lengths[1] })
    }

    fn waist(&self) -> Result<([ChainJoint; 2], [BodyMass; 2]), ModelError> {
        let yaw = self.chain_joint("waist_yaw", "pelvis", WAIST_AXES[0])?;
        let yaw_child = self.joint("waist_yaw").child.link.clone();
        let pitch = self.chain_joint("waist_pitch", &yaw_child, WAIST_AXES[1])?;
        let trunk = self.joint("waist_pitch").child.link.clone();
        Ok(([yaw, pitch], [self.body_mass(&yaw_child, false)?, self.body_mass(&trunk, false)?]))
    }

    /// foot link <- `link`, through fixed joints only.
    fn fixed_offset(&self, foot: &str, link: &str) -> Result<Isometry3<f64>, ModelError> {
        if !self.links.contains_key(link) {
            return Err(self.err_link(link, format!("is missing (a fixed child of `{foot}` is required)")));
        }
        let mut iso = Isometry3::identity();
        let mut name = link;
        while name != foot {
            let Some(j) = self.parent_joint.get(name) else {
                return Err(self.err_link(link, format!("must hang from `{foot}` by fixed joints")));
            };
            if j.joint_type != urdf_rs::JointType::Fixed {
                return Err(self
                    .err_link(link, format!("must hang from `{foot}` by fixed joints, `{}` moves", j.name)));
            }
            iso = iso_from_pose(&j.origin) * iso;
            name = j.parent.link.as_str();
        }
        Ok(iso)
    }

    fn sole(&self, side: Side) -> Result<SoleModel, ModelError> {
        let prefix = if side == Side::Left { "l" } else { "r" };
        let foot = self.joint(JOINT_NAMES[side.index() * LEG_JOINTS + 5]).child.link.clone();
        let sole_name = format!("{prefix}_sole");
        let sole_iso = self.fixed_offset(&foot, &sole_name)?;
        if sole_iso.rotation.angle() > GEOM_TOL {
            return Err(self.err_link(&sole_name, "the sole frame must keep the foot's axes"));
        }
        let sole_in_foot_m = sole_iso.translation.vector;
        if sole_in_foot_m.z >= 0.0 {
            return Err(self.err_link(
                &sole_name,
                format!("is {} m above the ankle; the sole must be below it", sole_in_foot_m.z),
            ));
        }
        let mut sensors_in_foot_m = [Vector3::zeros(); 4];
        for (k, suffix) in SENSOR_SUFFIXES.iter().enumerate() {
            let name = format!("{prefix}_{suffix}");
            let p = self.fixed_offset(&foot, &name)?.translation.vector;
            if (p.z - sole_in_foot_m.z).abs() > 1e-6 {
                return Err(self.err_link(
                    &name,
                    format!("is at z = {} m, not in the sole plane z = {} m", p.z, sole_in_foot_m.z),
                ));
            }
            sensors_in_foot_m[k] = p;
        }
        let [fl, fr, rl, rr] = sensors_in_foot_m;
        let front = fl.x.min(fr.x);
        let rear = rl.x.max(rr.x);
        let left = fl.y.min(rl.y);
        let right = fr.y.max(rr.y);
        if front <= rear || left <= right {
            return Err(self.err_link(
                &format!("{prefix}_fsr_*"),
                "the pressure sensors must sit front left, front right, rear left, rear right",
            ));
        }
        let xs = [fl.x, fr.x, rl.x, rr.x];
        let ys = [fl.y, fr.y, rl.y, rr.y];
        let max = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
        let min = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min);
        Ok(SoleModel {
            sole_in_foot_m,
            sensors_in_foot_m,
            length_m: max(&xs) - min(&xs),
            width_m: max(&ys) - min(&ys),
            centre_in_foot_m: [(max(&xs) + min(&xs)) / 2.0, (max(&ys) + min(&ys)) / 2.0],
        })
    }
}
