//! Trace recording throughput: messages and bytes per second that `loch-trace` writes at
//! the nominal rates, and a read-back that checks nothing was lost.
//!
//! Run: `cargo bench --bench trace` (optionally `-- <simulated seconds>`, default 60).
//!
//! Two recordings of the same simulated time:
//! - `topics`: loch/sensor 1 kHz, loch/command, loch/joint_state and loch/status 200 Hz,
//!   loch/walk every 2 s, the 3D view (loch/viz/transforms and loch/viz/scene, built by
//!   loch-sim's `Viz` as the recorders build them) at the configured `[view] trace_rate_hz`,
//!   a daemon's log line (loch/log) every second;
//! - `topics+can`: the same plus loch/can/can0 at 29 frames per 5 ms cycle (14 RPDOs, 14
//!   TPDOs and a SYNC: 5.8 kframes/s).
//!
//! Records are built before the clock starts; the timed part is `TraceWriter::write` for
//! every message plus `finish` (summary, fsync). "Real time" is simulated seconds over wall
//! seconds: how many times faster than the robot produces the data the recorder keeps up.

use loch_msg::{PlannerState, SensorSource, Side, WalkKind, WalkParam};
use loch_trace::{
    CanRecord, CommandRecord, JointStateRecord, Record, SensorRecord, StatusRecord, Topic, TraceOptions,
    TraceReader, TraceWriter, WalkParamsRecord, WalkRecord,
};
use std::time::Instant;

struct Msg {
    topic: Topic,
    log_ns: u64,
    publish_ns: u64,
    record: Record,
}

/// Smooth signals with a little deterministic noise: full-precision floats, as the daemons
/// produce them.
fn signal(t: f64, k: usize, amplitude: f64, offset: f64) -> f64 {
    let noise = ((t * 7919.0 + k as f64 * 104_729.0).sin() * 43_758.545_3).fract() * 0.01;
    offset + amplitude * (t * (0.7 + 0.1 * k as f64)).sin() + amplitude * noise
}

fn simulate(seconds: u64, with_can: bool) -> Vec<Msg> {
    let mut out = Vec::new();
    let viz = loch_sim::viz::Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").expect("urdf");
    let pace = loch_sim::viz::ViewPace::of(&loch_config::LochConfig::default());
    let mut view = loch_sim::viz::LiveView::new(viz, pace);
    let can0 = Topic::can("can0").expect("valid bus name");
    let mut can_seq = 0;
    for tick in 0..seconds * 1000 {
        let log_ns = 1_000_000 * tick;
        let t = tick as f64 / 1000.0;
        let sensor = SensorRecord {
            seq: tick,
            t_ns: log_ns - 80_000,
            source: SensorSource::Sim,
            ft_left_lf: std::array::from_fn(|k| signal(t, k, 30.0, if k == 2 { 390.0 } else { 0.0 })),
            ft_right_rf: std::array::from_fn(|k| signal(t, k + 6, 30.0, if k == 2 { 395.0 } else { 0.0 })),
            sole_left_n: std::array::from_fn(|k| signal(t, k + 12, 40.0, 100.0)),
            sole_right_n: std::array::from_fn(|k| signal(t, k + 16, 40.0, 100.0)),
            gyro_rpy_w_rad: std::array::from_fn(|k| signal(t, k + 20, 0.02, 0.0)),
            gyro_rate_rad_s: std::array::from_fn(|k| signal(t, k + 23, 0.1, 0.0)),
        };
        out.push(Msg { topic: Topic::Sensor, log_ns, publish_ns: log_ns - 80_000, record: sensor.into() });
        if tick % 5 == 0 {
            let cycle = tick / 5;
            let tc = log_ns + 300_000;
            let q: [f64; 14] = std::array::from_fn(|k| signal(t, k + 30, 0.3, 0.0));
            let command = CommandRecord {
                seq: cycle,
                t_ns: tc,
                sensor_seq: tick,
                joint_seq: Some(cycle.saturating_sub(1)),
                walks_served: Some(1),
                walk_t_ns: Some(500_000),
                core_t0_ns: Some(1_000_000),
                flags: 0,
                q_rad: q,
            };
            out.push(Msg { topic: Topic::Command, log_ns: tc, publish_ns: tc, record: command.into() });
            let status = StatusRecord {
                seq: cycle,
                t_ns: tc,
                state: PlannerState::Walking,
                phase: (1 + cycle / 32 % 4) as u8,
                base_foot: if cycle / 32 % 2 == 0 { Side::Left } else { Side::Right },
                zmp_ref_w_m: [signal(t, 50, 0.05, 0.0), signal(t, 51, 0.09, 0.0)],
                zmp_meas_w_m: [signal(t, 52, 0.05, 0.0), signal(t, 53, 0.09, 0.0)],
                com_w_m: [signal(t, 54, 0.05, 0.0), signal(t, 55, 0.05, 0.0), 0.82],
                zmp_margin_m: signal(t, 56, 0.02, 0.04),
                steps_done: (cycle / 64) as u32,
                last_fault: None,
                base_foot_w_m: [0.3 * (cycle / 64) as f64, 0.09, 0.1],
                base_foot_w_rpy_rad: [0.0, 0.0, signal(t, 57, 0.01, 0.0)],
                other_foot_w_m: [signal(t, 58, 0.15, 0.3), -0.09, signal(t, 59, 0.02, 0.12)],
                target_foot_w_m: [0.3 * (cycle / 64 + 1) as f64, -0.09, 0.1],
                target_foot_w_rpy_rad: [0.0, 0.0, signal(t, 64, 0.01, 0.0)],
                balance_offset_m: [signal(t, 60, 0.01, 0.0), signal(t, 61, 0.01, 0.0)],
                landing_rad: [signal(t, 62, 0.02, 0.0), signal(t, 63, 0.02, 0.0)],
            };
            let msg = loch_msg::PlannerStatus {
                seq: cycle,
                t_ns: tc,
                zmp_ref_w_m: status.zmp_ref_w_m,
                zmp_meas_w_m: status.zmp_meas_w_m,
                com_w_m: status.com_w_m,
                phase: status.phase,
                base_foot: status.base_foot.code(),
                known: loch_msg::status_known::KNOWN,
                ..loch_msg::PlannerStatus::default()
            };
            let w_from_pv = nalgebra::Isometry3::translation(0.3 * t / 1.6, 0.0, 0.8);
            if let Some((frames, scene)) = view.view_at(&msg, tc, &w_from_pv, &q) {
                out.push(Msg { topic: Topic::Transforms, log_ns: tc, publish_ns: tc, record: frames.into() });
                out.push(Msg { topic: Topic::Scene, log_ns: tc, publish_ns: tc, record: scene.into() });
            }
            out.push(Msg { topic: Topic::Status, log_ns: tc, publish_ns: tc, record: status.into() });
            let state = JointStateRecord {
                seq: cycle,
                t_ns: tc + 100_000,
                q_rad: std::array::from_fn(|k| q[k] + signal(t, k + 60, 1e-4, 0.0)),
                fault_code: [0; 14],
                buffer_fill: (cycle % 3) as u32 + 2,
                period_ns: 5_000_000,
                actuation_period_s: Some(0.005),
                drive_state: Some([6; 14]),
            };
            out.push(Msg {
                topic: Topic::JointState,
                log_ns: tc + 100_000,
                publish_ns: tc + 100_000,
                record: state.into(),
            });
            if with_can {
                for frame in 0..29u32 {
                    let (id, len) = match frame {
                        0 => (0x80, 0),
                        1..=14 => (0x200 + frame, 8),
                        _ => (0x180 + frame - 14, 8),
                    };
                    let data =
                        (0..len).map(|i| (i as u64 * 31 + cycle * 7 + u64::from(frame)) as u8).collect();
                    let rec = CanRecord { seq: can_seq, t_ns: tc + 150_000, id, flags: 0, len, data };
                    out.push(Msg {
                        topic: can0,
                        log_ns: tc + 150_000,
                        publish_ns: tc + 150_000,
                        record: rec.into(),
                    });
                    can_seq += 1;
                }
            }
        }
        if tick % 1000 == 500 {
            let line = loch_msg::LogLine::new(
                tick / 1000,
                log_ns,
                loch_msg::Daemon::Planner,
                loch_msg::LogLevel::Info,
                "loch_planner: walk request 3 (set-params): accepted",
            );
            let record = loch_sim::records::log(&line).expect("a valid line");
            out.push(Msg { topic: Topic::Log, log_ns, publish_ns: log_ns, record: record.into() });
        }
        if tick % 2000 == 0 {
            let walk = WalkRecord {
                seq: tick / 2000,
                t_ns: log_ns + 400_000,
                action: WalkKind::SetParams,
                params: WalkParamsRecord::from_fn(WalkParam::default_value),
                steps: 0,
            };
            out.push(Msg {
                topic: Topic::Walk,
                log_ns: log_ns + 400_000,
                publish_ns: log_ns + 400_000,
                record: walk.into(),
            });
        }
    }
    out.sort_by_key(|m| m.log_ns);
    out
}

