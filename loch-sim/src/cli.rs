//! The simulator's command line. `loch-sim run` is the simulated robot as a process
//! (emulated drives on the simulator's CAN buses, synthesised sensors); `loch-sim replay FILE
//! [--json]` runs the planning-and-control core in lockstep on a trace's sensor frames and
//! compares its commands with the recorded ones. `run --engine mujoco` hands over to the
//! physics twin `loch-sim-mujoco` ([`crate::twin`]).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(name = "loch-sim", version, about = "LOCH kinematic simulator")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run the simulated robot: its drives answer `loch-can run --bus sim`, its sensors feed
    /// `loch-sensor --source sim`.
    Run(crate::serve::RunArgs),
    /// Replay a trace: recompute every joint command from the recorded sensor frames.
    Replay {
        /// The MCAP trace.
        file: PathBuf,
        /// Print `{"commands_compared", "max_deviation_rad", "first_divergence_t_s"}`.
        #[arg(long)]
        json: bool,
    },
}

/// The command line of `loch-sim` and of its physics twin `loch-sim-mujoco` (which installs the
/// engine first): parses the arguments and runs the command.
#[must_use]
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Cmd::Run(args) => {
            if !args.engine.available() {
                eprintln!("loch-sim: {}", crate::twin::hand_over());
                return ExitCode::from(2);
            }
            loch_msg::init_logging();
            match crate::serve::run(&args) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    tracing::error!("{e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Cmd::Replay { file, json } => match crate::trace::replay(&file, None) {
            Ok(r) => {
                if json {
                    match serde_json::to_string(&r) {
                        Ok(text) => println!("{text}"),
                        Err(e) => {
                            eprintln!("loch-sim: {e}");
                            return ExitCode::FAILURE;
                        }
                    }
                } else {
                    println!(
                        "{} commands compared, largest deviation {} rad, {}",
                        r.commands_compared,
                        r.max_deviation_rad,
                        r.first_divergence_t_s
                            .map_or("identical".to_string(), |t| format!("first divergence at {t} s"))
                    );
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("loch-sim: {e}");
                ExitCode::from(2)
            }
        },
    }
}
