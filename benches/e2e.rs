//! End to end on the simulated robot as separate processes (loch-sim, loch-can on the
//! simulator's bus, loch-sensor, loch-planner), walking 6 steps on the flat floor:
//!
//! - latency from a sensor sample (the time loch-sim sent it, as the hardware source stamps a
//!   packet when it reads it, kept in `SensorFrame::t_ns`)
//!   to the command that used it (`JointCommand::sensor_seq`; the planner's tick time
//!   `JointCommand::t_ns`), and from that command to the CAN frames that carry it (its target
//!   in the RPDO1 of the knee's drive on `loch/can/can0`, stamped by loch-can when sent; the
//!   cycle's SYNC follows its RPDO1s). Every time is its publisher's stamp on the one
//!   monotonic clock, so this process's own lateness does not count. The part beyond the wait
//!   for the actuation period is the sample-to-command time plus the time the cycle takes to
//!   put its frames on the bus (the first RPDO1 to the SYNC). A command whose knee target
//!   repeats the one before is not timed: on the bus it cannot be told from it;
//! - the SYNC period over the walk, from loch-can's stamps of the SYNC frames it sent: mean,
//!   standard deviation, p99 and largest interval, and the intervals shorter than 0.9 of the
//!   shortest period the adaptive buffer may set (none, with the cycles on a fixed grid);
//! - each daemon's loop lateness since its start, as it publishes it on `loch/health`;
//! - resident memory of each daemon (VmRSS, and the peak VmHWM) after the walk, and the CPU
//!   time each used while walking.
//!
//! Run with `cargo bench --bench e2e`; it builds the release binaries first. With
//! `LOCH_E2E_VIEW=1` the live view (`loch-ctrl view`) runs beside the daemons with a Foxglove
//! client subscribed to every channel (scripts/foxglove_ws_client.py on the `websockets` of
//! scripts/setup, at `SCHED_IDLE` as a stand-in for a viewer on another machine; or on the
//! comma-separated channels of `LOCH_E2E_VIEW_TOPICS`): the same figures, to compare with a run
//! without it. With `LOCH_E2E_APART=1` the daemons run on CPU 1 (`[realtime.*] cpus`) and the
//! live view with its client on CPU 0 (`[view] cpus`), as on a robot whose viewer is kept off
//! the control CPUs. With `LOCH_E2E_FIFO=1` they run at `SCHED_FIFO` as on the robot (needs
//! CAP_SYS_NICE; refused, they run on the normal scheduler and say so in their logs).

use loch_can::ipc_bus;
use loch_canopen::CanConfig;
use loch_msg::{
    CanFrameMsg, IpcConfig, JointCommand, PlannerState, PlannerStatus, SensorFrame, WalkRequest, monotonic_ns,
};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// The joint whose RPDO1 targets are matched to commands: the left knee, which moves in every
/// tick of a walk.
const JOINT: usize = 3;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() - 1) as f64 * p).round() as usize;
    v[i.min(v.len() - 1)]
}

