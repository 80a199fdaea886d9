//! `loch-ctrl record`: the live topics into an MCAP trace: `loch/sensor`, `loch/command`,
//! `loch/joint_state`, `loch/status`, `loch/walk`, and with [`RecordOptions::sim_state`]
//! (`--sim-state`) the simulator's ground truth `loch/sim/state`.

use anyhow::Context;
use loch_msg::{
    COMMAND_SERVICE, IpcConfig, JOINT_STATE_SERVICE, JointCommand, JointState, PlannerStatus, SENSOR_SERVICE,
    SIM_STATE_SERVICE, STATUS_SERVICE, SensorFrame, SimState, WALK_SERVICE, WalkRequest, monotonic_ns,
};
use loch_sim::records;
use loch_trace::{Record, Topic, TraceOptions, TraceWriter};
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
    /// Also record loch/sim/state, the simulated robot's ground truth (true ZMP, centre of
    /// mass, pelvis, penetration, fall). Only for the simulator (`loch-sim run`, `loch-ctrl sim
    /// up`): without the flag the service is not opened, so a recording on the robot creates
    /// no unused service.
    #[arg(long)]
    pub sim_state: bool,
    /// Where the daemons are.
    #[command(flatten)]
    pub ipc: crate::ops::IpcArgs,
}

/// How [`record_until`] records.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct RecordOptions {
    /// Stop after this long (s); `None`: until the stop flag is set or a termination signal
    /// arrives.
    pub seconds: Option<f64>,
    /// Also record `loch/sim/state`, the simulator's ground truth (the demo and the soak, which
    /// run the simulated robot, do). Off by default: the robot has no simulator, and
    /// subscribing would create the service.
    pub sim_state: bool,
    /// Which ticks carry the 3D view (`loch/viz/*`; with [`Self::sim_state`] the pelvis is the
    /// simulator's, else where the planned base foot and the joint angles put it).
    pub view: loch_sim::viz::ViewPace,
    /// The floor the simulated robot walks on, drawn in the 3D view (`None`: unknown).
    pub floor: Option<loch_sim::Floor>,
}

/// The 3D view's pace of the configuration `text` that a recording carries (`file` names it
/// in errors).
///
/// # Errors
/// A configuration [`loch_config::LochConfig::from_toml`] refuses.
pub fn view_pace(text: &str, file: &Path) -> anyhow::Result<loch_sim::viz::ViewPace> {
    Ok(loch_sim::viz::ViewPace::of(&loch_config::LochConfig::from_toml(text, file)?))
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
    /// Simulator ground-truth states among them (0 unless [`RecordOptions::sim_state`]).
    pub sim_states: u64,
    /// Messages the recorder missed: gaps in a publisher's sequence numbers (samples
    /// overwritten in a full queue before they were read) on the sensor, command, joint state,
    /// status and (when recorded) sim-state channels.
    pub lost: u64,
}

