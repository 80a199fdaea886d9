//! `loch-ctrl check-config [FILE]`: every check a configuration must pass before it goes on
//! the robot, each reported on its own line, so that one run shows all that is wrong.
//!
//! The checks, in order: the file can be read; it is TOML with known keys and values of the
//! right types; `[timing]`, `[control]` and `[realtime]` are in range; the URDF it names loads
//! and validates (loch-model); the walking and planner parameters are inside the ranges the
//! model allows, and the standing posture is reachable; the CAN configuration's worst-case bus
//! load at the configured control rate is under its limit (loch-can). A check whose input
//! failed is skipped, not failed twice.

use loch_canopen::{CanConfig, LoadError};
use loch_config::{DEFAULT_TOML, LochConfig};
use loch_gait::GaitLimits;
use loch_model::RobotModel;
use std::fmt;
use std::path::{Path, PathBuf};

/// Options of `loch-ctrl check-config`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The configuration (default: the built-in configs/loch.toml).
    pub file: Option<PathBuf>,
    /// The CAN configuration whose bus load is checked at the configured control rate
    /// (default: loch-can's built-in one, 14 joints on can0 at 1 Mbit/s).
    #[arg(long)]
    pub can_config: Option<PathBuf>,
}

/// How one check came out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Passed; what was found.
    Ok(String),
    /// Failed; the error, naming the file, the key, the value and the range.
    Failed(String),
    /// Not run, because a check it needs failed.
    Skipped(&'static str),
}

/// One check.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Check {
    /// What was checked.
    pub name: &'static str,
    /// How it came out.
    pub outcome: Outcome,
}

/// Every check of one run.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Report {
    /// In the order run.
    pub checks: Vec<Check>,
}

impl Report {
    fn push(&mut self, name: &'static str, outcome: Outcome) {
        self.checks.push(Check { name, outcome });
    }

    fn push_result<E: fmt::Display>(&mut self, name: &'static str, result: Result<String, E>) -> bool {
        let ok = result.is_ok();
        self.push(name, result.map_or_else(|e| Outcome::Failed(e.to_string()), Outcome::Ok));
        ok
    }

    /// The failed checks: their names and errors.
    pub fn failures(&self) -> impl Iterator<Item = (&'static str, &str)> {
        self.checks.iter().filter_map(|c| match &c.outcome {
            Outcome::Failed(error) => Some((c.name, error.as_str())),
            _ => None,
        })
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, c) in self.checks.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            match &c.outcome {
                Outcome::Ok(text) => write!(f, "ok    {}: {text}", c.name)?,
                Outcome::Failed(text) => write!(f, "FAIL  {}: {text}", c.name)?,
                Outcome::Skipped(why) => write!(f, "skip  {}: {why}", c.name)?,
            }
        }
        Ok(())
    }
}

fn realtime_summary(config: &LochConfig) -> String {
    let r = &config.realtime;
    let one = |name: &str, d: &loch_config::DaemonRealtime| {
        let sched = match d.fifo_priority {
            0 => "normal scheduler".to_string(),
            p => format!("SCHED_FIFO {p}"),
        };
        let cpus = if d.cpus.is_empty() {
            "all CPUs".to_string()
        } else {
            format!("CPUs {}", d.cpus.iter().map(i64::to_string).collect::<Vec<_>>().join(","))
        };
        let memory = if d.lock_memory { ", memory locked" } else { "" };
        let slack = match d.timer_slack_ns {
            0 => "the kernel's timer slack".to_string(),
            ns => format!("timer slack {ns} ns"),
        };
        format!("{name} {sched}, {cpus}{memory}, {slack}")
    };
    r.daemons().map(|(name, d)| one(name, d)).join("; ")
}

