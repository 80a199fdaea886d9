//! `loch-ctrl soak`: the simulated robot walking for a long time (10 minutes by default) with
//! scheduling jitter injected, checked for buffer underruns, memory growth and trace loss.
//!
//! The jitter comes from busy threads of this process that compete with the daemons for the
//! CPUs in random bursts (each spins for up to `--jitter-ms`, then sleeps up to twice that), so
//! the daemons are woken late as on a loaded machine. Every 10 s the resident memory of each
//! daemon, the actuation's underrun count and the planner's state are sampled. At the end the
//! trace is read back and every channel checked for gaps in its sequence numbers.

use anyhow::{Context, bail};
use loch_msg::{
    IpcConfig, JointState, PlannerState, PlannerStatus, SimState, WalkKind, WalkRequest, monotonic_ns,
};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Options of `loch-ctrl soak`.
#[derive(Debug, clap::Args)]
pub struct SoakArgs {
    /// How long to walk (min).
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Busy threads that inject the scheduling jitter (0: none).
    #[arg(long, default_value_t = 1)]
    pub jitter_threads: usize,
    /// Longest burst of a jitter thread (ms).
    #[arg(long, default_value_t = 4.0)]
    pub jitter_ms: f64,
    /// Memory growth of a daemon between the first sample after the warm-up and the last
    /// that fails the soak (KiB).
    #[arg(long, default_value_t = 1024)]
    pub max_growth_kib: u64,
    /// Where to write soak.json, trace.mcap and the daemons' logs.
    #[arg(long, default_value = "out/soak")]
    pub out: PathBuf,
    /// Configuration file (default: the built-in configs/sim.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// One sample of the run.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Since the walk started (s).
    pub t_s: f64,
    /// Resident memory per daemon (KiB).
    pub rss_kib: BTreeMap<String, u64>,
    /// Buffer underruns since the walk started.
    pub buffer_underruns: u64,
    /// Planner deadline misses since it started.
    pub deadline_misses: u64,
    /// The planner's control period jitter (s).
    pub period_jitter_s: f64,
    /// Steps done.
    pub steps_done: u32,
}

/// `soak.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Whether every check passed.
    pub passed: bool,
    /// The checks that failed.
    pub failures: Vec<String>,
    /// Walking time (s).
    pub walked_s: f64,
    /// Steps done.
    pub steps_done: u32,
    /// Buffer underruns while walking.
    pub buffer_underruns: u64,
    /// Planner deadline misses while walking.
    pub deadline_misses: u64,
    /// The largest period jitter the planner reported (s).
    pub max_period_jitter_s: f64,
    /// Per daemon: resident memory after the warm-up and at the end (KiB), and the peak.
    pub memory_kib: BTreeMap<String, (u64, u64, u64)>,
    /// Messages the recorder wrote.
    pub trace_messages: u64,
    /// Messages the recorder missed (sequence gaps seen live).
    pub trace_missed_live: u64,
    /// Sequence gaps per channel in the trace as read back.
    pub trace_gaps: BTreeMap<String, u64>,
    /// Messages read back from the trace.
    pub trace_read_back: u64,
    /// The deepest any foot went into the floor (m, the simulator's ground truth).
    pub max_penetration_m: f64,
    /// Each daemon's loop lateness since its start, at the end of the walk.
    pub loops: BTreeMap<String, crate::ops::LoopJson>,
    /// The trace replayed through the planning core: every command bit for bit.
    pub replay: Option<loch_sim::trace::ReplayReport>,
    /// The samples.
    pub samples: Vec<Sample>,
}

/// The warm-up before the memory baseline (s): start-up allocations are done by then.
const WARM_UP_S: f64 = 30.0;
/// How often the run is sampled.
const SAMPLE_EVERY: Duration = Duration::from_secs(10);

/// `/proc/<pid>/status` field `key` (kB), if the process exists.
pub fn proc_kib(pid: u32, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
}

