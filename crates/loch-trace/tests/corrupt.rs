//! Damaged and foreign files: clear, typed errors naming the file and the byte offset, the
//! undamaged part still read, and never a panic (fuzz-style property tests).
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::{TempDir, simulate, top_level_records};
use loch_trace::{TraceEnd, TraceError, TraceReader};
use proptest::prelude::*;
use std::sync::OnceLock;

/// A small valid trace (1.2 s, two chunks, an attachment), built once.
fn valid_trace() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = TempDir::new("valid");
        let path = dir.path("t.mcap");
        let mut w = loch_trace::TraceWriter::create(&path, loch_trace::TraceOptions::default()).unwrap();
        w.attach("loch.urdf", "application/xml", b"<robot name=\"loch\"/>").unwrap();
        for s in simulate(1.2, 0, true) {
            w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
        }
        w.finish().unwrap();
        std::fs::read(&path).unwrap()
    })
}

/// Opens and reads everything; returns how the file ended (or the open error's text).
fn read_everything(bytes: Vec<u8>) -> Result<(TraceEnd, usize), String> {
    let reader = TraceReader::from_bytes("fuzz.mcap", bytes).map_err(|e| e.to_string())?;
    let _ = reader.channels();
    let _ = reader.attachments();
    let _ = reader.require_complete().map_err(|e| e.to_string());
    let mut messages = reader.messages().map_err(|e| e.to_string())?;
    let mut ok = 0;
    for m in messages.by_ref() {
        if m.is_ok() {
            ok += 1;
        }
    }
    assert!(ok as u64 <= reader.message_count());
    Ok((messages.end().cloned().unwrap_or(TraceEnd::Complete), ok))
}