/// Where the live view runs against the daemons: apart from every daemon's CPUs, or beside
/// whose loops it would delay (an empty list is every CPU).
fn view_cpus_summary(config: &LochConfig) -> String {
    let list = |cpus: &[i64]| cpus.iter().map(i64::to_string).collect::<Vec<_>>().join(",");
    let view = &config.view.cpus;
    let beside: Vec<&str> = config
        .realtime
        .daemons()
        .into_iter()
        .filter(|(_, d)| view.is_empty() || d.cpus.is_empty() || d.cpus.iter().any(|c| view.contains(c)))
        .map(|(name, _)| name)
        .collect();
    let on = if view.is_empty() { "all CPUs".to_string() } else { format!("CPUs {}", list(view)) };
    if beside.is_empty() {
        format!("the live view on {on}, apart from every daemon's")
    } else {
        format!(
            "the live view on {on}, shared with {}: with a client it delays their loops (keep it apart with [view] cpus)",
            beside.join(", ")
        )
    }
}

fn model_summary(model: &RobotModel, urdf: &Path) -> String {
    format!("{}: robot `{}`, 14 walking joints, {} kg", urdf.display(), model.name, model.total_mass_kg)
}

fn walk_summary(config: &LochConfig, model: &RobotModel) -> String {
    let ranges = config.walk.params.ranges(&GaitLimits::from_model(model));
    let max = |name: &str| ranges.iter().find(|r| r.name == name).map_or(f64::NAN, |r| r.max);
    format!(
        "inside the model's ranges (with these values: step_length_m <= {:.3} m, step_height_m <= \
         {:.3} m, pelvis_lateral_m <= {:.4} m, |turn_rad| <= {:.3} rad); standing posture reachable",
        max("step_length_m"),
        max("step_height_m"),
        max("pelvis_lateral_m"),
        max("turn_rad")
    )
}

fn can_check(can_file: Option<&Path>, config: &LochConfig, file: &Path) -> Result<String, String> {
    let can_name = can_file.map_or_else(|| "<built-in CAN config>".to_string(), |p| p.display().to_string());
    let (can, _) = CanConfig::load(can_file).map_err(|e| e.to_string())?;
    let rate_hz = config.timing.control_rate_hz;
    let rate = format!("[timing] control_rate_hz = {rate_hz} Hz of {}", file.display());
    match loch_canopen::check(&can, rate_hz) {
        Ok(report) => {
            let worst = report.buses.iter().max_by(|a, b| a.load.total_cmp(&b.load));
            Ok(format!(
                "{can_name} at {rate}: worst bus {} at {:.1} % worst case, limit {:.1} %",
                worst.map_or("-", |b| b.name.as_str()),
                100.0 * report.worst_load(),
                100.0 * report.max_load
            ))
        }
        Err(e @ LoadError::Overloaded(_)) => Err(format!("{can_name} at {rate}: {e}")),
        Err(e) => Err(format!("{can_name}: {e}")),
    }
}

const FILE_CHECK: &str = "file and keys";