/// CPU time `pid` has used so far (s): the first field of `/proc/<pid>/schedstat`, in ns, if
/// the process exists.
pub fn proc_cpu_s(pid: u32) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// A small xorshift generator for the jitter threads.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn jitter_thread(seed: u64, max_ms: f64, stop: &AtomicBool) {
    let mut rng = Rng(seed | 1);
    while !stop.load(Ordering::Relaxed) {
        let burst = Duration::from_secs_f64(rng.unit() * max_ms * 1e-3);
        let start = Instant::now();
        while start.elapsed() < burst {
            std::hint::spin_loop();
        }
        std::thread::sleep(Duration::from_secs_f64(rng.unit() * 2.0 * max_ms * 1e-3));
    }
}

/// Sequence gaps per channel of a trace, and the number of messages read.
///
/// # Errors
/// The trace cannot be read.
pub fn trace_gaps(path: &Path) -> anyhow::Result<(BTreeMap<String, u64>, u64)> {
    let reader = loch_trace::TraceReader::open(path)?;
    reader.require_complete()?;
    let mut last: BTreeMap<String, u32> = BTreeMap::new();
    let mut gaps: BTreeMap<String, u64> = BTreeMap::new();
    let mut n = 0;
    for m in reader.messages()? {
        let m = m?;
        n += 1;
        if !m.topic.counts_one_publisher() {
            continue;
        }
        let name = m.topic.to_string();
        let gap = gaps.entry(name.clone()).or_insert(0);
        if let Some(prev) = last.insert(name, m.sequence)
            && m.sequence != prev.wrapping_add(1)
        {
            *gap += 1;
        }
    }
    Ok((gaps, n))
}

