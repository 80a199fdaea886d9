//! Errors of the robot model: set-up errors that name the file, and `Copy` kinematics errors
//! for the control tick.

use crate::{Side, joint_name};
use std::path::PathBuf;

/// A URDF or model set-up error. Every variant names the file it came from.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not well-formed URDF.
    #[error("{file}: not a valid URDF: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// A walking joint is missing.
    #[error("{file}: joint `{joint}` is missing (the 14 walking joints are required)")]
    MissingJoint {
        /// The file.
        file: PathBuf,
        /// The missing joint.
        joint: &'static str,
    },
    /// A movable joint that is not one of the 14 walking joints.
    #[error("{file}: joint `{joint}` is not one of the 14 walking joints; only fixed joints may be added")]
    ExtraJoint {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: String,
    },
    /// Two joints or two links share a name.
    #[error("{file}: {what} `{name}` is defined twice")]
    Duplicate {
        /// The file.
        file: PathBuf,
        /// "joint" or "link".
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A walking joint is not revolute.
    #[error("{file}: joint `{joint}` is {found}, expected revolute")]
    WrongJointType {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// The type found.
        found: String,
    },
    /// A joint axis is not the one the leg kinematics require.
    #[error("{file}: joint `{joint}` has axis {found:?}, expected {expected:?}")]
    WrongAxis {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// The axis required.
        expected: [f64; 3],
        /// The axis found.
        found: [f64; 3],
    },
    /// Lower limit above the upper limit (or a non-finite limit).
    #[error("{file}: joint `{joint}` has limits lower {lower} > upper {upper} (or not finite)")]
    InvertedLimits {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// Lower limit (rad).
        lower: f64,
        /// Upper limit (rad).
        upper: f64,
    },
    /// A velocity or effort limit that is not a positive finite number.
    #[error("{file}: joint `{joint}` has {field} limit {value}, expected a positive finite number")]
    BadLimit {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// "velocity" or "effort".
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// A zero, negative or non-finite mass.
    #[error("{file}: link `{link}` has mass {mass_kg} kg, expected {expected}")]
    BadMass {
        /// The file.
        file: PathBuf,
        /// The link.
        link: String,
        /// The mass found (kg).
        mass_kg: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// The hip (or ankle) axes do not meet in one point, so the analytic IK cannot apply.
    #[error(
        "{file}: joint `{joint}` is offset {offset_m:?} m from the previous {group} joint: the {group} axes do not intersect, the analytic leg IK cannot apply"
    )]
    AxesDoNotIntersect {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// "hip" or "ankle".
        group: &'static str,
        /// The offset found (m).
        offset_m: [f64; 3],
    },
    /// A joint origin the analytic leg kinematics cannot use.
    #[error("{file}: joint `{joint}`: {what}")]
    UnsupportedGeometry {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// What is wrong.
        what: String,
    },
    /// The tree does not chain the way the robot does.
    #[error("{file}: joint `{joint}` has parent link `{found}`, expected `{expected}`")]
    WrongParent {
        /// The file.
        file: PathBuf,
        /// The joint.
        joint: &'static str,
        /// The parent link required.
        expected: String,
        /// The parent link found.
        found: String,
    },
    /// A link the model needs (root, sole, pressure sensor) is missing or misplaced.
    #[error("{file}: link `{link}`: {what}")]
    BadLink {
        /// The file.
        file: PathBuf,
        /// The link.
        link: String,
        /// What is wrong.
        what: String,
    },
}

/// Why the inverse kinematics of one leg has no exact solution. `Copy`, so the control tick
/// can hand it on without allocating.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The target contains NaN or infinity.
    #[error("{side} leg: target is not finite")]
    NonFinite {
        /// The leg.
        side: Side,
    },
    /// The ankle is farther from the hip than the stretched leg.
    #[error("{side} leg: ankle {distance_m} m from the hip, the leg reaches {max_m} m")]
    OutOfReach {
        /// The leg.
        side: Side,
        /// Hip-ankle distance asked for (m).
        distance_m: f64,
        /// Longest reach (m).
        max_m: f64,
    },
    /// The ankle is closer to the hip than the fully bent knee allows.
    #[error("{side} leg: ankle {distance_m} m from the hip, the knee folds to {min_m} m at most")]
    TooClose {
        /// The leg.
        side: Side,
        /// Hip-ankle distance asked for (m).
        distance_m: f64,
        /// Shortest distance (m).
        min_m: f64,
    },
    /// The hip is not above the sole plane of the foot (the foot would be upside down).
    #[error("{side} leg: the hip is not above the foot's sole plane")]
    FootInverted {
        /// The leg.
        side: Side,
    },
    /// The solution leaves a joint's position limits.
    #[error("joint `{}`: {value_rad} rad outside [{min_rad}, {max_rad}]", joint_name(*.joint))]
    JointLimit {
        /// The joint index.
        joint: usize,
        /// The angle the target needs (rad).
        value_rad: f64,
        /// Lower limit (rad).
        min_rad: f64,
        /// Upper limit (rad).
        max_rad: f64,
    },
}
