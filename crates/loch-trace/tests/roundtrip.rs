//! Writing and reading back: every topic, every field bit for bit, sequence numbers, rates,
//! attachments, metadata, and what the writer refuses.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::{Numbers, Sent, TempDir, assert_same, simulate, write_all};
use loch_trace::{
    CanRecord, Record, RecordKind, SCHEMA_ENCODING, Topic, TraceEnd, TraceError, TraceMessage, TraceOptions,
    TraceReader, TraceRecord, TraceWriter, can_flags,
};
use std::collections::BTreeMap;

fn read_all(path: &std::path::Path) -> (TraceReader, Vec<TraceMessage>) {
    let reader = TraceReader::open(path).unwrap();
    let messages = reader.messages().unwrap().collect::<Result<Vec<_>, _>>().unwrap();
    (reader, messages)
}

#[test]
fn every_topic_round_trips_bit_for_bit() {
    let dir = TempDir::new("every-topic");
    let path = dir.path("t.mcap");
    let mut n = Numbers::new(42);
    let can0 = Topic::can("can0").unwrap();
    let right = Topic::can("right_leg").unwrap();
    let mut sent = Vec::new();
    let mut t = 1_000;
    for seq in 0..300u64 {
        let items: [(Topic, Record); 8] = [
            (Topic::Sensor, common::sensor(&mut n, seq, t).into()),
            (Topic::Command, common::command(&mut n, seq, t, seq.saturating_sub(1)).into()),
            (Topic::JointState, common::joint_state(&mut n, seq, t).into()),
            (Topic::Walk, common::walk(&mut n, seq, t).into()),
            (Topic::Status, common::status(&mut n, seq, t).into()),
            (Topic::SimState, common::sim_state(&mut n, seq, t).into()),
            (can0, common::can(&mut n, seq, t).into()),
            (
                right,
                CanRecord {
                    seq,
                    t_ns: t,
                    id: 0x1000_0000 + seq as u32,
                    flags: can_flags::ALL,
                    len: 64,
                    data: (0..64).map(|i| (i as u64 * seq) as u8).collect(),
                }
                .into(),
            ),
        ];
        for (topic, record) in items {
            sent.push(Sent { topic, log_time_ns: t, publish_time_ns: t - 1, record });
            t += 137;
        }
    }
    let stats = write_all(&path, &sent).finish().unwrap();
    assert_eq!(stats.messages, sent.len() as u64);
    assert_eq!(stats.messages_flushed, stats.messages);
    assert_eq!(stats.bytes_flushed, std::fs::metadata(&path).unwrap().len());

    let (reader, read) = read_all(&path);
    assert_eq!(reader.end(), &TraceEnd::Complete);
    reader.require_complete().unwrap();
    assert!(reader.in_log_time_order());
    assert_eq!(reader.message_count(), sent.len() as u64);
    assert_eq!(reader.log_time_range(), Some((sent[0].log_time_ns, sent[sent.len() - 1].log_time_ns)));
    assert_same(&sent, &read);

    // One channel per topic, with the schema of its kind.
    let names: Vec<&str> = reader.channels().iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "loch/sensor",
            "loch/command",
            "loch/joint_state",
            "loch/walk",
            "loch/status",
            "loch/sim/state",
            "loch/can/can0",
            "loch/can/right_leg"
        ]
    );
    for c in reader.channels() {
        let topic = c.topic.unwrap();
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.schema_encoding, SCHEMA_ENCODING);
        assert_eq!(c.schema_name, topic.kind().schema_name());
        assert_eq!(c.message_count, 300, "{}", c.name);
    }
}

