#![doc = include_str!("../README.md")]

use loch_control::{ControlConfig, LandingConfig};
use loch_gait::{GaitLimits, ParamSets, PlannerConfig, WalkParams};
use loch_model::RobotModel;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The shipped `configs/loch.toml`.
pub const DEFAULT_TOML: &str = include_str!("../../../configs/loch.toml");
/// The shipped `configs/gait_sets.toml`: the allowed parameter sets of `loch-ctrl tune` for
/// the nominal robot.
pub const GAIT_SETS_TOML: &str = include_str!("../../../configs/gait_sets.toml");

/// A configuration error; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not TOML, an unknown key, or a value of the wrong type (the message names the key).
    #[error("{file}: {message}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// What the parser said, with the key and the line.
        message: String,
    },
    /// A value out of its range.
    #[error("{file}: [{section}] {key} = {value} is outside [{min}, {max}] {unit}")]
    OutOfRange {
        /// The file.
        file: PathBuf,
        /// The section.
        section: &'static str,
        /// The key.
        key: &'static str,
        /// The value.
        value: f64,
        /// Lowest allowed.
        min: f64,
        /// Highest allowed.
        max: f64,
        /// The unit.
        unit: &'static str,
    },
    /// `[timing]`: a sensor rate that is not a whole multiple of the control rate.
    #[error(
        "{file}: [timing] sensor_rate_hz = {sensor_rate_hz} is not a whole multiple of control_rate_hz = {control_rate_hz} (the planner ticks on every n-th sensor frame)"
    )]
    RatesNotMultiple {
        /// The file.
        file: PathBuf,
        /// The sensor rate (Hz).
        sensor_rate_hz: f64,
        /// The control rate (Hz).
        control_rate_hz: f64,
    },
    /// The robot model did not load.
    #[error(transparent)]
    Model(#[from] loch_model::ModelError),
}

/// `[robot]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// The URDF, relative to the configuration file.
    pub urdf: PathBuf,
}

impl Default for RobotSection {
    fn default() -> Self {
        Self { urdf: PathBuf::from("loch.urdf") }
    }
}

/// `[timing]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingSection {
    /// Control tick rate (Hz).
    pub control_rate_hz: f64,
    /// Sensor publishing rate (Hz).
    pub sensor_rate_hz: f64,
    /// loch-planner polls for the sensor frame of its next tick from this long before the
    /// time it is expected, instead of sleeping through the scheduler's wake-up latency and the
    /// frame's announcement (s).
    pub tick_poll_before_s: f64,
    /// ... and until this long after that time (s). Both 0: it sleeps until the frame is
    /// announced.
    pub tick_poll_after_s: f64,
    /// loch-sensor polls for the next sample of a source that announces its samples (the
    /// simulator's) from this long before it is expected, a sensor period after the last (s).
    pub sensor_poll_before_s: f64,
    /// ... and until this long after (s). Both 0: it sleeps until the sample is announced.
    pub sensor_poll_after_s: f64,
}

impl Default for TimingSection {
    fn default() -> Self {
        Self {
            control_rate_hz: 200.0,
            sensor_rate_hz: 1000.0,
            tick_poll_before_s: 0.0002,
            tick_poll_after_s: 0.0002,
            sensor_poll_before_s: 0.00005,
            sensor_poll_after_s: 0.00005,
        }
    }
}

/// The longest each side of the planner's poll may be configured (s).
pub const MAX_TICK_POLL_S: f64 = 0.0005;

impl TimingSection {
    /// The planner's poll before and after the time its tick's frame is expected (ns): the
    /// configured times, each cut to half a sensor period, so that at any sensor rate the
    /// planner polls for one frame at a time.
    #[must_use]
    pub fn tick_poll_ns(&self) -> (u64, u64) {
        self.poll_ns(self.tick_poll_before_s, self.tick_poll_after_s)
    }

    /// loch-sensor's poll before and after the time its source's next sample is expected (ns),
    /// each cut to half a sensor period as [`tick_poll_ns`](Self::tick_poll_ns).
    #[must_use]
    pub fn sensor_poll_ns(&self) -> (u64, u64) {
        self.poll_ns(self.sensor_poll_before_s, self.sensor_poll_after_s)
    }

