//! `loch-ctrl record`: the live topics into an MCAP trace.

use anyhow::Context;
use loch_msg::{
    COMMAND_SERVICE, IpcConfig, JOINT_STATE_SERVICE, JointCommand, JointState, PlannerState, PlannerStatus,
    SENSOR_SERVICE, STATUS_SERVICE, SensorFrame, WALK_SERVICE, WalkKind, WalkParam, WalkRequest,
    monotonic_ns,
};
use loch_trace::{
    CommandRecord, ControlState, JointStateRecord, SensorRecord, SensorSource, StatusRecord, Support, Topic,
    TraceOptions, TraceWriter, WalkAction, WalkParamsRecord, WalkRecord,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Options of `loch-ctrl record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The trace to write (replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this long (s); without it, record until interrupted (Ctrl-C, SIGTERM).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// The URDF to put into the trace (default: the nominal model).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// The configuration to put into the trace (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where the daemons are.
    #[command(flatten)]
    pub ipc: crate::ops::IpcArgs,
}

/// What a recording wrote.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Recorded {
    /// Messages written.
    pub messages: u64,
    /// Sensor frames among them.
    pub sensor: u64,
    /// Joint commands among them.
    pub commands: u64,
    /// Messages the recorder missed: gaps in a publisher's sequence numbers (samples
    /// overwritten in a full queue before they were read).
    pub lost: u64,
}

fn sensor_record(f: &SensorFrame) -> SensorRecord {
    SensorRecord {
        seq: f.seq,
        t_ns: f.t_ns,
        source: match f.source {
            2 => SensorSource::Replay,
            3 => SensorSource::Hardware,
            _ => SensorSource::Sim,
        },
        ft_left: f.ft_left,
        ft_right: f.ft_right,
        sole_left: f.sole_left,
        sole_right: f.sole_right,
        gyro_rpy: f.gyro_rpy,
        gyro_rate: f.gyro_rate,
    }
}

fn status_record(s: &PlannerStatus) -> StatusRecord {
    StatusRecord {
        seq: s.seq,
        t_ns: s.t_ns,
        state: match s.state() {
            Ok(PlannerState::Walking) => ControlState::Walking,
            Ok(PlannerState::Stopping) => ControlState::Stopping,
            Ok(PlannerState::Fault) => ControlState::Fault,
            _ => ControlState::Standing,
        },
        phase: s.phase,
        support: match loch_msg::Side::try_from(s.support) {
            Ok(loch_msg::Side::Left) => Support::Left,
            Ok(loch_msg::Side::Right) => Support::Right,
            Err(_) => Support::None,
        },
        zmp_ref: s.zmp_ref,
        zmp_meas: s.zmp_meas,
        com: s.com,
        zmp_margin_m: s.zmp_margin_m,
        steps_done: s.steps_done,
        last_fault: (!s.last_fault().is_empty()).then(|| s.last_fault().to_string()),
    }
}

fn walk_record(w: &WalkRequest) -> WalkRecord {
    let p = |param| w.param(param).unwrap_or(f64::NAN);
    WalkRecord {
        seq: w.seq,
        t_ns: w.t_ns,
        action: match w.kind() {
            Ok(WalkKind::Stop | WalkKind::EmergencyStop) => WalkAction::Stop,
            Ok(WalkKind::SetParams) => WalkAction::SetParams,
            Ok(WalkKind::ClearFault) => WalkAction::ClearFault,
            _ => WalkAction::Walk,
        },
        params: WalkParamsRecord {
            step_length_m: p(WalkParam::StepLengthM),
            step_width_m: p(WalkParam::StepWidthM),
            step_height_m: p(WalkParam::StepHeightM),
            pelvis_height_m: p(WalkParam::PelvisHeightM),
            pelvis_lateral_m: p(WalkParam::PelvisLateralM),
            ssp_s: p(WalkParam::SspS),
            dsp_s: p(WalkParam::DspS),
            turn_rad: p(WalkParam::TurnRad),
        },
        steps: w.steps,
    }
}

/// Records the live topics until `stop` is set or `seconds` have passed.
pub fn record_until(
    ipc: &IpcConfig,
    out: &Path,
    urdf: &str,
    config_toml: &str,
    seconds: Option<f64>,
    stop: &AtomicBool,
) -> anyhow::Result<Recorded> {
    let node = loch_msg::open_node(ipc, &format!("loch-record-{}", std::process::id()))?;
    let mut sensors = node.subscriber::<SensorFrame>(SENSOR_SERVICE)?;
    let mut commands = node.subscriber::<JointCommand>(COMMAND_SERVICE)?;
    let mut states = node.subscriber::<JointState>(JOINT_STATE_SERVICE)?;
    let mut status = node.subscriber::<PlannerStatus>(STATUS_SERVICE)?;
    let mut walks = node.subscriber::<WalkRequest>(WALK_SERVICE)?;
    let mut w = TraceWriter::create(out, TraceOptions { overwrite: true, ..TraceOptions::default() })
        .with_context(|| format!("creating {}", out.display()))?;
    w.attach("loch.urdf", "application/xml", urdf.as_bytes())?;
    w.attach("loch.toml", "application/toml", config_toml.as_bytes())?;
    let start = Instant::now();
    let mut n = Recorded::default();
    let mut last_log = 0u64;
    let mut failed = None;
    while !stop.load(Ordering::Relaxed) && seconds.is_none_or(|s| start.elapsed().as_secs_f64() < s) {
        if node.wait(Duration::ZERO).is_err() {
            break;
        }
        // The log time is the receive time on one clock, kept increasing.
        let mut log = |t: u64| {
            last_log = last_log.max(t).max(monotonic_ns());
            last_log
        };
        let mut put =
            |w: &mut TraceWriter, topic: Topic, rec: &loch_trace::Record, t: u64, n: &mut Recorded| {
                if failed.is_none()
                    && let Err(e) = w.write(topic, log(t), t, rec)
                {
                    failed = Some(e);
                }
                n.messages += 1;
            };
        sensors.try_recv_all(|f| {
            put(&mut w, Topic::Sensor, &loch_trace::Record::Sensor(sensor_record(&f)), f.t_ns, &mut n);
            n.sensor += 1;
        })?;
        commands.try_recv_all(|c| {
            let rec = CommandRecord { seq: c.seq, t_ns: c.t_ns, sensor_seq: c.sensor_seq, q: c.q };
            put(&mut w, Topic::Command, &loch_trace::Record::Command(rec), c.t_ns, &mut n);
            n.commands += 1;
        })?;
        states.try_recv_all(|j| {
            let rec = JointStateRecord {
                seq: j.seq,
                t_ns: j.t_ns,
                q: j.q,
                fault_code: j.fault_code,
                buffer_fill: j.buffer_fill,
                period_ns: (j.actuation_period_s * 1e9).round() as u64,
            };
            put(&mut w, Topic::JointState, &loch_trace::Record::JointState(rec), j.t_ns, &mut n);
        })?;
        status.try_recv_all(|s| {
            put(&mut w, Topic::Status, &loch_trace::Record::Status(status_record(&s)), s.t_ns, &mut n)
        })?;
        walks.try_recv_all(|r| {
            put(&mut w, Topic::Walk, &loch_trace::Record::Walk(walk_record(&r)), r.t_ns, &mut n)
        })?;
        if let Some(e) = failed.take() {
            return Err(e).context("writing the trace");
        }
        w.flush_due(monotonic_ns())?;
        std::thread::sleep(Duration::from_millis(1));
    }
    w.finish()?;
    n.lost = sensors.counters().seq_gaps
        + commands.counters().seq_gaps
        + states.counters().seq_gaps
        + status.counters().seq_gaps;
    Ok(n)
}

/// `loch-ctrl record`.
pub fn run(args: &RecordArgs) -> anyhow::Result<String> {
    let ipc = IpcConfig::resolve(args.ipc.ipc_prefix.as_deref(), args.ipc.ipc_root.as_deref())?;
    let urdf = match &args.urdf {
        Some(p) => std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        None => loch_model::NOMINAL_URDF.to_string(),
    };
    let config = match &args.config {
        Some(p) => std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        None => loch_config::DEFAULT_TOML.to_string(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let n = record_until(&ipc, &args.out, &urdf, &config, args.seconds, &stop)?;
    Ok(format!(
        "{} messages ({} sensor frames, {} commands) written to {}; {} missed",
        n.messages,
        n.sensor,
        n.commands,
        args.out.display(),
        n.lost
    ))
}
