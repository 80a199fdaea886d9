//! The MuJoCo model of the robot (MJCF), made from the project's URDF: every link a body with
//! the URDF's inertia and collision shapes, every revolute joint a hinge with its limits, a free
//! joint on the root link, a position servo per walking joint (the emulated drive's position
//! loop: stiffness, damping, the URDF's effort limit as its force range), and each sole's four
//! pressure sensors as small spheres, the only geometry of a foot that touches the floor. The
//! floor is a plane, or a height field sampled from [`Floor::height_m`].
//!
//! Robot geoms collide with the floor only (contype 2, conaffinity 1 against the floor's 1 and
//! 2): the URDF's shapes of neighbouring links overlap. Plain text, no MuJoCo needed: the model
//! can be written out and read by any MuJoCo tool (`loch-sim mjcf`).

use crate::error::SimError;
use crate::floor::Floor;
use loch_model::{JOINT_NAMES, LEG_JOINTS, RobotModel, Side};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// `[sim.mujoco]`: the physics engine's model of the robot and the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MujocoConfig {
    /// Physics time step (s), [0.0002, 0.002].
    pub timestep_s: f64,
    /// Stiffness of each drive's position loop (N m/rad), [100, 1e6].
    pub servo_kp_nm_per_rad: f64,
    /// Damping of each drive's position loop (N m s/rad), [0, 1e4].
    pub servo_kv_nms_per_rad: f64,
    /// Reflected rotor inertia of each joint (kg m²), [0, 1].
    pub armature_kg_m2: f64,
    /// Viscous friction of each joint (N m s/rad), [0, 100].
    pub joint_damping_nms_per_rad: f64,
    /// Radius of the sphere at each sole pressure sensor, the foot's contact with the floor
    /// (m), [0.001, 0.02].
    pub sole_sphere_radius_m: f64,
    /// Sliding friction coefficient between sole and floor, [0.1, 3].
    pub friction: f64,
    /// A trunk tilted further than this from vertical is a fall (degrees), [5, 90].
    pub fall_tilt_deg: f64,
    /// The pelvis lower than this above the floor under it is a fall (m), [0.1, 1.5].
    pub fall_pelvis_height_m: f64,
}

impl Default for MujocoConfig {
    fn default() -> Self {
        Self {
            timestep_s: 0.001,
            servo_kp_nm_per_rad: 20_000.0,
            servo_kv_nms_per_rad: 100.0,
            armature_kg_m2: 0.01,
            joint_damping_nms_per_rad: 1.0,
            sole_sphere_radius_m: 0.005,
            friction: 1.0,
            fall_tilt_deg: 30.0,
            fall_pelvis_height_m: 0.5,
        }
    }
}

impl MujocoConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), SimError> {
        let checks = [
            ("mujoco.timestep_s", self.timestep_s, 0.0002, 0.002),
            ("mujoco.servo_kp_nm_per_rad", self.servo_kp_nm_per_rad, 100.0, 1e6),
            ("mujoco.servo_kv_nms_per_rad", self.servo_kv_nms_per_rad, 0.0, 1e4),
            ("mujoco.armature_kg_m2", self.armature_kg_m2, 0.0, 1.0),
            ("mujoco.joint_damping_nms_per_rad", self.joint_damping_nms_per_rad, 0.0, 100.0),
            ("mujoco.sole_sphere_radius_m", self.sole_sphere_radius_m, 0.001, 0.02),
            ("mujoco.friction", self.friction, 0.1, 3.0),
            ("mujoco.fall_tilt_deg", self.fall_tilt_deg, 5.0, 90.0),
            ("mujoco.fall_pelvis_height_m", self.fall_pelvis_height_m, 0.1, 1.5),
        ];
        crate::error::check_ranges(&checks)
    }
}

/// The name of the floor's plane.
pub const FLOOR_GEOM: &str = "floor";
/// The names of the floor's other parts begin so.
pub const FLOOR_PART: &str = "floor_part_";
/// The free joint of the root link.
pub const ROOT_JOINT: &str = "root";

/// The name of the sphere (and site) at sensor `k` of a sole ([`loch_model::model::SENSOR_SUFFIXES`]).
#[must_use]
pub fn sole_geom_name(side: Side, k: usize) -> String {
    let prefix = if side == Side::Left { "l" } else { "r" };
    format!("{prefix}_{}_contact", loch_model::model::SENSOR_SUFFIXES[k])
}

