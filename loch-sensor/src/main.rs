//! `loch-sensor`: the sensory daemon. Reads the configuration, builds the source, publishes
//! at the sensor rate on its own timer; all logic lives in the library.

use anyhow::{Context, bail};
use clap::{Parser, ValueEnum};
use loch_msg::{SENSOR_SERVICE, SensorFrame, monotonic_ns};
use loch_sensor::{FrameSource, SimLinkSource};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tracing::{error, info, warn};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Source {
    /// The simulated robot of `loch-sim run` (its raw frames on `loch/sim/sensor`).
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

/// A source that announces its samples is waited for at most this many sensor periods at a
/// time (the loop checks for termination and silence in between).
const SOURCE_WAIT_PERIODS: u32 = 10;

/// A source silent this long is logged (once, until it sends again).
const SILENT_AFTER: Duration = Duration::from_millis(500);

fn main() -> ExitCode {
    loch_runtime::init_logging();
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
    let (ipc, node) = loch_runtime::start_daemon(
        "loch-sensor",
        &loaded.config.realtime.sensor.settings(),
        args.ipc_prefix.as_deref(),
        args.ipc_root.as_deref(),
    )?;
    let mut source: Box<dyn FrameSource> = match args.source {
        Source::Sim => Box::new(SimLinkSource::open(&node)?),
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
    // Every frame announced, so the planner ticks on the frame it uses.
    let mut frames = node.publisher::<SensorFrame>(SENSOR_SERVICE)?.announcing(&node)?;
    let period = Duration::from_secs_f64(1.0 / loaded.config.timing.sensor_rate_hz);
    info!(
        "source {} at {} Hz (ipc prefix `{}`)",
        source.name(),
        loaded.config.timing.sensor_rate_hz,
        ipc.effective_prefix()
    );
    let mut notify = loch_runtime::Notifier::from_env();
    notify.ready();
    let mut pacer = loch_runtime::Pacer::new(period, 100);
    let mut health = node.publisher::<loch_msg::LoopHealth>(loch_msg::HEALTH_SERVICE)?;
    let mut lateness = loch_runtime::LoopReport::new(loch_msg::Daemon::Sensor);
    let mut refused = 0u64;
    let mut last_frame = Instant::now();
    let mut silent_logged = false;
    let mut last_sensed_ns: Option<u64> = None;
    let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
    let wait_ns = u64::try_from((period * SOURCE_WAIT_PERIODS).as_nanos()).unwrap_or(u64::MAX);
    let (poll_before_ns, poll_after_ns) = loaded.config.timing.sensor_poll_ns();
    while node.wait(Duration::ZERO).is_ok() {
        notify.watchdog();
        let now_s = monotonic_ns() as f64 * 1e-9;
        match source.read(now_s) {
            Ok(Some(frame)) => {
                frames.publish_copy(&frame)?;
                last_sensed_ns = Some(frame.t_ns);
                // Woken by the frame's arrival: late by the time since it was sensed.
                if source.arrivals().is_some() {
                    lateness.record(monotonic_ns().saturating_sub(frame.t_ns));
                }
                last_frame = Instant::now();
                if silent_logged {
                    info!("the {} source sends again", source.name());
                    silent_logged = false;
                }
            }
            Ok(None) => {}
            Err(e) => {
                refused += 1;
                if refused.is_power_of_two() {
                    warn!("sample not published ({refused} so far): {e}");
                }
            }
        }
        if !silent_logged && last_frame.elapsed() > SILENT_AFTER {
            warn!(
                "no sample from the {} source for {} ms: nothing published (the planner stops safely on stale sensors)",
                source.name(),
                SILENT_AFTER.as_millis()
            );
            silent_logged = true;
        }
        match source.arrivals() {
            // The next sample as soon as it arrives; a source silent for longer than this is
            // polled again (and logged above).
            Some(arrivals) => {
                let deadline_ns = monotonic_ns().saturating_add(wait_ns);
                // Polled for around the time it is expected (`sensor_poll_before_s`,
                // `sensor_poll_after_s`): a sensor period after the last.
                let window = match last_sensed_ns {
                    Some(t) => loch_msg::PollWindow::around(
                        t.saturating_add(period_ns),
                        poll_before_ns,
                        poll_after_ns,
                        deadline_ns,
                    ),
                    None => loch_msg::PollWindow::none(deadline_ns),
                };
                arrivals.wait_expecting(window, || source.pending())?;
            }
            None => {
                pacer.wait();
                lateness.record(pacer.late_ns());
            }
        }
        if let Some(h) = lateness.due(monotonic_ns()) {
            health.publish_copy(&h)?;
        }
    }
    notify.stopping();
    info!("stopped");
    Ok(())
}
