//! `loch-ctrl view`: the running robot live in Foxglove, over Foxglove's WebSocket protocol
//! (`foxglove.sdk.v1`, the protocol's current name). A subscriber process like `record`, at
//! `SCHED_IDLE`, so that it takes the CPU only when no daemon wants it (on a small machine a
//! viewer still costs the planner some lateness: the README's benchmark table); it serves the
//! channels a trace carries, with the same names, schemas and
//! JSON (`loch/status`, `loch/sensor`, ... and the 3D view `loch/viz/transforms`,
//! `loch/viz/scene`, `/robot_description`), the view at every planner status (the control
//! rate). A message is encoded only for a channel some viewer subscribed to.

use anyhow::Context;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, PartialMetadata, RawChannel, Schema, WebSocketServer};
use loch_msg::{IpcConfig, monotonic_ns};
use loch_sim::viz::{LiveView, ViewPace, Viz};
use loch_trace::{Record, RecordKind, Topic};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The port Foxglove's app connects to by default.
pub const DEFAULT_PORT: u16 = 8765;

/// Options of `loch-ctrl view`.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// The TCP port to serve on (0: any free port, printed when serving).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// The address to serve on: the loopback by default; `0.0.0.0` for a viewer on another
    /// machine (the protocol has no authentication: only on a trusted network).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Stop after this long (s); without it, serve until interrupted (Ctrl-C, SIGTERM).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// The robot's URDF (default: the nominal model).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// The floor the simulated robot walks on, drawn in the 3D view: flat, hump, steps, slope
    /// or a height-map CSV file (default: none drawn).
    #[arg(long)]
    pub floor: Option<String>,
    /// The configuration whose walking parameters place the floor, as the simulated robot's,
    /// and whose `[view] cpus` the view runs on (default: the built-in configs/loch.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also serve loch/sim/state, the simulated robot's ground truth, which then places the
    /// pelvis in the 3D view (else the planned base foot and the joint angles do). Only for
    /// the simulator (`loch-ctrl sim up`): without the flag the service is not opened.
    #[arg(long)]
    pub sim_state: bool,
    /// Where the daemons are.
    #[command(flatten)]
    pub ipc: crate::ops::IpcArgs,
}

/// How [`serve`] serves.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    /// The address and port to bind (port 0: any free one).
    pub host: String,
    /// The port.
    pub port: u16,
    /// Stop after this long (s); `None`: until the stop flag or a termination signal.
    pub seconds: Option<f64>,
    /// Serve the simulator's ground truth, which places the pelvis in the 3D view.
    pub sim_state: bool,
    /// The floor to draw.
    pub floor: Option<loch_sim::Floor>,
    /// The CPUs to run on (`[view] cpus`); empty: all.
    pub cpus: Vec<usize>,
}

/// What a [`serve`] sent.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Served {
    /// Messages received from the daemons.
    pub received: u64,
    /// Views (frame transforms and a scene) built for a subscribed viewer.
    pub views: u64,
    /// Messages the daemons published that this process missed.
    pub lost: u64,
}

/// Sets a flag when a viewer subscribes, so that the loop sends what it otherwise sends once
/// (the URDF) or once a second (the fixed frames, the soles) at once.
struct Joined(Arc<AtomicBool>);

