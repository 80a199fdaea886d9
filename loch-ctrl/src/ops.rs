//! `loch-ctrl walk`, `stop` and `status`: the operator's requests to a running planner.

use anyhow::{Context, bail};
use loch_gait::WalkParams;
use loch_msg::{
    IpcConfig, PlannerState, PlannerStatus, STATUS_SERVICE, WALK_SERVICE, WalkKind, WalkParam, WalkRequest,
    monotonic_ns,
};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Where the daemons are.
#[derive(Debug, Clone, clap::Args)]
pub struct IpcArgs {
    /// iceoryx2 prefix (default: LOCH_IPC_PREFIX, else the configured one).
    #[arg(long, global = true)]
    pub ipc_prefix: Option<String>,
    /// iceoryx2 root directory (default: LOCH_IPC_ROOT, else the configured one).
    #[arg(long, global = true)]
    pub ipc_root: Option<PathBuf>,
}

/// Options of `loch-ctrl walk`.
#[derive(Debug, clap::Args)]
pub struct WalkArgs {
    /// Steps (swings), the last bringing the feet together; 0 walks until `loch-ctrl stop`.
    #[arg(long, default_value_t = 0)]
    pub steps: u32,
    /// The walking parameters.
    #[command(flatten)]
    pub params: crate::params::WalkParamArgs,
    /// Configuration file whose walking parameters `--from-sets` starts from (default: the
    /// built-in one).
    #[arg(long, requires = "from_sets")]
    pub config: Option<PathBuf>,
    /// Take the pelvis offset, pelvis height and phase times from the nearest allowed set in
    /// this file (written by `loch-ctrl tune`, e.g. configs/gait_sets.toml), as `plan
    /// --from-sets` does.
    #[arg(long)]
    pub from_sets: Option<PathBuf>,
    /// Where the daemons are.
    #[command(flatten)]
    pub ipc: IpcArgs,
}

/// How long a command waits for the planner's status before saying none is running.
const PEER_TIMEOUT: Duration = Duration::from_secs(2);

fn node(ipc: &IpcArgs) -> anyhow::Result<loch_msg::IpcNode> {
    let config = IpcConfig::resolve(ipc.ipc_prefix.as_deref(), ipc.ipc_root.as_deref())?;
    node_for(&config)
}

/// A node of this process on `config`.
pub fn node_for(config: &IpcConfig) -> anyhow::Result<loch_msg::IpcNode> {
    let name = format!("loch-ctrl-{}", std::process::id());
    Ok(loch_msg::open_node(config, &name)?)
}

/// The newest status of the planner on `node`, waiting at most a few seconds.
pub fn status_of(node: &loch_msg::IpcNode) -> anyhow::Result<PlannerStatus> {
    latest_status(node)
}

/// Sends a request on `node` and keeps it until the planner read it.
pub fn request(node: &loch_msg::IpcNode, req: &WalkRequest) -> anyhow::Result<()> {
    linger(send(node, req)?);
    Ok(())
}

