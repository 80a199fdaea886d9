//! Helpers shared by the integration tests: temporary directories, a simulated recording,
//! and comparisons that treat NaN as documented (written as null, read back as NaN).
#![allow(dead_code, missing_docs, clippy::unwrap_used, reason = "test helpers")]

use loch_msg::{PlannerState, SensorSource, Side, WalkKind, WalkParam};
use loch_trace::{
    CanRecord, CommandRecord, FrameTransformRecord, FrameTransformsRecord, JointStateRecord, LineRecord,
    PoseRecord, Record, Rgba, SceneEntityRecord, SceneUpdateRecord, SensorRecord, ShapeRecord,
    SimStateRecord, StatusRecord, Topic, TraceMessage, TraceOptions, TraceWriter, TriangleRecord,
    WalkParamsRecord, WalkRecord, Xyz, Xyzw,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// A directory removed when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("loch-trace-{}-{name}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// One message to write and to expect back.
#[derive(Debug, Clone, PartialEq)]
pub struct Sent {
    pub topic: Topic,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub record: Record,
}

/// A deterministic, varied number stream (xorshift), with the awkward values mixed in.
pub struct Numbers(u64);

impl Numbers {
    pub fn new(seed: u64) -> Self {
        Self(seed | 1)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    /// Mostly plain values of several magnitudes; sometimes -0.0, subnormals, extremes, NaN
    /// and infinities.
    pub fn f64(&mut self) -> f64 {
        let r = self.next_u64();
        match r % 97 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => -0.0,
            3 => 5e-324,
            4 => f64::MAX,
            5 => f64::from_bits(self.next_u64()),
            _ => {
                let scale = [1e-9, 1e-3, 0.1, 1.0, 80.0 * 9.81, 1e6][(r % 6) as usize];
                ((r >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale
            }
        }
    }

    pub fn array<const N: usize>(&mut self) -> [f64; N] {
        std::array::from_fn(|_| self.f64())
    }
}

pub fn sensor(n: &mut Numbers, seq: u64, t_ns: u64) -> SensorRecord {
    SensorRecord {
        seq,
        t_ns,
        source: SensorSource::Sim,
        ft_left_lf: n.array(),
        ft_right_rf: n.array(),
        sole_left_n: n.array(),
        sole_right_n: n.array(),
        gyro_rpy_w_rad: n.array(),
        gyro_rate_rad_s: n.array(),
    }
}

pub fn command(n: &mut Numbers, seq: u64, t_ns: u64, sensor_seq: u64) -> CommandRecord {
    // Every other one as an older trace wrote it, without what the tick read.
    let read = seq.is_multiple_of(2);
    CommandRecord {
        seq,
        t_ns,
        sensor_seq,
        joint_seq: read.then_some(seq / 2),
        walks_served: read.then_some(seq / 100),
        walk_t_ns: read.then_some(seq / 100 * 7),
        core_t0_ns: read.then_some(1_000),
        flags: if seq.is_multiple_of(10) { 4 } else { 0 },
        q_rad: n.array(),
    }
}

pub fn joint_state(n: &mut Numbers, seq: u64, t_ns: u64) -> JointStateRecord {
    JointStateRecord {
        seq,
        t_ns,
        q_rad: n.array(),
        fault_code: std::array::from_fn(|i| if i == 3 && seq.is_multiple_of(50) { 0x8130 } else { 0 }),
        buffer_fill: (seq % 7) as u32,
        period_ns: 5_000_000 + seq % 3,
        actuation_period_s: seq.is_multiple_of(2).then_some(0.005 + 1e-9 * (seq % 3) as f64),
        drive_state: seq.is_multiple_of(2).then(|| std::array::from_fn(|i| if i == 3 { 8 } else { 6 })),
    }
}

pub fn status(n: &mut Numbers, seq: u64, t_ns: u64) -> StatusRecord {
    StatusRecord {
        seq,
        t_ns,
        state: PlannerState::ALL[(seq / 100) as usize % PlannerState::ALL.len()],
        phase: (seq / 20 % 5) as u8,
        base_foot: Side::ALL[(seq / 20) as usize % Side::ALL.len()],
        zmp_ref_w_m: n.array(),
        zmp_meas_w_m: n.array(),
        com_w_m: n.array(),
        zmp_margin_m: n.f64(),
        steps_done: (seq / 40) as u32,
        last_fault: seq
            .is_multiple_of(3)
            .then(|| format!("sensor data stale: {} s old, \"limit\" 0.01 s", seq)),
        base_foot_w_m: n.array(),
        base_foot_w_rpy_rad: n.array(),
        other_foot_w_m: n.array(),
        target_foot_w_m: n.array(),
        target_foot_w_rpy_rad: n.array(),
        balance_offset_m: n.array(),
        landing_rad: n.array(),
    }
}

pub fn sim_state(n: &mut Numbers, seq: u64, t_ns: u64) -> SimStateRecord {
    let fallen = seq % 7 == 6;
    SimStateRecord {
        seq,
        t_ns,
        zmp_w_m: n.array(),
        com_w_m: n.array(),
        pelvis_w_m: n.array(),
        zmp_margin_m: n.f64(),
        penetration_m: n.f64(),
        max_penetration_m: n.f64(),
        fallen,
        // Also a fall without a reason, and a reason with quotes and non-ASCII text.
        fall: (fallen && seq.is_multiple_of(2)).then(|| format!("left foot {seq} mm into the \"floor\" ü")),
    }
}

pub fn transforms(n: &mut Numbers, seq: u64, t_ns: u64) -> FrameTransformsRecord {
    // Transforms are finite (JSON has no NaN, Foxglove's schema wants numbers).
    let mut finite = || {
        let v = n.f64();
        if v.is_finite() { v } else { 0.25 }
    };
    let (s, c) = (0.5 * finite().clamp(-1.0, 1.0)).sin_cos();
    FrameTransformsRecord {
        seq,
        transforms: vec![
            FrameTransformRecord::new(t_ns, "world", "pelvis", [finite(), finite(), 0.7], [0.0, 0.0, s, c]),
            FrameTransformRecord::new(
                t_ns,
                "pelvis",
                "l_hip_yaw_link",
                [0.0, 0.09, -0.05],
                [0.0, 0.0, 0.0, 1.0],
            ),
        ],
    }
}

pub fn scene(n: &mut Numbers, seq: u64, t_ns: u64) -> SceneUpdateRecord {
    let mut finite = || {
        let v = n.f64();
        if v.is_finite() { v } else { -0.5 }
    };
    let shape = |x: f64, y: f64| ShapeRecord {
        pose: PoseRecord {
            position: Xyz { x, y, z: 0.0 },
            orientation: Xyzw { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        },
        size: Xyz { x: 0.02, y: 0.02, z: 0.02 },
        color: Rgba { r: 0.1, g: 0.8, b: 0.2, a: 1.0 },
    };
    let zmp = shape(finite(), finite());
    let sole = shape(finite(), 0.09);
    let colour = Rgba { r: 0.2, g: 0.2, b: 0.9, a: 0.8 };
    let corners: Vec<Xyz> = [(0.0, 0.0), (0.3, 0.0), (0.3, 0.2), (finite(), 0.2)]
        .iter()
        .map(|&(x, y)| Xyz { x, y, z: 0.001 })
        .collect();
    let mut support = SceneEntityRecord::new(t_ns, "world", "support", Vec::new(), Vec::new());
    support.lines.push(LineRecord::closed(corners.clone(), 0.005, colour));
    let mut floor = SceneEntityRecord::new(t_ns, "world", "floor", Vec::new(), Vec::new());
    floor.triangles.push(TriangleRecord {
        pose: PoseRecord::IDENTITY,
        points: corners,
        color: colour,
        colors: Vec::new(),
        indices: vec![0, 1, 2, 0, 2, 3],
    });
    SceneUpdateRecord {
        seq,
        deletions: Vec::new(),
        entities: vec![
            SceneEntityRecord::new(t_ns, "world", "zmp_ref", Vec::new(), vec![zmp]),
            SceneEntityRecord::new(t_ns, "world", "soles", vec![sole], Vec::new()),
            support,
            floor,
        ],
    }
}

pub fn walk(n: &mut Numbers, seq: u64, t_ns: u64) -> WalkRecord {
    WalkRecord {
        seq,
        t_ns,
        action: [
            WalkKind::Walk,
            WalkKind::SetParams,
            WalkKind::Stop,
            WalkKind::EmergencyStop,
            WalkKind::ClearFault,
        ][(seq % 5) as usize],
        params: WalkParamsRecord::from_fn(|p| match p {
            WalkParam::StepLengthM | WalkParam::TurnRad => n.f64(),
            _ => p.default_value(),
        }),
        steps: (seq % 10) as u32,
    }
}

pub fn can(n: &mut Numbers, seq: u64, t_ns: u64) -> CanRecord {
    let len = (n.next_u64() % 9) as u8;
    CanRecord {
        seq,
        t_ns,
        id: 0x180 + (seq % 14) as u32 + 1,
        flags: 0,
        len,
        data: (0..len).map(|_| n.next_u64() as u8).collect(),
    }
}

/// A simulated recording: 1 kHz sensor frames, 200 Hz commands, joint states and status, a
/// walk request every 2 s and (with `with_can`) two CAN frames per command on `can0`,
/// starting at `t0_ns`.
pub fn simulate(seconds: f64, t0_ns: u64, with_can: bool) -> Vec<Sent> {
    let mut n = Numbers::new(0x5eed);
    let mut out = Vec::new();
    let ticks = (seconds * 1000.0).round() as u64;
    let can0 = Topic::can("can0").unwrap();
    let (mut cmd_seq, mut state_seq, mut status_seq, mut walk_seq, mut can_seq) = (0, 0, 0, 0, 0);
    for k in 0..ticks {
        let t = t0_ns + k * 1_000_000;
        let publish = t.saturating_sub(120_000);
        out.push(Sent {
            topic: Topic::Sensor,
            log_time_ns: t,
            publish_time_ns: publish,
            record: sensor(&mut n, k, publish).into(),
        });
        if k % 5 == 0 {
            let tc = t + 300_000;
            out.push(Sent {
                topic: Topic::Command,
                log_time_ns: tc,
                publish_time_ns: tc - 50_000,
                record: command(&mut n, cmd_seq, tc - 50_000, k).into(),
            });
            out.push(Sent {
                topic: Topic::Status,
                log_time_ns: tc,
                publish_time_ns: tc - 40_000,
                record: status(&mut n, status_seq, tc - 40_000).into(),
            });
            out.push(Sent {
                topic: Topic::JointState,
                log_time_ns: tc + 100_000,
                publish_time_ns: tc + 90_000,
                record: joint_state(&mut n, state_seq, tc + 90_000).into(),
            });
            if with_can {
                for _ in 0..2 {
                    out.push(Sent {
                        topic: can0,
                        log_time_ns: tc + 150_000,
                        publish_time_ns: tc + 150_000,
                        record: can(&mut n, can_seq, tc + 150_000).into(),
                    });
                    can_seq += 1;
                }
            }
            cmd_seq += 1;
            state_seq += 1;
            status_seq += 1;
        }
        if k % 2000 == 0 {
            out.push(Sent {
                topic: Topic::Walk,
                log_time_ns: t + 500_000,
                publish_time_ns: t + 400_000,
                record: walk(&mut n, walk_seq, t + 400_000).into(),
            });
            walk_seq += 1;
        }
    }
    out.sort_by_key(|s| s.log_time_ns);
    out
}

pub fn write_all(path: &Path, sent: &[Sent]) -> TraceWriter {
    let mut w = TraceWriter::create(path, TraceOptions::default()).unwrap();
    for s in sent {
        w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
    }
    w
}

/// f64s equal as documented: the same bits when finite, NaN when not.
pub fn same_f64(sent: f64, read: f64) -> bool {
    if sent.is_finite() { sent.to_bits() == read.to_bits() } else { read.is_nan() }
}

fn same_slice(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same_f64(*x, *y))
}

/// Records equal field by field, f64s by [`same_f64`].
pub fn same_record(sent: &Record, read: &Record) -> bool {
    match (sent, read) {
        (Record::Sensor(a), Record::Sensor(b)) => {
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && a.source == b.source
                && same_slice(&a.ft_left_lf, &b.ft_left_lf)
                && same_slice(&a.ft_right_rf, &b.ft_right_rf)
                && same_slice(&a.sole_left_n, &b.sole_left_n)
                && same_slice(&a.sole_right_n, &b.sole_right_n)
                && same_slice(&a.gyro_rpy_w_rad, &b.gyro_rpy_w_rad)
                && same_slice(&a.gyro_rate_rad_s, &b.gyro_rate_rad_s)
        }
        (Record::Command(a), Record::Command(b)) => {
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && a.sensor_seq == b.sensor_seq
                && same_slice(&a.q_rad, &b.q_rad)
        }
        (Record::JointState(a), Record::JointState(b)) => {
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && same_slice(&a.q_rad, &b.q_rad)
                && a.fault_code == b.fault_code
                && a.buffer_fill == b.buffer_fill
                && a.period_ns == b.period_ns
        }
        (Record::Walk(a), Record::Walk(b)) => {
            let (p, q) = (&a.params, &b.params);
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && a.action == b.action
                && a.steps == b.steps
                && same_slice(&p.0, &q.0)
        }
        (Record::Status(a), Record::Status(b)) => {
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && a.state == b.state
                && a.phase == b.phase
                && a.base_foot == b.base_foot
                && same_slice(&a.zmp_ref_w_m, &b.zmp_ref_w_m)
                && same_slice(&a.zmp_meas_w_m, &b.zmp_meas_w_m)
                && same_slice(&a.com_w_m, &b.com_w_m)
                && same_f64(a.zmp_margin_m, b.zmp_margin_m)
                && a.steps_done == b.steps_done
                && a.last_fault == b.last_fault
        }
        (Record::SimState(a), Record::SimState(b)) => {
            a.seq == b.seq
                && a.t_ns == b.t_ns
                && same_slice(&a.zmp_w_m, &b.zmp_w_m)
                && same_slice(&a.com_w_m, &b.com_w_m)
                && same_slice(&a.pelvis_w_m, &b.pelvis_w_m)
                && same_f64(a.zmp_margin_m, b.zmp_margin_m)
                && same_f64(a.penetration_m, b.penetration_m)
                && same_f64(a.max_penetration_m, b.max_penetration_m)
                && a.fallen == b.fallen
                && a.fall == b.fall
        }
        (Record::Can(a), Record::Can(b)) => a == b,
        // The sequence number is the MCAP message's, not in the JSON.
        (Record::Transforms(a), Record::Transforms(b)) => a.transforms == b.transforms,
        (Record::Scene(a), Record::Scene(b)) => a.entities == b.entities,
        _ => false,
    }
}

/// Asserts that `read` is exactly `sent` (as documented for NaN), in order.
pub fn assert_same(sent: &[Sent], read: &[TraceMessage]) {
    assert_eq!(sent.len(), read.len(), "message count");
    for (i, (s, r)) in sent.iter().zip(read).enumerate() {
        assert_eq!(s.topic, r.topic, "message {i}");
        assert_eq!(s.log_time_ns, r.log_time_ns, "message {i}");
        assert_eq!(s.publish_time_ns, r.publish_time_ns, "message {i}");
        assert_eq!(loch_trace::TraceRecord::seq(&s.record) as u32, r.sequence, "message {i}");
        assert!(same_record(&s.record, &r.record), "message {i}: sent {:?}\nread {:?}", s.record, r.record);
    }
}

/// The offsets and opcodes of the top-level records of a (complete or cut) MCAP file.
pub fn top_level_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x02 || at + 9 + len > bytes.len() {
            out.push((at, op, len));
            break;
        }
        out.push((at, op, len));
        at += 9 + len;
    }
    out
}
