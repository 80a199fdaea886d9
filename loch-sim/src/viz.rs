//! What Foxglove's 3D panel draws, in Foxglove's own schemas: the robot's frames
//! (`foxglove.FrameTransforms` on `loch/viz/transforms`) and what lies on the floor
//! (`foxglove.SceneUpdate` on `loch/viz/scene`). One builder for every recorder: the lockstep
//! run's, and `loch-ctrl record`'s of the running processes.

use crate::Floor;
use loch_model::{JOINT_COUNT, LinkTree, ModelError, SoleModel};
use loch_msg::{JointState, PlannerStatus, SensorFrame, SimState};
use loch_trace::{
    FoxgloveTime, FrameTransformRecord, FrameTransformsRecord, LineRecord, PoseRecord, Rgba,
    SceneEntityRecord, SceneUpdateRecord, ShapeRecord, TriangleRecord, Xyz, Xyzw,
};
use nalgebra::Isometry3;
#[cfg(test)]
use nalgebra::Vector3;

/// The name of {W} in the frame transforms and the scene.
pub const WORLD_FRAME: &str = "world";

/// The links whose frames carry the soles, left then right.
pub const FEET: [&str; 2] = ["l_foot", "r_foot"];

/// The URDF link of a foot.
#[must_use]
pub fn foot_link(side: loch_msg::Side) -> &'static str {
    match side {
        loch_msg::Side::Left => FEET[0],
        loch_msg::Side::Right => FEET[1],
    }
}

/// The pelvis in {W} from the simulator's ground truth (its position, `pelvis_w_m`) turned
/// as the gyro says (`gyro_rpy_w_rad`).
#[must_use]
pub fn pelvis_from_truth(pelvis_w_m: [f64; 3], gyro_rpy_w_rad: [f64; 3]) -> Isometry3<f64> {
    xyz_rpy(pelvis_w_m, gyro_rpy_w_rad)
}

/// A pose from a position (m) and roll, pitch, yaw (rad), as the messages carry them.
fn xyz_rpy(xyz_m: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    let [roll_rad, pitch_rad, yaw_rad] = rpy_rad;
    loch_model::iso_from_xyz_rpy(xyz_m.into(), loch_model::Rpy { roll_rad, pitch_rad, yaw_rad })
}

/// How often a recorder writes the frames of the fixed links again (ns).
pub const FIXED_EVERY_NS: u64 = 1_000_000_000;

/// Whether a recorder whose last fixed frames went out at `last_ns` (None: never) writes them
/// again at `t_ns`.
#[must_use]
pub fn fixed_due(last_ns: Option<u64>, t_ns: u64) -> bool {
    last_ns.is_none_or(|last| t_ns.saturating_sub(last) >= FIXED_EVERY_NS)
}

/// When a recorder writes the view: at most once per view period, on the control tick that
/// comes within half a tick of it, so that ticks a little early or late (the processes' status
/// times) keep the rate. The default: no view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ViewPace {
    /// The view's period (ns); `None`: no view.
    period_ns: Option<u64>,
    /// Half a control period (ns).
    slack_ns: u64,
    /// When the view last went out (ns).
    last_ns: Option<u64>,
}

impl ViewPace {
    /// A view at `rate_hz` (0: none) over control ticks at `control_rate_hz`, both as a
    /// validated configuration has them ([`loch_config::ViewSection`]); a rate above the
    /// control rate gives every tick.
    #[must_use]
    pub fn new(rate_hz: f64, control_rate_hz: f64) -> Self {
        let ns = |hz: f64| (hz > 0.0 && hz.is_finite()).then(|| (1e9 / hz).round() as u64);
        Self { period_ns: ns(rate_hz), slack_ns: ns(control_rate_hz).unwrap_or(0) / 2, last_ns: None }
    }

    /// A view at every tick (the live view's).
    #[must_use]
    pub fn every_tick() -> Self {
        Self { period_ns: Some(0), slack_ns: 0, last_ns: None }
    }

    /// The pace of a configuration's `[view]` and `[timing]`.
    #[must_use]
    pub fn of(config: &loch_config::LochConfig) -> Self {
        Self::new(config.view.trace_rate_hz, config.timing.control_rate_hz)
    }

    /// Whether there is a view at all.
    #[must_use]
    pub fn is_on(&self) -> bool {
        self.period_ns.is_some()
    }

    /// Whether the tick at `t_ns` carries the view (and if so, it is counted as sent).
    pub fn due(&mut self, t_ns: u64) -> bool {
        let Some(period_ns) = self.period_ns else { return false };
        let due = self
            .last_ns
            .is_none_or(|last| t_ns.saturating_sub(last).saturating_add(self.slack_ns) >= period_ns);
        if due {
            self.last_ns = Some(t_ns);
        }
        due
    }
}

/// Thickness of the sole boxes (m).
const SOLE_THICKNESS_M: f64 = 0.005;

/// Width of the support polygon's outline (m).
const SUPPORT_LINE_M: f64 = 0.006;

/// How far the steps and the slope reach past their start (m), and across (each side).
const FLOOR_REACH_M: f64 = 3.0;

/// The most vertices along each side of a height map's mesh (a coarser grid beyond).
const HEIGHT_MAP_VERTICES: usize = 60;