/// The newest planner status, waiting at most [`PEER_TIMEOUT`].
fn latest_status(node: &loch_msg::IpcNode) -> anyhow::Result<PlannerStatus> {
    let mut sub = node.subscriber::<PlannerStatus>(STATUS_SERVICE)?;
    let start = Instant::now();
    loop {
        if let Some(s) = sub.try_latest()? {
            return Ok(s);
        }
        if start.elapsed() > PEER_TIMEOUT {
            bail!("no planner running: no status on {STATUS_SERVICE} within {} s", PEER_TIMEOUT.as_secs());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends a request once it reaches the planner (see [`deliver`]).
fn send(node: &loch_msg::IpcNode, req: &WalkRequest) -> anyhow::Result<loch_msg::Publisher<WalkRequest>> {
    publish_when_heard(node, WALK_SERVICE, req, "no planner running")
}

/// Publishes `msg` on `service` once a subscriber hears it, and keeps it long enough for the
/// subscriber to read it. `nobody` starts the error when no one subscribes.
pub fn deliver<T: loch_msg::Message>(
    node: &loch_msg::IpcNode,
    service: &str,
    msg: &T,
    nobody: &str,
) -> anyhow::Result<()> {
    linger(publish_when_heard(node, service, msg, nobody)?);
    Ok(())
}

/// A new publisher is connected to the subscribers only after a moment, and requests keep no
/// history (a restarted peer must not act on an old one), so until then a sample reaches no
/// one: publish until it reaches someone. The sample lives in the publisher's memory: the
/// returned publisher must be kept until the peer has read it.
fn publish_when_heard<T: loch_msg::Message>(
    node: &loch_msg::IpcNode,
    service: &str,
    msg: &T,
    nobody: &str,
) -> anyhow::Result<loch_msg::Publisher<T>> {
    let mut publisher = node.publisher::<T>(service)?;
    let start = Instant::now();
    while start.elapsed() < PEER_TIMEOUT {
        publisher.update_connections()?;
        if publisher.publish_copy(msg)? > 0 {
            return Ok(publisher);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    bail!("{nobody}: nobody subscribes to {service}")
}

/// Keeps a sent message's publisher a few control periods, for the peer to read it.
fn linger<T: loch_msg::Message>(publisher: loch_msg::Publisher<T>) {
    std::thread::sleep(Duration::from_millis(200));
    drop(publisher);
}

/// `loch-ctrl walk`: asks the planner for the walk (the options are within their wire ranges,
/// checked as they were read); the planner checks them against the robot and the plan's
/// stability, and its refusal is the answer.
pub fn walk(args: &WalkArgs) -> anyhow::Result<String> {
    let mut changes = args.params.changes();
    if let Some(path) = &args.from_sets {
        // Every value the set changes is sent, so the planner walks the set as it is.
        let loaded = loch_config::load(args.config.as_deref())?;
        let p: WalkParams = args.params.apply(loaded.config.walk.params);
        let chosen = loch_config::load_param_sets(path)?.choose(&p);
        for param in WalkParam::ALL {
            if chosen.get(param) != p.get(param) {
                changes = changes
                    .with(param, chosen.get(param))
                    .with_context(|| format!("the set chosen from {}", path.display()))?;
            }
        }
    }
    let req = WalkRequest::from_request(
        1,
        monotonic_ns(),
        &loch_msg::Request::Walk { steps: args.steps, params: changes },
    );
    let node = node(&args.ipc)?;
    let before = latest_status(&node)?;
    if before.state() == Ok(PlannerState::Fault) {
        bail!("walk refused: the planner is in safe stop ({}); clear the fault first", before.last_fault());
    }
    let _publisher = send(&node, &req)?;
    // The planner answers in its status: the request it served last, refused (the reason in
    // last_fault) or taken.
    let start = Instant::now();
    let mut sub = node.subscriber::<PlannerStatus>(STATUS_SERVICE)?;
    while start.elapsed() < PEER_TIMEOUT {
        if let Some(s) = sub.try_latest()?
            && s.request_t_ns == req.t_ns
        {
            if s.request_refused != 0 {
                bail!("walk refused: {}", s.last_fault());
            }
            return Ok(match before.state() {
                Ok(PlannerState::Standing) => format!("walking: {} steps", args.steps),
                _ => "new walking parameters from the next phase boundary".to_string(),
            });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    bail!("the planner did not answer the walk request within {} s", PEER_TIMEOUT.as_secs())
}

/// `loch-ctrl stop`: the planner stops at the next double support, feet together.
pub fn stop(ipc: &IpcArgs, emergency: bool) -> anyhow::Result<String> {
    let node = node(ipc)?;
    latest_status(&node)?;
    let kind = if emergency { WalkKind::EmergencyStop } else { WalkKind::Stop };
    linger(send(&node, &WalkRequest::new(1, monotonic_ns(), kind))?);
    Ok(format!("{} sent", kind.name()))
}

/// `loch-ctrl clear-fault`.
pub fn clear_fault(ipc: &IpcArgs) -> anyhow::Result<String> {
    let node = node(ipc)?;
    latest_status(&node)?;
    linger(send(&node, &WalkRequest::new(1, monotonic_ns(), WalkKind::ClearFault))?);
    Ok("clear-fault sent".into())
}

/// The JSON of `loch-ctrl status --json`.
#[derive(Debug, Serialize)]
pub struct StatusJson {
    /// "standing", "walking", "stopping" or "fault".
    pub state: String,
    /// 1-4, 0 for start and stop.
    pub phase: u8,
    /// The base foot: "left" or "right".
    pub base_foot: String,
    /// Steps done in this walk.
    pub steps_done: u32,
    /// ZMP margin to the support polygon (m); null while unknown (no foot carries load).
    pub zmp_margin_m: Option<f64>,
    /// Commands waiting in the actuation's adaptive buffer.
    pub buffer_fill: u32,
    /// The actuation's current period (s).
    pub actuation_period_s: f64,
    /// The control loop's measured period jitter (s).
    pub period_jitter_s: f64,
    /// Control periods that missed their deadline.
    pub deadline_misses: u64,
    /// Why the last safe stop or refusal happened ("" if none).
    pub last_fault: String,
    /// Each running daemon's loop lateness since its start, by name (`loch-planner`, ...).
    pub loops: std::collections::BTreeMap<String, LoopJson>,
}

/// A daemon's loop lateness in `loch-ctrl status --json` (see `loch_msg::LoopHealth`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopJson {
    /// Iterations measured.
    pub iterations: u64,
    /// Median lateness (s).
    pub late_p50_s: f64,
    /// 99th percentile (s).
    pub late_p99_s: f64,
    /// 99.9th percentile (s).
    pub late_p999_s: f64,
    /// Largest (s).
    pub late_max_s: f64,
}

/// How long `loch-ctrl status` waits for the daemons' loop lateness (each publishes it every
/// `loch_runtime::HEALTH_PERIOD_NS`).
const HEALTH_WAIT: Duration = Duration::from_millis(150);

/// The latest loop lateness of each daemon that reports one within 0.15 s (returns
/// as soon as all four have).
pub fn loop_health(node: &loch_msg::IpcNode) -> anyhow::Result<std::collections::BTreeMap<String, LoopJson>> {
    let mut sub = node.subscriber::<loch_msg::LoopHealth>(loch_msg::HEALTH_SERVICE)?;
    let mut out = std::collections::BTreeMap::new();
    let start = Instant::now();
    while out.len() < loch_msg::Daemon::ALL.len() && start.elapsed() < HEALTH_WAIT {
        sub.try_recv_all(|h| {
            if let Ok(d) = h.daemon() {
                out.insert(
                    d.name().to_string(),
                    LoopJson {
                        iterations: h.iterations,
                        late_p50_s: h.late_p50_s,
                        late_p99_s: h.late_p99_s,
                        late_p999_s: h.late_p999_s,
                        late_max_s: h.late_max_s,
                    },
                );
            }
        })?;
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(out)
}

/// `loch-ctrl status`.
pub fn status(ipc: &IpcArgs, json: bool) -> anyhow::Result<String> {
    let node = node(ipc)?;
    let s = latest_status(&node)?;
    let loops = loop_health(&node)?;
    let out = StatusJson {
        state: s.state().map_or("?", |x| x.name()).to_string(),
        phase: s.phase,
        base_foot: loch_msg::Side::try_from(s.base_foot).map_or("?", |x| x.name()).to_string(),
        steps_done: s.steps_done,
        zmp_margin_m: s.zmp_margin(),
        buffer_fill: s.buffer_fill,
        actuation_period_s: s.actuation_period_s,
        period_jitter_s: s.period_jitter_s,
        deadline_misses: s.deadline_misses,
        last_fault: s.last_fault().to_string(),
        loops,
    };
    if json {
        return Ok(serde_json::to_string(&out)?);
    }
    let loops: String = out
        .loops
        .iter()
        .map(|(name, l)| {
            format!(
                "\n  {name:12} late p50 {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms over {} iterations",
                l.late_p50_s * 1e3,
                l.late_p99_s * 1e3,
                l.late_p999_s * 1e3,
                l.late_max_s * 1e3,
                l.iterations
            )
        })
        .collect();
    Ok(format!(
        "{} phase {} on the {} foot, {} steps done, ZMP margin {}, buffer {} at {:.5} s, jitter {:.6} s{}{loops}",
        out.state,
        out.phase,
        out.base_foot,
        out.steps_done,
        out.zmp_margin_m.map_or("unknown".to_string(), |m| format!("{m:.4} m")),
        out.buffer_fill,
        out.actuation_period_s,
        out.period_jitter_s,
        if out.last_fault.is_empty() { String::new() } else { format!(", last fault: {}", out.last_fault) }
    ))
}