/// The foot link of a side: the link its ankle roll joint carries ({LF}, {RF}).
pub fn foot_link(urdf: &urdf_rs::Robot, side: Side) -> Result<String, SimError> {
    let ankle_roll = JOINT_NAMES[side.index() * LEG_JOINTS + 5];
    urdf.joints
        .iter()
        .find(|j| j.name == ankle_roll)
        .map(|j| j.child.link.clone())
        .ok_or_else(|| SimError::Setup(format!("the URDF has no joint `{ankle_roll}`")))
}

/// The root link: the one that is no joint's child.
pub fn root_link(urdf: &urdf_rs::Robot) -> Result<String, SimError> {
    urdf.links
        .iter()
        .find(|l| !urdf.joints.iter().any(|j| j.child.link == l.name))
        .map(|l| l.name.clone())
        .ok_or_else(|| SimError::Setup("the URDF has no root link".into()))
}

/// Parses URDF text (`name` for errors).
pub fn parse_urdf(text: &str, name: &str) -> Result<urdf_rs::Robot, SimError> {
    urdf_rs::read_from_string(text)
        .map_err(|e| SimError::Setup(format!("{name}: not a URDF the engine can use: {e}")))
}

/// The MJCF of the robot standing with its root at `w_from_root` (joints at zero) on `floor`.
pub fn mjcf(
    urdf: &urdf_rs::Robot,
    model: &RobotModel,
    floor: &Floor,
    config: &MujocoConfig,
    w_from_root: &Isometry3<f64>,
) -> Result<String, SimError> {
    config.validate()?;
    let root = root_link(urdf)?;
    let feet = [foot_link(urdf, Side::Left)?, foot_link(urdf, Side::Right)?];
    let mut x = String::new();
    let _ = writeln!(x, "<mujoco model=\"{}\">", urdf.name);
    let _ = writeln!(x, "  <compiler angle=\"radian\" autolimits=\"true\" inertiafromgeom=\"false\"/>");
    let _ = writeln!(
        x,
        "  <option timestep=\"{}\" integrator=\"implicitfast\" gravity=\"0 0 {}\"/>",
        config.timestep_s,
        -loch_gait::zmp::STANDARD_GRAVITY_M_S2
    );
    let _ = writeln!(x, "  <default>");
    let _ = writeln!(
        x,
        "    <joint armature=\"{}\" damping=\"{}\"/>",
        config.armature_kg_m2, config.joint_damping_nms_per_rad
    );
    let _ = writeln!(
        x,
        "    <geom contype=\"2\" conaffinity=\"1\" friction=\"{} 0.005 0.0001\"/>",
        config.friction
    );
    let _ = writeln!(x, "  </default>");
    let floor_geom = floor_xml(floor, config, &mut x)?;
    let _ = writeln!(x, "  <worldbody>");
    x.push_str(&floor_geom);
    body_xml(urdf, model, config, &root, &feet, Some(w_from_root), 2, &mut x)?;
    let _ = writeln!(x, "  </worldbody>");
    let _ = writeln!(x, "  <actuator>");
    for (k, name) in JOINT_NAMES.iter().enumerate() {
        let effort = model.limits[k].effort_nm;
        let _ = writeln!(
            x,
            "    <position name=\"{name}\" joint=\"{name}\" kp=\"{}\" kv=\"{}\" forcerange=\"{} {effort}\"/>",
            config.servo_kp_nm_per_rad, config.servo_kv_nms_per_rad, -effort
        );
    }
    let _ = writeln!(x, "  </actuator>");
    let _ = writeln!(x, "</mujoco>");
    Ok(x)
}