/// Records the live topics until `stop` is set or [`RecordOptions::seconds`] have passed;
/// `ready` is called once every subscriber is open (a recording started before the daemons
/// has each of their messages from the first on: the replay needs the planner's first tick).
pub fn record_until(
    ipc: &IpcConfig,
    out: &Path,
    urdf: &str,
    config_toml: &str,
    options: &RecordOptions,
    stop: &AtomicBool,
    ready: impl FnOnce(),
) -> anyhow::Result<Recorded> {
    let seconds = options.seconds;
    let node = loch_msg::open_node(ipc, &format!("loch-record-{}", std::process::id()))?;
    let mut topics = LiveTopics::open(&node, options.sim_state)?;
    let mut w = TraceWriter::create(out, TraceOptions { overwrite: true, ..TraceOptions::default() })
        .with_context(|| format!("creating {}", out.display()))?;
    w.attach("loch.urdf", "application/xml", urdf.as_bytes())?;
    w.attach("loch.toml", "application/toml", config_toml.as_bytes())?;
    // The 3D view: the pelvis from the simulator's ground truth with --sim-state, else from the
    // planned base foot. A URDF the view cannot draw costs the view, not the recording.
    let viz = match options.view.is_on().then(|| loch_sim::viz::Viz::from_urdf_str(urdf, "loch.urdf")) {
        Some(Ok(viz)) => Some(viz),
        Some(Err(e)) => {
            eprintln!("recording without the 3D view (loch/viz/*): {e}");
            None
        }
        None => None,
    };
    let mut view = viz.map(|viz| {
        let viz = match &options.floor {
            Some(floor) => viz.with_floor(floor),
            None => viz,
        };
        loch_sim::viz::LiveView::new(viz, options.view)
    });
    let mut n = Recorded::default();
    // The URDF for the 3D panel, once, before the first view.
    if view.is_some() {
        let data = urdf.to_string();
        let t = monotonic_ns();
        w.write(Topic::RobotDescription, t, t, &loch_trace::RobotDescriptionRecord { seq: 0, data })?;
        n.messages += 1;
    }
    ready();
    let start = Instant::now();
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
        // A record is made of a validated message: a code it holds is one (an error if not).
        let mut put = |w: &mut TraceWriter,
                       topic: Topic,
                       rec: Result<loch_trace::Record, loch_msg::InvalidCode>,
                       t: u64,
                       n: &mut Recorded| {
            if failed.is_none() {
                let written = match rec {
                    Ok(rec) => w.write(topic, log(t), t, &rec).context("writing the trace"),
                    Err(e) => Err(anyhow::anyhow!("a message on {}: {e}", topic.channel())),
                };
                failed = written.err();
            }
            n.messages += 1;
        };
        let mut newest_status = None;
        topics.drain(
            view.as_mut(),
            |topic, t, rec| {
                match topic {
                    Topic::Command => n.commands += 1,
                    Topic::Sensor => n.sensor += 1,
                    Topic::SimState => n.sim_states += 1,
                    _ => {}
                }
                put(&mut w, topic, rec, t, &mut n);
            },
            |st| newest_status = Some(*st),
        )?;
        // The 3D view at the pace, of the newest status of this pass.
        if let (Some(v), Some(st)) = (&mut view, newest_status)
            && let Some((frames, scene)) = v.status(&st, st.t_ns)
        {
            put(&mut w, Topic::Transforms, Ok(loch_trace::Record::Transforms(frames)), st.t_ns, &mut n);
            put(&mut w, Topic::Scene, Ok(loch_trace::Record::Scene(scene)), st.t_ns, &mut n);
        }
        if let Some(e) = failed.take() {
            return Err(e);
        }
        w.flush_due(monotonic_ns())?;
        std::thread::sleep(Duration::from_millis(1));
    }
    w.finish()?;
    n.lost = topics.lost();
    Ok(n)
}

/// The live topics, one subscriber each, as the recorder and the live view read them:
/// `loch/sensor`, `loch/command`, `loch/joint_state`, `loch/status`, `loch/walk`, `loch/log`,
/// and with `sim_state` the simulator's ground truth `loch/sim/state`.
pub struct LiveTopics {
    sensors: loch_msg::Subscriber<SensorFrame>,
    commands: loch_msg::Subscriber<JointCommand>,
    states: loch_msg::Subscriber<JointState>,
    statuses: loch_msg::Subscriber<PlannerStatus>,
    walks: loch_msg::Subscriber<WalkRequest>,
    logs: loch_msg::Subscriber<loch_msg::LogLine>,
    sim_states: Option<loch_msg::Subscriber<SimState>>,
}

impl LiveTopics {
    /// A subscriber on each topic (the ground truth's only with `sim_state`: on the robot the
    /// service would be created for nothing).
    ///
    /// # Errors
    /// A service or subscriber that cannot be opened.
    pub fn open(node: &loch_msg::IpcNode, sim_state: bool) -> Result<Self, loch_msg::IpcSetupError> {
        Ok(Self {
            sensors: node.subscriber(SENSOR_SERVICE)?,
            commands: node.subscriber(COMMAND_SERVICE)?,
            states: node.subscriber(JOINT_STATE_SERVICE)?,
            statuses: node.subscriber(STATUS_SERVICE)?,
            walks: node.subscriber(WALK_SERVICE)?,
            logs: node.subscriber(loch_msg::LOG_SERVICE)?,
            sim_states: if sim_state { Some(node.subscriber(SIM_STATE_SERVICE)?) } else { None },
        })
    }