    /// A poll's two sides (s) in ns, each cut to half a sensor period.
    fn poll_ns(&self, before_s: f64, after_s: f64) -> (u64, u64) {
        let half_period_s = 0.5 / self.sensor_rate_hz;
        let ns = |s: f64| (s.min(half_period_s) * 1e9).round() as u64;
        (ns(before_s), ns(after_s))
    }

    /// The control period (s).
    #[must_use]
    pub fn control_period_s(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// The sensor frames per control period: the planner ticks on every n-th frame (a whole
    /// number in a validated configuration).
    #[must_use]
    pub fn frames_per_tick(&self) -> u32 {
        (self.sensor_rate_hz / self.control_rate_hz).round().clamp(1.0, 100.0) as u32
    }
}

/// `[realtime.sensor]`, `[realtime.planner]`, `[realtime.can]`, `[realtime.sim]`: the real-time
/// set-up of one daemon, applied by [`loch_runtime::realtime::apply`] first thing in its
/// `main`. The default asks for nothing that needs a privilege (the normal scheduler, all
/// CPUs, pageable memory), so the simulator and CI runs do not depend on privileges, and for a
/// timer slack of [`DEFAULT_TIMER_SLACK_NS`], which needs none.
///
/// The numbers are TOML integers of any size here so that a value out of range is refused by
/// [`LochConfig::from_toml`] with the key, the value and the range, not by the parser.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonRealtime {
    /// `SCHED_FIFO` priority, 1..=99; 0 leaves the daemon on the normal scheduler.
    pub fifo_priority: i64,
    /// The CPUs the daemon may run on (indices 0..=1023); empty: all CPUs.
    pub cpus: Vec<i64>,
    /// Lock all the daemon's memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    pub lock_memory: bool,
    /// The timer slack (ns), 1..=1 ms; 0 leaves the kernel's 50 µs.
    pub timer_slack_ns: i64,
}

/// The default `timer_slack_ns` of every daemon (ns): its timed waits end when asked, not up
/// to the kernel's 50 µs later.
pub const DEFAULT_TIMER_SLACK_NS: i64 = 1;

impl Default for DaemonRealtime {
    fn default() -> Self {
        Self {
            fifo_priority: 0,
            cpus: Vec::new(),
            lock_memory: false,
            timer_slack_ns: DEFAULT_TIMER_SLACK_NS,
        }
    }
}

impl DaemonRealtime {
    /// The settings for [`loch_runtime::realtime::apply`]. Values out of range (which a validated
    /// configuration does not hold) become requests that `apply` refuses with a warning.
    #[must_use]
    pub fn settings(&self) -> loch_runtime::realtime::RealtimeSettings {
        loch_runtime::realtime::RealtimeSettings {
            fifo_priority: u8::try_from(self.fifo_priority).unwrap_or(u8::MAX),
            cpus: cpu_indices(&self.cpus),
            lock_memory: self.lock_memory,
            timer_slack_ns: u64::try_from(self.timer_slack_ns).unwrap_or(u64::MAX),
        }
    }

    fn validate(&self, section: &'static str, file: &Path) -> Result<(), ConfigError> {
        let max_priority = f64::from(loch_runtime::realtime::MAX_FIFO_PRIORITY);
        if !(0..=i64::from(loch_runtime::realtime::MAX_FIFO_PRIORITY)).contains(&self.fifo_priority) {
            return Err(ConfigError::OutOfRange {
                file: file.to_path_buf(),
                section,
                key: "fifo_priority",
                value: self.fifo_priority as f64,
                min: 0.0,
                max: max_priority,
                unit: "(0: the normal scheduler)",
            });
        }
        validate_cpus(&self.cpus, section, file)?;
        let max_slack = i64::try_from(loch_runtime::realtime::MAX_TIMER_SLACK_NS).unwrap_or(i64::MAX);
        if !(0..=max_slack).contains(&self.timer_slack_ns) {
            return Err(ConfigError::OutOfRange {
                file: file.to_path_buf(),
                section,
                key: "timer_slack_ns",
                value: self.timer_slack_ns as f64,
                min: 0.0,
                max: max_slack as f64,
                unit: "ns (0: the kernel's)",
            });
        }
        Ok(())
    }
}

