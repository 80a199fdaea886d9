//! `loch-sim`: the simulator's command line ([`loch_sim::cli`]). It does not link the physics
//! engine: `run --engine mujoco` hands over to `loch-sim-mujoco`.

fn main() -> std::process::ExitCode {
    loch_sim::cli::main()
}