/// Runs the soak; returns the report (also written to `soak.json`).
pub fn run(args: &SoakArgs) -> anyhow::Result<String> {
    if !(args.minutes > 0.0 && args.minutes.is_finite()) {
        bail!("--minutes {}: expected a positive number", args.minutes);
    }
    if !(0.0..=50.0).contains(&args.jitter_ms) {
        bail!("--jitter-ms {}: expected 0..=50", args.jitter_ms);
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let config_file = crate::sim::write_config(args.config.as_deref(), &args.out)?;
    let prefix = format!("loch_soak_{}_", std::process::id());
    let root = std::env::temp_dir().join(format!("loch-soak-{}", std::process::id()));
    let ipc = IpcConfig::new(prefix, root.clone())?;
    let spec = crate::sim::Spec::in_dir("flat", loch_sim::Engine::Kinematic, &args.out, ipc.clone(), false)?;
    let stop = Arc::new(AtomicBool::new(false));
    // Every topic recorded (the ground truth too) from before the daemons start.
    let (daemons, recorder) = crate::record::start_recorded(
        &spec,
        args.out.join("trace.mcap"),
        std::fs::read_to_string(args.out.join("loch.urdf"))?,
        std::fs::read_to_string(&config_file)?,
        &stop,
    )?;
    let pids = daemons.pids();
    let jitter: Vec<_> = (0..args.jitter_threads)
        .map(|k| {
            let (stop, max_ms) = (stop.clone(), args.jitter_ms);
            std::thread::spawn(move || jitter_thread(0x9E37_79B9 + k as u64, max_ms, &stop))
        })
        .collect();
    let node = crate::ops::node_for(&ipc)?;
    let mut status = node.subscriber::<PlannerStatus>(loch_msg::STATUS_SERVICE)?;
    let mut joints = node.subscriber::<JointState>(loch_msg::JOINT_STATE_SERVICE)?;
    let mut truth = node.subscriber::<SimState>(loch_msg::SIM_STATE_SERVICE)?;
    std::thread::sleep(Duration::from_millis(300));
    crate::ops::request(&node, &WalkRequest::walk(1, monotonic_ns(), 0))?;
    let walk_start = Instant::now();
    let duration = Duration::from_secs_f64(args.minutes * 60.0);
    let mut failures = Vec::new();
    let mut samples: Vec<Sample> = Vec::new();
    let mut last_status: Option<PlannerStatus> = None;
    let mut last_joints: Option<JointState> = None;
    let mut underruns_at_start = None;
    let mut misses_at_start = None;
    let mut max_jitter = 0.0f64;
    let mut max_penetration_m = 0.0f64;
    let mut next_sample = Instant::now() + SAMPLE_EVERY;
    while walk_start.elapsed() < duration {
        if let Some(s) = status.try_latest()? {
            misses_at_start.get_or_insert(s.deadline_misses);
            if s.state() == Ok(PlannerState::Fault) {
                failures.push(format!(
                    "safe stop after {:.1} s: {}",
                    walk_start.elapsed().as_secs_f64(),
                    s.last_fault()
                ));
                break;
            }
            max_jitter = max_jitter.max(s.period_jitter_s);
            last_status = Some(s);
        }
        if let Some(j) = joints.try_latest()? {
            underruns_at_start.get_or_insert(j.buffer_underruns);
            last_joints = Some(j);
        }
        if let Some(t) = truth.try_latest()? {
            max_penetration_m = max_penetration_m.max(t.max_penetration_m);
            if t.fallen == 1 {
                failures.push(format!(
                    "fell after {:.1} s: {}",
                    walk_start.elapsed().as_secs_f64(),
                    t.fall()
                ));
                break;
            }
        }
        if Instant::now() >= next_sample {
            next_sample += SAMPLE_EVERY;
            let rss_kib =
                pids.iter().filter_map(|(n, p)| Some((n.to_string(), proc_kib(*p, "VmRSS:")?))).collect();
            let sample = Sample {
                t_s: walk_start.elapsed().as_secs_f64(),
                rss_kib,
                buffer_underruns: last_joints
                    .map_or(0, |j| j.buffer_underruns - underruns_at_start.unwrap_or(j.buffer_underruns)),
                deadline_misses: last_status
                    .map_or(0, |s| s.deadline_misses - misses_at_start.unwrap_or(s.deadline_misses)),
                period_jitter_s: last_status.map_or(0.0, |s| s.period_jitter_s),
                steps_done: last_status.map_or(0, |s| s.steps_done),
            };
            eprintln!(
                "soak {:6.0} s  steps {:5}  underruns {}  deadline misses {}  jitter {:.4} s  rss {:?} KiB",
                sample.t_s,
                sample.steps_done,
                sample.buffer_underruns,
                sample.deadline_misses,
                sample.period_jitter_s,
                sample.rss_kib
            );
            samples.push(sample);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let walked_s = walk_start.elapsed().as_secs_f64();
    let loops = crate::ops::loop_health(&node).unwrap_or_else(|e| {
        failures.push(format!("no loop lateness from the daemons: {e:#}"));
        BTreeMap::new()
    });
    let _ = crate::ops::request(&node, &WalkRequest::new(2, monotonic_ns(), WalkKind::Stop));
    std::thread::sleep(Duration::from_secs(3));
    let peaks: BTreeMap<String, u64> =
        pids.iter().filter_map(|(n, p)| Some((n.to_string(), proc_kib(*p, "VmHWM:")?))).collect();
    stop.store(true, Ordering::Relaxed);
    for j in jitter {
        let _ = j.join();
    }
    let recorded = recorder.join().map_err(|_| anyhow::anyhow!("the recorder thread failed"))??;
    drop(daemons);
    drop((status, joints, truth));
    drop(node);
    let _ = std::fs::remove_dir_all(&root);

    let (trace_gaps, read_back) = trace_gaps(&args.out.join("trace.mcap"))?;
    // The whole recording, run again through the planning core.
    let replay = match loch_sim::trace::replay(&args.out.join("trace.mcap"), None, None) {
        Ok(r) => {
            if let Some(m) = &r.missing {
                failures.push(format!("the trace does not replay: {m}"));
            }
            if let Some(t) = r.first_divergence_t_s {
                failures.push(format!(
                    "the replay differs from {t:.6} s on by up to {} rad",
                    r.max_deviation_rad
                ));
            }
            Some(r)
        }
        Err(e) => {
            failures.push(format!("the trace does not replay: {e}"));
            None
        }
    };
    let last = samples.last().cloned();
    let baseline = samples.iter().find(|s| s.t_s >= WARM_UP_S).or(samples.first()).cloned();
    let mut memory_kib = BTreeMap::new();
    if let (Some(b), Some(l)) = (&baseline, &last) {
        for (name, first) in &b.rss_kib {
            let end = l.rss_kib.get(name).copied().unwrap_or(0);
            memory_kib.insert(name.clone(), (*first, end, peaks.get(name).copied().unwrap_or(0)));
            if end > first + args.max_growth_kib {
                failures.push(format!("{name} grew from {first} KiB to {end} KiB"));
            }
        }
    }
    let buffer_underruns = last.as_ref().map_or(0, |s| s.buffer_underruns);
    if buffer_underruns > 0 {
        failures.push(format!("{buffer_underruns} buffer underrun(s)"));
    }
    if recorded.lost > 0 {
        failures.push(format!("the recorder missed {} message(s)", recorded.lost));
    }
    if read_back != recorded.messages {
        failures.push(format!("{} messages written, {read_back} read back", recorded.messages));
    }
    for (channel, gaps) in &trace_gaps {
        if *gaps > 0 {
            failures.push(format!("{gaps} sequence gap(s) on {channel} in the trace"));
        }
    }
    let report = SoakReport {
        passed: failures.is_empty(),
        failures,
        walked_s,
        steps_done: last_status.map_or(0, |s| s.steps_done),
        buffer_underruns,
        deadline_misses: last.as_ref().map_or(0, |s| s.deadline_misses),
        max_period_jitter_s: max_jitter,
        memory_kib,
        trace_messages: recorded.messages,
        trace_missed_live: recorded.lost,
        trace_gaps,
        trace_read_back: read_back,
        max_penetration_m,
        loops,
        replay,
        samples,
    };
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(args.out.join("soak.json"), &json).context("writing soak.json")?;
    if !report.passed {
        bail!("soak failed: {}; see {}/soak.json", report.failures.join("; "), args.out.display());
    }
    Ok(json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_trace::{LogRecord, RobotDescriptionRecord, Topic};

    #[test]
    fn a_gap_is_a_loss_only_in_one_publishers_count() {
        let dir = std::env::temp_dir().join(format!("loch-soak-gaps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trace.mcap");
        let options = loch_trace::TraceOptions { overwrite: true, ..Default::default() };
        let mut w = loch_trace::TraceWriter::create(&path, options).unwrap();
        let t = |k: u64| 1_000_000 * k;
        w.write(
            Topic::RobotDescription,
            t(0),
            t(0),
            &RobotDescriptionRecord { seq: 0, data: "<robot/>".into() },
        )
        .unwrap();
        // Frame 3 lost: one gap.
        for seq in [1, 2, 4] {
            let frame = loch_msg::SensorFrame {
                seq,
                t_ns: t(seq),
                source: loch_msg::SensorSource::Sim as u8,
                ..Default::default()
            };
            w.write(Topic::Sensor, t(seq), t(seq), &loch_sim::records::sensor(&frame).unwrap()).unwrap();
        }
        // Two daemons' lines, each counted by its own publisher: no gap.
        for (k, (seq, name)) in
            [(1, "loch-planner"), (1, "loch-can"), (2, "loch-planner")].into_iter().enumerate()
        {
            let line = LogRecord {
                seq,
                timestamp: loch_trace::FoxgloveTime::from_ns(t(10 + k as u64)),
                level: 2,
                message: "state walking".into(),
                name: name.into(),
                file: String::new(),
                line: 0,
            };
            w.write(Topic::Log, t(10 + k as u64), t(10 + k as u64), &line).unwrap();
        }
        w.finish().unwrap();
        let (gaps, n) = trace_gaps(&path).unwrap();
        assert_eq!(n, 7, "every message read back");
        assert_eq!(gaps, BTreeMap::from([("loch/sensor".to_string(), 1)]), "only the lost frame");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
