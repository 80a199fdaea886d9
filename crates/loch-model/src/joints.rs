//! The 14 walking joints: names, order and the joint vector.

use crate::Side;
use nalgebra::SVector;

/// Number of walking joints: 6 per leg and 2 in the waist.
pub const JOINT_COUNT: usize = 14;

/// Joints per leg.
pub const LEG_JOINTS: usize = 6;

/// The joint vector `q` (rad), in the order of [`JOINT_NAMES`].
pub type JointVector = SVector<f64, JOINT_COUNT>;

/// The six joint angles of one leg (rad): hip yaw, hip roll, hip pitch, knee, ankle pitch,
/// ankle roll.
pub type LegAngles = SVector<f64, LEG_JOINTS>;

/// Joint names by index (DESIGN.md joint order); node ID on the CAN bus is index + 1.
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
    "waist_yaw",
    "waist_pitch",
];

/// Index of the waist yaw joint.
pub const WAIST_YAW: usize = 12;
/// Index of the waist pitch joint.
pub const WAIST_PITCH: usize = 13;

/// Index of the first joint of a leg in the joint vector.
#[must_use]
pub fn leg_offset(side: Side) -> usize {
    side.index() * LEG_JOINTS
}

/// The six angles of one leg out of the joint vector.
#[must_use]
pub fn leg_angles(q: &JointVector, side: Side) -> LegAngles {
    q.fixed_rows::<LEG_JOINTS>(leg_offset(side)).into_owned()
}

/// Writes the six angles of one leg into the joint vector.
pub fn set_leg_angles(q: &mut JointVector, side: Side, leg: &LegAngles) {
    q.fixed_rows_mut::<LEG_JOINTS>(leg_offset(side)).copy_from(leg);
}

/// The name of a joint index; `"?"` for an index out of range.
#[must_use]
pub fn joint_name(index: usize) -> &'static str {
    JOINT_NAMES.get(index).copied().unwrap_or("?")
}

/// The index of a joint name.
#[must_use]
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|n| *n == name)
}
