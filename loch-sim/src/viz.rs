//! What Foxglove's 3D panel draws, in Foxglove's own schemas: the robot's frames
//! (`foxglove.FrameTransforms` on `loch/viz/transforms`) and what lies on the floor
//! (`foxglove.SceneUpdate` on `loch/viz/scene`). One builder for every recorder: the lockstep
//! run's, and `loch-ctrl record`'s of the running processes.

use loch_model::{JOINT_COUNT, LinkTree, ModelError, SoleModel};
use loch_msg::PlannerStatus;
use loch_trace::{
    FrameTransformRecord, FrameTransformsRecord, PoseRecord, Rgba, SceneEntityRecord, SceneUpdateRecord,
    ShapeRecord, Xyz, Xyzw,
};
use nalgebra::Isometry3;

/// The name of {W} in the frame transforms and the scene.
pub const WORLD_FRAME: &str = "world";

/// The links whose frames carry the soles, left then right.
const FEET: [&str; 2] = ["l_foot", "r_foot"];

/// How often a recorder writes the frames of the fixed links again (ns).
pub const FIXED_EVERY_NS: u64 = 1_000_000_000;

/// Whether a recorder whose last fixed frames went out at `last_ns` (None: never) writes them
/// again at `t_ns`.
#[must_use]
pub fn fixed_due(last_ns: Option<u64>, t_ns: u64) -> bool {
    last_ns.is_none_or(|last| t_ns.saturating_sub(last) >= FIXED_EVERY_NS)
}

/// Thickness of the sole boxes (m).
const SOLE_THICKNESS_M: f64 = 0.005;

/// Diameter of the ZMP and centre-of-mass dots (m).
const DOT_M: f64 = 0.03;

