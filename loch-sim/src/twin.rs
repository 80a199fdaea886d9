//! The physics engine in binaries of its own. A binary that links libmujoco cannot start where
//! the library is missing (the dynamic loader refuses it before `main`), so the operator's
//! binaries (`loch-sim`, `loch-ctrl`) never link it: each has a twin with the same command
//! line, built with the `mujoco` feature, named with [`PHYSICS_SUFFIX`], which installs the
//! engine and runs the same `main`. A command that needs physics in its own process hands over
//! to the twin ([`hand_over`]) after checking that it starts ([`physics_twin`]); a twin that
//! is missing or cannot load the library is a clear error, never the loader's exit 127.

use crate::error::SimError;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// What a physics twin's name adds to its plain binary's (`loch-sim-mujoco`).
pub const PHYSICS_SUFFIX: &str = "-mujoco";

/// What the dynamic loader writes when a library is missing.
const LOADER_ERROR: &str = "error while loading shared libraries";

/// The physics twin of the binary `plain`, checked to start: it is there and loads libmujoco.
///
/// # Errors
/// [`SimError::EngineUnavailable`] without the twin (a build without the `mujoco` feature),
/// [`SimError::PhysicsLibrary`] when it cannot load the library or does not run.
pub fn physics_twin(plain: &Path) -> Result<PathBuf, SimError> {
    let mut name = plain.file_name().unwrap_or_default().to_os_string();
    name.push(PHYSICS_SUFFIX);
    let twin = plain.with_file_name(name);
    if !twin.is_file() {
        return Err(SimError::EngineUnavailable { engine: crate::Engine::Mujoco.name() });
    }
    let fail = |detail: String| SimError::PhysicsLibrary { binary: twin.display().to_string(), detail };
    let out = Command::new(&twin)
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .map_err(|e| fail(format!("it does not start: {e}")))?;
    if out.status.success() {
        return Ok(twin);
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let detail = match stderr.lines().find_map(|l| l.split_once(LOADER_ERROR)) {
        Some((_, why)) => why.trim_start_matches(':').trim().to_string(),
        None => format!("`--version` ended with {}: {}", out.status, stderr.trim()),
    };
    Err(fail(detail))
}

/// Replaces this process with the physics twin of its own binary, with the same arguments
/// (the process id stays, for whoever started it). Returns only when that cannot be done.
#[must_use]
pub fn hand_over() -> SimError {
    use std::os::unix::process::CommandExt as _;
    let twin = match std::env::current_exe() {
        Ok(exe) => physics_twin(&exe),
        Err(e) => Err(SimError::Setup(format!("finding this binary's own path: {e}"))),
    };
    match twin {
        Ok(twin) => {
            let e = Command::new(&twin).args(std::env::args_os().skip(1)).exec();
            SimError::PhysicsLibrary {
                binary: twin.display().to_string(),
                detail: format!("it does not start: {e}"),
            }
        }
        Err(e) => e,
    }
}