/// The floor: an asset (written to `x`) and its geoms (returned, for the world body): the
/// plane `z = 0` (named [`FLOOR_GEOM`]) and, for a floor other than flat, boxes whose top faces
/// are its raised parts ([`FLOOR_PART`] and a number): exact edges and faces, on which a sole
/// sphere rests as on a plane. A height map becomes a height field.
fn floor_xml(floor: &Floor, config: &MujocoConfig, x: &mut String) -> Result<String, SimError> {
    let contact = format!("contype=\"1\" conaffinity=\"2\" friction=\"{} 0.005 0.0001\"", config.friction);
    let mut geoms = format!("    <geom name=\"{FLOOR_GEOM}\" type=\"plane\" size=\"0 0 0.05\" {contact}/>\n");
    let mut part = 0;
    // A box of half sizes `h` whose top face has its centre at `top` and its normal along
    // the rotation's z axis.
    let mut block = |top: Vector3<f64>, h: Vector3<f64>, rot: UnitQuaternion<f64>, geoms: &mut String| {
        let centre = top - rot * Vector3::new(0.0, 0.0, h.z);
        let iso = Isometry3::from_parts(Translation3::from(centre), rot);
        let _ = writeln!(
            geoms,
            "    <geom name=\"{FLOOR_PART}{part}\" type=\"box\" size=\"{} {} {}\" {} {contact}/>",
            h.x,
            h.y,
            h.z,
            placement(&iso)
        );
        part += 1;
    };
    // Deep enough to reach below the plane under any raised part.
    const DEPTH_M: f64 = 0.5;
    const FAR_M: f64 = 20.0;
    match floor {
        Floor::Flat => {}
        Floor::Hump { x0_m, x1_m, y0_m, y1_m, height_m, roll_slope, pitch_slope } => {
            let n = Vector3::new(-pitch_slope, -roll_slope, 1.0);
            let rot =
                UnitQuaternion::rotation_between(&Vector3::z(), &n).unwrap_or_else(UnitQuaternion::identity);
            let top = Vector3::new((x0_m + x1_m) / 2.0, (y0_m + y1_m) / 2.0, *height_m);
            block(top, Vector3::new((x1_m - x0_m) / 2.0, (y1_m - y0_m) / 2.0, DEPTH_M), rot, &mut geoms);
        }
        Floor::Steps { x0_m, run_m, rise_m, count } => {
            // Step k covers from its edge on; the next one stands on it.
            for k in 0..*count {
                let start = x0_m + f64::from(k) * run_m;
                let top = Vector3::new(start + FAR_M / 2.0, 0.0, f64::from(k + 1) * rise_m);
                block(
                    top,
                    Vector3::new(FAR_M / 2.0, FAR_M / 2.0, DEPTH_M),
                    UnitQuaternion::identity(),
                    &mut geoms,
                );
            }
        }
        Floor::Slope { x0_m, angle_rad } => {
            let rot = UnitQuaternion::from_euler_angles(0.0, -angle_rad, 0.0);
            // The top face starts at (x0, 0) and rises along x.
            let half = Vector3::new(FAR_M / 2.0, FAR_M / 2.0, DEPTH_M);
            let top = Vector3::new(*x0_m, 0.0, 0.0) + rot * Vector3::new(half.x, 0.0, 0.0);
            block(top, half, rot, &mut geoms);
        }
        Floor::HeightMap { .. } => {
            let geom = height_field(floor, &contact, x)?;
            geoms.push_str(&geom);
        }
    }
    Ok(geoms)
}

/// A height map as a height field on the map's own grid (an asset written to `x`; the geom
/// returned). MuJoCo scales elevations of [0, 1] by the field's height above its base, which
/// sits at the lowest point; its rows run along y, its columns along x.
fn height_field(floor: &Floor, contact: &str, x: &mut String) -> Result<String, SimError> {
    let Floor::HeightMap { x0_m, y0_m, cell_m, heights_m } = floor else {
        return Err(SimError::Setup(format!("floor `{}` is not a height map", floor.name())));
    };
    let (along_x, along_y) = (heights_m.len(), heights_m.first().map_or(0, Vec::len));
    if along_x < 2 || along_y < 2 || heights_m.iter().any(|r| r.len() != along_y) {
        return Err(SimError::Setup(format!(
            "height map of {along_x} rows by {along_y}: at least 2 by 2, all rows alike"
        )));
    }
    let flat: Vec<f64> = heights_m.iter().flatten().copied().collect();
    if let Some(h) = flat.iter().find(|h| !h.is_finite()) {
        return Err(SimError::Setup(format!("floor `{}`: height {h}", floor.name())));
    }
    let lo = flat.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = flat.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = (hi - lo).max(1e-6);
    let (size_x, size_y) = ((along_x - 1) as f64 * cell_m, (along_y - 1) as f64 * cell_m);
    let _ = writeln!(x, "  <asset>");
    let _ = write!(
        x,
        "    <hfield name=\"{FLOOR_PART}map\" nrow=\"{along_y}\" ncol=\"{along_x}\" size=\"{} {} {span} 0.05\" elevation=\"",
        size_x / 2.0,
        size_y / 2.0
    );
    // Row r of the field (along y) is column r of every row of the map (along x).
    for r in 0..along_y {
        for (c, row) in heights_m.iter().enumerate() {
            if r + c > 0 {
                x.push(' ');
            }
            let _ = write!(x, "{}", (row[r] - lo) / span);
        }
    }
    let _ = writeln!(x, "\"/>");
    let _ = writeln!(x, "  </asset>");
    Ok(format!(
        "    <geom name=\"{FLOOR_PART}map\" type=\"hfield\" hfield=\"{FLOOR_PART}map\" pos=\"{} {} {lo}\" {contact}/>\n",
        x0_m + size_x / 2.0,
        y0_m + size_y / 2.0
    ))
}

