//! `loch-ctrl`: the operator's command-line tool. All logic lives in the library.

use clap::Parser;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(name = "loch-ctrl", version, about = "LOCH locomotion control: operator commands")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Leg kinematics of the robot model.
    #[command(subcommand)]
    Kin(loch_ctrl::kin::KinCommand),
    /// Preview a walk offline: phases, costs J1..J4, ZMP margins; CSV and SVG.
    Plan(loch_ctrl::plan::PlanArgs),
    /// Walk the simulated robot, write summary.json and gait.svg.
    Demo(loch_ctrl::demo::DemoArgs),
    /// Search the walking parameters offline for low J and a large ZMP margin (paper III.C).
    Tune(loch_ctrl::tune::TuneArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Kin(cmd) => loch_ctrl::kin::run(cmd),
        Command::Plan(args) => loch_ctrl::plan::run(args),
        Command::Tune(args) => loch_ctrl::tune::run(args),
        Command::Demo(args) => loch_ctrl::demo::run(args),
    };
    match result {
        Ok(text) => {
            println!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("loch-ctrl: {e:#}");
            ExitCode::from(2)
        }
    }
}