impl ServerListener for Joined {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// The Foxglove channel of a LOCH topic: its name, `json`, its JSON schema.
fn channel(ctx: &Arc<foxglove::Context>, topic: Topic) -> anyhow::Result<Arc<RawChannel>> {
    let kind: RecordKind = topic.kind();
    ChannelBuilder::new(topic.channel())
        .message_encoding(loch_trace::MESSAGE_ENCODING)
        .schema(Schema::new(kind.schema_name(), loch_trace::SCHEMA_ENCODING, kind.schema().as_bytes()))
        .context(ctx)
        .build_raw()
        .with_context(|| format!("the Foxglove channel {topic}"))
}

/// The wall clock (ns since the Unix epoch) less the monotonic clock: Foxglove shows live
/// data on the wall clock, the daemons stamp their messages on the monotonic one.
fn wall_offset_ns() -> u64 {
    let wall = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    u64::try_from(wall.as_nanos()).unwrap_or(u64::MAX).saturating_sub(monotonic_ns())
}

/// Serves the live view until `stop`, `options.seconds` or a termination signal; calls `ready`
/// with the bound port once the server listens and every subscriber is open.
///
/// # Errors
/// The subscribers', the server's (a port in use, an address that does not parse), a URDF
/// the view cannot draw.
pub fn serve(
    ipc: &IpcConfig,
    urdf: &str,
    options: &ViewOptions,
    stop: &AtomicBool,
    ready: impl FnOnce(u16),
) -> anyhow::Result<Served> {
    // The daemons first: this process (and the server's threads, which inherit it) takes the
    // CPU only when no daemon wants it (SCHED_IDLE; on the robot the daemons run SCHED_FIFO
    // and come first anyway).
    if let Err(errno) = loch_runtime::realtime::run_when_idle() {
        eprintln!("the live view runs at the normal priority: SCHED_IDLE refused, errno {errno}");
    }
    // Away from the daemons' CPUs, where it delays no control loop at all.
    let settings =
        loch_runtime::realtime::RealtimeSettings { cpus: options.cpus.clone(), ..Default::default() };
    let rt = loch_runtime::realtime::apply(&settings);
    rt.applied.iter().for_each(|a| eprintln!("the live view: {a}"));
    rt.warnings.iter().for_each(|w| eprintln!("the live view: {w}"));
    let node = loch_msg::open_node(ipc, &format!("loch-view-{}", std::process::id()))?;
    let mut live = crate::record::LiveTopics::open(&node, options.sim_state)?;
    // The pelvis from the ground truth where there is one, else from the planned base foot.
    let mut viz = Viz::from_urdf_str(urdf, "loch.urdf").context("the URDF of the 3D view")?;
    if let Some(floor) = &options.floor {
        viz = viz.with_floor(floor);
    }
    let mut view = LiveView::new(viz, ViewPace::every_tick());

    let ctx = foxglove::Context::new();
    let mut topics = vec![
        Topic::Sensor,
        Topic::Command,
        Topic::JointState,
        Topic::Status,
        Topic::Walk,
        Topic::Transforms,
        Topic::Scene,
        Topic::RobotDescription,
        Topic::Log,
    ];
    if options.sim_state {
        topics.push(Topic::SimState);
    }
    let channels: Vec<(Topic, Arc<RawChannel>)> =
        topics.into_iter().map(|t| Ok((t, channel(&ctx, t)?))).collect::<anyhow::Result<_>>()?;
    let find = |topic: Topic| channels.iter().find(|(t, _)| *t == topic).map(|(_, c)| c.clone());
    let joined = Arc::new(AtomicBool::new(false));
    let server = WebSocketServer::new()
        .name("loch")
        .context(&ctx)
        .bind(options.host.clone(), options.port)
        .listener(Arc::new(Joined(joined.clone())))
        .start_blocking()
        .with_context(|| format!("serving on {}:{}", options.host, options.port))?;
    ready(server.port());

    let offset_ns = wall_offset_ns();
    let description = serde_json::to_vec(&Record::RobotDescription(loch_trace::RobotDescriptionRecord {
        seq: 0,
        data: urdf.to_string(),
    }))?;
    let start = Instant::now();
    let mut n = Served::default();
    let mut status_list = Vec::with_capacity(64);
    // The first message that could not be encoded (a code that is not one): ends the view.
    let failed: std::cell::RefCell<Option<anyhow::Error>> = std::cell::RefCell::new(None);
    // Encodes a record for the viewers of its topic, stamped on the wall clock; nothing when
    // none subscribed.
    let send = |topic: Topic, t_ns: u64, record: Result<Record, loch_msg::InvalidCode>| {
        let Some(ch) = find(topic) else { return };
        if !ch.has_sinks() {
            return;
        }
        match record.map_err(anyhow::Error::from).and_then(|r| Ok(serde_json::to_vec(&r)?)) {
            Ok(json) => {
                ch.log_with_meta(&json, PartialMetadata::with_log_time(t_ns.saturating_add(offset_ns)))
            }
            Err(e) => {
                failed.borrow_mut().get_or_insert(e.context(format!("a message on {topic}")));
            }
        }
    };
    while !stop.load(Ordering::Relaxed) && options.seconds.is_none_or(|s| start.elapsed().as_secs_f64() < s) {
        if node.wait(Duration::ZERO).is_err() {
            break;
        }
        if joined.swap(false, Ordering::Relaxed) {
            view.resend_fixed();
            if let Some(ch) = find(Topic::RobotDescription) {
                let t_ns = monotonic_ns().saturating_add(offset_ns);
                ch.log_with_meta(&description, PartialMetadata::with_log_time(t_ns));
            }
        }
        status_list.clear();
        live.drain(
            Some(&mut view),
            |topic, t_ns, record| {
                n.received += 1;
                // A log line on the wall clock, as the view's other stamps.
                let record = record.map(|r| match r {
                    Record::Log(mut l) => {
                        l.timestamp = loch_trace::FoxgloveTime::from_ns(t_ns.saturating_add(offset_ns));
                        Record::Log(l)
                    }
                    other => other,
                });
                send(topic, t_ns, record);
            },
            |st| status_list.push(*st),
        )?;
        // The view at every status, on the wall clock, while a viewer looks.
        let watched =
            [Topic::Transforms, Topic::Scene].iter().any(|t| find(*t).is_some_and(|c| c.has_sinks()));
        if watched {
            for st in &status_list {
                if let Some((frames, scene)) = view.status(st, st.t_ns.saturating_add(offset_ns)) {
                    n.views += 1;
                    send(Topic::Transforms, st.t_ns, Ok(Record::Transforms(frames)));
                    send(Topic::Scene, st.t_ns, Ok(Record::Scene(scene)));
                }
            }
        }
        if let Some(e) = failed.borrow_mut().take() {
            return Err(e);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // Closes the connections and waits for the server to let go of the port.
    server.stop().wait_blocking();
    n.lost = live.lost();
    Ok(n)
}

/// `loch-ctrl view`.
pub fn run(args: &ViewArgs) -> anyhow::Result<String> {
    // The server's own warnings (a slow viewer's dropped messages) on stderr.
    loch_runtime::init_logging();
    let ipc = IpcConfig::resolve(args.ipc.ipc_prefix.as_deref(), args.ipc.ipc_root.as_deref())?;
    let urdf = crate::urdf_text(args.urdf.as_deref())?;
    let config = loch_config::load(args.config.as_deref())?.config;
    let floor = match &args.floor {
        Some(name) => {
            let params = config.walk.params;
            Some(loch_sim::Floor::by_name(name, params.step_length_m, params.step_width_m)?)
        }
        None => None,
    };
    let options = ViewOptions {
        host: args.host.clone(),
        port: args.port,
        seconds: args.seconds,
        sim_state: args.sim_state,
        floor,
        cpus: config.view.cpus(),
    };
    let stop = AtomicBool::new(false);
    let host = args.host.clone();
    let ready = |port| eprintln!("serving the live view on ws://{host}:{port} (Foxglove: Open connection)");
    let n = serve(&ipc, &urdf, &options, &stop, ready)?;
    Ok(format!("{} messages received, {} views built, {} missed", n.received, n.views, n.lost))
}
