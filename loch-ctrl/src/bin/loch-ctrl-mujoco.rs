//! `loch-ctrl-mujoco`: `loch-ctrl` with the physics engine (MuJoCo) linked and installed. The
//! plain binary hands `demo --lockstep --engine mujoco` over to it; without libmujoco it cannot
//! start.

fn main() -> std::process::ExitCode {
    loch_sim::physics::install();
    loch_ctrl::cli::main()
}