#[test]
fn files_that_are_not_mcap_say_so() {
    let dir = TempDir::new("not-mcap");
    for (name, bytes) in [
        ("empty.mcap", &b""[..]),
        ("short.mcap", &b"\x89MCA"[..]),
        ("text.mcap", &b"time,x,y\n0,1,2\n"[..]),
        ("png.mcap", &b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR"[..]),
    ] {
        let path = dir.path(name);
        std::fs::write(&path, bytes).unwrap();
        let e = TraceReader::open(&path).unwrap_err();
        assert!(matches!(e, TraceError::NotMcap { .. }), "{name}: {e}");
        assert!(e.to_string().contains(name), "{e}");
    }
    let e = TraceReader::open(dir.path("missing.mcap")).unwrap_err();
    assert!(matches!(e, TraceError::Open { .. }), "{e}");
    assert!(e.to_string().contains("missing.mcap"), "{e}");
}

#[test]
fn a_damaged_chunk_is_reported_at_its_offset_and_what_comes_before_is_read() {
    let bytes = valid_trace();
    let records = top_level_records(bytes);
    let chunks: Vec<(usize, usize)> = records.iter().filter(|r| r.1 == 0x06).map(|r| (r.0, r.2)).collect();
    assert!(chunks.len() >= 2, "{records:?}");
    let first = TraceReader::from_bytes("ok.mcap", bytes.to_vec()).unwrap();
    let (second_at, second_len) = chunks[1];

    // Flip a byte in the middle of the second chunk's compressed data.
    let mut damaged = bytes.to_vec();
    damaged[second_at + 9 + second_len / 2] ^= 0x5a;
    let reader = TraceReader::from_bytes("damaged.mcap", damaged).unwrap();
    let TraceEnd::Corrupt { at_byte, after_messages, detail } = reader.end().clone() else {
        panic!("{:?}", reader.end())
    };
    assert_eq!(at_byte, second_at as u64, "{detail}");
    let in_first = reader.message_count();
    assert!(in_first > 0 && after_messages <= in_first && in_first < first.message_count());
    let read = reader.messages().unwrap().collect::<Result<Vec<_>, _>>().unwrap();
    assert!(read.len() as u64 >= after_messages);
    let e = reader.require_complete().unwrap_err().to_string();
    assert!(e.contains("damaged.mcap") && e.contains(&format!("byte {second_at}")), "{e}");
}

#[test]
fn damage_outside_chunks_is_found_too() {
    let bytes = valid_trace();
    let records = top_level_records(bytes);
    let (attach_at, _, attach_len) = *records.iter().find(|r| r.1 == 0x09).unwrap();
    let mut damaged = bytes.to_vec();
    damaged[attach_at + 9 + attach_len - 6] ^= 1; // in the attachment's data: its CRC fails
    let reader = TraceReader::from_bytes("a.mcap", damaged).unwrap();
    assert!(
        matches!(reader.end(), TraceEnd::Corrupt { at_byte, after_messages: 0, .. } if *at_byte == attach_at as u64),
        "{:?}",
        reader.end()
    );

    // A bad end magic, and bytes after it.
    let mut bad_end = bytes.to_vec();
    let n = bad_end.len();
    bad_end[n - 1] = b'X';
    let reader = TraceReader::from_bytes("end.mcap", bad_end).unwrap();
    assert!(matches!(reader.end(), TraceEnd::Corrupt { .. }), "{:?}", reader.end());
    assert_eq!(
        reader.message_count(),
        TraceReader::from_bytes("ok", bytes.to_vec()).unwrap().message_count()
    );
    let mut trailing = bytes.to_vec();
    trailing.extend_from_slice(b"junk");
    let reader = TraceReader::from_bytes("trailing.mcap", trailing).unwrap();
    assert!(matches!(reader.end(), TraceEnd::Corrupt { .. }), "{:?}", reader.end());
}

#[test]
fn a_lying_length_does_not_allocate_it() {
    // Magic, a header, then a record that claims 2^62 bytes.
    let bytes = valid_trace();
    let records = top_level_records(bytes);
    let (second, _, _) = records[1];
    let mut lying = bytes[..second].to_vec();
    lying.push(0x05);
    lying.extend_from_slice(&(1u64 << 62).to_le_bytes());
    lying.extend_from_slice(&[0; 100]);
    let reader = TraceReader::from_bytes("lying.mcap", lying).unwrap();
    assert!(matches!(reader.end(), TraceEnd::Truncated { .. }), "{:?}", reader.end());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let _ = read_everything(bytes.clone());
        let mut with_magic = mcap::MAGIC.to_vec();
        with_magic.extend_from_slice(&bytes);
        let _ = read_everything(with_magic);
    }

    #[test]
    fn arbitrary_records_after_a_valid_header_never_panic(
        records in proptest::collection::vec((any::<u8>(), proptest::collection::vec(any::<u8>(), 0..200)), 0..8),
        opcodes in proptest::collection::vec(1u8..=0x0F, 8),
    ) {
        let bytes = valid_trace();
        let header_end = top_level_records(bytes)[1].0;
        let mut file = bytes[..header_end].to_vec();
        for (i, (op, body)) in records.iter().enumerate() {
            // Mostly known opcodes, so the body parsers get exercised.
            let op = if op % 4 == 0 { *op } else { opcodes[i % opcodes.len()] };
            file.push(op);
            file.extend_from_slice(&(body.len() as u64).to_le_bytes());
            file.extend_from_slice(body);
        }
        let _ = read_everything(file);
    }

    #[test]
    fn truncations_never_panic_and_keep_a_prefix(cut in 0usize..100_000) {
        let bytes = valid_trace();
        let cut = cut % (bytes.len() + 1);
        let full = TraceReader::from_bytes("full", bytes.to_vec()).unwrap().message_count();
        if let Ok((end, n)) = read_everything(bytes[..cut].to_vec()) {
            prop_assert!(n as u64 <= full);
            prop_assert!(cut == bytes.len() || !end.is_complete());
        }
    }

    #[test]
    fn damaged_bytes_never_panic(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..6)) {
        let mut bytes = valid_trace().to_vec();
        let n = bytes.len();
        for (at, x) in flips {
            bytes[at % n] ^= x | 1;
        }
        let _ = read_everything(bytes);
    }
}