fn iso_from_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// `pos=".." quat=".."` of an isometry.
fn placement(iso: &Isometry3<f64>) -> String {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    format!("pos=\"{} {} {}\" quat=\"{} {} {} {}\"", t.x, t.y, t.z, q.w, q.i, q.j, q.k)
}

/// A link, its shapes and its children, `indent` spaces deep; `free`: the root's pose.
#[allow(clippy::too_many_arguments)]
fn body_xml(
    urdf: &urdf_rs::Robot,
    model: &RobotModel,
    config: &MujocoConfig,
    link_name: &str,
    feet: &[String; 2],
    free: Option<&Isometry3<f64>>,
    indent: usize,
    x: &mut String,
) -> Result<(), SimError> {
    let pad = " ".repeat(indent);
    let link = urdf
        .links
        .iter()
        .find(|l| l.name == link_name)
        .ok_or_else(|| SimError::Setup(format!("the URDF has no link `{link_name}`")))?;
    let parent_joint = urdf.joints.iter().find(|j| j.child.link == link_name);
    let pose = match (free, parent_joint) {
        (Some(iso), _) => *iso,
        (None, Some(j)) => iso_from_pose(&j.origin),
        (None, None) => Isometry3::identity(),
    };
    let _ = writeln!(x, "{pad}<body name=\"{link_name}\" {}>", placement(&pose));
    if free.is_some() {
        let _ = writeln!(x, "{pad}  <freejoint name=\"{ROOT_JOINT}\"/>");
    }
    if let Some(j) = parent_joint {
        match j.joint_type {
            urdf_rs::JointType::Fixed => {}
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let a = &j.axis.xyz;
                let range = if j.joint_type == urdf_rs::JointType::Revolute {
                    format!(" range=\"{} {}\"", j.limit.lower, j.limit.upper)
                } else {
                    String::new()
                };
                let _ = writeln!(
                    x,
                    "{pad}  <joint name=\"{}\" type=\"hinge\" axis=\"{} {} {}\"{range}/>",
                    j.name, a[0], a[1], a[2]
                );
            }
            ref other => {
                return Err(SimError::Setup(format!(
                    "joint `{}` is {other:?}: the physics engine takes revolute and fixed joints",
                    j.name
                )));
            }
        }
    }
    let i = &link.inertial;
    if i.mass.value > 0.0 {
        // The inertia in the body frame (MJCF's full inertia takes no orientation of its own).
        let m = &i.inertia;
        let origin = iso_from_pose(&i.origin);
        let r = origin.rotation.to_rotation_matrix();
        let local = nalgebra::Matrix3::new(m.ixx, m.ixy, m.ixz, m.ixy, m.iyy, m.iyz, m.ixz, m.iyz, m.izz);
        let b = r.matrix() * local * r.matrix().transpose();
        let t = origin.translation.vector;
        let _ = writeln!(
            x,
            "{pad}  <inertial pos=\"{} {} {}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            t.x,
            t.y,
            t.z,
            i.mass.value,
            b[(0, 0)],
            b[(1, 1)],
            b[(2, 2)],
            b[(0, 1)],
            b[(0, 2)],
            b[(1, 2)]
        );
    }
    // A foot touches the floor only at its sole sensors.
    let side = feet.iter().position(|f| f == link_name).map(|k| Side::BOTH[k]);
    for c in &link.collision {
        let contact = if side.is_some() { " contype=\"0\" conaffinity=\"0\"" } else { "" };
        let shape = match &c.geometry {
            urdf_rs::Geometry::Box { size } => {
                format!("type=\"box\" size=\"{} {} {}\"", size[0] / 2.0, size[1] / 2.0, size[2] / 2.0)
            }
            urdf_rs::Geometry::Cylinder { radius, length } => {
                format!("type=\"cylinder\" size=\"{radius} {}\"", length / 2.0)
            }
            urdf_rs::Geometry::Capsule { radius, length } => {
                format!("type=\"capsule\" size=\"{radius} {}\"", length / 2.0)
            }
            urdf_rs::Geometry::Sphere { radius } => format!("type=\"sphere\" size=\"{radius}\""),
            urdf_rs::Geometry::Mesh { filename, .. } => {
                return Err(SimError::Setup(format!(
                    "link `{link_name}`: mesh `{filename}`: the physics engine takes boxes, cylinders, capsules and spheres"
                )));
            }
        };
        let _ = writeln!(x, "{pad}  <geom {shape} {}{contact}/>", placement(&iso_from_pose(&c.origin)));
    }
    if let Some(side) = side {
        let r = config.sole_sphere_radius_m;
        for (k, p) in model.sole(side).sensors_in_foot_m.iter().enumerate() {
            let name = sole_geom_name(side, k);
            let c = Vector3::new(p.x, p.y, p.z + r);
            let _ = writeln!(
                x,
                "{pad}  <geom name=\"{name}\" type=\"sphere\" size=\"{r}\" pos=\"{} {} {}\" mass=\"0\"/>",
                c.x, c.y, c.z
            );
            let _ = writeln!(x, "{pad}  <site name=\"{name}\" pos=\"{} {} {}\"/>", p.x, p.y, p.z);
        }
    }
    for j in urdf.joints.iter().filter(|j| j.parent.link == link_name) {
        body_xml(urdf, model, config, &j.child.link, feet, None, indent + 2, x)?;
    }
    let _ = writeln!(x, "{pad}</body>");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> (urdf_rs::Robot, RobotModel) {
        (
            parse_urdf(loch_model::NOMINAL_URDF, "loch.urdf").expect("urdf"),
            loch_model::nominal().expect("model"),
        )
    }

    #[test]
    fn every_link_joint_servo_and_sole_sensor_is_in_the_model() {
        let (urdf, model) = nominal();
        let text = mjcf(&urdf, &model, &Floor::Flat, &MujocoConfig::default(), &Isometry3::identity())
            .expect("mjcf");
        for l in &urdf.links {
            assert!(text.contains(&format!("<body name=\"{}\"", l.name)), "{}", l.name);
        }
        for name in JOINT_NAMES {
            assert!(text.contains(&format!("<joint name=\"{name}\" type=\"hinge\"")), "{name}");
            assert!(text.contains(&format!("<position name=\"{name}\" joint=\"{name}\"")), "{name}");
        }
        assert_eq!(text.matches("<freejoint").count(), 1);
        for side in Side::BOTH {
            for k in 0..4 {
                assert!(
                    text.contains(&format!("<geom name=\"{}\" type=\"sphere\"", sole_geom_name(side, k)))
                );
            }
        }
        assert!(text.contains("type=\"plane\""));
        // The knee's effort limit of the URDF is its servo's force range.
        assert!(text.contains(
            "<position name=\"l_knee\" joint=\"l_knee\" kp=\"20000\" kv=\"100\" forcerange=\"-250 250\""
        ));
    }

    #[test]
    fn the_shipped_sim_robot_toml_documents_the_defaults() {
        let sim = crate::serve::load_sim_config(None).expect("configs/sim-robot.toml");
        assert_eq!(sim.mujoco, MujocoConfig::default());
    }

    #[test]
    fn an_uneven_floor_is_boxes_on_the_plane_a_height_map_a_height_field() {
        let (urdf, model) = nominal();
        let config = MujocoConfig::default();
        for (name, parts) in [("hump", 1), ("steps", 2), ("slope", 1)] {
            let floor = Floor::by_name(name, 0.15, 0.18).expect("floor");
            let text = mjcf(&urdf, &model, &floor, &config, &Isometry3::identity()).expect("mjcf");
            assert_eq!(text.matches("name=\"floor_part_").count(), parts, "{name}");
            assert!(text.contains("type=\"plane\""));
        }
        let map =
            Floor::HeightMap { x0_m: 0.0, y0_m: -0.5, cell_m: 0.1, heights_m: vec![vec![0.01; 10]; 10] };
        let text = mjcf(&urdf, &model, &map, &config, &Isometry3::identity()).expect("mjcf");
        assert!(text.contains("<hfield name=\"floor_part_map\" nrow=\"10\" ncol=\"10\""), "{text}");
        let bad =
            Floor::HeightMap { x0_m: 0.0, y0_m: -0.5, cell_m: 0.1, heights_m: vec![vec![f64::NAN; 10]; 10] };
        let err = mjcf(&urdf, &model, &bad, &config, &Isometry3::identity()).expect_err("NaN");
        assert!(err.to_string().contains("height NaN"), "{err}");
        let ragged = Floor::HeightMap {
            x0_m: 0.0,
            y0_m: -0.5,
            cell_m: 0.1,
            heights_m: vec![vec![0.0; 3], vec![0.0; 2]],
        };
        assert!(mjcf(&urdf, &model, &ragged, &config, &Isometry3::identity()).is_err());
        let err = mjcf(
            &urdf,
            &model,
            &Floor::Flat,
            &MujocoConfig { timestep_s: 0.1, ..config },
            &Isometry3::identity(),
        )
        .expect_err("range");
        assert!(err.to_string().contains("mujoco.timestep_s = 0.1"), "{err}");
    }
}
