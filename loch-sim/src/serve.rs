//! `loch-sim run`: the simulated robot as a process. Its emulated drives answer the master of
//! `loch-can run --bus sim` on `loch/can/<bus>`; its synthesised sensors go out raw on
//! `loch/sim/sensor` for `loch-sensor --source sim`; its ground truth on `loch/sim/state`;
//! faults on demand come in on `loch/sim/control`.

use crate::process::SimCore;
use crate::{Floor, SimConfig};
use anyhow::Context;
use loch_can::IpcCanBus;
use loch_canopen::CanConfig;
use loch_msg::{
    PlannerStatus, SIM_CONTROL_SERVICE, SIM_SENSOR_SERVICE, SIM_STATE_SERVICE, STATUS_SERVICE, SensorFrame,
    SimCommand, SimState, monotonic_ns,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tracing::{error, info, warn};

/// The shipped `configs/sim-robot.toml`: the simulated robot of the multi-process set-up.
pub const DEFAULT_SIM_TOML: &str = include_str!("../../configs/sim-robot.toml");

/// Options of `loch-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The floor: flat, hump, steps, slope, or a height-map CSV file.
    #[arg(long, default_value = "flat")]
    pub floor: String,
    /// LOCH configuration (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// CAN configuration: the buses the drives sit on (default: the built-in one, 14 joints on
    /// can0).
    #[arg(long)]
    pub can_config: Option<PathBuf>,
    /// The simulated robot's `[sim]` settings (default: the built-in configs/sim-robot.toml).
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// The engine that moves the robot: kinematic, or mujoco (rigid-body physics; a build
    /// with the `mujoco` feature).
    #[arg(long, value_enum, default_value_t = crate::plant::Engine::Kinematic)]
    pub engine: crate::plant::Engine,
    /// iceoryx2 prefix (default: LOCH_IPC_PREFIX, else the configured one).
    #[arg(long)]
    pub ipc_prefix: Option<String>,
    /// iceoryx2 root directory (default: LOCH_IPC_ROOT, else the configured one).
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SimFile {
    #[serde(default)]
    sim: SimConfig,
}

/// Reads a `[sim]` file (`None`: the built-in one), every value checked.
///
/// # Errors
/// The file cannot be read, is not TOML, has an unknown key, or a value out of range; the
/// message names the file.
pub fn load_sim_config(path: Option<&Path>) -> anyhow::Result<SimConfig> {
    let (text, name) = match path {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (DEFAULT_SIM_TOML.to_string(), "configs/sim-robot.toml (built in)".to_string()),
    };
    let file: SimFile = toml::from_str(&text).with_context(|| name.clone())?;
    file.sim.validate().with_context(|| name.clone())?;
    Ok(file.sim)
}

/// Runs the simulated robot until SIGTERM or SIGINT.
///
/// # Errors
/// A configuration that does not load, or the IPC failing.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let loaded = loch_config::load(args.config.as_deref())?;
    let (can, setup) = CanConfig::load(args.can_config.as_deref()).context("loading the CAN config")?;
    let sim = load_sim_config(args.sim_config.as_deref())?;
    let params = loaded.config.walk.params;
    let standing = loch_gait::evaluate::standing_posture(&loaded.model, loaded.config.planner, params)?;
    let floor = Floor::by_name(&args.floor, params.step_length_m, params.step_width_m)?;
    let (ipc, node) = loch_runtime::start_daemon(
        "loch-sim",
        &loaded.config.realtime.sim.settings(),
        args.ipc_prefix.as_deref(),
        args.ipc_root.as_deref(),
    )?;
    let mut buses = Vec::new();
    for bus in &can.buses {
        buses.push(
            IpcCanBus::open(&node, &bus.name, bus.fd).with_context(|| format!("joining {}", bus.name))?,
        );
    }
    let robot = crate::plant::PlantSpec {
        urdf: &loaded.urdf,
        model: &loaded.model,
        floor: &floor,
        config: sim,
        q: standing,
        step_width_m: params.step_width_m,
    };
    let mut core =
        SimCore::new(args.engine, &robot, setup, buses, 1.0 / loaded.config.timing.sensor_rate_hz)?;
    // Every frame announced, so loch-sensor reads it as it arrives.
    let mut sensors = node.publisher::<SensorFrame>(SIM_SENSOR_SERVICE)?.announcing(&node)?;
    let mut states = node.publisher::<SimState>(SIM_STATE_SERVICE)?;
    let mut status = node.subscriber::<PlannerStatus>(STATUS_SERVICE)?;
    let mut control = node.subscriber::<SimCommand>(SIM_CONTROL_SERVICE)?;
    info!(
        "simulated robot ({} engine) on the {} floor, {} drive(s) on {} bus(es) (ipc prefix `{}`)",
        args.engine.name(),
        args.floor,
        setup.joints.len(),
        setup.bus_count,
        ipc.effective_prefix()
    );
    let mut notify = loch_runtime::Notifier::from_env();
    notify.ready();
    let period = Duration::from_secs_f64(1.0 / loaded.config.timing.sensor_rate_hz);
    let (mut support, mut phase) = (loch_model::Side::Right, 0u8);
    let mut seq = 0u64;
    let mut fall_logged = false;
    let mut refusals = loch_msg::Refusals::default();
    let mut pacer = loch_runtime::Pacer::new(period, 100);
    let mut health = node.publisher::<loch_msg::LoopHealth>(loch_msg::HEALTH_SERVICE)?;
    let mut lateness = loch_runtime::LoopReport::new(loch_msg::Daemon::Sim);
    while node.wait(Duration::ZERO).is_ok() {
        notify.watchdog();
        if let Some(s) = status.try_latest_or(|seq, e| refusals.log("planner status", seq, e))? {
            if let Ok(side) = loch_msg::Side::try_from(s.base_foot) {
                support = match side {
                    loch_msg::Side::Left => loch_model::Side::Left,
                    loch_msg::Side::Right => loch_model::Side::Right,
                };
            }
            phase = s.phase;
        }
        control.try_recv_all(|c| match core.command(&c) {
            Ok(done) => warn!("fault on demand: {done}"),
            Err(e) => warn!("{e}"),
        })?;
        core.poll(monotonic_ns() as f64 * 1e-9);
        if let Some((lost, option)) = core.master_lost() {
            if lost > 0 {
                warn!(
                    "the master is lost (its SYNC or heartbeat stopped): {lost} of {} drive(s) reacted as 0x6007 = {option} sets ({})",
                    setup.joints.len(),
                    match option {
                        loch_canopen::cia402::ABORT_CONNECTION_QUICK_STOP =>
                            "quick stop, then switch on disabled",
                        loch_canopen::cia402::ABORT_CONNECTION_DISABLE_VOLTAGE => "disable voltage",
                        loch_canopen::cia402::ABORT_CONNECTION_FAULT => "fault",
                        _ => "no action",
                    }
                );
            } else {
                info!("the master is back (SYNC and heartbeat)");
            }
        }
        // The robot is sensed after the drives took this period's frames.
        let now_s = monotonic_ns() as f64 * 1e-9;
        if let Some(out) = core.step(now_s, support, phase) {
            if let Some(mut frame) = out.sensors {
                seq += 1;
                frame.seq = seq;
                // Stamped as it leaves, as the hardware source stamps a packet when it reads
                // it: the simulator's computing (the drives, the plant, the sensors: p50 23 µs,
                // p99 123 µs on the kinematic engine) is the sensor hub's latency, not the
                // control's.
                frame.t_ns = monotonic_ns();
                sensors.publish_copy(&frame)?;
            }
            states.publish_copy(&out.state)?;
            if !fall_logged && out.state.fallen == 1 {
                error!("fall: {}", out.state.fall());
                fall_logged = true;
            }
        }
        if let Some(h) = lateness.due(monotonic_ns()) {
            health.publish_copy(&h)?;
        }
        pacer.wait();
        lateness.record(pacer.late_ns());
    }
    notify.stopping();
    info!("stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_sets_every_field() {
        let c = load_sim_config(None).unwrap();
        assert_eq!(
            c,
            SimConfig {
                force_bandwidth_hz: 3.0,
                contact: crate::ContactModel::Settled,
                ..SimConfig::default()
            }
        );
        // Every field is written out in the file, with its documentation.
        fn leaves(t: &toml::Table) -> usize {
            t.values().map(|v| v.as_table().map_or(1, leaves)).sum()
        }
        let table = toml::from_str::<toml::Table>(DEFAULT_SIM_TOML).unwrap();
        let written = leaves(table["sim"].as_table().unwrap());
        let all = leaves(&toml::Table::try_from(SimConfig::default()).unwrap());
        assert_eq!(written, all);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_file_and_the_key() {
        let dir = std::env::temp_dir().join(format!("loch-sim-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.toml");
        std::fs::write(&file, "[sim]\ndrive_lag = 0.1\n").unwrap();
        let e = format!("{:#}", load_sim_config(Some(&file)).unwrap_err());
        assert!(e.contains("bad.toml") && e.contains("drive_lag"), "{e}");
        std::fs::write(&file, "[sim]\nmax_penetration_m = 0.5\n").unwrap();
        let e = format!("{:#}", load_sim_config(Some(&file)).unwrap_err());
        assert!(e.contains("bad.toml") && e.contains("max_penetration_m = 0.5"), "{e}");
        let e = format!("{:#}", load_sim_config(Some(&dir.join("missing.toml"))).unwrap_err());
        assert!(e.contains("missing.toml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