    /// Every message waiting, each as its record to `each` (with its topic and its
    /// publisher's time) and each planner status to `status` too; the sensor frames, joint
    /// states and ground truths also feed `view`. The commands come first: the inputs a
    /// command names were published before it, so they are read in this pass or an earlier
    /// one, and a recording stopped here has them all. A record is made of a validated
    /// message: a code it holds is one (an error if not).
    ///
    /// # Errors
    /// A subscriber's receive error.
    pub fn drain(
        &mut self,
        mut view: Option<&mut loch_sim::viz::LiveView>,
        mut each: impl FnMut(Topic, u64, Result<Record, loch_msg::InvalidCode>),
        mut status: impl FnMut(&PlannerStatus),
    ) -> Result<(), loch_msg::IpcError> {
        self.commands
            .try_recv_all(|c| each(Topic::Command, c.t_ns, Ok(Record::Command(records::command(&c)))))?;
        self.sensors.try_recv_all(|f| {
            each(Topic::Sensor, f.t_ns, records::sensor(&f).map(Record::Sensor));
            if let Some(v) = view.as_deref_mut() {
                v.sensor(&f);
            }
        })?;
        self.states.try_recv_all(|j| {
            each(Topic::JointState, j.t_ns, Ok(Record::JointState(records::joint_state(&j))));
            if let Some(v) = view.as_deref_mut() {
                v.joint_state(&j);
            }
        })?;
        self.statuses.try_recv_all(|st| {
            each(Topic::Status, st.t_ns, records::status(&st).map(Record::Status));
            status(&st);
        })?;
        self.walks.try_recv_all(|r| each(Topic::Walk, r.t_ns, records::walk(&r).map(Record::Walk)))?;
        self.logs.try_recv_all(|l| each(Topic::Log, l.t_ns, records::log(&l).map(Record::Log)))?;
        if let Some(sub) = &mut self.sim_states {
            sub.try_recv_all(|s| {
                each(Topic::SimState, s.t_ns, Ok(Record::SimState(records::sim_state(&s))));
                if let Some(v) = view.as_deref_mut() {
                    v.sim_state(&s);
                }
            })?;
        }
        Ok(())
    }

    /// Messages the publishers sent that these subscribers missed (gaps in `seq`).
    #[must_use]
    pub fn lost(&self) -> u64 {
        self.sensors.counters().seq_gaps
            + self.commands.counters().seq_gaps
            + self.states.counters().seq_gaps
            + self.statuses.counters().seq_gaps
            + self.walks.counters().seq_gaps
            + self.logs.counters().seq_gaps
            + self.sim_states.as_ref().map_or(0, |s| s.counters().seq_gaps)
    }
}

/// A recording in a thread of its own, every subscriber open when this returns: started before
/// the daemons, it has their messages from the first on.
///
/// # Errors
/// The recorder's, when it stopped before its subscribers were open.
fn start_recording(
    ipc: &IpcConfig,
    out: PathBuf,
    urdf: String,
    config_toml: String,
    options: RecordOptions,
    stop: Arc<AtomicBool>,
) -> anyhow::Result<std::thread::JoinHandle<anyhow::Result<Recorded>>> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let ipc = ipc.clone();
    let handle = std::thread::spawn(move || {
        record_until(&ipc, &out, &urdf, &config_toml, &options, &stop, move || {
            let _ = ready_tx.send(());
        })
    });
    if ready_rx.recv().is_err() {
        // The sender is gone without a word: the recorder stopped while opening.
        return match handle.join() {
            Ok(Err(e)) => Err(e.context("starting the recorder")),
            Ok(Ok(_)) => anyhow::bail!("the recorder stopped before it was ready"),
            Err(_) => anyhow::bail!("the recorder thread panicked while starting"),
        };
    }
    Ok(handle)
}