#[test]
fn ten_seconds_at_the_nominal_rates_lose_nothing() {
    let dir = TempDir::new("ten-seconds");
    let path = dir.path("t.mcap");
    let sent = simulate(10.0, 5_000_000_000, true);
    let sensors = sent.iter().filter(|s| s.topic == Topic::Sensor).count();
    let commands = sent.iter().filter(|s| s.topic == Topic::Command).count();
    assert_eq!((sensors, commands), (10_000, 2_000));
    let stats = write_all(&path, &sent).finish().unwrap();
    // Chunks close every second of log time.
    assert!((10..=11).contains(&stats.chunks), "{stats:?}");

    let (reader, read) = read_all(&path);
    assert!(reader.end().is_complete());
    assert_same(&sent, &read);
    assert!(read.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    for (topic, count) in [(Topic::Sensor, 10_000), (Topic::Command, 2_000), (Topic::Status, 2_000)] {
        assert_eq!(reader.channel(topic).unwrap().message_count, count);
        // Sequence numbers of each topic come back gap-free.
        let seqs: Vec<u64> = read.iter().filter(|m| m.topic == topic).map(|m| m.record.seq()).collect();
        assert!(seqs.iter().enumerate().all(|(i, s)| *s == i as u64), "{topic}");
    }
}

#[test]
fn sequence_numbers_wider_than_32_bits_are_kept_in_the_record() {
    let dir = TempDir::new("wide-seq");
    let path = dir.path("t.mcap");
    let mut n = Numbers::new(3);
    let seq = (7u64 << 32) + 12;
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.write(Topic::Sensor, 10, 9, &common::sensor(&mut n, seq, 9)).unwrap();
    w.finish().unwrap();
    let (_, read) = read_all(&path);
    assert_eq!(read[0].sequence, 12);
    assert_eq!(read[0].record.seq(), seq);
}

#[test]
fn attachments_and_metadata_round_trip() {
    let dir = TempDir::new("attach");
    let path = dir.path("t.mcap");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let urdf = std::fs::read(root.join("loch.urdf")).unwrap_or_else(|_| b"<robot name=\"loch\"/>".to_vec());
    let toml = std::fs::read(root.join("loch.toml")).unwrap_or_else(|_| b"[control]\n".to_vec());
    let binary: Vec<u8> = (0..=255u8).cycle().take(100_000).collect();

    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.attach("loch.urdf", "application/xml", &urdf).unwrap();
    w.attach("loch.toml", "application/toml", &toml).unwrap();
    let mut n = Numbers::new(1);
    w.write(Topic::Sensor, 100, 99, &common::sensor(&mut n, 0, 99)).unwrap();
    w.attach("blob.bin", "application/octet-stream", &binary).unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("robot".to_string(), "LOCH".to_string());
    meta.insert("run".to_string(), "floor 2, \"uneven\"".to_string());
    w.write_metadata("loch.run", &meta).unwrap();
    w.write(Topic::Sensor, 200, 199, &common::sensor(&mut n, 1, 199)).unwrap();
    w.finish().unwrap();

    let (reader, read) = read_all(&path);
    assert!(reader.end().is_complete());
    assert_eq!(read.len(), 2);
    let names: Vec<&str> = reader.attachments().iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, ["loch.urdf", "loch.toml", "blob.bin"]);
    assert_eq!(reader.attachment("loch.urdf").unwrap().data, urdf);
    assert_eq!(reader.attachment("loch.urdf").unwrap().media_type, "application/xml");
    assert_eq!(reader.attachment("loch.toml").unwrap().data, toml);
    let blob = reader.attachment("blob.bin").unwrap();
    assert_eq!((blob.data.as_slice(), blob.log_time_ns), (binary.as_slice(), 100));
    let trace_meta = &reader.metadata()[0];
    assert_eq!(trace_meta.name, loch_trace::TRACE_METADATA);
    assert_eq!(trace_meta.entries["format_version"], loch_trace::FORMAT_VERSION);
    assert_eq!(reader.metadata()[1].entries, meta);
    assert!(reader.header().library.starts_with("loch-trace/"));
}

#[test]
fn dropping_the_writer_finishes_the_file() {
    let dir = TempDir::new("drop");
    let path = dir.path("t.mcap");
    let sent = simulate(1.5, 0, false);
    drop(write_all(&path, &sent));
    let (reader, read) = read_all(&path);
    assert!(reader.end().is_complete(), "{:?}", reader.end());
    assert_same(&sent, &read);
}

#[test]
fn an_empty_trace_is_complete() {
    let dir = TempDir::new("empty");
    let path = dir.path("t.mcap");
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.add_topic(Topic::Status).unwrap();
    w.finish().unwrap();
    let (reader, read) = read_all(&path);
    assert!(reader.end().is_complete());
    assert!(read.is_empty());
    assert_eq!(reader.log_time_range(), None);
    assert_eq!(reader.channels().len(), 1);
    assert_eq!(reader.channels()[0].message_count, 0);
}

