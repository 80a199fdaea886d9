#![doc = include_str!("../README.md")]

pub mod error;
pub mod frames;
pub mod joints;
pub mod kinematics;
pub mod links;
pub mod model;

pub use error::{IkError, ModelError};
pub use frames::{Rpy, Side, iso_from_vec6, iso_from_xyz_rpy, rot_from_rpy, rpy_from_rot, vec6_from_iso};
pub use joints::{
    JOINT_COUNT, JOINT_NAMES, JointVector, LEG_JOINTS, LegAngles, WAIST_PITCH, WAIST_YAW, joint_index,
    joint_name, leg_angles, leg_offset, set_leg_angles,
};
pub use kinematics::{BodyState, FeetPoses, IkClamp, LegTrig};
pub use links::{LinkTree, TreeJoint};
pub use model::{BodyMass, ChainJoint, JointLimits, LegModel, RobotModel, SoleModel};

/// Standard gravity (m/s²).
pub const GRAVITY_M_S2: f64 = 9.80665;

/// The nominal LOCH URDF shipped in `configs/loch.urdf`, for tests, tools and the simulator.
pub const NOMINAL_URDF: &str = include_str!("../../../configs/loch.urdf");

/// The nominal LOCH model, from [`NOMINAL_URDF`].
pub fn nominal() -> Result<RobotModel, ModelError> {
    RobotModel::from_urdf_str(NOMINAL_URDF, "configs/loch.urdf")
}
