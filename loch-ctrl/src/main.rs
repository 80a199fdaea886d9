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
    /// Ask the running planner to walk.
    Walk(loch_ctrl::ops::WalkArgs),
    /// Ask the running planner to stop at the next double support.
    Stop {
        /// Safe stop at once: hold the posture.
        #[arg(long)]
        emergency: bool,
        /// Where the daemons are.
        #[command(flatten)]
        ipc: loch_ctrl::ops::IpcArgs,
    },
    /// Leave the safe stop.
    ClearFault {
        /// Where the daemons are.
        #[command(flatten)]
        ipc: loch_ctrl::ops::IpcArgs,
    },
    /// The running planner's status.
    Status {
        /// As JSON.
        #[arg(long)]
        json: bool,
        /// Where the daemons are.
        #[command(flatten)]
        ipc: loch_ctrl::ops::IpcArgs,
    },
    /// Record the live topics to an MCAP trace.
    Record(loch_ctrl::record::RecordArgs),
    /// Walk the simulated robot, write summary.json and gait.svg.
    Demo(loch_ctrl::demo::DemoArgs),
    /// The simulated robot in the background: `sim up [--floor ..]`, `sim down`, `sim fault`.
    #[command(subcommand)]
    Sim(loch_ctrl::sim::SimCommandArgs),
    /// Walk the simulated robot for a long time with scheduling jitter injected; check for
    /// buffer underruns, memory growth and trace loss.
    Soak(loch_ctrl::soak::SoakArgs),
    /// Search the walking parameters offline for low J and a large ZMP margin (paper III.C).
    Tune(loch_ctrl::tune::TuneArgs),
    /// Check a configuration before it goes on the robot: keys, ranges, the URDF, the walking
    /// parameters against the model, the real-time set-up and the CAN bus load; exit 2 on any
    /// failure.
    CheckConfig(loch_ctrl::check::CheckArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Kin(cmd) => loch_ctrl::kin::run(cmd),
        Command::Plan(args) => loch_ctrl::plan::run(args),
        Command::Tune(args) => loch_ctrl::tune::run(args),
        Command::CheckConfig(args) => loch_ctrl::check::run(args),
        Command::Demo(args) => loch_ctrl::demo::run(args),
        Command::Sim(cmd) => loch_ctrl::sim::run(cmd),
        Command::Soak(args) => loch_ctrl::soak::run(args),
        Command::Walk(args) => loch_ctrl::ops::walk(args),
        Command::Record(args) => loch_ctrl::record::run(args),
        Command::Stop { emergency, ipc } => loch_ctrl::ops::stop(ipc, *emergency),
        Command::ClearFault { ipc } => loch_ctrl::ops::clear_fault(ipc),
        Command::Status { json, ipc } => loch_ctrl::ops::status(ipc, *json),
    };
    match result {
        Ok(text) => {
            println!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => match e.downcast_ref::<loch_ctrl::Verdict>() {
            Some(refused) => {
                if !refused.output.is_empty() {
                    println!("{}", refused.output);
                }
                eprintln!("loch-ctrl: {refused}");
                ExitCode::from(1)
            }
            None => {
                eprintln!("loch-ctrl: {e:#}");
                ExitCode::from(2)
            }
        },
    }
}