#[test]
fn the_writer_refuses_what_it_cannot_keep() {
    let dir = TempDir::new("refuse");
    let path = dir.path("t.mcap");
    let mut n = Numbers::new(9);
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    let s = common::sensor(&mut n, 0, 0);

    let e = w.write(Topic::Command, 10, 10, &s).unwrap_err();
    assert!(matches!(e, TraceError::TopicMismatch { kind: RecordKind::Sensor, .. }), "{e}");
    w.write(Topic::Sensor, 10, 10, &s).unwrap();
    let e = w.write(Topic::Sensor, 9, 9, &s).unwrap_err();
    assert!(matches!(e, TraceError::LogTimeBackwards { log_time_ns: 9, last_log_time_ns: 10, .. }), "{e}");
    assert!(e.to_string().contains("t.mcap"), "{e}");
    let bad_can = CanRecord { seq: 0, t_ns: 0, id: 0x800, flags: 0, len: 0, data: vec![] };
    let e = w.write(Topic::can("can0").unwrap(), 11, 11, &bad_can).unwrap_err();
    assert!(matches!(e, TraceError::InvalidRecord { .. }), "{e}");
    // Equal log times are fine; the refused messages left no trace.
    w.write(Topic::Sensor, 10, 10, &s).unwrap();
    assert_eq!(w.stats().messages, 2);
    w.finish().unwrap();
    let (reader, read) = read_all(&path);
    assert_eq!(read.len(), 2);
    assert_eq!(reader.channels().len(), 1);

    // An existing file is not overwritten unless asked.
    let e = TraceWriter::create(&path, TraceOptions::default()).unwrap_err();
    assert!(matches!(e, TraceError::Create { .. }), "{e}");
    assert_eq!(TraceReader::open(&path).unwrap().message_count(), 2);
    let w = TraceWriter::create(&path, TraceOptions { overwrite: true, ..TraceOptions::default() }).unwrap();
    w.finish().unwrap();
    assert_eq!(TraceReader::open(&path).unwrap().message_count(), 0);
}

#[cfg(unix)]
#[test]
fn trace_files_are_not_readable_by_others() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new("mode");
    let path = dir.path("t.mcap");
    TraceWriter::create(&path, TraceOptions::default()).unwrap().finish().unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode();
    assert_eq!(mode & 0o007, 0, "{mode:o}");
}

#[test]
fn flush_due_closes_a_quiet_chunk() {
    let dir = TempDir::new("flush-due");
    let path = dir.path("t.mcap");
    let mut n = Numbers::new(5);
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.write(Topic::Status, 1_000, 1_000, &common::status(&mut n, 0, 1_000)).unwrap();
    assert!(!w.flush_due(500_000_000).unwrap());
    assert_eq!(w.stats().messages_flushed, 0);
    assert!(w.flush_due(1_000_001_000).unwrap());
    assert_eq!(w.stats().messages_flushed, 1);
    assert!(!w.flush_due(9_000_000_000).unwrap(), "nothing open");
    w.finish().unwrap();
}

