//! `loch-can`: the CAN actuation daemon and tool. Subcommands: `run` (the daemon), `check`
//! (bus load of a configuration), `table` (the README bus-load table).
//!
//! Exit codes: 0 ok, 1 error (bad config, bad rate), 2 bus load refused, 64 bad command line.

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use loch_canopen::CanConfig;
use loch_canopen::busload::{self, LoadError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(name = "loch-can", version, about = "LOCH CAN actuation (CiA 402 master)")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Print the bus load of a configuration; exit 2 when a bus is over the limit.
    Check {
        /// CAN config (TOML; top level or a [can] table). Default: the built-in LOCH config
        /// (14 joints on can0, 1 Mbit/s classic CAN).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Control rate (Hz).
        #[arg(long, default_value_t = busload::DEFAULT_RATE_HZ)]
        rate_hz: f64,
    },
    /// Print the README bus-load table of the built-in configurations.
    Table,
    /// Run the actuation daemon: joint commands from `loch/command` through the adaptive buffer
    /// onto the buses, the drives' state on `loch/joint_state`.
    Run(loch_can::run::RunArgs),
}

/// Exit code of a command line that does not parse (sysexits EX_USAGE), kept apart from 2,
/// which means "refused".
const EXIT_USAGE: u8 = 64;

fn main() -> ExitCode {
    loch_runtime::init_logging();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(EXIT_USAGE) } else { ExitCode::SUCCESS };
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("loch-can: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Cmd::Check { config, rate_hz } => check(config, rate_hz),
        Cmd::Run(args) => loch_can::run::run(&args).map(|()| ExitCode::SUCCESS),
        Cmd::Table => {
            print!("{}", busload::readme_table());
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn check(path: Option<PathBuf>, rate_hz: f64) -> anyhow::Result<ExitCode> {
    let (config, _) = CanConfig::load(path.as_deref()).context("loading the CAN config")?;
    match busload::check(&config, rate_hz) {
        Ok(report) => {
            print!("{report}");
            Ok(ExitCode::SUCCESS)
        }
        Err(LoadError::Overloaded(report)) => {
            print!("{report}");
            eprintln!("loch-can: {}", LoadError::Overloaded(report));
            Ok(ExitCode::from(2))
        }
        Err(e) => Err(e).context(match path {
            Some(p) => format!("checking {}", p.display()),
            None => "checking the built-in config".to_owned(),
        }),
    }
}