/// The floor's features as one entity in {W} (`None` for a flat floor): the hump as a box with
/// its tilted top, each step as a box, the slope as a plate, a height map as triangles.
#[must_use]
pub fn floor_entity(floor: &Floor) -> Option<SceneEntityRecord> {
    let colour = Rgba { r: 0.55, g: 0.45, b: 0.3, a: 0.6 };
    let cube = |centre: [f64; 3], size: [f64; 3], rpy: [f64; 3]| {
        let ([x, y, z], [qx, qy, qz, qw]) = parts(&xyz_rpy(centre, rpy));
        ShapeRecord {
            pose: PoseRecord { position: Xyz { x, y, z }, orientation: Xyzw { x: qx, y: qy, z: qz, w: qw } },
            size: Xyz { x: size[0], y: size[1], z: size[2] },
            color: colour,
        }
    };
    let mut entity = SceneEntityRecord::new(0, WORLD_FRAME, "floor", Vec::new(), Vec::new());
    match floor {
        Floor::Flat => return None,
        Floor::Hump { x0_m, x1_m, y0_m, y1_m, height_m, roll_slope, pitch_slope } => {
            // A box whose top is the hump's tilted plane through its centre.
            let centre = [0.5 * (x0_m + x1_m), 0.5 * (y0_m + y1_m), 0.5 * height_m];
            let rpy = [roll_slope.atan(), -pitch_slope.atan(), 0.0];
            entity.cubes.push(cube(centre, [x1_m - x0_m, y1_m - y0_m, *height_m], rpy));
        }
        Floor::Steps { x0_m, run_m, rise_m, count } => {
            for k in 0..*count {
                let from = x0_m + f64::from(k) * run_m;
                let depth = if k + 1 == *count { FLOOR_REACH_M } else { *run_m };
                let height = f64::from(k + 1) * rise_m;
                let centre = [from + 0.5 * depth, 0.0, 0.5 * height];
                entity.cubes.push(cube(centre, [depth, 2.0 * FLOOR_REACH_M, height], [0.0; 3]));
            }
        }
        Floor::Slope { x0_m, angle_rad } => {
            let (s, c) = angle_rad.sin_cos();
            let thickness = 0.01;
            // A plate whose top rises from (x0, 0) along the slope.
            let centre = [
                x0_m + 0.5 * FLOOR_REACH_M * c + 0.5 * thickness * s,
                0.0,
                0.5 * FLOOR_REACH_M * s - 0.5 * thickness * c,
            ];
            entity.cubes.push(cube(
                centre,
                [FLOOR_REACH_M, 2.0 * FLOOR_REACH_M, thickness],
                [0.0, -angle_rad, 0.0],
            ));
        }
        Floor::HeightMap { x0_m, y0_m, cell_m, heights_m } => {
            let rows = heights_m.len();
            let cols = heights_m.first().map_or(0, Vec::len);
            if rows < 2 || cols < 2 {
                return None;
            }
            let stride = |n: usize| n.div_ceil(HEIGHT_MAP_VERTICES).max(1);
            let (si, sj) = (stride(rows), stride(cols));
            let is: Vec<usize> = (0..rows).step_by(si).chain(std::iter::once(rows - 1)).collect();
            let js: Vec<usize> = (0..cols).step_by(sj).chain(std::iter::once(cols - 1)).collect();
            let (is, js) = (dedup(is), dedup(js));
            let mut points = Vec::with_capacity(is.len() * js.len());
            for &i in &is {
                for &j in &js {
                    let (x, y) = (x0_m + i as f64 * cell_m, y0_m + j as f64 * cell_m);
                    points.push(Xyz { x, y, z: floor.height_m(x, y) });
                }
            }
            let mut indices = Vec::with_capacity(6 * is.len() * js.len());
            let at = |a: usize, b: usize| u32::try_from(a * js.len() + b).unwrap_or(u32::MAX);
            for a in 0..is.len() - 1 {
                for b in 0..js.len() - 1 {
                    indices.extend([
                        at(a, b),
                        at(a + 1, b),
                        at(a + 1, b + 1),
                        at(a, b),
                        at(a + 1, b + 1),
                        at(a, b + 1),
                    ]);
                }
            }
            entity.triangles.push(TriangleRecord {
                pose: PoseRecord::IDENTITY,
                points,
                color: colour,
                colors: Vec::new(),
                indices,
            });
        }
    }
    Some(entity)
}

/// `v` without repeated neighbours.
fn dedup(mut v: Vec<usize>) -> Vec<usize> {
    v.dedup();
    v
}

/// Diameter of the ZMP and centre-of-mass dots (m).
const DOT_M: f64 = 0.03;

/// `iso` as Foxglove's translation and rotation (full precision, as every number LOCH writes).
fn parts(iso: &Isometry3<f64>) -> ([f64; 3], [f64; 4]) {
    let (t, q) = (iso.translation.vector, iso.rotation.quaternion());
    ([t.x, t.y, t.z], [q.i, q.j, q.k, q.w])
}

/// Footprints the scene keeps: the latest ones, so a long walk's scene does not grow.
pub const FOOTPRINTS: usize = 20;

/// The robot as the 3D panel draws it: its links and its soles, and the footprints so far.
#[derive(Debug, Clone)]
pub struct Viz {
    links: LinkTree,
    soles: [SoleModel; 2],
    /// Where each base foot stood when it became the base foot, the latest [`FOOTPRINTS`].
    footprints: std::collections::VecDeque<ShapeRecord>,
    /// Where the plan had each base foot when it became the base foot (the status's
    /// `base_foot_w_m`, `base_foot_w_rpy_rad`): a sole's outline each, the latest
    /// [`FOOTPRINTS`].
    planned: std::collections::VecDeque<LineRecord>,
    /// The base foot of the last scene (a `Side` code).
    base_foot: Option<u8>,
    /// When the footprints last went out (ns).
    footprints_at_ns: Option<u64>,
    /// The floor's features, drawn with the fixed frames; `None`: a flat or unknown floor.
    floor: Option<SceneEntityRecord>,
}