/// Each of `cpus` is a CPU index the kernel interface takes.
fn validate_cpus(cpus: &[i64], section: &'static str, file: &Path) -> Result<(), ConfigError> {
    let max_cpu = loch_runtime::realtime::MAX_CPUS as i64 - 1;
    match cpus.iter().find(|&&c| !(0..=max_cpu).contains(&c)) {
        Some(&cpu) => Err(ConfigError::OutOfRange {
            file: file.to_path_buf(),
            section,
            key: "cpus",
            value: cpu as f64,
            min: 0.0,
            max: max_cpu as f64,
            unit: "(a CPU index)",
        }),
        None => Ok(()),
    }
}

/// The CPU indices of a validated list (an index out of range becomes one `apply` refuses).
fn cpu_indices(cpus: &[i64]) -> Vec<usize> {
    cpus.iter().map(|&c| usize::try_from(c).unwrap_or(usize::MAX)).collect()
}

/// `[realtime]`: the real-time set-up of each daemon.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// `[realtime.sensor]`: loch-sensor.
    pub sensor: DaemonRealtime,
    /// `[realtime.planner]`: loch-planner.
    pub planner: DaemonRealtime,
    /// `[realtime.can]`: loch-can.
    pub can: DaemonRealtime,
    /// `[realtime.sim]`: loch-sim, the simulated robot.
    pub sim: DaemonRealtime,
}

impl RealtimeSection {
    /// Each daemon's set-up with its name: sensor, planner, can, sim.
    #[must_use]
    pub fn daemons(&self) -> [(&'static str, &DaemonRealtime); 4] {
        [("sensor", &self.sensor), ("planner", &self.planner), ("can", &self.can), ("sim", &self.sim)]
    }

    /// Checks every daemon's priority and CPU indices.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        self.sensor.validate("realtime.sensor", file)?;
        self.planner.validate("realtime.planner", file)?;
        self.can.validate("realtime.can", file)?;
        self.sim.validate("realtime.sim", file)
    }
}

/// `[view]`: what the recorders write for Foxglove's 3D panel, and where the live view runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewSection {
    /// How often a trace carries the 3D view (`loch/viz/*`), at most once a control tick
    /// (Hz); 0: traces carry no view.
    pub trace_rate_hz: f64,
    /// The CPUs the live view (`loch-ctrl view`) may run on (indices 0..=1023); empty: all.
    pub cpus: Vec<i64>,
}

impl Default for ViewSection {
    fn default() -> Self {
        Self { trace_rate_hz: DEFAULT_VIEW_TRACE_RATE_HZ, cpus: Vec::new() }
    }
}

/// The default of `[view] trace_rate_hz` (Hz).
pub const DEFAULT_VIEW_TRACE_RATE_HZ: f64 = 25.0;

impl ViewSection {
    /// The live view's CPU affinity, for [`loch_runtime::realtime::apply`].
    #[must_use]
    pub fn cpus(&self) -> Vec<usize> {
        cpu_indices(&self.cpus)
    }

    /// `trace_rate_hz` is 0 or within [1 Hz, the control rate]; `cpus` are CPU indices.
    pub fn validate(&self, timing: &TimingSection, file: &Path) -> Result<(), ConfigError> {
        validate_cpus(&self.cpus, "view", file)?;
        let rate = self.trace_rate_hz;
        if rate == 0.0 || (1.0..=timing.control_rate_hz).contains(&rate) {
            return Ok(());
        }
        Err(ConfigError::OutOfRange {
            file: file.to_path_buf(),
            section: "view",
            key: "trace_rate_hz",
            value: rate,
            min: 1.0,
            max: timing.control_rate_hz,
            unit: "Hz (0: off; at most [timing] control_rate_hz)",
        })
    }
}

/// `[walk]`: the walking parameters, and the smallest ZMP margin of a walk the planner takes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WalkSection {
    /// The walking parameters (every key of [`WalkParams`]).
    #[serde(flatten)]
    pub params: WalkParams,
    /// A walk, or a change of parameters while walking, whose planned cart-table ZMP comes
    /// closer than this to the support polygon's edge is refused (m).
    pub min_zmp_margin_m: f64,
}

impl Default for WalkSection {
    fn default() -> Self {
        Self {
            params: WalkParams::default(),
            min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
        }
    }
}