/// The simulated robot of `spec` started with every topic recorded into `trace` (its ground
/// truth too) from before the daemons start, so the trace holds the planner's every tick and
/// replays bit for bit. `stop` ends the recording; a robot that does not come up stops it.
///
/// # Errors
/// The recorder's or [`crate::sim::start`]'s.
pub fn start_recorded(
    spec: &crate::sim::Spec,
    trace: PathBuf,
    urdf: String,
    config_toml: String,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<(crate::sim::Daemons, std::thread::JoinHandle<anyhow::Result<Recorded>>)> {
    let file = Path::new("the simulated robot's configuration");
    let config = loch_config::LochConfig::from_toml(&config_toml, file)?;
    let params = config.walk.params;
    // The floor as the simulated robot places it (`loch-sim run`, from the same configuration).
    let floor = loch_sim::Floor::by_name(&spec.floor, params.step_length_m, params.step_width_m)?;
    let options = RecordOptions {
        seconds: None,
        sim_state: true,
        view: loch_sim::viz::ViewPace::of(&config),
        floor: Some(floor),
    };
    let recorder = start_recording(&spec.ipc, trace, urdf, config_toml, options, stop.clone())?;
    match crate::sim::start(spec) {
        Ok(daemons) => Ok((daemons, recorder)),
        Err(e) => {
            stop.store(true, Ordering::Relaxed);
            let _ = recorder.join();
            Err(e)
        }
    }
}

/// `loch-ctrl record`.
pub fn run(args: &RecordArgs) -> anyhow::Result<String> {
    let ipc = IpcConfig::resolve(args.ipc.ipc_prefix.as_deref(), args.ipc.ipc_root.as_deref())?;
    let urdf = crate::urdf_text(args.urdf.as_deref())?;
    let (config, file) = match &args.config {
        Some(p) => {
            (std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?, p.clone())
        }
        None => (loch_config::DEFAULT_TOML.to_string(), PathBuf::from("<built-in configs/loch.toml>")),
    };
    let view = view_pace(&config, &file)?;
    let stop = Arc::new(AtomicBool::new(false));
    let options = RecordOptions { seconds: args.seconds, sim_state: args.sim_state, view, floor: None };
    let ready = || eprintln!("recording every topic to {}", args.out.display());
    let n = record_until(&ipc, &args.out, &urdf, &config, &options, &stop, ready)?;
    let sim = if args.sim_state { format!(", {} sim states", n.sim_states) } else { String::new() };
    Ok(format!(
        "{} messages ({} sensor frames, {} commands{sim}) written to {}; {} missed",
        n.messages,
        n.sensor,
        n.commands,
        args.out.display(),
        n.lost
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_msg::PlannerState;
    use loch_msg::iceoryx2::prelude::{MessagingPattern, Service as _, ServiceName, ipc};
    use loch_trace::SimStateRecord;

    fn sim_state(seq: u64) -> SimState {
        SimState {
            seq,
            t_ns: 5_000 + seq,
            zmp_w_m: [0.01, -0.02],
            com_w_m: [0.0, 0.01, 0.8],
            pelvis_w_m: [0.0, -0.0, 0.72],
            zmp_margin_m: 0.03,
            penetration_m: 0.001,
            max_penetration_m: 0.002,
            ..SimState::default()
        }
    }

    #[test]
    fn sim_states_become_records() {
        let r = records::sim_state(&sim_state(3));
        let expected = SimStateRecord {
            seq: 3,
            t_ns: 5_003,
            zmp_w_m: [0.01, -0.02],
            com_w_m: [0.0, 0.01, 0.8],
            pelvis_w_m: [0.0, -0.0, 0.72],
            zmp_margin_m: 0.03,
            penetration_m: 0.001,
            max_penetration_m: 0.002,
            fallen: false,
            fall: None,
        };
        assert_eq!(r, expected);
        let mut fell = sim_state(4);
        fell.set_fall("left foot 5.2 mm into the floor");
        let r = records::sim_state(&fell);
        assert!(r.fallen);
        assert_eq!(r.fall.as_deref(), Some("left foot 5.2 mm into the floor"));
        // Fallen without a reason: no text, still fallen.
        let r = records::sim_state(&SimState { fallen: 1, ..sim_state(5) });
        assert!(r.fallen && r.fall.is_none(), "{r:?}");
    }

    /// Whether the service exists now on `node`'s iceoryx2 configuration.
    fn service_exists(node: &loch_msg::IpcNode, service: &str) -> bool {
        let name = ServiceName::new(service).expect("service name");
        ipc::Service::does_exist(&name, node.iceoryx2().config(), MessagingPattern::PublishSubscribe)
            .expect("service lookup")
    }

    /// Waits (at most 20 s, so that a broken recorder fails instead of hanging) until `f`.
    fn wait_for(what: &str, mut f: impl FnMut() -> bool) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while !f() {
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Records on an isolated iceoryx2 set-up while this test publishes the planner's status
    /// and (when the recorder takes it) the simulator's state; returns what was recorded, the
    /// trace, its sim states, and whether `loch/sim/state` existed before this test's
    /// publisher made it.
    fn record_with(
        tag: &str,
        sim_state_on: bool,
    ) -> (Recorded, loch_trace::TraceReader, Vec<SimStateRecord>, bool) {
        let ipc = loch_msg::IsolatedIpc::new(tag);
        let dir = std::env::temp_dir().join(format!("loch-ctrl-record-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let out = dir.join("t.mcap");
        let stop = Arc::new(AtomicBool::new(false));
        let recorder = {
            let (config, out, stop) = (ipc.config().clone(), out.clone(), stop.clone());
            let view = loch_sim::viz::ViewPace::new(200.0, 200.0);
            let options = RecordOptions { seconds: Some(60.0), sim_state: sim_state_on, view, floor: None };
            std::thread::spawn(move || {
                record_until(&config, &out, "<robot name=\"t\"/>", "", &options, &stop, || ())
            })
        };
        let node = loch_msg::open_node(&ipc, "record-test").expect("node");
        let mut status = node.publisher::<PlannerStatus>(STATUS_SERVICE).expect("status publisher");
        let mut seq = 0;
        // The recorder is up once its status subscriber takes a sample.
        wait_for("the recorder's subscriber", || {
            seq += 1;
            let s = PlannerStatus {
                seq,
                t_ns: seq,
                state: PlannerState::Standing.code(),
                base_foot: loch_msg::Side::Left.code(),
                actuation_period_s: 0.005,
                ..PlannerStatus::default()
            };
            status.publish_copy(&s).expect("publish") > 0
        });
        let existed = if sim_state_on {
            wait_for("the recorder's sim-state subscriber", || service_exists(&node, SIM_STATE_SERVICE));
            let mut states = node.publisher::<SimState>(SIM_STATE_SERVICE).expect("sim-state publisher");
            let mut k = 0;
            wait_for("a sim state delivered", || {
                k += 1;
                states.publish_copy(&sim_state(k)).expect("publish") > 0
            });
            for _ in 0..40 {
                k += 1;
                let mut s = sim_state(k);
                if k % 10 == 0 {
                    s.set_fall("ZMP outside the support polygon for 0.300 s");
                }
                states.publish_copy(&s).expect("publish");
                std::thread::sleep(Duration::from_millis(2));
            }
            true
        } else {
            // Give the recorder time to open whatever it opens, then look.
            std::thread::sleep(Duration::from_millis(200));
            service_exists(&node, SIM_STATE_SERVICE)
        };
        std::thread::sleep(Duration::from_millis(100));
        stop.store(true, Ordering::Relaxed);
        let recorded = recorder.join().expect("recorder thread").expect("recording");
        let reader = loch_trace::TraceReader::open(&out).expect("trace");
        reader.require_complete().expect("complete");
        let states = reader
            .messages()
            .expect("messages")
            .filter_map(|m| m.expect("decodes").record.as_sim_state().cloned())
            .collect();
        drop(node);
        std::fs::remove_dir_all(&dir).ok();
        (recorded, reader, states, existed)
    }

    #[test]
    fn the_recorder_takes_sim_states_only_when_asked() {
        let (n, trace, states, existed) = record_with("rec_off", false);
        assert!(states.is_empty());
        assert!(!existed, "without sim_state the recorder opened loch/sim/state");
        assert_eq!(n.sim_states, 0);
        assert!(trace.channel(Topic::SimState).is_none());
        assert!(trace.channel(Topic::Status).is_some_and(|c| c.message_count > 0));

        let (n, trace, states, _) = record_with("rec_on", true);
        assert!(n.sim_states >= 40, "{n:?}");
        assert_eq!(n.lost, 0, "{n:?}");
        let channel = trace.channel(Topic::SimState).expect("a loch/sim/state channel");
        assert_eq!((channel.message_count, channel.schema_name.as_str()), (n.sim_states, "loch.SimState"));
        assert_eq!(states.len() as u64, n.sim_states);
        assert!(states.windows(2).all(|w| w[1].seq == w[0].seq + 1), "gap-free");
        let fell: Vec<&SimStateRecord> = states.iter().filter(|s| s.fallen).collect();
        assert_eq!(fell.len(), 4);
        assert!(fell.iter().all(|s| s.seq % 10 == 0 && s.fall.as_deref().is_some_and(|f| f.contains("ZMP"))));
        assert_eq!(states.last().map(|s| s.pelvis_w_m[1].to_bits()), Some((-0.0f64).to_bits()));
    }
}