/// Files from other MCAP writers: foreign channels, other compressions, no chunks, no
/// summary, messages out of log-time order.
#[test]
fn files_from_other_writers_are_read() {
    use mcap::{Compression, WriteOptions, records::MessageHeader};
    let dir = TempDir::new("foreign");
    let mut n = Numbers::new(11);
    let sensor = |n: &mut Numbers, seq| serde_json::to_vec(&common::sensor(n, seq, 0)).unwrap();
    let variants = [
        ("lz4", WriteOptions::new().compression(Some(Compression::Lz4))),
        ("none", WriteOptions::new().compression(None)),
        ("unchunked", WriteOptions::new().use_chunks(false)),
        ("no-summary", WriteOptions::new().emit_summary_records(false).emit_summary_offsets(false)),
        ("small-chunks", WriteOptions::new().chunk_size(Some(200))),
    ];
    for (name, options) in variants {
        let path = dir.path(&format!("{name}.mcap"));
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = options.create(file).unwrap();
        let schema =
            w.add_schema("loch.SensorFrame", "jsonschema", RecordKind::Sensor.schema().as_bytes()).unwrap();
        let sensor_ch = w.add_channel(schema, "loch/sensor", "json", &BTreeMap::new()).unwrap();
        let other = w.add_channel(0, "/tf", "json", &BTreeMap::new()).unwrap();
        for (i, log_time) in [30u64, 10, 20, 40].into_iter().enumerate() {
            let header =
                MessageHeader { channel_id: sensor_ch, sequence: i as u32, log_time, publish_time: log_time };
            w.write_to_known_channel(&header, &sensor(&mut n, i as u64)).unwrap();
            let header = MessageHeader { channel_id: other, sequence: 0, log_time, publish_time: log_time };
            w.write_to_known_channel(&header, b"{}").unwrap();
        }
        w.finish().unwrap();
        drop(w);

        let reader = TraceReader::open(&path).unwrap();
        assert!(reader.end().is_complete(), "{name}: {:?}", reader.end());
        assert!(!reader.in_log_time_order(), "{name}");
        assert_eq!(reader.message_count(), 8, "{name}");
        assert_eq!(reader.channels()[1].topic, None);
        let mut messages = reader.messages().unwrap();
        let seqs: Vec<u32> = messages.by_ref().map(|m| m.unwrap().sequence).collect();
        assert_eq!(seqs, [0, 1, 2, 3], "{name}: file order");
        assert_eq!(messages.skipped(), 4);
        assert_eq!(messages.end(), Some(&TraceEnd::Complete));
        let sorted: Vec<u64> = reader.messages_sorted().unwrap().iter().map(|m| m.log_time_ns).collect();
        assert_eq!(sorted, [10, 20, 30, 40], "{name}");
    }
}

#[test]
fn a_message_that_does_not_decode_is_an_error_naming_it_and_reading_goes_on() {
    use mcap::records::MessageHeader;
    let dir = TempDir::new("decode");
    let path = dir.path("t.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    let ch = w.add_channel(0, "loch/command", "json", &BTreeMap::new()).unwrap();
    let good = serde_json::to_vec(&common::command(&mut Numbers::new(1), 5, 0, 4)).unwrap();
    for (seq, data) in [(1, &b"{\"seq\": 1}"[..]), (2, &good[..])] {
        let header = MessageHeader { channel_id: ch, sequence: seq, log_time: 77, publish_time: 0 };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    let reader = TraceReader::open(&path).unwrap();
    let items: Vec<_> = reader.messages().unwrap().collect();
    assert_eq!(items.len(), 2);
    let e = items[0].as_ref().unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, TraceError::Decode { sequence: 1, log_time_ns: 77, .. }), "{text}");
    assert!(
        text.contains("t.mcap") && text.contains("loch/command") && text.contains("missing field"),
        "{text}"
    );
    assert_eq!(items[1].as_ref().unwrap().sequence, 2);
}

#[test]
fn sim_state_records_round_trip() {
    let dir = TempDir::new("sim-state");
    let path = dir.path("t.mcap");
    let mut n = Numbers::new(21);
    // 2 s at 200 Hz beside the status: the ground truth of a lockstep run.
    let mut sent = Vec::new();
    for seq in 0..400u64 {
        let t = 1_000_000_000 + seq * 5_000_000;
        sent.push(Sent {
            topic: Topic::Status,
            log_time_ns: t,
            publish_time_ns: t,
            record: common::status(&mut n, seq, t).into(),
        });
        sent.push(Sent {
            topic: Topic::SimState,
            log_time_ns: t + 10,
            publish_time_ns: t,
            record: common::sim_state(&mut n, seq + 1, t).into(),
        });
    }
    let stats = write_all(&path, &sent).finish().unwrap();
    assert_eq!(stats.messages, 800);
    let (reader, read) = read_all(&path);
    reader.require_complete().unwrap();
    assert_same(&sent, &read);
    let channel = reader.channel(Topic::SimState).unwrap();
    assert_eq!((channel.name.as_str(), channel.schema_name.as_str()), ("loch/sim/state", "loch.SimState"));
    assert_eq!((channel.message_count, channel.schema_encoding.as_str()), (400, SCHEMA_ENCODING));
    let states: Vec<_> = read.iter().filter_map(|m| m.record.as_sim_state()).collect();
    assert_eq!(states.len(), 400);
    assert!(states.iter().enumerate().all(|(i, s)| s.seq == i as u64 + 1), "gap-free sequence numbers");
    assert!(states.iter().any(|s| s.fallen && s.fall.is_none()));
    assert!(states.iter().any(|s| s.fallen && s.fall.as_deref().is_some_and(|f| f.contains('ü'))));
    assert!(states.iter().any(|s| !s.fallen && s.fall.is_none()));
    // A sim-state record goes on its own topic only.
    let mut w = TraceWriter::create(dir.path("u.mcap"), TraceOptions::default()).unwrap();
    let e = w.write(Topic::Status, 1, 1, &common::sim_state(&mut n, 0, 1)).unwrap_err();
    assert!(matches!(e, TraceError::TopicMismatch { kind: RecordKind::SimState, .. }), "{e}");
    let e = w.write(Topic::SimState, 1, 1, &common::status(&mut n, 0, 1)).unwrap_err();
    assert!(matches!(e, TraceError::TopicMismatch { kind: RecordKind::Status, .. }), "{e}");
    w.finish().unwrap();
}