/// The keys of [`WalkParams`] and `min_zmp_margin_m`, each at most once, unknown keys named.
impl<'de> Deserialize<'de> for WalkSection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let mut table = toml::Table::deserialize(d)?;
        let min_zmp_margin_m = match table.remove("min_zmp_margin_m") {
            None => loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
            Some(toml::Value::Float(v)) => v,
            Some(toml::Value::Integer(v)) => v as f64,
            Some(other) => {
                return Err(D::Error::custom(format!(
                    "[walk] min_zmp_margin_m: expected a number of metres, got {other}"
                )));
            }
        };
        let params =
            toml::Value::Table(table).try_into().map_err(|e| D::Error::custom(format!("[walk] {e}")))?;
        Ok(Self { params, min_zmp_margin_m })
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LochConfig {
    /// `[robot]`.
    pub robot: RobotSection,
    /// `[timing]`.
    pub timing: TimingSection,
    /// `[walk]`: the walking parameters and the stability margin.
    pub walk: WalkSection,
    /// `[planner]`.
    pub planner: PlannerConfig,
    /// `[control]`: the balance controller and the supervisor.
    pub control: ControlConfig,
    /// `[landing]`: how a swing foot comes down and is landed.
    pub landing: LandingConfig,
    /// `[realtime]`: scheduling, CPU affinity and locked memory of each daemon.
    pub realtime: RealtimeSection,
    /// `[view]`: the 3D view in traces.
    pub view: ViewSection,
}

/// The parameter sets found by `loch-ctrl tune`, from a TOML file (`configs/gait_sets.toml`).
pub fn load_param_sets(path: &Path) -> Result<ParamSets, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ConfigError::Read { file: path.to_path_buf(), source })?;
    toml::from_str(&text)
        .map_err(|e| ConfigError::Syntax { file: path.to_path_buf(), message: one_line(&e.to_string()) })
}

/// The shipped parameter sets ([`GAIT_SETS_TOML`]).
pub fn built_in_param_sets() -> Result<ParamSets, ConfigError> {
    toml::from_str(GAIT_SETS_TOML).map_err(|e| ConfigError::Syntax {
        file: PathBuf::from("<built-in configs/gait_sets.toml>"),
        message: one_line(&e.to_string()),
    })
}

/// A loaded configuration with the file it came from and the robot model it names.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The configuration.
    pub config: LochConfig,
    /// The file (`<built-in>` for the defaults).
    pub file: PathBuf,
    /// The robot model.
    pub model: RobotModel,
    /// The URDF text the model was loaded from (the physics engine builds its robot from it,
    /// traces carry it).
    pub urdf: String,
}

impl LochConfig {
    /// Parses and validates TOML text; `file` names it in errors. Does not load the URDF.
    pub fn from_toml(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let config = Self::parse(text, file)?;
        config.validate_timing(file)?;
        config.validate_control(file)?;
        config.realtime.validate(file)?;
        config.view.validate(&config.timing, file)?;
        Ok(config)
    }

