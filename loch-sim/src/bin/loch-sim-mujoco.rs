//! `loch-sim-mujoco`: `loch-sim` with the physics engine (MuJoCo) linked and installed. The
//! plain binary hands `run --engine mujoco` over to it; without libmujoco it cannot start.

fn main() -> std::process::ExitCode {
    loch_sim::physics::install();
    loch_sim::cli::main()
}
