//! A recording that is killed keeps everything up to its last flushed chunk, at most about a
//! second of data is lost, and what is left reads with the project's reader.
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::{Sent, TempDir, assert_same, simulate, top_level_records};
use loch_trace::{TraceEnd, TraceOptions, TraceReader, TraceWriter};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const ONE_SECOND_NS: u64 = 1_000_000_000;

/// What was lost spans less than one chunk interval of log time.
fn assert_lost_under_a_second(sent: &[Sent], kept: usize, written: usize) {
    assert!(kept <= written);
    if kept < written {
        let span = sent[written - 1].log_time_ns - sent[kept].log_time_ns;
        assert!(span < ONE_SECOND_NS, "lost {} messages over {span} ns", written - kept);
    }
}

fn read_prefix(name: &str, bytes: &[u8]) -> (TraceReader, Vec<loch_trace::TraceMessage>) {
    let reader = TraceReader::from_bytes(name, bytes.to_vec()).unwrap();
    let mut messages = reader.messages().unwrap();
    let read = messages.by_ref().collect::<Result<Vec<_>, _>>().unwrap();
    assert_eq!(messages.end(), Some(reader.end()));
    (reader, read)
}

#[test]
fn a_forgotten_writer_keeps_its_flushed_chunks() {
    let dir = TempDir::new("forget");
    let path = dir.path("t.mcap");
    let sent = simulate(3.7, 1_000, true);
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.attach("loch.urdf", "application/xml", b"<robot name=\"loch\"/>").unwrap();
    for s in &sent {
        w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
    }
    let stats = w.stats();
    // As if the process died here: nothing more reaches the file, no destructor runs.
    std::mem::forget(w);

    let reader = TraceReader::open(&path).unwrap();
    let flushed = stats.messages_flushed as usize;
    assert_eq!(
        reader.end(),
        &TraceEnd::Truncated {
            at_byte: std::fs::metadata(&path).unwrap().len(),
            after_messages: flushed as u64
        }
    );
    assert_eq!(reader.message_count(), stats.messages_flushed);
    assert_eq!(stats.chunks, 3);
    assert_lost_under_a_second(&sent, flushed, sent.len());
    let read = reader.messages().unwrap().collect::<Result<Vec<_>, _>>().unwrap();
    assert_same(&sent[..flushed], &read);
    assert!(reader.attachment("loch.urdf").is_some());
    let e = reader.require_complete().unwrap_err().to_string();
    assert!(
        e.contains("t.mcap") && e.contains("truncated") && e.contains(&format!("after {flushed} messages")),
        "{e}"
    );
}

/// The file as it is on disk at any moment of a recording reads back to exactly the messages
/// flushed by then.
#[test]
fn the_file_at_any_moment_holds_what_was_flushed() {
    let dir = TempDir::new("snapshots");
    let path = dir.path("t.mcap");
    let sent = simulate(4.3, 0, false);
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    let mut checked = 0;
    for (i, s) in sent.iter().enumerate() {
        w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
        if i % 1733 == 0 || i + 1 == sent.len() {
            let stats = w.stats();
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(bytes.len() as u64, stats.bytes_flushed);
            let (reader, read) = read_prefix("snapshot", &bytes);
            assert!(matches!(reader.end(), TraceEnd::Truncated { .. }), "{:?}", reader.end());
            let kept = stats.messages_flushed as usize;
            assert_same(&sent[..kept], &read);
            assert_lost_under_a_second(&sent, kept, i + 1);
            checked += 1;
        }
    }
    assert!(checked > 4);
    w.finish().unwrap();
}