    /// Parses TOML text without checking the ranges: not TOML, an unknown key or a value of
    /// the wrong type is an error naming the key. [`from_toml`](Self::from_toml) parses and
    /// checks; this is for tools that report each check on its own (`loch-ctrl check-config`).
    pub fn parse(text: &str, file: &Path) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| {
            let mut message = one_line(&e.to_string());
            if upgrade_old_layout(text).is_some() {
                message.push_str(
                    " (the landing's keys of [control] and [planner] are now in [landing]: `landing` as \
                     `enabled`, the others without the `landing_` prefix; see configs/loch.toml)",
                );
            }
            ConfigError::Syntax { file: file.to_path_buf(), message }
        })
    }

    /// Checks `[control]` and `[landing]`: gains, filters and limits in their ranges.
    pub fn validate_control(&self, file: &Path) -> Result<(), ConfigError> {
        let out_of_range = |section| {
            move |(key, value, min, max)| ConfigError::OutOfRange {
                file: file.to_path_buf(),
                section,
                key,
                value,
                min,
                max,
                unit: "",
            }
        };
        self.control.validate().map_err(out_of_range("control"))?;
        self.landing.validate().map_err(out_of_range("landing"))
    }

    /// Checks `[timing]`: the control and sensor rates.
    pub fn validate_timing(&self, file: &Path) -> Result<(), ConfigError> {
        let t = &self.timing;
        let checks = [
            ("control_rate_hz", t.control_rate_hz, 50.0, 1000.0),
            ("sensor_rate_hz", t.sensor_rate_hz, t.control_rate_hz.max(100.0), 5000.0),
        ];
        for (key, value, min, max) in checks {
            if !(min..=max).contains(&value) {
                return Err(ConfigError::OutOfRange {
                    file: file.to_path_buf(),
                    section: "timing",
                    key,
                    value,
                    min,
                    max,
                    unit: "Hz",
                });
            }
        }
        let ratio = t.sensor_rate_hz / t.control_rate_hz;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio {
            return Err(ConfigError::RatesNotMultiple {
                file: file.to_path_buf(),
                sensor_rate_hz: t.sensor_rate_hz,
                control_rate_hz: t.control_rate_hz,
            });
        }
        // Each side of the planner's and loch-sensor's polls: at most MAX_TICK_POLL_S (cut to half
        // a sensor period, see `tick_poll_ns`).
        for (key, value) in [
            ("tick_poll_before_s", t.tick_poll_before_s),
            ("tick_poll_after_s", t.tick_poll_after_s),
            ("sensor_poll_before_s", t.sensor_poll_before_s),
            ("sensor_poll_after_s", t.sensor_poll_after_s),
        ] {
            if !(0.0..=MAX_TICK_POLL_S).contains(&value) {
                return Err(ConfigError::OutOfRange {
                    file: file.to_path_buf(),
                    section: "timing",
                    key,
                    value,
                    min: 0.0,
                    max: MAX_TICK_POLL_S,
                    unit: "s",
                });
            }
        }
        Ok(())
    }

    /// Checks the walking parameters and the planner settings against the robot model.
    pub fn validate_with_model(&self, model: &RobotModel, file: &Path) -> Result<(), ConfigError> {
        let limits = GaitLimits::from_model(model);
        let gait_err = |section: &'static str, e: loch_gait::GaitError| match e {
            loch_gait::GaitError::ParamOutOfRange { name, value, min, max, unit } => {
                ConfigError::OutOfRange {
                    file: file.to_path_buf(),
                    section,
                    key: name,
                    value,
                    min,
                    max,
                    unit,
                }
            }
            other => {
                ConfigError::Syntax { file: file.to_path_buf(), message: format!("[{section}] {other}") }
            }
        };
        self.walk.params.validate(&limits).map_err(|e| gait_err("walk", e))?;
        let (min, max) = loch_gait::evaluate::MIN_ZMP_MARGIN_RANGE_M;
        if !(min..=max).contains(&self.walk.min_zmp_margin_m) {
            return Err(ConfigError::OutOfRange {
                file: file.to_path_buf(),
                section: "walk",
                key: "min_zmp_margin_m",
                value: self.walk.min_zmp_margin_m,
                min,
                max,
                unit: "m",
            });
        }
        self.planner.validate().map_err(|e| gait_err("planner", e))?;
        Ok(())
    }
}

/// A configuration in the layout of before `[landing]` (traces recorded then carry one), moved
/// to today's: the landing's keys of `[control]` (`landing`, `landing_*`, `contact_*`) and of
/// `[planner]` (`landing_*`) go to `[landing]`, `landing` as `enabled` and the others without
/// their `landing_` prefix; and as the swing foot of that time did not lift before moving,
/// `[planner] swing_lift_fraction` is 0 unless the file says otherwise. `None` when the text
/// is not TOML or has none of the moved keys: it is then read as it is.
#[must_use]
pub fn upgrade_old_layout(text: &str) -> Option<String> {
    let mut table: toml::Table = toml::from_str(text).ok()?;
    let mut landing = match table.remove("landing") {
        Some(toml::Value::Table(t)) => t,
        Some(other) => {
            table.insert("landing".into(), other);
            return None;
        }
        None => toml::Table::new(),
    };
    let mut moved = false;
    for section in ["control", "planner"] {
        let Some(toml::Value::Table(t)) = table.get_mut(section) else { continue };
        let keys: Vec<String> = t
            .keys()
            .filter(|k| {
                k.as_str() == "landing"
                    || k.starts_with("landing_")
                    || (section == "control" && k.starts_with("contact_"))
            })
            .cloned()
            .collect();
        for key in keys {
            if let Some(value) = t.remove(&key) {
                let new = match key.as_str() {
                    "landing" => "enabled",
                    k => k.strip_prefix("landing_").unwrap_or(k),
                };
                landing.insert(new.to_string(), value);
                moved = true;
            }
        }
    }
    if !moved {
        return None;
    }
    table.insert("landing".into(), toml::Value::Table(landing));
    if let toml::Value::Table(planner) =
        table.entry("planner").or_insert_with(|| toml::Value::Table(toml::Table::new()))
    {
        planner.entry("swing_lift_fraction").or_insert(toml::Value::Float(0.0));
    }
    toml::to_string(&table).ok()
}

