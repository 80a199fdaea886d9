#![doc = include_str!("../README.md")]

pub mod cli;
pub mod error;
pub mod floor;
pub mod lockstep;
pub mod mjcf;
#[cfg(feature = "mujoco")]
pub mod physics;
pub mod plant;
pub mod process;
pub mod records;
pub mod robot;
pub mod serve;
pub mod trace;
pub mod twin;
pub mod viz;

pub use error::SimError;
pub use floor::Floor;
pub use lockstep::{RunOptions, Summary, TickLog, run};
pub use mjcf::MujocoConfig;
pub use plant::{ControllerView, Engine, Plant, PlantSpec, install_physics, make_plant};
pub use process::{SimCore, SimOutput};
pub use robot::{
    BASE_MIN_POINTS, BASE_SWITCH_FRACTION, ContactModel, FACE_HIT_DEPTH_M, Fall, SUPPORT_GAP_M, SimConfig,
    SimRobot, Truth,
};
