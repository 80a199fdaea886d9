//! Errors of the simulator.

/// A simulator set-up error.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A floor file that cannot be used.
    #[error("{file}: line {line}: {what}")]
    Floor {
        /// The file.
        file: String,
        /// The line (1-based; 0 for the whole file).
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// A `[sim]` value out of range.
    #[error("[sim] {name} = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// The field.
        name: &'static str,
        /// The value.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
    },
    /// An engine this build does not have.
    #[error(
        "this build has no {engine} engine: build with `--features mujoco` after scripts/setup (scripts/demo and scripts/test do both)"
    )]
    EngineUnavailable {
        /// The engine's name.
        engine: &'static str,
    },
    /// The physics engine's binary cannot start (its library missing, most often).
    #[error(
        "the physics engine cannot start: {binary}: {detail}; scripts/setup installs libmujoco where the build looks for it"
    )]
    PhysicsLibrary {
        /// The binary that links libmujoco.
        binary: String,
        /// What went wrong, as the loader or the binary said it.
        detail: String,
    },
    /// The simulated robot's process could not be set up (the message says why).
    #[error("{0}")]
    Setup(String),
    /// The controller could not be set up.
    #[error(transparent)]
    Control(#[from] loch_control::ControlError),
    /// The planning core refused the run's walk.
    #[error(transparent)]
    Refused(#[from] loch_core::RequestError),
    /// The walk could not be planned.
    #[error(transparent)]
    Gait(#[from] loch_gait::GaitError),
}

/// [`SimError::OutOfRange`] for the first `(name, value, min, max)` whose value is outside
/// `[min, max]` (or not a number).
pub(crate) fn check_ranges(checks: &[(&'static str, f64, f64, f64)]) -> Result<(), SimError> {
    match checks.iter().find(|(_, value, min, max)| !(*min..=*max).contains(value)) {
        Some(&(name, value, min, max)) => Err(SimError::OutOfRange { name, value, min, max }),
        None => Ok(()),
    }
}