fn release_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the bench's own path");
    // target/release/deps/e2e-... -> target/release
    exe.parent().and_then(std::path::Path::parent).expect("target dir").to_path_buf()
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        println!("e2e: benchmark");
        return;
    }
    let view = std::env::var("LOCH_E2E_VIEW").as_deref() == Ok("1");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let built = Command::new(cargo)
        .args(["build", "--release", "--workspace", "--bins"])
        .status()
        .expect("cargo runs");
    assert!(built.success(), "building the release binaries failed");

    let out = std::env::temp_dir().join(format!("loch-e2e-{}", std::process::id()));
    let config_file = loch_ctrl::sim::write_config(None, &out).expect("the configuration");
    let edit_config = |edit: &dyn Fn(&mut loch_config::LochConfig)| {
        let mut config = loch_config::load(Some(&config_file)).expect("the configuration").config;
        edit(&mut config);
        std::fs::write(&config_file, toml::to_string(&config).expect("toml")).expect("the configuration");
    };
    if std::env::var("LOCH_E2E_FIFO").as_deref() == Ok("1") {
        // As on the robot (docs/operating.md): SCHED_FIFO, the simulated robot above the
        // daemons as the hardware is.
        edit_config(&|c| {
            let r = &mut c.realtime;
            for (d, p) in [(&mut r.sim, 90), (&mut r.can, 80), (&mut r.planner, 70), (&mut r.sensor, 60)] {
                d.fifo_priority = p;
            }
        });
        println!("the daemons at SCHED_FIFO: loch-sim 90, loch-can 80, loch-planner 70, loch-sensor 60");
    }
    if apart() {
        // The daemons on CPU 1, the live view on CPU 0 ([realtime.*] cpus, [view] cpus).
        edit_config(&|c| {
            let r = &mut c.realtime;
            for d in [&mut r.sim, &mut r.sensor, &mut r.planner, &mut r.can] {
                d.cpus = vec![1];
            }
            c.view.cpus = vec![0];
        });
        println!("the daemons on CPU 1, the live view and its client on CPU 0");
    }
    let ipc = IpcConfig::new(format!("loch_e2e_{}_", std::process::id()), out.join("ipc")).expect("ipc");
    let spec = loch_ctrl::sim::Spec {
        engine: loch_sim::Engine::Kinematic,
        floor: "flat".into(),
        config_file,
        can_config_file: out.join("can.toml"),
        ipc: ipc.clone(),
        log_dir: out.clone(),
        detach: false,
        bin_dir: release_dir(),
        view_port: view.then_some(0),
    };
    let period_s = loch_config::load(Some(&spec.config_file))
        .expect("the simulator's configuration")
        .config
        .timing
        .control_period_s();
    let daemons = loch_ctrl::sim::start(&spec).expect("the simulated robot comes up");
    let setup = CanConfig::default().validate().expect("the CAN config");
    let can_cfg: CanConfig =
        CanConfig::from_file(&out.join("can.toml")).map(|(c, _)| c).expect("the simulator's CAN config");
    let joint = setup.joints[JOINT];
    let node = loch_ctrl::ops::node_for(&ipc).expect("node");
    let mut sensors = node.subscriber::<SensorFrame>(loch_msg::SENSOR_SERVICE).expect("sensor");
    let mut commands = node.subscriber::<JointCommand>(loch_msg::COMMAND_SERVICE).expect("command");
    let mut status = node.subscriber::<PlannerStatus>(loch_msg::STATUS_SERVICE).expect("status");
    let bus = loch_msg::can_service_name(&can_cfg.buses[0].name).expect("bus name");
    let mut frames = node.subscriber::<CanFrameMsg>(&bus).expect("can");
    std::thread::sleep(Duration::from_millis(300));
    let client = view.then(|| viewer(&out));
    let cpu_at = |pids: &[(&str, u32)]| -> Vec<f64> {
        pids.iter().map(|(_, pid)| loch_ctrl::soak::proc_cpu_s(*pid).unwrap_or(f64::NAN)).collect()
    };
    let (cpu_start, walk_start) = (cpu_at(&daemons.pids()), Instant::now());
    loch_ctrl::ops::request(&node, &WalkRequest::walk(1, monotonic_ns(), 6)).expect("walk");

    let mut sensed_ns: BTreeMap<u64, u64> = BTreeMap::new();
    // Commands seen, waiting for their frames: (tick time, sensed at, target counts).
    let mut pending: VecDeque<(u64, u64, i32)> = VecDeque::new();
    let (mut last_command_target, mut last_frame_target) = (None, None);
    let mut sample_to_command = Vec::new();
    let mut command_to_frames = Vec::new();
    let mut end_to_end = Vec::new();
    let mut emission = Vec::new();
    let mut first_rpdo_ns = None;
    let mut sync_ns: Vec<u64> = Vec::new();
    let start = Instant::now();
    let mut walking = false;
    while start.elapsed() < Duration::from_secs(60) {
        sensors
            .try_recv_all(|f| {
                sensed_ns.insert(f.seq, f.t_ns);
            })
            .expect("sensors");
        commands
            .try_recv_all(|c| {
                if let (Some(&t), Ok(counts)) =
                    (sensed_ns.get(&c.sensor_seq), joint.transmission.to_counts(c.q_rad[JOINT]))
                {
                    // A target that repeats the one before cannot be told apart on the bus:
                    // only the command that changes it is timed.
                    if last_command_target.replace(counts) != Some(counts) {
                        pending.push_back((c.t_ns, t, counts));
                    }
                }
            })
            .expect("commands");
        frames
            .try_recv_all(|m| {
                let Some(frame) = ipc_bus::from_msg(&m) else { return };
                if frame.id().raw() == u32::from(loch_canopen::cia301::COB_SYNC) {
                    if walking {
                        sync_ns.push(m.t_ns);
                    }
                    if let Some(first) = first_rpdo_ns.take() {
                        emission.push((m.t_ns.saturating_sub(first)) as f64 * 1e-9);
                    }
                    return;
                }
                let Ok((n, pdo)) = loch_canopen::cia402::decode_rpdo1(&frame, &setup.pdo) else { return };
                first_rpdo_ns.get_or_insert(m.t_ns);
                if n != joint.node
                    || last_frame_target.replace(pdo.target_position) == Some(pdo.target_position)
                {
                    return;
                }
                // The oldest pending command with this target, once it is on the bus.
                if let Some(k) = pending.iter().position(|p| p.2 == pdo.target_position && p.0 <= m.t_ns) {
                    let (seen, sensed, _) = pending[k];
                    pending.drain(..=k);
                    sample_to_command.push((seen.saturating_sub(sensed)) as f64 * 1e-9);
                    command_to_frames.push((m.t_ns.saturating_sub(seen)) as f64 * 1e-9);
                    end_to_end.push((m.t_ns.saturating_sub(sensed)) as f64 * 1e-9);
                }
            })
            .expect("frames");
        while sensed_ns.len() > 4096 {
            sensed_ns.pop_first();
        }
        while pending.len() > 256 {
            pending.pop_front();
        }
        if let Some(s) = status.try_latest().expect("status") {
            walking |= s.state() == Ok(PlannerState::Walking);
            if walking && s.state() == Ok(PlannerState::Standing) {
                break;
            }
            if s.state() == Ok(PlannerState::Fault) {
                eprintln!("e2e: safe stop during the walk: {}", s.last_fault());
                break;
            }
        }
        // The subscribers' queues hold far more than 2 ms of their messages: this process
        // wakes seldom, so as not to compete with the daemons for the CPUs it measures.
        std::thread::sleep(Duration::from_millis(2));
    }
    let walk_s = walk_start.elapsed().as_secs_f64();
    let cpu_end = cpu_at(&daemons.pids());
    // Each daemon's loop lateness since its start, as `loch-ctrl status --json` reports it.
    let loops = loch_ctrl::ops::loop_health(&node).expect("loop health");
    let memory: Vec<(String, u64, u64, f64)> = daemons
        .pids()
        .iter()
        .zip(cpu_start.iter().zip(&cpu_end))
        .map(|((name, pid), (c0, c1))| {
            (
                (*name).to_string(),
                loch_ctrl::soak::proc_kib(*pid, "VmRSS:").unwrap_or(0),
                loch_ctrl::soak::proc_kib(*pid, "VmHWM:").unwrap_or(0),
                (c1 - c0) / walk_s * 100.0,
            )
        })
        .collect();
    if let Some(mut client) = client {
        let _ = client.kill();
        let _ = client.wait();
    }
    drop(daemons);
    drop((sensors, commands, status, frames));
    drop(node);
    let _ = std::fs::remove_dir_all(&out);

    let n = end_to_end.len();
    let emission_p50 = percentile(&mut emission.clone(), 0.5);
    let beyond: Vec<f64> = sample_to_command.iter().map(|a| a + emission_p50).collect();
    println!("e2e latency over {n} commands of a 6-step walk that moved the knee (p50 / p99, µs):");
    for (name, mut v) in [
        ("sensor sample -> command", sample_to_command),
        ("command -> its CAN frame (buffer wait)", command_to_frames),
        ("sensor sample -> CAN frame", end_to_end),
        ("cycle emission, first RPDO1 -> SYNC", emission),
        ("beyond the wait for the actuation period", beyond),
    ] {
        let p50 = percentile(&mut v, 0.5) * 1e6;
        let p99 = percentile(&mut v, 0.99) * 1e6;
        println!("  {name:44} {p50:10.0} / {p99:10.0}");
    }
    let mut intervals: Vec<f64> =
        sync_ns.windows(2).map(|w| w[1].saturating_sub(w[0]) as f64 * 1e-9).collect();
    let mean = intervals.iter().sum::<f64>() / intervals.len().max(1) as f64;
    let sd =
        (intervals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / intervals.len().max(1) as f64).sqrt();
    // The adapted period may be up to max_adjust shorter than the nominal one, and two SYNCs
    // never closer than 0.9 of the period in force.
    let shortest = period_s * (1.0 - loch_buffer::AdaptiveConfig::default().max_adjust);
    let short = intervals.iter().filter(|&&x| x < 0.9 * shortest).count();
    let max = intervals.iter().copied().fold(f64::NAN, f64::max);
    let p99 = percentile(&mut intervals, 0.99);
    println!(
        "SYNC period over the walk ({} intervals, nominal {:.1} ms): mean {:.3} ms, standard deviation {:.0} µs, \
         p99 {:.3} ms, largest {:.3} ms, {short} shorter than 0.9 of the shortest adapted period",
        intervals.len(),
        period_s * 1e3,
        mean * 1e3,
        sd * 1e6,
        p99 * 1e3,
        max * 1e3
    );
    println!("loop lateness since start (p50 / p99 / p99.9 / max, µs):");
    for (name, l) in &loops {
        let us = |s: f64| s * 1e6;
        println!(
            "  {name:14} {:8.0} / {:8.0} / {:8.0} / {:8.0}  ({} iterations)",
            us(l.late_p50_s),
            us(l.late_p99_s),
            us(l.late_p999_s),
            us(l.late_max_s),
            l.iterations
        );
    }
    println!("resident memory (VmRSS now / VmHWM peak, MiB) and CPU while walking (% of one CPU):");
    for (name, rss, hwm, cpu) in memory {
        println!("  {name:14} {:6.1} / {:6.1}   {cpu:5.1} %", rss as f64 / 1024.0, hwm as f64 / 1024.0);
    }
}