/// Cut the finished file anywhere: the reader gets every message of every chunk that is
/// wholly before the cut (counted independently with the mcap crate), and says it is
/// truncated.
#[test]
fn a_file_cut_anywhere_reads_up_to_its_last_whole_chunk() {
    let dir = TempDir::new("cuts");
    let path = dir.path("t.mcap");
    let sent = simulate(2.6, 0, true);
    common::write_all(&path, &sent).finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let mut chunk_ends = Vec::new();
    for (at, op, len) in top_level_records(&bytes) {
        if op == 0x06 {
            let body = &bytes[at + 9..at + 9 + len];
            let mcap::records::Record::Chunk { header, data } = mcap::parse_record(op, body).unwrap() else {
                panic!("not a chunk")
            };
            let n = mcap::read::ChunkReader::new(header, &data)
                .unwrap()
                .filter(|r| matches!(r, Ok(mcap::records::Record::Message { .. })))
                .count();
            chunk_ends.push((at + 9 + len, n));
        }
    }
    assert_eq!(chunk_ends.iter().map(|(_, n)| n).sum::<usize>(), sent.len());
    let expected =
        |cut: usize| chunk_ends.iter().filter(|(end, _)| *end <= cut).map(|(_, n)| n).sum::<usize>();

    // About 150 cuts spread over the file, and each chunk's end and the bytes around it.
    let mut cuts: Vec<usize> = (8..bytes.len()).step_by(bytes.len() / 150).collect();
    for (end, _) in &chunk_ends {
        cuts.extend([end - 1, *end, end + 1]);
    }
    cuts.extend([8, 9, 17, bytes.len() - 9, bytes.len() - 8, bytes.len() - 1]);
    for cut in cuts {
        let (reader, read) = read_prefix(&format!("cut at {cut}"), &bytes[..cut]);
        assert!(matches!(reader.end(), TraceEnd::Truncated { .. }), "cut {cut}: {:?}", reader.end());
        assert_eq!(read.len(), expected(cut), "cut {cut}");
        assert_same(&sent[..read.len()], &read);
    }
    for short in 0..8 {
        assert!(TraceReader::from_bytes("short", bytes[..short].to_vec()).is_err());
    }
    let (reader, read) = read_prefix("whole", &bytes);
    assert!(reader.end().is_complete());
    assert_eq!(read.len(), sent.len());
}

/// The child half of [`a_killed_recording_keeps_its_flushed_chunks`]: records, reports what
/// it flushed, then waits to be killed.
#[test]
#[ignore = "child process of a_killed_recording_keeps_its_flushed_chunks"]
fn recording_child() {
    let Ok(path) = std::env::var("LOCH_TRACE_CHILD_PATH") else { return };
    let sent = simulate(3.5, 0, true);
    let mut w = TraceWriter::create(&path, TraceOptions::default()).unwrap();
    w.attach("loch.toml", "application/toml", b"[control]\n").unwrap();
    for s in &sent {
        w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
    }
    let stats = w.stats();
    println!("LOCH-TRACE-READY {} {}", stats.messages_flushed, stats.messages);
    // Wait for SIGKILL; a parent that never kills gets a process that ends by itself,
    // still without finishing the file.
    std::thread::sleep(Duration::from_secs(60));
    std::process::exit(3);
}

/// A real `kill -9` of a recording process.
#[test]
fn a_killed_recording_keeps_its_flushed_chunks() {
    let dir = TempDir::new("kill");
    let path = dir.path("t.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "recording_child", "--ignored", "--nocapture", "--test-threads=1"])
        .env("LOCH_TRACE_CHILD_PATH", &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            // The test harness may put its own "test recording_child ... " in front.
            if let Some((_, rest)) = line.split_once("LOCH-TRACE-READY ") {
                let _ = tx.send(rest.to_string());
                return;
            }
        }
    });
    let report = rx.recv_timeout(Duration::from_secs(300));
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    let report = report.expect("the child reports before it is killed");
    assert!(!status.success());
    let mut numbers = report.split(' ').map(|n| n.parse::<usize>().unwrap());
    let (flushed, written) = (numbers.next().unwrap(), numbers.next().unwrap());

    let sent = simulate(3.5, 0, true);
    assert_eq!(written, sent.len());
    let reader = TraceReader::open(&path).unwrap();
    assert!(matches!(reader.end(), TraceEnd::Truncated { .. }), "{:?}", reader.end());
    assert_eq!(reader.message_count() as usize, flushed);
    assert_lost_under_a_second(&sent, flushed, written);
    assert_eq!(reader.attachment("loch.toml").unwrap().data, b"[control]\n");
    let read = reader.messages().unwrap().collect::<Result<Vec<_>, _>>().unwrap();
    assert_same(&sent[..flushed], &read);
}