/// Runs every check.
#[must_use]
pub fn check(args: &CheckArgs) -> Report {
    let mut report = Report::default();
    let (file, text) = match &args.file {
        Some(path) => (
            path.clone(),
            std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display())),
        ),
        None => (PathBuf::from("<built-in configs/loch.toml>"), Ok(DEFAULT_TOML.to_string())),
    };
    let parsed = text.and_then(|text| LochConfig::parse(&text, &file).map_err(|e| e.to_string()));
    let config = match parsed {
        Ok(c) => {
            report.push(FILE_CHECK, Outcome::Ok(format!("{}: TOML, every key known", file.display())));
            c
        }
        Err(e) => {
            report.push(FILE_CHECK, Outcome::Failed(e));
            for name in [
                "[timing]",
                "[control]",
                "[realtime]",
                "[view]",
                "[robot] urdf",
                "[walk] [planner]",
                "CAN bus load",
            ] {
                report.push(name, Outcome::Skipped("the configuration did not parse"));
            }
            return report;
        }
    };
    let t = config.timing;
    let timing_ok = report.push_result(
        "[timing]",
        config.validate_timing(&file).map(|()| {
            format!(
                "control {} Hz ({} s period), sensor {} Hz",
                t.control_rate_hz,
                1.0 / t.control_rate_hz,
                t.sensor_rate_hz
            )
        }),
    );
    let stale_s = f64::from(config.control.stale_periods) / t.control_rate_hz;
    report.push_result(
        "[control] [landing]",
        config.validate_control(&file).map(|()| {
            format!(
                "balance {}, landing {}, data stale after {} periods ({stale_s} s)",
                if config.control.balance { "on" } else { "off" },
                if config.landing.enabled { "on" } else { "off" },
                config.control.stale_periods
            )
        }),
    );
    report.push_result("[realtime]", config.realtime.validate(&file).map(|()| realtime_summary(&config)));
    report.push_result(
        "[view]",
        config.view.validate(&t, &file).map(|()| {
            let traces = match config.view.trace_rate_hz {
                0.0 => "traces carry no 3D view".to_string(),
                hz => format!("traces carry the 3D view at {hz} Hz"),
            };
            format!("{traces}; {}", view_cpus_summary(&config))
        }),
    );
    let model = match &args.file {
        Some(path) => {
            let urdf = path.parent().unwrap_or(Path::new(".")).join(&config.robot.urdf);
            RobotModel::from_urdf_file(&urdf).map(|m| (m, urdf))
        }
        None => loch_model::nominal().map(|m| (m, PathBuf::from("<built-in configs/loch.urdf>"))),
    };
    let model = match model {
        Ok((model, urdf)) => {
            report.push("[robot] urdf", Outcome::Ok(model_summary(&model, &urdf)));
            Some(model)
        }
        Err(e) => {
            let message = format!("{}: [robot] urdf = {:?}: {e}", file.display(), config.robot.urdf);
            report.push("[robot] urdf", Outcome::Failed(message));
            None
        }
    };
    match &model {
        Some(model) => {
            let walk = config.validate_with_model(model, &file).map_err(|e| e.to_string()).and_then(|()| {
                loch_gait::evaluate::standing_posture(model, config.planner, config.walk.params)
                    .map(|_| walk_summary(&config, model))
                    .map_err(|e| format!("{}: [walk] standing posture: {e}", file.display()))
            });
            report.push_result("[walk] [planner]", walk);
        }
        None => report.push("[walk] [planner]", Outcome::Skipped("the robot model did not load")),
    }
    if timing_ok {
        report.push_result("CAN bus load", can_check(args.can_config.as_deref(), &config, &file));
    } else {
        report.push("CAN bus load", Outcome::Skipped("the control rate is out of range"));
    }
    report
}

/// `loch-ctrl check-config`: the report, and an error (exit code 2) when any check failed.
/// On failure the report goes to stdout here and the error names the first failure.
pub fn run(args: &CheckArgs) -> anyhow::Result<String> {
    let report = check(args);
    let failed: Vec<(&str, &str)> = report.failures().collect();
    let Some((name, error)) = failed.first() else {
        return Ok(format!("{report}\nall {} checks passed", report.checks.len()));
    };
    println!("{report}");
    let skipped = report.checks.iter().filter(|c| matches!(c.outcome, Outcome::Skipped(_))).count();
    let skipped = if skipped > 0 { format!(" ({skipped} skipped)") } else { String::new() };
    anyhow::bail!(
        "{} of {} checks failed{skipped}; the first: {name}: {error}",
        failed.len(),
        report.checks.len()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_is_said_to_share_the_cpus_of_the_daemons_it_would_delay() {
        let mut config = LochConfig::default();
        let summary = view_cpus_summary(&config);
        assert!(summary.contains("all CPUs, shared with sensor, planner, can, sim"), "{summary}");
        for d in [&mut config.realtime.sensor, &mut config.realtime.planner, &mut config.realtime.can] {
            d.cpus = vec![1];
        }
        config.realtime.sim.cpus = vec![1, 2];
        config.view.cpus = vec![0];
        assert_eq!(view_cpus_summary(&config), "the live view on CPUs 0, apart from every daemon's");
        config.view.cpus = vec![0, 2];
        let summary = view_cpus_summary(&config);
        assert!(summary.starts_with("the live view on CPUs 0,2, shared with sim: "), "{summary}");
        config.realtime.can.cpus.clear();
        let summary = view_cpus_summary(&config);
        assert!(summary.contains("shared with can, sim"), "an empty list is every CPU: {summary}");
    }
}
