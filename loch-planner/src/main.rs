//! `loch-planner`: the planning-and-control daemon. Reads the configuration, builds the core,
//! runs it on its own timer at the control rate; all logic lives in the library.

use anyhow::Context;
use clap::Parser;
use loch_control::Controller;
use loch_msg::{
    COMMAND_SERVICE, JOINT_STATE_SERVICE, JointCommand, JointState, PlannerStatus, SENSOR_SERVICE,
    STATUS_SERVICE, SensorFrame, WALK_SERVICE, WalkRequest, monotonic_ns,
};
use loch_planner::{PlannerCore, seconds};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use tracing::{error, info, warn};

#[derive(Debug, Parser)]
#[command(name = "loch-planner", version, about = "LOCH planning-and-control daemon")]
struct Args {
    /// Configuration file (default: the built-in configs/loch.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Allowed parameter sets from `loch-ctrl tune` (e.g. configs/gait_sets.toml): each walk
    /// takes the pelvis offset, height and phase times of the set nearest its step.
    #[arg(long)]
    parameter_sets: Option<PathBuf>,
    /// iceoryx2 prefix (default: LOCH_IPC_PREFIX, else the configured one).
    #[arg(long)]
    ipc_prefix: Option<String>,
    /// iceoryx2 root directory (default: LOCH_IPC_ROOT, else the configured one).
    #[arg(long)]
    ipc_root: Option<PathBuf>,
}

/// How long the planner keeps publishing the held posture after SIGTERM, so the actuation
/// sees the safe stop before the stream ends (s).
const SHUTDOWN_HOLD_S: f64 = 0.2;

/// A loop woken late runs the missed ticks back to back, up to this many periods late (the
/// actuation's buffer then fills again); later than that it starts the clock again from now.
const CATCH_UP_PERIODS: u32 = 40;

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
    let (ipc, node) = loch_msg::start_daemon(
        "loch-planner",
        &loaded.config.realtime.planner.settings(),
        args.ipc_prefix.as_deref(),
        args.ipc_root.as_deref(),
    )?;
    let mut sensors = node.subscriber::<SensorFrame>(SENSOR_SERVICE)?;
    let mut joints = node.subscriber::<JointState>(JOINT_STATE_SERVICE)?;
    let mut walks = node.subscriber::<WalkRequest>(WALK_SERVICE)?;
    let mut commands = node.publisher::<JointCommand>(COMMAND_SERVICE)?;
    let mut status = node.publisher::<PlannerStatus>(STATUS_SERVICE)?;

    let period_s = loaded.config.timing.control_period_s();
    let now = seconds(monotonic_ns());
    let controller = Controller::new(
        loaded.model.clone(),
        loaded.config.control,
        loaded.config.landing,
        loaded.config.planner,
        loaded.config.walk.params,
        period_s,
        now,
    )
    .and_then(|c| c.with_min_zmp_margin(loaded.config.walk.min_zmp_margin_m))
    .context("setting up the controller")?;
    let mut core = PlannerCore::new(controller, loaded.config.walk.params);
    core = match &args.parameter_sets {
        Some(path) => {
            let sets = loch_config::load_param_sets(path)?;
            info!("{} allowed parameter sets from {}", sets.sets.len(), path.display());
            core.with_parameter_sets(sets)
        }
        // A walk refused as not stable is pointed to the shipped sets.
        None => core.with_suggested_sets(loch_config::built_in_param_sets()?),
    };
    info!(
        "running at {} Hz (config {}, ipc prefix `{}`)",
        loaded.config.timing.control_rate_hz,
        loaded.file.display(),
        ipc.effective_prefix()
    );

    let mut notify = loch_msg::Notifier::from_env();
    notify.ready();
    let period = Duration::from_secs_f64(period_s);
    let mut pacer = loch_msg::Pacer::new(period, CATCH_UP_PERIODS);
    let mut last_sensor: Option<SensorFrame> = None;
    let mut last_joints: Option<JointState> = None;
    let mut waiting_logged = Instant::now() - Duration::from_secs(10);
    let mut shutdown_at: Option<f64> = None;
    let mut deadline_misses = 0u64;
    let mut jitter_s = 0.0f64;
    let mut last_tick: Option<Instant> = None;
    let mut last_state = None;
    let mut refusals = loch_msg::Refusals::default();
    loop {
        if shutdown_at.is_none() && node.wait(Duration::ZERO).is_err() {
            warn!("termination requested: safe stop, then exit");
            core_emergency(&mut core);
            shutdown_at = Some(seconds(monotonic_ns()));
        }
        let now_s = seconds(monotonic_ns());
        if let Some(t) = shutdown_at
            && now_s - t > SHUTDOWN_HOLD_S
        {
            notify.stopping();
            info!("stopped");
            return Ok(());
        }
        notify.watchdog();
        // The tick's time is its scheduled time: ticks that catch up after a late wake-up
        // plan their own periods (and stamp their commands so), not all the same moment.
        let tick_s = seconds(pacer.scheduled_ns());
        // A bad sample is refused and logged; the tick goes on with the last good one, whose
        // age the supervisor checks.
        if let Some(f) = sensors.try_latest_or(|seq, e| refusals.log("sensor frame", seq, e))? {
            last_sensor = Some(f);
        }
        if let Some(j) = joints.try_latest_or(|seq, e| refusals.log("joint state", seq, e))? {
            last_joints = Some(j);
        }
        let drained = walks.try_recv_all(|req| match core.handle(tick_s, &req) {
            Ok(()) => info!("walk request {} ({}): accepted", req.seq, req.kind().map_or("?", |k| k.name())),
            Err(e) => warn!("walk request {} refused: {e}", req.seq),
        })?;
        if let Some(r) = drained.first_rejected {
            warn!("{} walk request(s) refused at the boundary: {r:?}", drained.rejected);
        }
        if last_sensor.is_none() || last_joints.is_none() {
            if waiting_logged.elapsed() > Duration::from_secs(1) {
                warn!(
                    "waiting for {}{}",
                    if last_sensor.is_none() { "loch/sensor (is loch-sensor running?) " } else { "" },
                    if last_joints.is_none() { "loch/joint_state (is loch-can running?)" } else { "" }
                );
                waiting_logged = Instant::now();
            }
        } else {
            let (cmd, mut st) = core.step(tick_s, last_sensor.as_ref(), last_joints.as_ref());
            st.deadline_misses = deadline_misses;
            st.period_jitter_s = jitter_s;
            commands.publish_copy(&cmd)?;
            status.publish_copy(&st)?;
            let state = st.state;
            if last_state != Some(state) {
                info!("state {}", st.state().map_or("?", |s| s.name()));
                if let Some(f) = core.fault() {
                    error!("safe stop: {f}");
                }
                last_state = Some(state);
            }
        }
        // Timing: the period's deviation and the missed deadlines.
        let tick = Instant::now();
        if let Some(prev) = last_tick {
            // A decaying peak of the period's deviation, at most 1 s (a process stopped for
            // longer, e.g. in a debugger, reports 1 s).
            let dev = ((tick - prev).as_secs_f64() - period_s).abs().min(1.0);
            jitter_s = dev.max(jitter_s * 0.999);
        }
        last_tick = Some(tick);
        if !pacer.wait() {
            deadline_misses += 1;
        }
    }
}

fn core_emergency(core: &mut PlannerCore) {
    let req = WalkRequest::new(0, monotonic_ns(), loch_msg::WalkKind::EmergencyStop);
    if let Err(e) = core.handle(seconds(monotonic_ns()), &req) {
        warn!("safe stop at shutdown: {e}");
    }
}
