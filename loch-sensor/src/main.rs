//! `loch-sensor`: the sensory daemon. Reads the configuration, builds the source, publishes
//! at the sensor rate on its own timer; all logic lives in the library.

use anyhow::{Context, bail};
use clap::{Parser, ValueEnum};
use loch_msg::{
    IpcConfig, JOINT_STATE_SERVICE, JointState, PlannerStatus, SENSOR_SERVICE, STATUS_SERVICE, SensorFrame,
    monotonic_ns,
};
use loch_sensor::{SensorSource, SimSource, SourceInputs};
use loch_sim::{Floor, SimConfig};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tracing::{error, info, warn};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Source {
    /// The kinematic simulator, following the drives' reported positions.
    Sim,
    /// A recorded MCAP trace.
    Replay,
    /// The robot's sensors.
    Hardware,
}

#[derive(Debug, Parser)]
#[command(name = "loch-sensor", version, about = "LOCH sensory daemon")]
struct Args {
    /// Where the samples come from.
    #[arg(long, value_enum, default_value = "sim")]
    source: Source,
    /// The trace to replay (with --source replay).
    file: Option<PathBuf>,
    /// The sensor hub's serial device (with --source hardware).
    #[arg(long, default_value = "/dev/ttyACM0")]
    device: PathBuf,
    /// The simulated floor (with --source sim): flat, hump, steps, slope or a height-map CSV.
    #[arg(long, default_value = "flat")]
    floor: String,
    /// Configuration file (default: the built-in configs/loch.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// iceoryx2 prefix (default: LOCH_IPC_PREFIX, else the configured one).
    #[arg(long)]
    ipc_prefix: Option<String>,
    /// iceoryx2 root directory (default: LOCH_IPC_ROOT, else the configured one).
    #[arg(long)]
    ipc_root: Option<PathBuf>,
}

fn main() -> ExitCode {
    loch_msg::init_logging();
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> anyhow::Result<()> {
    let loaded = loch_config::load(args.config.as_deref())?;
    // First, before any thread starts: the threads started later inherit policy and affinity.
    let rt = loch_msg::realtime::apply(&loaded.config.realtime.sensor.settings());
    rt.applied.iter().for_each(|a| info!("real-time: {a}"));
    rt.warnings.iter().for_each(|w| warn!("real-time: {w}"));
    let mut source: Box<dyn SensorSource> = match args.source {
        Source::Sim => {
            let params = loaded.config.walk;
            let standing =
                loch_gait::evaluate::standing_posture(&loaded.model, loaded.config.planner, params)?;
            let floor = Floor::by_name(&args.floor, params.step_length_m, params.step_width_m)?;
            // This process sees the drives only through joint states that come in bursts when a
            // daemon is scheduled late: a 3 Hz force-sensing bandwidth keeps those out of the ZMP.
            let sim = SimConfig { force_bandwidth_hz: 3.0, ..SimConfig::default() };
            let period = loaded.config.timing.control_period_s();
            Box::new(SimSource::new(loaded.model.clone(), floor, sim, standing, params.step_width_m, period)?)
        }
        Source::Replay => {
            let Some(file) = &args.file else {
                bail!("--source replay needs the trace: loch-sensor --source replay FILE")
            };
            let src = loch_sensor::replay::ReplaySource::open(file)?;
            info!("replaying {} sensor frames from {}", src.len(), file.display());
            Box::new(src)
        }
        Source::Hardware => {
            let device = args.device.clone();
            Box::new(
                loch_sensor::hardware::HardwareSource::open(&device)
                    .with_context(|| format!("opening the sensor hub {}", device.display()))?,
            )
        }
    };
    let ipc = IpcConfig::resolve(args.ipc_prefix.as_deref(), args.ipc_root.as_deref())?;
    let cleaned = loch_msg::cleanup_dead_nodes(&ipc)?;
    if cleaned.cleaned > 0 {
        warn!("removed the resources of {} dead node(s) of a crashed predecessor", cleaned.cleaned);
    }
    let node = loch_msg::open_node(&ipc, "loch-sensor")?;
    let mut frames = node.publisher::<SensorFrame>(SENSOR_SERVICE)?;
    let mut joints = node.subscriber::<JointState>(JOINT_STATE_SERVICE)?;
    let mut status = node.subscriber::<PlannerStatus>(STATUS_SERVICE)?;
    let period = Duration::from_secs_f64(1.0 / loaded.config.timing.sensor_rate_hz);
    info!(
        "source {} at {} Hz (ipc prefix `{}`)",
        source.name(),
        loaded.config.timing.sensor_rate_hz,
        ipc.effective_prefix()
    );
    let mut notify = loch_msg::Notifier::from_env();
    notify.ready();
    let mut inputs = SourceInputs::default();
    let mut next = Instant::now();
    let mut refused = 0u64;
    let mut fall_logged = false;
    while node.wait(Duration::ZERO).is_ok() {
        notify.watchdog();
        if let Some(j) = joints.try_latest()? {
            inputs.joints = Some(j);
        }
        if let Some(s) = status.try_latest()? {
            inputs.status = Some(s);
        }
        let now_s = monotonic_ns() as f64 * 1e-9;
        match source.read(now_s, &inputs) {
            Ok(Some(frame)) => {
                frames.publish_copy(&frame)?;
            }
            Ok(None) => {}
            Err(e) => {
                refused += 1;
                if refused.is_power_of_two() {
                    warn!("sample not published ({refused} so far): {e}");
                }
            }
        }
        if !fall_logged && let Some(f) = source.fall() {
            error!("fall: {f}");
            fall_logged = true;
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > period * 100 {
            next = now;
        }
    }
    notify.stopping();
    info!("stopped");
    Ok(())
}