impl Viz {
    /// From the URDF text (`file` names it in errors).
    ///
    /// # Errors
    /// A URDF that [`loch_model::RobotModel::from_urdf_str`] refuses.
    pub fn from_urdf_str(urdf: &str, file: &str) -> Result<Self, ModelError> {
        let (model, links) = LinkTree::with_model(urdf, file)?;
        Ok(Self {
            links,
            soles: model.soles,
            footprints: std::collections::VecDeque::with_capacity(FOOTPRINTS),
            planned: std::collections::VecDeque::with_capacity(FOOTPRINTS),
            base_foot: None,
            footprints_at_ns: None,
            floor: None,
        })
    }

    /// The same, with the floor's features in the scene (`floor`, with the fixed frames): the
    /// hump and the steps as boxes, the slope as a tilted plate, a height map as triangles.
    #[must_use]
    pub fn with_floor(mut self, floor: &Floor) -> Self {
        self.floor = floor_entity(floor);
        self
    }

    /// The frames at `t_ns`: {W} <- pelvis, then every URDF link that a walking joint moves
    /// from its parent at the joint angles `q_rad`, and with `fixed` the links fixed to their
    /// parents too (they never change: a recorder writes them at its first message and then
    /// once a second, [`FIXED_EVERY_NS`], so a view opened anywhere in a trace has them
    /// within a second).
    #[must_use]
    pub fn transforms(
        &self,
        seq: u64,
        t_ns: u64,
        w_from_pv: &Isometry3<f64>,
        q_rad: &[f64; JOINT_COUNT],
        fixed: bool,
    ) -> FrameTransformsRecord {
        let frame = |parent: &str, child: &str, iso: &Isometry3<f64>| {
            let (t, q) = parts(iso);
            FrameTransformRecord::new(t_ns, parent, child, t, q)
        };
        let mut transforms = Vec::with_capacity(self.links.joints.len() + 1);
        transforms.push(frame(WORLD_FRAME, &self.links.root, w_from_pv));
        transforms.extend(
            self.links
                .joints
                .iter()
                .filter(|j| fixed || j.motion.is_some())
                .map(|j| frame(&j.parent, &j.child, &j.parent_from_child(q_rad))),
        );
        FrameTransformsRecord { seq, transforms }
    }

    /// The pelvis in {W} where the plan has the base foot (`status.base_foot_w_m`,
    /// `base_foot_w_rpy_rad`) and the joint angles `q_rad` put the pelvis above it; `None`
    /// for a status without a base foot.
    #[must_use]
    pub fn pelvis_on_base_foot(
        &self,
        status: &PlannerStatus,
        q_rad: &[f64; JOINT_COUNT],
    ) -> Option<Isometry3<f64>> {
        let base = loch_msg::Side::try_from(status.base_foot).ok()?;
        self.pelvis_on_foot(base, status.base_foot_w_m, status.base_foot_w_rpy_rad, q_rad)
    }

    /// The pelvis in {W} when the `base` foot's ankle stands at `foot_w_m`, turned by
    /// `foot_w_rpy_rad`, and the joint angles are `q_rad`; `None` for a foot the URDF lacks.
    #[must_use]
    pub fn pelvis_on_foot(
        &self,
        base: loch_msg::Side,
        foot_w_m: [f64; 3],
        foot_w_rpy_rad: [f64; 3],
        q_rad: &[f64; JOINT_COUNT],
    ) -> Option<Isometry3<f64>> {
        Some(xyz_rpy(foot_w_m, foot_w_rpy_rad) * self.links.root_from(foot_link(base), q_rad)?.inverse())
    }

    /// Each foot in {W} (left, right) when the pelvis is at `w_from_pv` and the joint angles
    /// are `q_rad`.
    #[must_use]
    pub fn feet(
        &self,
        w_from_pv: &Isometry3<f64>,
        q_rad: &[f64; JOINT_COUNT],
    ) -> [Option<Isometry3<f64>>; 2] {
        FEET.map(|foot| self.links.root_from(foot, q_rad).map(|f| w_from_pv * f))
    }

    /// The soles of the model (left, right).
    #[must_use]
    pub fn soles(&self) -> &[SoleModel; 2] {
        &self.soles
    }