/// A number of the view to a millionth (1 µm, 1e-6 of a unit quaternion): far finer than the
/// 3D panel draws, and a third of the text of a full-precision number.
fn fine(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// `iso` as Foxglove's translation and rotation, each number to a millionth.
fn parts(iso: &Isometry3<f64>) -> ([f64; 3], [f64; 4]) {
    let (t, q) = (iso.translation.vector, iso.rotation.quaternion());
    ([fine(t.x), fine(t.y), fine(t.z)], [fine(q.i), fine(q.j), fine(q.k), fine(q.w)])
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
    /// The base foot of the last scene (a `Side` code).
    base_foot: Option<u8>,
    /// When the footprints last went out (ns).
    footprints_at_ns: Option<u64>,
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
            base_foot: None,
            footprints_at_ns: None,
        })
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

    /// What lies on the floor at `t_ns`, in {W}: both soles as thin boxes (where the pelvis
    /// and the joint angles put the feet), the desired ZMP (green), the measured one (red,
    /// while a foot carries load) and the planned centre of mass projected on the floor
    /// (blue), each dot at the height of the lower sole. An estimate the status does not know
    /// is left out. `footprints`: the sole of each foot that became the base foot, where it
    /// stood then (the latest [`FOOTPRINTS`]); the entity goes out when a footprint is added
    /// and otherwise once a second ([`FIXED_EVERY_NS`]), and the panel keeps it in between.
    pub fn scene(
        &mut self,
        seq: u64,
        t_ns: u64,
        w_from_pv: &Isometry3<f64>,
        q_rad: &[f64; JOINT_COUNT],
        status: &PlannerStatus,
    ) -> SceneUpdateRecord {
        let colour = |r, g, b| Rgba { r, g, b, a: 0.9 };
        let soles: Vec<ShapeRecord> = FEET
            .iter()
            .zip(&self.soles)
            .filter_map(|(foot, sole)| {
                let w_from_foot = w_from_pv * self.links.root_from(foot, q_rad)?;
                let [cx, cy] = sole.centre_in_foot_m;
                let centre = Isometry3::translation(cx, cy, sole.sole_in_foot_m.z + 0.5 * SOLE_THICKNESS_M);
                let ([x, y, z], [qx, qy, qz, qw]) = parts(&(w_from_foot * centre));
                Some(ShapeRecord {
                    pose: PoseRecord {
                        position: Xyz { x, y, z },
                        orientation: Xyzw { x: qx, y: qy, z: qz, w: qw },
                    },
                    size: Xyz { x: sole.length_m, y: sole.width_m, z: SOLE_THICKNESS_M },
                    color: colour(0.6, 0.6, 0.6),
                })
            })
            .collect();
        let base = match loch_msg::Side::try_from(status.base_foot) {
            Ok(loch_msg::Side::Left) => Some(0),
            Ok(loch_msg::Side::Right) => Some(1),
            Err(_) => None,
        };
        let mut added = false;
        if self.base_foot != Some(status.base_foot)
            && soles.len() == 2
            && let Some(sole) = base.and_then(|k| soles.get(k))
        {
            if self.footprints.len() == FOOTPRINTS {
                self.footprints.pop_front();
            }
            self.footprints.push_back(ShapeRecord { color: colour(0.2, 0.25, 0.35), ..*sole });
            self.base_foot = Some(status.base_foot);
            added = true;
        }
        let footprints = (added || fixed_due(self.footprints_at_ns, t_ns)).then(|| {
            self.footprints_at_ns = Some(t_ns);
            let cubes = self.footprints.iter().copied().collect();
            SceneEntityRecord::new(t_ns, WORLD_FRAME, "footprints", cubes, Vec::new())
        });
        let floor_z =
            soles.iter().map(|s| s.pose.position.z).fold(f64::INFINITY, f64::min) + 0.5 * SOLE_THICKNESS_M;
        let dot = |[x, y]: [f64; 2], color| ShapeRecord {
            pose: PoseRecord {
                position: Xyz { x: fine(x), y: fine(y), z: fine(floor_z) },
                orientation: Xyzw { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            },
            size: Xyz { x: DOT_M, y: DOT_M, z: DOT_M },
            color,
        };
        let one = |id: &str, point: Option<[f64; 2]>, color| {
            let spheres = point.map(|p| dot(p, color)).into_iter().collect();
            SceneEntityRecord::new(t_ns, WORLD_FRAME, id, Vec::new(), spheres)
        };
        let mut entities = vec![
            SceneEntityRecord::new(t_ns, WORLD_FRAME, "soles", soles, Vec::new()),
            one("zmp_ref", status.zmp_ref_w(), colour(0.1, 0.8, 0.2)),
            one("zmp_meas", status.zmp_meas_w(), colour(0.9, 0.1, 0.1)),
            one("com", status.com_w().map(|[x, y, _]| [x, y]), colour(0.1, 0.3, 0.9)),
        ];
        entities.extend(footprints);
        SceneUpdateRecord { seq, deletions: Vec::new(), entities }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soles_lie_under_the_feet_and_the_dots_on_the_lower_one() {
        let viz = Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
        let w_from_pv = Isometry3::translation(0.1, 0.0, 0.8);
        let q = [0.0; JOINT_COUNT];
        let status = PlannerStatus {
            zmp_ref_w_m: [0.12, 0.01],
            known: loch_msg::status_known::ZMP_REF,
            ..PlannerStatus::default()
        };
        let mut viz = viz;
        let scene = viz.scene(3, 7, &w_from_pv, &q, &status);
        let entity = |id: &str| scene.entities.iter().find(|e| e.id == id).unwrap();
        let soles = entity("soles");
        assert_eq!((soles.id.as_str(), soles.cubes.len()), ("soles", 2));
        // Straight legs: the soles' tops a leg length below the pelvis, left at +y.
        assert!(soles.cubes[0].pose.position.y > 0.0 && soles.cubes[1].pose.position.y < 0.0);
        let zmp = &entity("zmp_ref").spheres;
        assert_eq!(zmp.len(), 1);
        assert_eq!((zmp[0].pose.position.x, zmp[0].pose.position.y), (0.12, 0.01));
        let top =
            soles.cubes.iter().map(|c| c.pose.position.z + 0.5 * c.size.z).fold(f64::INFINITY, f64::min);
        assert!((zmp[0].pose.position.z - top).abs() < 1e-12, "on the lower sole");
        // Unknown estimates are left out, not drawn at 0.
        assert!(entity("zmp_meas").spheres.is_empty() && entity("com").spheres.is_empty());
        assert!(entity("footprints").cubes.is_empty(), "no base foot yet (the first scene has it)");
        assert!(scene.validate().is_ok());
        // A footprint where each foot stood when it became the base foot, the latest 20; the
        // entity goes out when one is added, else once a second.
        let mut prints = |side: loch_msg::Side, t_ns: u64| {
            let mut on = status;
            on.base_foot = side.code();
            let scene = viz.scene(4, t_ns, &w_from_pv, &q, &on);
            scene.entities.into_iter().find(|e| e.id == "footprints").map(|e| e.cubes)
        };
        let left = prints(loch_msg::Side::Left, 10).unwrap();
        assert_eq!(left.len(), 1);
        assert!(left[0].pose.position.y > 0.0, "the left sole");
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
        let frames = viz.transforms(3, 7, &w_from_pv, &q, true);
        assert_eq!(frames.transforms[0].parent_frame_id, WORLD_FRAME);
        assert_eq!(frames.transforms[0].translation.z, 0.8);
        let moving = viz.transforms(3, 7, &w_from_pv, &q, false);
        assert_eq!(moving.transforms.len(), JOINT_COUNT + 1, "the pelvis and the walking joints' links");
        assert!(frames.transforms.len() > moving.transforms.len());
        assert!(fixed_due(None, 0) && !fixed_due(Some(10), 10 + FIXED_EVERY_NS - 1));
        assert!(fixed_due(Some(10), 10 + FIXED_EVERY_NS));
    }
}