/// A `loch/sim/state` message that is not a `loch.SimState` record (another writer's, a
/// future version's, garbage): a `Decode` error naming the channel, and reading goes on.
#[test]
fn a_sim_state_message_that_does_not_decode_is_a_clear_error() {
    use mcap::records::MessageHeader;
    let dir = TempDir::new("sim-state-decode");
    let path = dir.path("t.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    // Under another schema name too: the channel name decides the record kind.
    let schema = w.add_schema("loch.SimState.v9", "jsonschema", b"{}").unwrap();
    let ch = w.add_channel(schema, "loch/sim/state", "json", &BTreeMap::new()).unwrap();
    let good = serde_json::to_vec(&common::sim_state(&mut Numbers::new(1), 9, 0)).unwrap();
    let text = String::from_utf8(good.clone()).unwrap();
    let as_number = text.replace("\"fallen\":false", "\"fallen\":0");
    assert_ne!(as_number, text);
    let bad: [&[u8]; 5] =
        [b"{\"seq\": 1, \"t_ns\": 2}", as_number.as_bytes(), b"\xff\xfe not json", b"", b"[1, 2, 3]"];
    for (i, data) in bad.iter().chain([&good[..]].iter()).enumerate() {
        let header =
            MessageHeader { channel_id: ch, sequence: i as u32, log_time: 100 + i as u64, publish_time: 0 };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    let reader = TraceReader::open(&path).unwrap();
    assert!(reader.end().is_complete());
    assert_eq!(reader.channels()[0].topic, Some(Topic::SimState));
    let items: Vec<_> = reader.messages().unwrap().collect();
    assert_eq!(items.len(), 6);
    for (i, item) in items[..5].iter().enumerate() {
        let e = item.as_ref().unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, TraceError::Decode { sequence, .. } if *sequence == i as u32), "{text}");
        assert!(text.contains("t.mcap") && text.contains("loch/sim/state"), "{text}");
    }
    assert!(items[0].as_ref().unwrap_err().to_string().contains("missing field"));
    let last = items[5].as_ref().unwrap();
    assert_eq!(last.record.as_sim_state().map(|s| s.seq), Some(9));
}

/// Traces written before `loch/sim/state` existed (`tests/data`, made by
/// `scripts/record-test-traces`) read as they did: every message decodes, and there is no
/// sim-state channel.
#[test]
fn traces_without_sim_state_still_read() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    let mut checked = 0;
    for name in ["flat.mcap", "hump.mcap", "hump-off.mcap"] {
        let path = data.join(name);
        if !path.exists() {
            eprintln!("{}: not there, skipped", path.display());
            continue;
        }
        let (reader, read) = read_all(&path);
        reader.require_complete().unwrap();
        assert_eq!(read.len() as u64, reader.message_count(), "{name}");
        if reader.channel(Topic::SimState).is_none() {
            assert!(read.iter().all(|m| m.record.as_sim_state().is_none()), "{name}");
        }
        assert!(read.iter().any(|m| m.record.as_command().is_some()), "{name}");
        checked += 1;
    }
    // Also a trace made here the old way: the five topics of a lockstep run.
    let dir = TempDir::new("old");
    let path = dir.path("t.mcap");
    let sent = simulate(0.5, 0, false);
    write_all(&path, &sent).finish().unwrap();
    let (reader, read) = read_all(&path);
    assert!(reader.channel(Topic::SimState).is_none());
    assert_same(&sent, &read);
    eprintln!("{checked} recorded traces checked");
}
