//! The actuation daemon's loop (`loch-can run`): its own timer at the adapted period, iceoryx2
//! in and out, the [`ActuationCore`] in between.

use crate::daemon::ActuationCore;
use anyhow::Context;
use loch_buffer::AdaptiveConfig;
use loch_canopen::candump::{CandumpRecorder, TapBus};
use loch_canopen::{CanConfig, JointLimit};
use loch_msg::{
    COMMAND_SERVICE, DriveStateCode, IpcConfig, JOINT_STATE_SERVICE, JointCommand, JointState, WALK_SERVICE,
    WalkKind, WalkRequest, monotonic_ns,
};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tracing::{error, info, warn};

/// Options of `loch-can run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// LOCH configuration (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// CAN configuration (default: the built-in one: 14 joints on can0).
    #[arg(long)]
    pub can_config: Option<PathBuf>,
    /// `loopback`: emulated drives answer in this process; `sim`: the simulator's buses
    /// (`loch/can/<bus>`), where the drives of `loch-sim run` answer; `socketcan`: the buses
    /// named in the CAN configuration.
    #[arg(long, default_value = "loopback")]
    pub bus: String,
    /// Time constant of the emulated drives of `--bus loopback` (s).
    #[arg(long, default_value_t = 0.01)]
    pub drive_lag: f64,
    /// Log every frame sent and received on every bus to FILE in candump format (with ` T` /
    /// ` R` for the direction and the real time it went out or was read); overrides the CAN
    /// configuration's `candump`.
    #[arg(long, value_name = "FILE")]
    pub candump: Option<PathBuf>,
    /// iceoryx2 prefix (default: LOCH_IPC_PREFIX, else the configured one).
    #[arg(long)]
    pub ipc_prefix: Option<String>,
    /// iceoryx2 root directory (default: LOCH_IPC_ROOT, else the configured one).
    #[arg(long)]
    pub ipc_root: Option<PathBuf>,
}

/// Runs the daemon until SIGTERM or SIGINT.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let loaded = loch_config::load(args.config.as_deref())?;
    let (can, setup) = CanConfig::load(args.can_config.as_deref()).context("loading the CAN config")?;
    let limits = loaded.model.limits.map(JointLimit::from);
    let period_s = loaded.config.timing.control_period_s();
    let setup = setup.with_cycle_period_s(period_s).context("the drives' cycle period")?;
    // A bus the cycle would overload is refused before anything is sent.
    loch_canopen::busload::check(&can, loaded.config.timing.control_rate_hz)
        .map_err(|e| anyhow::anyhow!("{e}"))
        .context("checking the bus load at the control rate")?;
    let buffer = AdaptiveConfig {
        nominal_period_s: period_s,
        low_fill: can.buffer_low_fill,
        high_fill: can.buffer_high_fill,
        ..AdaptiveConfig::default()
    };
    let standing = loch_gait::evaluate::standing_posture(
        &loaded.model,
        loaded.config.planner,
        loaded.config.walk.params,
    )?;
    let mut start = [0.0; loch_model::JOINT_COUNT];
    start.copy_from_slice(standing.as_slice());
    let (ipc, node) = loch_runtime::start_daemon(
        "loch-can",
        &loaded.config.realtime.can.settings(),
        args.ipc_prefix.as_deref(),
        args.ipc_root.as_deref(),
    )?;
    let max_age = Some(can.max_command_age_s);
    let candump = match args.candump.as_ref().or(can.candump.as_ref()) {
        Some(path) => {
            let names = can.buses.iter().map(|b| b.name.clone()).collect();
            let recorder = CandumpRecorder::create(path, names)
                .with_context(|| format!("creating the candump log {}", path.display()))?;
            info!("candump of every frame to {}", path.display());
            Some((recorder, path.clone()))
        }
        None => None,
    };
    let tap = candump.as_ref().and_then(|(r, _)| r.sender());
    let served = match args.bus.as_str() {
        "loopback" => {
            let mut core =
                ActuationCore::loopback(setup, limits, start, args.drive_lag, buffer, |b, end| {
                    TapBus::new(end, b, tap.clone())
                })?;
            core.set_max_command_age_s(max_age);
            serve(args, &ipc, &node, core, setup.bus_count)
        }
        "sim" => {
            let mut buses = Vec::new();
            for (b, bus) in can.buses.iter().enumerate() {
                let end = crate::IpcCanBus::open(&node, &bus.name, bus.fd)
                    .with_context(|| format!("joining the simulator's bus {}", bus.name))?;
                buses.push(TapBus::new(end, b, tap.clone()));
            }
            let mut core = ActuationCore::new(setup, limits, buses, buffer)?;
            core.set_max_command_age_s(max_age);
            serve(args, &ipc, &node, core, setup.bus_count)
        }
        "socketcan" => {
            let mut buses = Vec::new();
            for (b, bus) in can.buses.iter().enumerate() {
                let end = loch_canopen::SocketCanBus::open(&bus.name, bus.fd)
                    .with_context(|| format!("opening {}", bus.name))?;
                buses.push(TapBus::new(end, b, tap.clone()));
            }
            let mut core = ActuationCore::new(setup, limits, buses, buffer)?;
            core.set_max_command_age_s(max_age);
            serve(args, &ipc, &node, core, setup.bus_count)
        }
        other => Err(anyhow::anyhow!("--bus {other}: expected loopback, sim or socketcan")),
    };
    drop(tap);
    // The cores (and their taps) are gone: the recorder writes the rest and closes the file.
    if let Some((recorder, path)) = candump {
        match recorder.finish() {
            Ok(r) if r.dropped == 0 => info!("candump: {} frames in {}", r.written, path.display()),
            Ok(r) => warn!(
                "candump: {} frames in {}, {} dropped (the writer fell behind)",
                r.written,
                path.display(),
                r.dropped
            ),
            Err(e) => error!("candump {}: {e}", path.display()),
        }
    }
    served
}