fn run(name: &str, seconds: u64, with_can: bool, dir: &std::path::Path) {
    let messages = simulate(seconds, with_can);
    let path = dir.join(format!("{name}.mcap"));
    let _ = std::fs::remove_file(&path);

    let start = Instant::now();
    let mut writer = TraceWriter::create(&path, TraceOptions::default()).expect("create the trace");
    writer.attach("loch.urdf", "application/xml", b"<robot name=\"loch\"/>").expect("attach");
    for m in &messages {
        writer.write(m.topic, m.log_ns, m.publish_ns, &m.record).expect("write");
    }
    let stats = writer.finish().expect("finish");
    let write_s = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let reader = TraceReader::open(&path).expect("open");
    let mut read = 0u64;
    for m in reader.messages().expect("read") {
        m.expect("decode");
        read += 1;
    }
    let read_s = start.elapsed().as_secs_f64();

    let n = messages.len() as f64;
    let bytes = stats.bytes_flushed as f64;
    let lost = messages.len() as u64 - read;
    println!(
        "{name:>11}: {} msgs over {seconds} s simulated in {} chunks, {:.1} MB file ({:.0} kB per simulated s)",
        messages.len(),
        stats.chunks,
        bytes / 1e6,
        bytes / 1e3 / seconds as f64
    );
    println!(
        "{:>11}  write {:.0} kmsg/s, {:.1} MB/s to disk, {:.2} us/msg, {:.0}x real time",
        "",
        n / write_s / 1e3,
        bytes / write_s / 1e6,
        write_s / n * 1e6,
        seconds as f64 / write_s
    );
    println!(
        "{:>11}  read back {read} msgs ({lost} lost), {:.0} kmsg/s decoded, end: {}",
        "",
        read as f64 / read_s / 1e3,
        reader.end()
    );
    assert_eq!(lost, 0, "messages lost");
    assert!(reader.end().is_complete());
    let _ = std::fs::remove_file(&path);
}

fn main() {
    // `cargo bench` passes `--bench`; a number among the arguments sets the simulated seconds.
    let seconds = std::env::args().skip(1).find_map(|a| a.parse::<u64>().ok()).unwrap_or(60);
    let dir = std::env::temp_dir().join(format!("loch-trace-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    run("topics", seconds, false, &dir);
    run("topics+can", seconds, true, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}