/// `LOCH_E2E_APART=1`: the daemons on one CPU and the live view with its client on the other.
fn apart() -> bool {
    std::env::var("LOCH_E2E_APART").as_deref() == Ok("1")
}

/// The Foxglove client on every channel of the live view that `sim::start` put beside the
/// daemons (its port is in its log), for the whole walk.
fn viewer(dir: &std::path::Path) -> std::process::Child {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let log = dir.join("loch-ctrl.log");
    let start = Instant::now();
    let port = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(p) =
            text.split("ws://127.0.0.1:").nth(1).and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
            && let Ok(p) = p.parse::<u16>()
        {
            break p;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "the live view never served: {text}");
        std::thread::sleep(Duration::from_millis(50));
    };
    let every = "loch/sensor,loch/command,loch/joint_state,loch/status,loch/walk,loch/sim/state,loch/viz/transforms,loch/viz/scene,/robot_description,loch/log";
    let topics = std::env::var("LOCH_E2E_VIEW_TOPICS").unwrap_or_else(|_| every.to_string());
    println!("live view on port {port}, a client on {topics}");
    Command::new("taskset")
        .args(["-c", if apart() { "0" } else { "0,1" }, "chrt", "--idle", "0", "python3"])
        .arg(root.join("scripts/foxglove_ws_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(["--topics", &topics, "--seconds", "40"])
        .env("PYTHONPATH", root.join(".deps/websockets"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("the client starts")
}
