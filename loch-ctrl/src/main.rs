//! `loch-ctrl`: the operator's command-line tool ([`loch_ctrl::cli`]). It does not link the
//! physics engine, so it runs on the robot without libmujoco.

fn main() -> std::process::ExitCode {
    loch_ctrl::cli::main()
}
