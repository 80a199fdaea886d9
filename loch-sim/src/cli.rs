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
    /// Replay a trace: recompute every joint command from the inputs its tick read and
    /// compare it with the recorded one, bit for bit. Exit 0: every command recomputed and
    /// identical; 1: a command differs, or the trace lacks an input (named, with the commands
    /// it could not check); 2: the trace cannot be read.
    Replay {
        /// The MCAP trace.
        file: PathBuf,
        /// Print the report as JSON: `commands_compared`, `max_deviation_rad`,
        /// `first_divergence_t_s`, `commands_unchecked`, `missing`.
        #[arg(long)]
        json: bool,
        /// The allowed parameter sets the recorded planner ran with (its `--parameter-sets`).
        #[arg(long)]
        parameter_sets: Option<PathBuf>,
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
            loch_runtime::init_logging();
            match crate::serve::run(&args) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    tracing::error!("{e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Cmd::Replay { file, json, parameter_sets } => replay(&file, json, parameter_sets.as_deref()),
    }
}

fn replay(file: &std::path::Path, json: bool, parameter_sets: Option<&std::path::Path>) -> ExitCode {
    let sets = match parameter_sets.map(loch_config::load_param_sets).transpose() {
        Ok(sets) => sets,
        Err(e) => {
            eprintln!("loch-sim: {e}");
            return ExitCode::from(2);
        }
    };
    let r = match crate::trace::replay(file, None, sets) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("loch-sim: {e}");
            return ExitCode::from(2);
        }
    };
    if json {
        match serde_json::to_string(&r) {
            Ok(text) => println!("{text}"),
            Err(e) => {
                eprintln!("loch-sim: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        let unchecked = if r.commands_unchecked > 0 {
            format!(" ({} not checked)", r.commands_unchecked)
        } else {
            String::new()
        };
        println!(
            "{} commands compared{unchecked}, largest deviation {} rad, {}",
            r.commands_compared,
            r.max_deviation_rad,
            r.first_divergence_t_s
                .map_or("no divergence".to_string(), |t| format!("first divergence at {t} s"))
        );
    }
    if let Some(m) = &r.missing {
        eprintln!(
            "loch-sim: {}: {m}: {} command(s) from there on not checked",
            file.display(),
            r.commands_unchecked
        );
    }
    if r.identical() { ExitCode::SUCCESS } else { ExitCode::FAILURE }
}