    /// The corners of the sole of `foot` (0 left, 1 right) `lift_m` above its face, with the
    /// foot's frame at `w_from_foot`: rear right, front right, front left, rear left.
    fn sole_corners(
        &self,
        foot: usize,
        w_from_foot: &Isometry3<f64>,
        lift_m: f64,
    ) -> [nalgebra::Point3<f64>; 4] {
        let sole = &self.soles[foot];
        let (hl, hw) = (0.5 * sole.length_m, 0.5 * sole.width_m);
        let [cx, cy] = sole.centre_in_foot_m;
        let z = sole.sole_in_foot_m.z + lift_m;
        [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
            .map(|(dx, dy)| w_from_foot * nalgebra::Point3::new(cx + dx, cy + dy, z))
    }

    /// The sole of `foot` (0 left, 1 right) outlined just above its face, the ankle at `xyz_m`
    /// turned by `rpy_rad` in {W} (a planned pose of the status); `None` for a pose that is
    /// not finite.
    fn outline(&self, foot: usize, xyz_m: [f64; 3], rpy_rad: [f64; 3], color: Rgba) -> Option<LineRecord> {
        let corners = self.sole_corners(foot, &xyz_rpy(xyz_m, rpy_rad), 0.002);
        corners.iter().all(|p| p.iter().all(|v| v.is_finite())).then(|| {
            let points = corners.iter().map(|p| Xyz { x: p.x, y: p.y, z: p.z }).collect();
            LineRecord::closed(points, SUPPORT_LINE_M, color)
        })
    }

    /// The sole of `foot` (0 left, 1 right) as a thin box in the foot's frame.
    fn sole_in_foot(&self, foot: usize, color: Rgba) -> ShapeRecord {
        let sole = &self.soles[foot];
        let [x, y] = sole.centre_in_foot_m;
        let z = sole.sole_in_foot_m.z + 0.5 * SOLE_THICKNESS_M;
        ShapeRecord {
            pose: PoseRecord {
                position: Xyz { x, y, z },
                orientation: Xyzw { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            },
            size: Xyz { x: sole.length_m, y: sole.width_m, z: SOLE_THICKNESS_M },
            color,
        }
    }

    /// What lies on the floor at `t_ns`, in {W}:
    /// - `zmp_com`: the desired ZMP (green), the measured one (red, while a foot carries load)
    ///   and the planned centre of mass projected on the floor (blue), each dot at the height
    ///   of the lower sole; an estimate the status does not know is left out;
    /// - `footprints`: the sole of each foot that became the base foot, where it stood then
    ///   (the latest [`FOOTPRINTS`]), and `planned_footprints`, its outline where the plan had
    ///   it then (the status's base foot in {W}), both sent when one is added and otherwise
    ///   once a second ([`FIXED_EVERY_NS`]); the panel keeps an entity until it is replaced;
    /// - `support`: the support polygon (the soles on the floor as the plan has them);
    /// - `target_footprint`: in single support, the swing foot's sole outlined where the plan
    ///   lands it (the status's `target_foot_w_m`, `target_foot_w_rpy_rad`): the footprint
    ///   ahead of the robot, the only one the on-line planner has planned; empty otherwise;
    /// - with `fixed` (as for [`Viz::transforms`]): `left_sole` and `right_sole`, thin boxes
    ///   in the feet's frames that move with them (`frame_locked`).
    pub fn scene(
        &mut self,
        seq: u64,
        t_ns: u64,
        w_from_pv: &Isometry3<f64>,
        q_rad: &[f64; JOINT_COUNT],
        status: &PlannerStatus,
        fixed: bool,
    ) -> SceneUpdateRecord {
        let colour = |r, g, b| Rgba { r, g, b, a: 0.9 };
        let w_from_feet = self.feet(w_from_pv, q_rad);
        let mut entities = Vec::with_capacity(5);
        let base = match loch_msg::Side::try_from(status.base_foot) {
            Ok(loch_msg::Side::Left) => Some(0),
            Ok(loch_msg::Side::Right) => Some(1),
            Err(_) => None,
        };
        let mut added = false;
        if self.base_foot != Some(status.base_foot)
            && let Some(k) = base
            && let Some(w_from_foot) = &w_from_feet[k]
        {
            let in_foot = self.sole_in_foot(k, colour(0.2, 0.25, 0.35));
            let p = &in_foot.pose.position;
            let ([x, y, z], [qx, qy, qz, qw]) = parts(&(w_from_foot * Isometry3::translation(p.x, p.y, p.z)));
            if self.footprints.len() == FOOTPRINTS {
                self.footprints.pop_front();
            }
            self.footprints.push_back(ShapeRecord {
                pose: PoseRecord {
                    position: Xyz { x, y, z },
                    orientation: Xyzw { x: qx, y: qy, z: qz, w: qw },
                },
                ..in_foot
            });
            // The same sole where the plan has it, as an outline.
            let white = colour(0.95, 0.95, 0.95);
            if let Some(outline) = self.outline(k, status.base_foot_w_m, status.base_foot_w_rpy_rad, white) {
                if self.planned.len() == FOOTPRINTS {
                    self.planned.pop_front();
                }
                self.planned.push_back(outline);
            }
            self.base_foot = Some(status.base_foot);
            added = true;
        }
        // The dots on the lower sole's top.
        let floor_z = w_from_feet
            .iter()
            .zip(&self.soles)
            .filter_map(|(w_from_foot, sole)| {
                Some(w_from_foot.as_ref()?.translation.z + sole.sole_in_foot_m.z)
            })
            .fold(f64::INFINITY, f64::min);
        let floor_z = if floor_z.is_finite() { floor_z + SOLE_THICKNESS_M } else { 0.0 };
        let dot = |[x, y]: [f64; 2], color| ShapeRecord {
            pose: PoseRecord {
                position: Xyz { x, y, z: floor_z },
                orientation: Xyzw { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            },
            size: Xyz { x: DOT_M, y: DOT_M, z: DOT_M },
            color,
        };
        let dots = [
            (status.zmp_ref_w(), colour(0.1, 0.8, 0.2)),
            (status.zmp_meas_w(), colour(0.9, 0.1, 0.1)),
            (status.com_w().map(|[x, y, _]| [x, y]), colour(0.1, 0.3, 0.9)),
        ]
        .into_iter()
        .filter_map(|(point, color)| point.map(|p| dot(p, color)))
        .collect();
        entities.push(SceneEntityRecord::new(t_ns, WORLD_FRAME, "zmp_com", Vec::new(), dots));
        if added || fixed_due(self.footprints_at_ns, t_ns) {
            self.footprints_at_ns = Some(t_ns);
            let cubes = self.footprints.iter().copied().collect();
            entities.push(SceneEntityRecord::new(t_ns, WORLD_FRAME, "footprints", cubes, Vec::new()));
            let mut planned =
                SceneEntityRecord::new(t_ns, WORLD_FRAME, "planned_footprints", Vec::new(), Vec::new());
            planned.lines = self.planned.iter().cloned().collect();
            entities.push(planned);
        }
        // The support polygon: the soles on the floor (both in double support, the base one in
        // single support), as the plan has them.
        let on_floor: &[usize] = match (status.phase, base) {
            (2 | 4, Some(k)) => &[k][..],
            (2 | 4, None) => &[],
            _ => &[0, 1],
        };
        let mut corners = [nalgebra::Vector2::zeros(); 8];
        let mut n = 0;
        for &k in on_floor {
            if let Some(w_from_foot) = &w_from_feet[k] {
                for p in self.sole_corners(k, w_from_foot, 0.0) {
                    corners[n] = nalgebra::Vector2::new(p.x, p.y);
                    n += 1;
                }
            }
        }
        let mut support = SceneEntityRecord::new(t_ns, WORLD_FRAME, "support", Vec::new(), Vec::new());
        if let Ok(hull) = loch_gait::support::ConvexPolygon::<8>::hull(&corners[..n]) {
            let z = floor_z + 0.001;
            let points = hull.vertices().iter().map(|v| Xyz { x: v.x, y: v.y, z }).collect();
            support.lines.push(LineRecord::closed(points, SUPPORT_LINE_M, colour(0.95, 0.75, 0.1)));
        }
        entities.push(support);
        let mut ahead = SceneEntityRecord::new(t_ns, WORLD_FRAME, "target_footprint", Vec::new(), Vec::new());
        if let (2 | 4, Some(k)) = (status.phase, base) {
            let cyan = colour(0.3, 0.85, 0.95);
            ahead.lines.extend(self.outline(
                1 - k,
                status.target_foot_w_m,
                status.target_foot_w_rpy_rad,
                cyan,
            ));
        }
        entities.push(ahead);
        if fixed {
            entities.extend(
                self.floor
                    .iter()
                    .map(|f| SceneEntityRecord { timestamp: FoxgloveTime::from_ns(t_ns), ..f.clone() }),
            );
            for (k, (foot, id)) in FEET.iter().zip(["left_sole", "right_sole"]).enumerate() {
                let sole = self.sole_in_foot(k, colour(0.6, 0.6, 0.6));
                let mut entity = SceneEntityRecord::new(t_ns, foot, id, vec![sole], Vec::new());
                entity.frame_locked = true;
                entities.push(entity);
            }
        }
        SceneUpdateRecord { seq, deletions: Vec::new(), entities }
    }
}

/// The 3D view of the running processes, built from the messages a subscriber receives (the
/// recorder's and the live view's), at each planner status the pace lets through, the joints
/// as the drives report: the pelvis where the simulator has it, turned as the gyro says; on
/// the robot (no ground truth), where the base foot stands in the plan (the status's
/// `base_foot_w_m`, `base_foot_w_rpy_rad`) and the joint angles put it.
#[derive(Debug, Clone)]
pub struct LiveView {
    viz: Viz,
    pace: ViewPace,
    /// When the fixed links' frames last went out (ns); `None`: with the next view.
    fixed_at_ns: Option<u64>,
    frame: Option<SensorFrame>,
    joints: Option<JointState>,
    sim: Option<SimState>,
}

impl LiveView {
    /// A view of the robot `viz` draws, at `pace`.
    #[must_use]
    pub fn new(viz: Viz, pace: ViewPace) -> Self {
        Self { viz, pace, fixed_at_ns: None, frame: None, joints: None, sim: None }
    }

    /// The newest sensor frame (its gyro turns the pelvis).
    pub fn sensor(&mut self, frame: &SensorFrame) {
        self.frame = Some(*frame);
    }

    /// The newest joint state.
    pub fn joint_state(&mut self, joints: &JointState) {
        self.joints = Some(*joints);
    }

    /// The newest ground truth of the simulator (the pelvis's position).
    pub fn sim_state(&mut self, sim: &SimState) {
        self.sim = Some(*sim);
    }

    /// The same, with the floor's features in the scene ([`Viz::with_floor`]).
    #[must_use]
    pub fn with_floor(mut self, floor: &Floor) -> Self {
        self.viz = self.viz.with_floor(floor);
        self
    }

    /// The next view carries the fixed links' frames and the soles again (a viewer joined).
    pub fn resend_fixed(&mut self) {
        self.fixed_at_ns = None;
    }

    /// The view at a planner status, stamped `t_ns` (the status's time, or the viewer's
    /// clock): `None` when the pace skips it, when a joint state (and with a ground truth, a
    /// sensor frame) has not come yet, or when a pose is not finite (a robot gone numerically
    /// wrong).
    pub fn status(
        &mut self,
        status: &PlannerStatus,
        t_ns: u64,
    ) -> Option<(FrameTransformsRecord, SceneUpdateRecord)> {
        let q_rad = self.joints.as_ref()?.q_rad;
        let w_from_pv = match (&self.sim, &self.frame) {
            (Some(sim), Some(f)) => pelvis_from_truth(sim.pelvis_w_m, f.gyro_rpy_w_rad),
            (Some(_), None) => return None,
            (None, _) => self.viz.pelvis_on_base_foot(status, &q_rad)?,
        };
        self.view_at(status, t_ns, &w_from_pv, &q_rad)
    }

    /// The view at a planner status, stamped `t_ns`, with the pelvis at `w_from_pv` and the
    /// joint angles `q_rad` (a lockstep run's ground truth, or what [`LiveView::status`]
    /// made of the messages): `None` when the pace skips it or a pose is not finite. The
    /// fixed links' frames, the soles and the floor go out with the first view and then once
    /// a second ([`FIXED_EVERY_NS`]).
    pub fn view_at(
        &mut self,
        status: &PlannerStatus,
        t_ns: u64,
        w_from_pv: &Isometry3<f64>,
        q_rad: &[f64; JOINT_COUNT],
    ) -> Option<(FrameTransformsRecord, SceneUpdateRecord)> {
        if !self.pace.due(t_ns) {
            return None;
        }
        let fixed = fixed_due(self.fixed_at_ns, t_ns);
        let frames = self.viz.transforms(status.seq, t_ns, w_from_pv, q_rad, fixed);
        let scene = self.viz.scene(status.seq, t_ns, w_from_pv, q_rad, status, fixed);
        if frames.validate().is_err() || scene.validate().is_err() {
            return None;
        }
        if fixed {
            self.fixed_at_ns = Some(t_ns);
        }
        Some((frames, scene))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soles_lie_under_the_feet_and_the_dots_on_the_lower_one() {
        let mut viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let w_from_pv = Isometry3::translation(0.1, 0.0, 0.8);
        let q = [0.0; JOINT_COUNT];
        let status = PlannerStatus {
            zmp_ref_w_m: [0.12, 0.01],
            known: loch_msg::status_known::ZMP_REF,
            ..PlannerStatus::default()
        };
        let scene = viz.scene(3, 7, &w_from_pv, &q, &status, true);
        let entity =
            |scene: &SceneUpdateRecord, id: &str| scene.entities.iter().find(|e| e.id == id).cloned();
        // The soles in the feet's frames, moving with them.
        for (id, foot) in [("left_sole", "l_foot"), ("right_sole", "r_foot")] {
            let sole = entity(&scene, id).unwrap();
            assert_eq!((sole.frame_id.as_str(), sole.frame_locked, sole.cubes.len()), (foot, true, 1));
            assert!(sole.cubes[0].pose.position.z < 0.0, "below the ankle");
        }
        // Straight legs: the lower sole's top a leg length below the pelvis.
        let (model, links) = LinkTree::with_model(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let w_from_foot = w_from_pv * links.root_from("l_foot", &q).unwrap();
        let top = w_from_foot.translation.z + model.soles[0].sole_in_foot_m.z + SOLE_THICKNESS_M;
        let zmp = entity(&scene, "zmp_com").unwrap().spheres;
        assert_eq!(zmp.len(), 1, "the desired ZMP only: unknown estimates are left out, not drawn at 0");
        assert_eq!((zmp[0].pose.position.x, zmp[0].pose.position.y), (0.12, 0.01));
        assert!((zmp[0].pose.position.z - top).abs() < 1e-6, "on the lower sole");
        assert!(entity(&scene, "footprints").unwrap().cubes.is_empty(), "no base foot yet");
        assert!(scene.validate().is_ok());
        let moving = viz.scene(3, 8, &w_from_pv, &q, &status, false);
        assert_eq!(entity(&moving, "left_sole"), None, "the soles only with the fixed frames");
        // A footprint where each foot stood when it became the base foot, the latest 20; the
        // entity goes out when one is added, else once a second.
        let mut prints = |side: loch_msg::Side, t_ns: u64| {
            let mut on = status;
            on.base_foot = side.code();
            let scene = viz.scene(4, t_ns, &w_from_pv, &q, &on, false);
            scene.entities.into_iter().find(|e| e.id == "footprints").map(|e| e.cubes)
        };
        let left = prints(loch_msg::Side::Left, 10).unwrap();
        assert_eq!(left.len(), 1);
        assert!(left[0].pose.position.y > 0.0, "the left sole");
        assert!((left[0].pose.position.z + 0.5 * SOLE_THICKNESS_M - top).abs() < 1e-6, "on the floor");
        assert_eq!(prints(loch_msg::Side::Left, 20), None, "nothing new: not sent");
        assert_eq!(
            prints(loch_msg::Side::Left, 10 + FIXED_EVERY_NS).map(|c| c.len()),
            Some(1),
            "a second on"
        );
        assert_eq!(prints(loch_msg::Side::Right, 30 + FIXED_EVERY_NS).map(|c| c.len()), Some(2));
        for k in 0..40 {
            let side = if k % 2 == 0 { loch_msg::Side::Left } else { loch_msg::Side::Right };
            assert!(prints(side, 2 * FIXED_EVERY_NS + k).is_some_and(|c| c.len() <= FOOTPRINTS));
        }
        assert_eq!(prints(loch_msg::Side::Left, 3 * FIXED_EVERY_NS).map(|c| c.len()), Some(FOOTPRINTS));
        // Beside each landed footprint, the outline where the plan had that base foot.
        let mut viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let mut planned_at = status;
        planned_at.base_foot = loch_msg::Side::Right.code();
        planned_at.base_foot_w_m = [0.5, -0.09, 0.1];
        let scene = viz.scene(5, 11, &w_from_pv, &q, &planned_at, false);
        let planned = scene.entities.iter().find(|e| e.id == "planned_footprints").unwrap();
        assert_eq!(planned.lines.len(), 1, "the outline where the plan had the new base foot");
        let xs: Vec<f64> = planned.lines[0].points.iter().map(|p| p.x).collect();
        assert!(xs.iter().all(|x| (x - 0.5).abs() < 0.2), "around x = 0.5 m: {xs:?}");
        let frames = viz.transforms(3, 7, &w_from_pv, &q, true);
        assert_eq!(frames.transforms[0].parent_frame_id, WORLD_FRAME);
        assert_eq!(frames.transforms[0].translation.z, 0.8);
        let moving = viz.transforms(3, 7, &w_from_pv, &q, false);
        assert_eq!(moving.transforms.len(), JOINT_COUNT + 1, "the pelvis and the walking joints' links");
        assert!(frames.transforms.len() > moving.transforms.len());
        assert!(fixed_due(None, 0) && !fixed_due(Some(10), 10 + FIXED_EVERY_NS - 1));
        assert!(fixed_due(Some(10), 10 + FIXED_EVERY_NS));
    }

    #[test]
    fn the_footprint_ahead_is_drawn_in_single_support_only() {
        let mut viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let w_from_pv = Isometry3::translation(0.0, 0.0, 0.8);
        let q = [0.0; JOINT_COUNT];
        let status = PlannerStatus {
            base_foot: loch_msg::Side::Right.code(),
            target_foot_w_m: [0.3, 0.09, 0.1],
            target_foot_w_rpy_rad: [0.0, 0.0, 0.2],
            ..PlannerStatus::default()
        };
        let ahead = |viz: &mut Viz, phase: u8| {
            let mut at = status;
            at.phase = phase;
            let scene = viz.scene(1, 1, &w_from_pv, &q, &at, false);
            scene.entities.into_iter().find(|e| e.id == "target_footprint").expect("always sent").lines
        };
        for phase in [0, 1, 3] {
            assert!(ahead(&mut viz, phase).is_empty(), "phase {phase}: no swing, no footprint ahead");
        }
        let lines = ahead(&mut viz, 2);
        assert_eq!(lines.len(), 1, "the swing's target");
        // The left sole (the swing foot's), around its ankle's target, turned by its yaw.
        let left = &viz.soles[0];
        let points = &lines[0].points;
        let (cx, cy) = (
            points[..4].iter().map(|p| p.x).sum::<f64>() / 4.0,
            points[..4].iter().map(|p| p.y).sum::<f64>() / 4.0,
        );
        let [ox, oy] = left.centre_in_foot_m;
        let (sin, cos) = 0.2f64.sin_cos();
        assert!((cx - (0.3 + cos * ox - sin * oy)).abs() < 1e-9, "centre x {cx}");
        assert!((cy - (0.09 + sin * ox + cos * oy)).abs() < 1e-9, "centre y {cy}");
        let edge = (points[1].x - points[0].x, points[1].y - points[0].y);
        assert!((edge.1.atan2(edge.0) - 0.2).abs() < 1e-9, "turned with the target: {edge:?}");
        assert!(
            points.iter().all(|p| (p.z - (0.1 + left.sole_in_foot_m.z + 0.002)).abs() < 1e-9),
            "on the target's floor: {points:?}"
        );
    }

    #[test]
    fn the_support_polygon_is_the_soles_on_the_floor() {
        let mut viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let w_from_pv = Isometry3::translation(0.0, 0.0, 0.8);
        let q = [0.0; JOINT_COUNT];
        let mut status =
            PlannerStatus { base_foot: loch_msg::Side::Right.code(), phase: 1, ..PlannerStatus::default() };
        let outline = |viz: &mut Viz, status: &PlannerStatus| {
            let scene = viz.scene(1, 1, &w_from_pv, &q, status, false);
            let support = scene.entities.into_iter().find(|e| e.id == "support").unwrap();
            assert_eq!(support.lines.len(), 1);
            support.lines[0].clone()
        };
        // Double support: one outline around both soles, as wide as the two feet together.
        let both = outline(&mut viz, &status);
        assert_eq!((both.kind, both.points.len()), (1, 4), "a closed loop: the two soles' outer corners");
        let ys: Vec<f64> = both.points.iter().map(|p| p.y).collect();
        let width = ys.iter().copied().fold(f64::MIN, f64::max) - ys.iter().copied().fold(f64::MAX, f64::min);
        assert!(width > 0.18 + 0.13, "both feet: {width} m");
        // Single support on the right foot: its sole only, all at negative y.
        status.phase = 2;
        let one = outline(&mut viz, &status);
        assert_eq!(one.points.len(), 4);
        assert!(one.points.iter().all(|p| p.y < 0.0), "{:?}", one.points);
    }

    #[test]
    fn every_floor_but_the_flat_one_is_drawn() {
        assert_eq!(floor_entity(&Floor::Flat), None);
        let hump = floor_entity(&Floor::paper_hump(0.15, 0.18)).unwrap();
        assert_eq!(hump.cubes.len(), 1);
        assert!((hump.cubes[0].size.z - 0.01).abs() < 1e-12, "1 cm high");
        let steps = floor_entity(&Floor::by_name("steps", 0.15, 0.18).unwrap()).unwrap();
        assert!(steps.cubes.len() >= 2);
        assert!(steps.cubes.windows(2).all(|w| w[1].size.z > w[0].size.z), "each step higher");
        let slope = floor_entity(&Floor::by_name("slope", 0.15, 0.18).unwrap()).unwrap();
        assert_eq!(slope.cubes.len(), 1);
        let big =
            Floor::HeightMap { x0_m: 0.0, y0_m: -1.0, cell_m: 0.01, heights_m: vec![vec![0.02; 300]; 500] };
        let mesh = floor_entity(&big).unwrap();
        let t = &mesh.triangles[0];
        assert!(
            t.points.len() <= (HEIGHT_MAP_VERTICES + 1) * (HEIGHT_MAP_VERTICES + 1),
            "{}",
            t.points.len()
        );
        assert_eq!(t.indices.len() % 3, 0);
        assert!(t.points.iter().any(|p| (p.x - 4.99).abs() < 1e-9), "the last row is kept");
        for entity in [hump, steps, slope, mesh] {
            let scene = SceneUpdateRecord { seq: 0, deletions: Vec::new(), entities: vec![entity] };
            assert!(scene.validate().is_ok(), "{:?}", scene.validate());
        }
        // The floor goes out with the fixed frames.
        let mut viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf")
            .unwrap()
            .with_floor(&Floor::paper_hump(0.15, 0.18));
        let status = PlannerStatus::default();
        let (w, q) = (Isometry3::translation(0.0, 0.0, 0.8), [0.0; JOINT_COUNT]);
        let has_floor = |s: SceneUpdateRecord| s.entities.iter().any(|e| e.id == "floor");
        assert!(has_floor(viz.scene(1, 7, &w, &q, &status, true)));
        assert!(!has_floor(viz.scene(2, 8, &w, &q, &status, false)));
    }

    #[test]
    fn without_ground_truth_the_pelvis_stands_on_the_planned_base_foot() {
        let viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let mut q = [0.0; JOINT_COUNT];
        q[2] = -0.3;
        q[3] = 0.6;
        q[4] = -0.3;
        let status = PlannerStatus {
            base_foot: loch_msg::Side::Left.code(),
            base_foot_w_m: [0.4, 0.09, 0.1],
            base_foot_w_rpy_rad: [0.0, 0.0, 0.2],
            ..PlannerStatus::default()
        };
        let w_from_pv = viz.pelvis_on_base_foot(&status, &q).unwrap();
        let w_from_foot = w_from_pv * viz.links.root_from("l_foot", &q).unwrap();
        assert!((w_from_foot.translation.vector - Vector3::new(0.4, 0.09, 0.1)).norm() < 1e-12);
        assert!((w_from_foot.rotation.euler_angles().2 - 0.2).abs() < 1e-12, "the foot's yaw");
        assert!(w_from_pv.translation.z > 0.8, "the pelvis above the bent leg");
        // The live view of the robot: no simulator, no sensor frame needed.
        let mut live = LiveView::new(viz, ViewPace::every_tick());
        assert!(live.status(&status, 1).is_none(), "no joint state yet");
        live.joint_state(&JointState { q_rad: q, ..JointState::default() });
        let (frames, _) = live.status(&status, 2).unwrap();
        let pelvis = frames.transforms.iter().find(|t| t.child_frame_id == "pelvis").unwrap();
        assert!((pelvis.translation.z - w_from_pv.translation.z).abs() < 1e-12);
        let mut no_base = status;
        no_base.base_foot = 9;
        assert!(live.status(&no_base, 3).is_none(), "no base foot, no pelvis");
    }

    #[test]
    fn the_view_keeps_its_rate_over_ticks_a_little_early_or_late() {
        let sent = |mut pace: ViewPace, jitter_ns: i64| {
            (0..200i64)
                .filter(|k| {
                    let wobble = if k % 2 == 0 { jitter_ns } else { -jitter_ns };
                    pace.due((1_000_000_000 + k * 5_000_000 + wobble) as u64)
                })
                .count()
        };
        // One second of 200 Hz ticks.
        assert_eq!(sent(ViewPace::new(50.0, 200.0), 0), 50);
        assert_eq!(sent(ViewPace::new(50.0, 200.0), 200_000), 50, "ticks 0.2 ms early or late");
        assert_eq!(sent(ViewPace::new(200.0, 200.0), 200_000), 200);
        assert_eq!(sent(ViewPace::new(1000.0, 200.0), 0), 200, "at most every tick");
        assert_eq!(sent(ViewPace::new(0.0, 200.0), 0), 0, "off");
        assert!(!ViewPace::new(0.0, 200.0).is_on() && ViewPace::new(1.0, 200.0).is_on());
        assert_eq!(sent(ViewPace::every_tick(), 200_000), 200);
        let config = loch_config::LochConfig::default();
        let rate = loch_config::DEFAULT_VIEW_TRACE_RATE_HZ;
        assert_eq!(ViewPace::of(&config), ViewPace::new(rate, 200.0));
        assert_eq!(sent(ViewPace::new(rate, 200.0), 200_000), rate as usize);
    }
}