fn one_line(message: &str) -> String {
    message.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

/// Loads a configuration file, or the built-in defaults (the shipped file) when `path` is
/// `None`, with its robot model, and validates everything.
pub fn load(path: Option<&Path>) -> Result<Loaded, ConfigError> {
    let (config, file, model, urdf) = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|source| ConfigError::Read { file: path.to_path_buf(), source })?;
            let config = LochConfig::from_toml(&text, path)?;
            let urdf_file = path.parent().unwrap_or(Path::new(".")).join(&config.robot.urdf);
            let urdf = std::fs::read_to_string(&urdf_file)
                .map_err(|source| loch_model::ModelError::Read { file: urdf_file.clone(), source })?;
            let model = RobotModel::from_urdf_str(&urdf, &urdf_file)?;
            (config, path.to_path_buf(), model, urdf)
        }
        None => return load_built_in(DEFAULT_TOML, "configs/loch.toml"),
    };
    config.validate_with_model(&model, &file)?;
    Ok(Loaded { config, file, model, urdf })
}

/// Loads configuration text built into a binary (`name`: the shipped file it comes from, for
/// errors) with the built-in robot model, and validates everything.
pub fn load_built_in(text: &str, name: &str) -> Result<Loaded, ConfigError> {
    let file = PathBuf::from(format!("<built-in {name}>"));
    let config = LochConfig::from_toml(text, &file)?;
    let model = loch_model::nominal()?;
    config.validate_with_model(&model, &file)?;
    Ok(Loaded { config, file, model, urdf: loch_model::NOMINAL_URDF.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_file_is_the_default() {
        let parsed = LochConfig::from_toml(DEFAULT_TOML, Path::new("loch.toml")).expect("parses");
        assert_eq!(parsed, LochConfig::default(), "configs/loch.toml and the Default impls disagree");
        load(None).expect("built-in loads");
    }

    #[test]
    fn a_configuration_of_before_the_landing_section_is_moved_into_it() {
        let old = "[planner]\nstart_s = 1.5\nlanding_approach_m = 0.02\nlanding_descent_m_s = 0.04\n\n\
                   [control]\nbalance = false\nlanding = false\nlanding_fraction = 0.55\n\
                   landing_touch_hold = false\ncontact_sensors = 2\n";
        let err = LochConfig::from_toml(old, Path::new("old.toml")).expect_err("the old layout").to_string();
        assert!(err.contains("unknown field") && err.contains("now in [landing]"), "{err}");
        let new = upgrade_old_layout(old).expect("moved");
        let c = LochConfig::from_toml(&new, Path::new("old.toml")).expect("today's layout");
        let want = LandingConfig {
            enabled: false,
            fraction: 0.55,
            approach_m: 0.02,
            descent_m_s: 0.04,
            touch_hold: false,
            contact_sensors: 2,
            ..LandingConfig::default()
        };
        assert_eq!(c.landing, want);
        assert_eq!((c.planner.start_s, c.control.balance), (1.5, false));
        assert_eq!(c.planner.swing_lift_fraction, 0.0, "the swing of then");
        assert_eq!(upgrade_old_layout(DEFAULT_TOML), None, "today's layout is left as it is");
        assert_eq!(upgrade_old_layout("not = [toml"), None);
    }

    #[test]
    fn unknown_key_is_named() {
        let text = DEFAULT_TOML.replace("ssp_s = 0.9", "ssp_s = 0.9\nssp_time = 1.0");
        let err = LochConfig::from_toml(&text, Path::new("x.toml")).expect_err("unknown key").to_string();
        assert!(err.starts_with("x.toml: ") && err.contains("ssp_time"), "{err}");
    }

    #[test]
    fn the_shipped_walking_parameters_are_the_tables_defaults() {
        let c = LochConfig::from_toml(DEFAULT_TOML, Path::new("configs/loch.toml")).expect("parses");
        for p in loch_gait::WalkParam::ALL {
            assert_eq!(c.walk.params.get(p), p.default_value(), "[walk] {p}");
            assert!(DEFAULT_TOML.contains(&format!("\n{} = ", p.name())), "[walk] {p} is in the file");
        }
    }

    #[test]
    fn out_of_range_names_key_value_range() {
        let text = DEFAULT_TOML.replace("step_length_m = 0.10", "step_length_m = 0.75");
        let c = LochConfig::from_toml(&text, Path::new("x.toml")).expect("parses");
        let model = loch_model::nominal().expect("model");
        let err = c.validate_with_model(&model, Path::new("x.toml")).expect_err("too long").to_string();
        assert!(err.contains("x.toml: [walk] step_length_m = 0.75 is outside [0, 0.3"), "{err}");
        let text = DEFAULT_TOML.replace("sensor_rate_hz = 1000.0", "sensor_rate_hz = 1100.0");
        let err = LochConfig::from_toml(&text, Path::new("t.toml")).expect_err("not a multiple").to_string();
        assert!(
            err.contains("[timing] sensor_rate_hz = 1100 is not a whole multiple of control_rate_hz = 200"),
            "{err}"
        );
        let text = DEFAULT_TOML.replace("control_rate_hz = 200.0", "control_rate_hz = 5000.0");
        let err = LochConfig::from_toml(&text, Path::new("x.toml")).expect_err("rate").to_string();
        assert!(err.contains("[timing] control_rate_hz = 5000 is outside [50, 1000] Hz"), "{err}");
        let text = DEFAULT_TOML.replace("tick_poll_after_s = 0.0002", "tick_poll_after_s = 0.0007");
        let err = LochConfig::from_toml(&text, Path::new("x.toml")).expect_err("window").to_string();
        assert!(err.contains("[timing] tick_poll_after_s = 0.0007 is outside [0, 0.0005] s"), "{err}");
        // The shipped poll at the highest sensor rate: taken, and cut to half its period.
        let text = DEFAULT_TOML.replace("sensor_rate_hz = 1000.0", "sensor_rate_hz = 5000.0");
        let fast = LochConfig::from_toml(&text, Path::new("x.toml")).expect("5 kHz with the default poll");
        assert_eq!(fast.timing.tick_poll_ns(), (100_000, 100_000));
        let c = LochConfig::from_toml(DEFAULT_TOML, Path::new("x.toml")).unwrap();
        assert_eq!(c.timing.tick_poll_ns(), (200_000, 200_000));
        assert_eq!(c.timing.sensor_poll_ns(), (50_000, 50_000));
        let text = DEFAULT_TOML.replace("sensor_poll_before_s = 0.00005", "sensor_poll_before_s = 0.001");
        let err = LochConfig::from_toml(&text, Path::new("x.toml")).expect_err("window").to_string();
        assert!(err.contains("[timing] sensor_poll_before_s = 0.001 is outside [0, 0.0005] s"), "{err}");
        let text = DEFAULT_TOML.replace("ssp_s = 0.9", "ssp_s = \"slow\"");
        let err = LochConfig::from_toml(&text, Path::new("x.toml")).expect_err("type").to_string();
        assert!(err.contains("ssp_s") || err.contains("invalid type"), "{err}");
    }

    #[test]
    fn the_view_rate_is_off_or_at_most_the_control_rate() {
        let rate =
            |text: &str| LochConfig::from_toml(text, Path::new("x.toml")).map(|c| c.view.trace_rate_hz);
        assert_eq!(rate("").ok(), Some(DEFAULT_VIEW_TRACE_RATE_HZ));
        assert_eq!(rate("[view]\ntrace_rate_hz = 0").ok(), Some(0.0), "off");
        assert_eq!(rate("[view]\ntrace_rate_hz = 200").ok(), Some(200.0), "every tick");
        let more = "[timing]\ncontrol_rate_hz = 500\n[view]\ntrace_rate_hz = 500";
        assert_eq!(rate(more).ok(), Some(500.0), "the control rate is the limit");
        let cpus = LochConfig::from_toml("[view]\ncpus = [0]", Path::new("x.toml")).expect("CPU 0");
        assert_eq!(cpus.view.cpus(), vec![0]);
        let err =
            LochConfig::from_toml("[view]\ncpus = [1024]", Path::new("x.toml")).expect_err("CPU").to_string();
        assert!(err.starts_with("x.toml: [view] cpus = 1024 is outside [0, 1023] (a CPU index)"), "{err}");
        for (text, value) in [("0.5", "0.5"), ("201", "201"), ("-50", "-50"), ("nan", "NaN")] {
            let err = rate(&format!("[view]\ntrace_rate_hz = {text}")).expect_err(text).to_string();
            let expected = format!("x.toml: [view] trace_rate_hz = {value} is outside [1, 200] Hz");
            assert!(err.starts_with(&expected), "{err}");
        }
    }

    #[test]
    fn realtime_is_off_by_default_and_checked() {
        let c = LochConfig::default();
        let nothing_but_the_slack = |s: loch_runtime::realtime::RealtimeSettings| {
            s == loch_runtime::realtime::RealtimeSettings { timer_slack_ns: 1, ..Default::default() }
        };
        for (name, d) in c.realtime.daemons() {
            assert!(nothing_but_the_slack(d.settings()), "{name}: {d:?}");
        }
        let shipped = LochConfig::from_toml(DEFAULT_TOML, Path::new("x.toml")).unwrap();
        assert_eq!(shipped.realtime, c.realtime, "the shipped file holds the defaults");
        // Every key left out takes its default: a file of one section is a whole config.
        let text = "[realtime.planner]\nfifo_priority = 50\ncpus = [0, 1]\nlock_memory = true\n";
        let c = LochConfig::from_toml(text, Path::new("x.toml")).expect("in range");
        let s = c.realtime.planner.settings();
        assert_eq!((s.fifo_priority, s.cpus.as_slice(), s.lock_memory), (50, [0, 1].as_slice(), true));
        assert!(
            nothing_but_the_slack(c.realtime.can.settings())
                && nothing_but_the_slack(c.realtime.sim.settings())
        );
        let c = LochConfig::from_toml("[realtime.sim]\ntimer_slack_ns = 0", Path::new("x.toml")).expect("0");
        assert!(c.realtime.sim.settings().is_empty(), "0 asks for nothing");
        let bad = [
            (
                "[realtime.planner]\nfifo_priority = 120",
                "x.toml: [realtime.planner] fifo_priority = 120 is outside [0, 99] (0: the normal scheduler)",
            ),
            (
                "[realtime.can]\nfifo_priority = -1",
                "x.toml: [realtime.can] fifo_priority = -1 is outside [0, 99]",
            ),
            (
                "[realtime.can]\ncpus = [0, 2048]",
                "x.toml: [realtime.can] cpus = 2048 is outside [0, 1023] (a CPU index)",
            ),
            (
                "[realtime.sensor]\ncpus = [1024]",
                "x.toml: [realtime.sensor] cpus = 1024 is outside [0, 1023]",
            ),
            ("[realtime.sensor]\ncpus = [-3]", "x.toml: [realtime.sensor] cpus = -3 is outside [0, 1023]"),
            (
                "[realtime.sim]\ntimer_slack_ns = 2000000",
                "x.toml: [realtime.sim] timer_slack_ns = 2000000 is outside [0, 1000000] ns (0: the kernel's)",
            ),
            (
                "[realtime.planner]\ntimer_slack_ns = -1",
                "x.toml: [realtime.planner] timer_slack_ns = -1 is outside",
            ),
        ];
        for (text, want) in bad {
            let err = LochConfig::from_toml(text, Path::new("x.toml")).expect_err(want).to_string();
            assert!(err.starts_with(want), "{err}");
        }
        for (text, key) in
            [("[realtime.can]\npriority = 5", "priority"), ("[realtime.arm]\ncpus = [1]", "arm")]
        {
            let err = LochConfig::from_toml(text, Path::new("x.toml")).expect_err("unknown").to_string();
            assert!(err.starts_with("x.toml: ") && err.contains(key), "{err}");
        }
    }

    #[test]
    fn file_paths_and_urdf_relative_to_the_file() {
        let dir = std::env::temp_dir().join(format!("loch-config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let cfg = dir.join("loch.toml");
        std::fs::write(&cfg, DEFAULT_TOML).expect("write");
        let err = load(Some(&cfg)).expect_err("no urdf beside it").to_string();
        assert!(err.contains("loch.urdf"), "{err}");
        std::fs::write(dir.join("loch.urdf"), loch_model::NOMINAL_URDF).expect("write");
        load(Some(&cfg)).expect("loads with the URDF beside it");
        std::fs::remove_dir_all(&dir).ok();
        let err = load(Some(Path::new("/nonexistent/loch.toml"))).expect_err("missing").to_string();
        assert!(err.contains("/nonexistent/loch.toml"), "{err}");
    }
}
