//! `loch-ctrl kin`: forward and inverse kinematics from the command line.

use crate::{load_model, parse_numbers};
use anyhow::Context;
use loch_model::{JOINT_COUNT, JointVector, Rpy, Side, iso_from_xyz_rpy, rpy_from_rot, set_leg_angles};
use nalgebra::{Isometry3, Vector3};
use serde::Serialize;
use std::path::PathBuf;

/// The `kin` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum KinCommand {
    /// Forward kinematics: both ankles and the centre of mass relative to {PV}, as JSON.
    Fk {
        /// The 14 joint angles in rad, comma-separated, in the DESIGN.md joint order.
        #[arg(long, allow_hyphen_values = true)]
        q: String,
        /// The robot's URDF (default: the nominal LOCH model).
        #[arg(long)]
        urdf: Option<PathBuf>,
    },
    /// Inverse kinematics: the 14 joint angles (waist at 0) that put the ankles at the poses.
    Ik {
        /// The left ankle relative to {PV}: x,y,z (m),roll,pitch,yaw (rad).
        #[arg(long, allow_hyphen_values = true)]
        left: String,
        /// The right ankle relative to {PV}: x,y,z (m),roll,pitch,yaw (rad).
        #[arg(long, allow_hyphen_values = true)]
        right: String,
        /// The robot's URDF (default: the nominal LOCH model).
        #[arg(long)]
        urdf: Option<PathBuf>,
    },
}

/// A pose as printed: position (m) and RPY (rad).
#[derive(Debug, Serialize)]
pub struct PoseJson {
    /// x, y, z (m).
    pub xyz: [f64; 3],
    /// roll, pitch, yaw (rad).
    pub rpy: [f64; 3],
}

impl From<&Isometry3<f64>> for PoseJson {
    fn from(iso: &Isometry3<f64>) -> Self {
        let t = iso.translation.vector;
        Self { xyz: [t.x, t.y, t.z], rpy: rpy_from_rot(&iso.rotation.to_rotation_matrix()).to_array() }
    }
}

/// Output of `kin fk`.
#[derive(Debug, Serialize)]
pub struct FkJson {
    /// {PV} <- {LF}.
    pub left: PoseJson,
    /// {PV} <- {RF}.
    pub right: PoseJson,
    /// Centre of mass in {PV} (m).
    pub com: [f64; 3],
}

/// Output of `kin ik`.
#[derive(Debug, Serialize)]
pub struct IkJson {
    /// The 14 joint angles (rad).
    pub q: [f64; JOINT_COUNT],
}

/// Runs a `kin` subcommand and returns the JSON text to print.
pub fn run(cmd: &KinCommand) -> anyhow::Result<String> {
    match cmd {
        KinCommand::Fk { q, urdf } => {
            let model = load_model(urdf.as_deref())?;
            let q = JointVector::from(parse_numbers::<JOINT_COUNT>(q, "--q")?);
            let body = model.body_fk(&q);
            let c = body.com_pv_m;
            let out = FkJson {
                left: (&body.feet.pv_from_lf).into(),
                right: (&body.feet.pv_from_rf).into(),
                com: [c.x, c.y, c.z],
            };
            Ok(serde_json::to_string(&out)?)
        }
        KinCommand::Ik { left, right, urdf } => {
            let model = load_model(urdf.as_deref())?;
            let mut q = JointVector::zeros();
            for (side, text, opt) in [(Side::Left, left, "--left"), (Side::Right, right, "--right")] {
                let p = parse_numbers::<6>(text, opt)?;
                let pose = iso_from_xyz_rpy(Vector3::new(p[0], p[1], p[2]), Rpy::new(p[3], p[4], p[5]));
                let leg = model.leg_ik(side, &pose).with_context(|| format!("{opt} {text}"))?;
                set_leg_angles(&mut q, side, &leg);
            }
            let mut out = IkJson { q: [0.0; JOINT_COUNT] };
            out.q.copy_from_slice(q.as_slice());
            Ok(serde_json::to_string(&out)?)
        }
    }
}
