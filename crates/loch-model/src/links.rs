//! Every link of the URDF as a tree of frames: each joint's parent and child link and the
//! transform between them at given joint angles. What a viewer needs to draw the robot
//! (Foxglove's frame transforms); the controllers use the chains of [`RobotModel`] instead.

use crate::{ModelError, RobotModel, joint_index};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::path::Path;

/// One joint of the tree: `parent_from_child` at the joint's angle.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeJoint {
    /// The URDF joint's name.
    pub name: String,
    /// The parent link.
    pub parent: String,
    /// The child link.
    pub child: String,
    /// parent link <- joint frame at zero angle (the URDF origin).
    pub parent_from_joint: Isometry3<f64>,
    /// For a walking joint: its index in the joint vector and its unit axis in the joint
    /// frame. `None` for a fixed joint.
    pub motion: Option<(usize, Unit<Vector3<f64>>)>,
}

impl TreeJoint {
    /// parent link <- child link with the walking joints at `q_rad` (the joint order).
    #[must_use]
    pub fn parent_from_child(&self, q_rad: &[f64; crate::JOINT_COUNT]) -> Isometry3<f64> {
        match self.motion {
            Some((k, axis)) => self.parent_from_joint * UnitQuaternion::from_axis_angle(&axis, q_rad[k]),
            None => self.parent_from_joint,
        }
    }
}

/// The links of a robot as a tree rooted at `pelvis` ({PV}), parents before children.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkTree {
    /// The root link.
    pub root: String,
    /// Every joint of the URDF, each one's parent reached before it.
    pub joints: Vec<TreeJoint>,
}

impl LinkTree {
    /// The tree of a URDF that [`RobotModel::from_urdf_str`] takes (the same checks first:
    /// one tree rooted at the pelvis, only the walking joints move); `file` names it in errors.
    ///
    /// # Errors
    /// [`ModelError`] as [`RobotModel::from_urdf_str`] gives it.
    pub fn from_urdf_str(text: &str, file: impl AsRef<Path>) -> Result<Self, ModelError> {
        Self::with_model(text, file).map(|(_, tree)| tree)
    }

    /// The model and the tree of a URDF, from one parse.
    ///
    /// # Errors
    /// [`ModelError`] as [`RobotModel::from_urdf_str`] gives it.
    pub fn with_model(text: &str, file: impl AsRef<Path>) -> Result<(RobotModel, Self), ModelError> {
        let (model, robot) = RobotModel::from_urdf_str_parsed(text, file.as_ref())?;
        let root = "pelvis".to_string();
        // Parents before children: from the root down.
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut frontier = vec![root.clone()];
        while let Some(link) = frontier.pop() {
            for j in robot.joints.iter().filter(|j| j.parent.link == link) {
                let [x, y, z] = j.origin.xyz.0;
                let [r, p, yaw] = j.origin.rpy.0;
                let parent_from_joint = Isometry3::from_parts(
                    Translation3::new(x, y, z),
                    UnitQuaternion::from_euler_angles(r, p, yaw),
                );
                let motion = joint_index(&j.name).map(|k| {
                    let [ax, ay, az] = j.axis.xyz.0;
                    (k, Unit::new_normalize(Vector3::new(ax, ay, az)))
                });
                joints.push(TreeJoint {
                    name: j.name.clone(),
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    parent_from_joint,
                    motion,
                });
                frontier.push(j.child.link.clone());
            }
        }
        Ok((model, Self { root, joints }))
    }

    /// Every link but the root, with its parent and parent <- link at `q_rad`.
    pub fn transforms<'a>(
        &'a self,
        q_rad: &'a [f64; crate::JOINT_COUNT],
    ) -> impl Iterator<Item = (&'a str, &'a str, Isometry3<f64>)> + 'a {
        self.joints.iter().map(move |j| (j.parent.as_str(), j.child.as_str(), j.parent_from_child(q_rad)))
    }

    /// root <- `link` at `q_rad`, or `None` for a link the tree does not hold.
    #[must_use]
    pub fn root_from(&self, link: &str, q_rad: &[f64; crate::JOINT_COUNT]) -> Option<Isometry3<f64>> {
        let mut iso = Isometry3::identity();
        let mut name = link;
        while name != self.root {
            let j = self.joints.iter().find(|j| j.child == name)?;
            iso = j.parent_from_child(q_rad) * iso;
            name = &j.parent;
        }
        Some(iso)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{JOINT_COUNT, NOMINAL_URDF, Side, nominal};

    #[test]
    fn every_link_hangs_from_the_pelvis_once() {
        let tree = LinkTree::from_urdf_str(NOMINAL_URDF, "loch.urdf").unwrap();
        let robot = urdf_rs::read_from_string(NOMINAL_URDF).unwrap();
        assert_eq!(tree.joints.len(), robot.links.len() - 1);
        let q = [0.1; JOINT_COUNT];
        for l in &robot.links {
            assert!(tree.root_from(&l.name, &q).is_some(), "{} reaches the pelvis", l.name);
        }
        // Parents come before their children.
        for (i, j) in tree.joints.iter().enumerate() {
            let parent_at = tree.joints.iter().position(|p| p.child == j.parent);
            assert!(j.parent == tree.root || parent_at.is_some_and(|p| p < i), "{}", j.name);
        }
        assert_eq!(tree.joints.iter().filter(|j| j.motion.is_some()).count(), JOINT_COUNT);
        assert_eq!(tree.root_from("nowhere", &q), None);
    }

    #[test]
    fn the_feet_are_where_the_legs_forward_kinematics_put_them() {
        let model = nominal().unwrap();
        let tree = LinkTree::from_urdf_str(NOMINAL_URDF, "loch.urdf").unwrap();
        let mut q = [0.0; JOINT_COUNT];
        for (k, v) in q.iter_mut().enumerate() {
            *v = 0.05 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -1.0 };
        }
        for (side, foot) in [(Side::Left, "l_foot"), (Side::Right, "r_foot")] {
            let leg = model.leg(side);
            let mut fk = Isometry3::identity();
            for (k, joint) in leg.chain.iter().enumerate() {
                fk *= joint.transform(q[side.index() * crate::LEG_JOINTS + k]);
            }
            let from_tree = tree.root_from(foot, &q).unwrap();
            assert!((from_tree.translation.vector - fk.translation.vector).norm() < 1e-12, "{side:?}");
            assert!(from_tree.rotation.angle_to(&fk.rotation) < 1e-12, "{side:?}");
        }
    }
}