/// The loop, over any bus.
fn serve<B: loch_canopen::CanBus>(
    args: &RunArgs,
    ipc: &IpcConfig,
    node: &loch_msg::IpcNode,
    mut core: ActuationCore<B>,
    bus_count: usize,
) -> anyhow::Result<()> {
    let mut commands = node.subscriber::<JointCommand>(COMMAND_SERVICE)?;
    let mut states = node.publisher::<JointState>(JOINT_STATE_SERVICE)?;
    let mut health = node.publisher::<loch_msg::LoopHealth>(loch_msg::HEALTH_SERVICE)?;
    let mut lateness = loch_runtime::LoopReport::new(loch_msg::Daemon::Can);
    // The operator's clear-fault (`loch-ctrl clear-fault`) also clears the drives: a quick
    // stop latched when the commands stopped, and CiA 402 faults. Nothing else re-enables them.
    let mut walks = node.subscriber::<WalkRequest>(WALK_SERVICE)?;
    info!("actuation on {bus_count} bus(es), {} (ipc prefix `{}`)", args.bus, ipc.effective_prefix());
    let mut notify = loch_runtime::Notifier::from_env();
    notify.ready();
    // Each period from the buffer, on a fixed grid: each cycle's SYNC is an interpolation
    // period to the drives, so a cycle woken late drops the slots it missed and goes out on
    // the next slot of the grid that is at least SYNC_MIN_SPACING of a period after its SYNC:
    // two SYNCs are never closer. The commands of the periods that passed are dropped once
    // too old (`max_command_age_s`).
    let mut pacer = loch_runtime::Pacer::grid(Duration::ZERO);
    let mut discarded = loch_runtime::CountLog::default();
    let mut dropped_slots = loch_runtime::CountLog::default();
    let mut all_enabled = false;
    let mut last_command = Instant::now();
    let mut silent_logged = false;
    let mut safe_logged = false;
    let mut quick_stop_logged = None;
    while node.wait(Duration::ZERO).is_ok() {
        notify.watchdog();
        let now_s = monotonic_ns() as f64 * 1e-9;
        walks.try_recv_all(|req| {
            if req.kind() == Ok(WalkKind::ClearFault) {
                let m = core.master_mut();
                m.request_fault_reset();
                m.request_enable();
                info!("clear-fault: drive faults reset, quick stop released, drives enabled again");
            }
        })?;
        commands.try_recv_all(|cmd| {
            last_command = Instant::now();
            if let Err(e) = core.push(&cmd) {
                warn!("joint command {} refused at the boundary: {e}", cmd.seq);
            }
        })?;
        let (js, period) = core.cycle(now_s);
        let synced = Instant::now();
        if let Some(new) = discarded.due(core.discarded()) {
            let all = core.discarded();
            warn!("{new} joint command(s) older than max_command_age_s dropped unsent ({all} in all)");
        }
        let now_enabled = core.last_report().is_some_and(|r| r.all_enabled);
        if now_enabled && !all_enabled {
            info!("all {} drives in operation enabled", js.state.len());
        }
        all_enabled = now_enabled;
        if let Some(new) = dropped_slots.due(pacer.dropped()) {
            warn!("woken late: {new} SYNC slot(s) dropped to keep the grid ({} in all)", pacer.dropped());
        }
        states.publish_copy(&js)?;
        if last_command.elapsed() > Duration::from_millis(200) {
            if !silent_logged {
                warn!("no joint commands for 0.2 s (is loch-planner running?): holding position");
                silent_logged = true;
            }
        } else {
            silent_logged = false;
        }
        if let Some(r) = core.last_report()
            && r.quick_stop != quick_stop_logged
        {
            quick_stop_logged = r.quick_stop;
            match r.quick_stop {
                Some(why) => warn!("drives in quick stop ({why:?}): they hold until `loch-ctrl clear-fault`"),
                None => info!("quick stop released"),
            }
        }
        if let Some(r) = core.last_report()
            && r.safe_stop_required != safe_logged
        {
            safe_logged = r.safe_stop_required;
            if safe_logged {
                let joints: Vec<String> = r
                    .joints
                    .iter()
                    .enumerate()
                    .filter(|(_, j)| j.flags.needs_safe_stop())
                    .map(|(k, j)| {
                        let node = core.master().setup().joints.get(k).map_or(0, |s| s.node.get());
                        format!(
                            "{} (node {node}: {})",
                            loch_model::JOINT_NAMES.get(k).unwrap_or(&"?"),
                            j.flags.describe()
                        )
                    })
                    .collect();
                error!("drive fault flagged for the planner's safe stop: {}", joints.join("; "));
            }
        }
        if let Some(h) = lateness.due(monotonic_ns()) {
            health.publish_copy(&h)?;
        }
        let period = Duration::from_secs_f64(period);
        pacer.wait_spaced(period, synced, period.mul_f64(SYNC_MIN_SPACING));
        lateness.record(pacer.late_ns());
    }
    notify.stopping();
    shut_down(&mut core, &mut pacer, &mut states);
    Ok(())
}

