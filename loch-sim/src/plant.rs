//! The simulated robot behind one small trait, whatever engine moves it: the kinematic engine
//! ([`SimRobot`]: posed by forward kinematics from its base foot; fast and deterministic) and,
//! with the `mujoco` feature, rigid-body physics ([`crate::physics::MujocoRobot`]). Both are
//! stepped with the drives' targets and the period, and read as the robot's sensors plus the
//! ground truth; one conformance suite (`tests/engines.rs`) runs against both.

use crate::error::SimError;
use crate::floor::Floor;
use crate::robot::{Fall, SimConfig, SimRobot, Truth};
use loch_control::{JointFeedback, SensorSample};
use loch_model::{JointVector, RobotModel, Side};
use serde::Serialize;

/// A simulation engine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Engine {
    /// The robot posed by forward kinematics from its base foot, sensors synthesised from the
    /// cart-table model: fast, deterministic, cannot tip (the engine of replay).
    #[default]
    Kinematic,
    /// Rigid-body physics (MuJoCo) on the same URDF; needs the `mujoco` feature.
    Mujoco,
}

impl Engine {
    /// "kinematic" or "mujoco".
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Engine::Kinematic => "kinematic",
            Engine::Mujoco => "mujoco",
        }
    }

    /// Whether this process has the engine: the kinematic one always; physics once the binary
    /// that links it has installed it ([`install_physics`]).
    #[must_use]
    pub fn available(self) -> bool {
        match self {
            Engine::Kinematic => true,
            Engine::Mujoco => PHYSICS.get().is_some(),
        }
    }
}

/// Makes the physics engine's robot.
pub type PhysicsMaker = fn(&PlantSpec<'_>) -> Result<Box<dyn Plant>, SimError>;

/// The physics engine of this process, installed once at start-up by a binary that links it.
static PHYSICS: std::sync::OnceLock<PhysicsMaker> = std::sync::OnceLock::new();

/// Installs the physics engine for [`make_plant`]: only the binaries that link libmujoco (the
/// `-mujoco` twins, the tests) call it, so that every other binary runs without the library.
pub fn install_physics(make: PhysicsMaker) {
    let _ = PHYSICS.set(make);
}

/// What the controller believes this period, which the kinematic engine needs to pose its
/// robot and to judge a swing foot's touch (physics finds all of it out by itself).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerView {
    /// The controller's support (base) foot.
    pub support: Side,
    /// Double support: both feet carry the weight.
    pub both_loaded: bool,
    /// The swing foot may touch the floor now (lifting off or landing).
    pub contact_allowed: bool,
}

/// A simulated robot.
pub trait Plant {
    /// Which engine.
    fn engine(&self) -> Engine;
    /// Moves the drives towards `command` (rad) over `dt_s`.
    fn step(&mut self, command: &JointVector, view: &ControllerView, dt_s: f64);
    /// The sensors, the drives' positions and the ground truth at `t_s`, `dt_s` after the last.
    fn sense(&mut self, t_s: f64, dt_s: f64, view: &ControllerView) -> (SensorSample, JointFeedback, Truth);
    /// The fall that ended the run, if any.
    fn fall(&self) -> Option<Fall>;
    /// The deepest any sole went into the floor (m).
    fn max_penetration_m(&self) -> f64;
    /// The drives' positions (rad).
    fn q(&self) -> &JointVector;
    /// Makes a drive report a fault code from now on (0 clears it).
    fn set_drive_fault(&mut self, joint: usize, code: u16);
}

impl Plant for SimRobot {
    fn engine(&self) -> Engine {
        Engine::Kinematic
    }

    fn step(&mut self, command: &JointVector, view: &ControllerView, dt_s: f64) {
        SimRobot::step(self, command, view.support, dt_s);
    }

    fn sense(&mut self, t_s: f64, dt_s: f64, view: &ControllerView) -> (SensorSample, JointFeedback, Truth) {
        SimRobot::sense(self, t_s, dt_s, view.both_loaded, view.contact_allowed)
    }

    fn fall(&self) -> Option<Fall> {
        SimRobot::fall(self)
    }

    fn max_penetration_m(&self) -> f64 {
        SimRobot::max_penetration_m(self)
    }

    fn q(&self) -> &JointVector {
        SimRobot::q(self)
    }

    fn set_drive_fault(&mut self, joint: usize, code: u16) {
        SimRobot::set_drive_fault(self, joint, code);
    }
}

/// Everything an engine needs to make the robot, standing at `q`.
#[derive(Debug, Clone)]
pub struct PlantSpec<'a> {
    /// The URDF text of `model` (the physics engine builds its robot from it).
    pub urdf: &'a str,
    /// The validated robot model.
    pub model: &'a RobotModel,
    /// The floor.
    pub floor: &'a Floor,
    /// The robot's imperfections and fall criteria.
    pub config: SimConfig,
    /// The standing posture (rad).
    pub q: JointVector,
    /// Lateral distance of the feet (m).
    pub step_width_m: f64,
}

/// The robot of `spec` in `engine`.
pub fn make_plant(engine: Engine, spec: &PlantSpec<'_>) -> Result<Box<dyn Plant>, SimError> {
    match engine {
        Engine::Kinematic => Ok(Box::new(SimRobot::new(
            spec.model.clone(),
            spec.floor.clone(),
            spec.config,
            spec.q,
            spec.step_width_m,
        )?)),
        Engine::Mujoco => match PHYSICS.get() {
            Some(make) => make(spec),
            None => Err(SimError::EngineUnavailable { engine: engine.name() }),
        },
    }
}
