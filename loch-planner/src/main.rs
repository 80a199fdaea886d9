//! `loch-planner`: the planning-and-control daemon. Reads the configuration, builds the core,
//! runs it on every n-th sensor frame (its own timer only while frames stay away); all logic
//! lives in the library.

use anyhow::Context;
use clap::Parser;
use loch_core::{PlannerCore, seconds};
use loch_msg::{
    COMMAND_SERVICE, JOINT_STATE_SERVICE, JointCommand, JointState, PlannerStatus, SENSOR_SERVICE,
    STATUS_SERVICE, SensorFrame, WALK_SERVICE, WalkRequest, monotonic_ns,
};
use loch_planner::grid::TickGrid;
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

/// After a late wake-up the planner runs the missed ticks back to back, each on its own frame,
/// up to this many (the actuation's buffer then fills again); older ones are left out.
const CATCH_UP_TICKS: usize = 40;

/// Without a fresh sensor frame for this many control periods the planner ticks on its
/// fallback timer (and stays on it, a period apart, until frames come again).
const FALLBACK_PERIODS: f64 = 1.5;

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
    let mut health = node.publisher::<loch_msg::LoopHealth>(loch_msg::HEALTH_SERVICE)?;
    let mut lateness = loch_runtime::LoopReport::new(loch_msg::Daemon::Planner);

    let period_s = loaded.config.timing.control_period_s();
    let mut core = PlannerCore::from_config(loaded.model.clone(), &loaded.config, period_s, monotonic_ns())
        .context("setting up the controller")?;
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

    let mut notify = loch_runtime::Notifier::from_env();
    notify.ready();
    let period = Duration::from_secs_f64(period_s);
    // Each tick starts on the sensor frame it will use, announced on loch/sensor/arrived.
    // Without frames the fallback timer ticks at the control period (the supervisor stops
    // safely on the stale samples).
    let arrivals = loch_msg::Arrivals::open(&node, SENSOR_SERVICE)?;
    // The ticks on a grid one control period apart in the frames' sensed time (`TickGrid`).
    let mut grid = TickGrid::new(period_s, loaded.config.timing.sensor_rate_hz);
    let period_ns = (period_s * 1e9) as u64;
    let fallback = period.mul_f64(FALLBACK_PERIODS);
    // The frame of the next slot is polled for around the time it is expected
    // (`tick_poll_before_s`, `tick_poll_after_s`).
    let (poll_before_ns, poll_after_ns) = loaded.config.timing.tick_poll_ns();
    let mut due = Instant::now() + fallback;
    let mut due_frames: Vec<(SensorFrame, u64)> = Vec::with_capacity(CATCH_UP_TICKS);
    let mut last_sensor: Option<SensorFrame> = None;
    let mut last_joints: Option<JointState> = None;
    let mut waiting_logged = Instant::now() - Duration::from_secs(10);
    let mut shutdown_at: Option<f64> = None;
    let mut deadline_misses = 0u64;
    let mut jitter_s = 0.0f64;
    let mut last_tick: Option<Instant> = None;
    let mut last_state = None;
    let mut refusals = loch_msg::Refusals::default();
    let mut timer_ticks = 0u64;
    let mut timer_log = loch_runtime::CountLog::default();
    'ticks: loop {
        if shutdown_at.is_none() && node.wait(Duration::ZERO).is_err() {
            warn!("termination requested: safe stop, then exit");
            core.shut_down();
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
        // Wait for the frames that start ticks, or the fallback timer.
        due_frames.clear();
        loop {
            // Every frame in order: each starts the ticks of the slots it reached (after a
            // late wake-up, several: the missed ticks are caught up). A bad sample is refused
            // and logged; a tick goes on with the last good one, whose age the supervisor
            // checks.
            let drained = sensors.try_recv_all(|f| {
                let room = due_frames.capacity() - due_frames.len();
                grid.on_frame(f.t_ns, room, |slot| due_frames.push((f, slot)));
                last_sensor = Some(f);
            })?;
            if let Some(r) = drained.first_rejected {
                refusals.log("sensor frame", r.seq, &r.error);
            }
            let now = Instant::now();
            if !due_frames.is_empty() || now >= due {
                break;
            }
            if shutdown_at.is_some() {
                // Holding the posture until the exit: the timer is enough.
                std::thread::sleep(due - now);
            } else {
                let deadline_ns =
                    monotonic_ns().saturating_add(u64::try_from((due - now).as_nanos()).unwrap_or(u64::MAX));
                let window = match last_sensor.and_then(|f| grid.expected_ns(f.t_ns)) {
                    Some(t) => loch_msg::PollWindow::around(t, poll_before_ns, poll_after_ns, deadline_ns),
                    None => loch_msg::PollWindow::none(deadline_ns),
                };
                arrivals.wait_expecting(window, || sensors.has_samples())?;
                if node.wait(Duration::ZERO).is_err() {
                    // Straight to the safe stop (the node keeps reporting the request),
                    // without a tick in between.
                    continue 'ticks;
                }
            }
        }
        let triggered = !due_frames.is_empty();
        if !triggered && shutdown_at.is_none() {
            timer_ticks += 1;
        }
        if let Some(new) = timer_log.due(timer_ticks) {
            warn!(
                "{new} tick(s) on the fallback timer ({timer_ticks} in all): no fresh frame on {SENSOR_SERVICE} within {:.1} ms",
                fallback.as_secs_f64() * 1e3
            );
        }
        // The newest slot's tick takes the newest frame (one that came with it in the same
        // wake-up is fresher than the one that reached the slot).
        if let (Some(last), Some(f)) = (due_frames.last_mut(), &last_sensor) {
            last.0 = *f;
        }
        let woke = Instant::now();
        let wake_ns = monotonic_ns();
        // Lateness: a tick on a frame began this long after the frame was sensed; one on the
        // timer, after the timer was due.
        for (frame, _) in &due_frames {
            lateness.record(wake_ns.saturating_sub(frame.t_ns));
        }
        if due_frames.is_empty() && shutdown_at.is_none() {
            lateness
                .record(u64::try_from(woke.saturating_duration_since(due).as_nanos()).unwrap_or(u64::MAX));
        }
        // Each tick's time: now for the newest slot's, and for a tick caught up as many
        // periods before it as its slot is before the newest.
        let newest_slot = due_frames.last().map_or(0, |d| d.1);
        let tick_ns_of = |d: &(SensorFrame, u64)| TickGrid::stamp(wake_ns, newest_slot, d.1);
        let first_tick_ns = due_frames.first().map_or(wake_ns, tick_ns_of);
        if let Some(j) = joints.try_latest_or(|seq, e| refusals.log("joint state", seq, e))? {
            last_joints = Some(j);
        }
        let drained = walks.try_recv_all(|req| match core.handle(first_tick_ns, &req) {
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
            // On the frames, or on the timer with the last frame.
            let on_timer = last_sensor.filter(|_| !triggered).map(|f| (wake_ns, f));
            for (tick_ns, frame) in due_frames.iter().map(|d| (tick_ns_of(d), d.0)).chain(on_timer) {
                // Late: the tick started more than a period after its frame was sensed.
                if triggered && wake_ns.saturating_sub(frame.t_ns) > period_ns {
                    deadline_misses += 1;
                }
                let (cmd, mut st) = core.step(tick_ns, Some(&frame), last_joints.as_ref());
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
        }
        // The loop's lateness, after the ticks (never between a wake-up and its command).
        if let Some(h) = lateness.due(wake_ns) {
            health.publish_copy(&h)?;
        }
        // Timing: the period's deviation.
        if let Some(prev) = last_tick {
            // A decaying peak of the period's deviation, at most 1 s (a process stopped for
            // longer, e.g. in a debugger, reports 1 s).
            let dev = ((woke - prev).as_secs_f64() - period_s).abs().min(1.0);
            jitter_s = dev.max(jitter_s * 0.999);
        }
        last_tick = Some(woke);
        // The next fallback: a little more than a period after a frame's tick (the next frame
        // normally comes first); a period after a timer's tick, while frames stay away.
        due = woke + if triggered { fallback } else { period };
        if !triggered {
            grid.on_timer();
        }
    }
}