/// How long a normal shutdown waits for the drives to confirm their quick stop.
const SHUTDOWN_QUICK_STOP: Duration = Duration::from_millis(200);

/// A normal shutdown (SIGTERM, SIGINT): every drive is asked for quick stop (it brakes and
/// holds position, as configured by its quick-stop option code), the cycles go on until none
/// is in Operation enabled any more or [`SHUTDOWN_QUICK_STOP`] has passed, and the log says
/// how many confirmed. The joint states of those cycles are still published.
fn shut_down<B: loch_canopen::CanBus>(
    core: &mut ActuationCore<B>,
    pacer: &mut loch_runtime::Pacer,
    states: &mut loch_msg::Publisher<JointState>,
) {
    core.master_mut().request_quick_stop();
    let start = Instant::now();
    loop {
        let (js, period) = core.cycle(monotonic_ns() as f64 * 1e-9);
        let synced = Instant::now();
        let _ = states.publish_copy(&js);
        let count = |code: DriveStateCode| js.state.iter().filter(|&&s| s == code.code()).count();
        let enabled = count(DriveStateCode::OperationEnabled);
        if enabled == 0 || start.elapsed() > SHUTDOWN_QUICK_STOP {
            let stopped = count(DriveStateCode::QuickStopActive);
            let msg = format!(
                "shutdown: quick stop asked of the drives: {stopped} of {} in quick stop active, \
                 {enabled} still in operation enabled after {} ms; stopped",
                js.state.len(),
                start.elapsed().as_millis()
            );
            if enabled == 0 {
                info!("{msg}")
            } else {
                warn!("{msg}")
            }
            return;
        }
        let period = Duration::from_secs_f64(period);
        pacer.wait_spaced(period, synced, period.mul_f64(SYNC_MIN_SPACING));
    }
}

/// The closest two SYNCs may be, as a fraction of the period in force (the adaptive buffer's,
/// within 5 % of the nominal one): a slot closer than this to the last SYNC (sent late) is
/// dropped, and the next on the grid goes instead. Each SYNC is an interpolation period to the
/// drives in cyclic synchronous position mode. (Measured from the nominal period instead, the
/// rule drops a slot after every cycle more than 0.25 ms late at the shortest adapted period:
/// beside a release build the cycles then fell behind the planner and the buffer wait grew
/// from about 12 ms to 74 ms.)
pub const SYNC_MIN_SPACING: f64 = 0.9;
