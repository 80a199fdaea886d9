//! Other MCAP implementations accept the files: the `mcap` CLI (`mcap doctor`, `mcap info`)
//! when it is on PATH; Foxglove's Python `mcap` library (`pip install mcap`) when `python3`
//! can import it; and `@mcap/core`, the TypeScript reader the Foxglove app itself uses, when
//! `node` can require it (`npm install @mcap/core @mcap/support @mcap/nodejs` in a folder,
//! then `NODE_PATH=<folder>/node_modules`). Each check is skipped, with a note on stderr, when
//! its tool is absent (none is installed by default on the project's machines), unless
//! `LOCH_REQUIRE_MCAP_TOOLS` is set: then the Python and the TypeScript checks must run (the
//! `mcap` CLI is a Go binary that no package registry reachable here ships, so it stays
//! optional).
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

mod common;

use common::{TempDir, simulate};
use loch_trace::{TraceOptions, TraceReader, TraceWriter};
use std::path::Path;
use std::process::Command;

/// A complete trace and a killed one (the writer forgotten mid-recording).
fn traces(dir: &TempDir) -> (std::path::PathBuf, std::path::PathBuf, u64) {
    let complete = dir.path("complete.mcap");
    let killed = dir.path("killed.mcap");
    for (path, finish) in [(&complete, true), (&killed, false)] {
        let mut w = TraceWriter::create(path, TraceOptions::default()).unwrap();
        w.attach("loch.urdf", "application/xml", b"<robot name=\"loch\"/>").unwrap();
        w.attach("loch.toml", "application/toml", b"[control]\n").unwrap();
        for s in simulate(2.5, 0, true) {
            w.write(s.topic, s.log_time_ns, s.publish_time_ns, &s.record).unwrap();
        }
        if finish {
            w.finish().unwrap();
        } else {
            std::mem::forget(w);
        }
    }
    let kept = TraceReader::open(&killed).unwrap().message_count();
    (complete, killed, kept)
}

fn have(program: &str, args: &[&str]) -> bool {
    Command::new(program).args(args).output().is_ok_and(|o| o.status.success())
}

/// Skips (returns true) when a tool is missing, or fails when the tools are required.
fn skip(missing: &str, required: bool) -> bool {
    assert!(
        !required || std::env::var_os("LOCH_REQUIRE_MCAP_TOOLS").is_none(),
        "LOCH_REQUIRE_MCAP_TOOLS is set but {missing}"
    );
    eprintln!("skipped: {missing}");
    true
}

#[test]
fn the_mcap_cli_accepts_the_files() {
    if !have("mcap", &["version"]) && skip("the `mcap` CLI is not on PATH", false) {
        return;
    }
    let dir = TempDir::new("cli");
    let (complete, killed, _) = traces(&dir);
    for args in [&["doctor"][..], &["info"][..]] {
        let out = Command::new("mcap").args(args).arg(&complete).output().unwrap();
        assert!(out.status.success(), "mcap {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    // A killed recording has no summary: `mcap recover` rebuilds one, and the result passes.
    let recovered = dir.path("recovered.mcap");
    let out = Command::new("mcap").arg("recover").arg(&killed).arg("-o").arg(&recovered).output().unwrap();
    assert!(out.status.success(), "mcap recover: {}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new("mcap").arg("doctor").arg(&recovered).output().unwrap();
    assert!(out.status.success(), "mcap doctor: {}", String::from_utf8_lossy(&out.stderr));
}

/// Reads a file with the Python library: prints the messages, the JSON ones that parse, the
/// attachments, and (for a complete file) the statistics' count.
const PYTHON_CHECK: &str = r#"
import json, sys
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message, Attachment, Schema, Channel

path, complete = sys.argv[1], sys.argv[2] == "1"
messages = parsed = 0
attachments = []
schemas = {}
channels = {}
if complete:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and json.loads(schema.data)["type"] == "object"
            assert channel.message_encoding == "json"
            json.loads(message.data)
            messages += 1
            parsed += 1
        attachments = [a.name for a in reader.iter_attachments()]
        assert summary.statistics.message_count == messages, (summary.statistics.message_count, messages)
else:
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Message):
                    messages += 1
                    json.loads(record.data)
                    parsed += 1
                elif isinstance(record, Attachment):
                    attachments.append(record.name)
        except Exception as e:
            print("stopped:", type(e).__name__, file=sys.stderr)
print("OK", messages, parsed, ",".join(attachments))
"#;

fn python_reads(path: &Path, complete: bool) -> (u64, u64, String) {
    let out = Command::new("python3")
        .arg("-c")
        .arg(PYTHON_CHECK)
        .arg(path)
        .arg(if complete { "1" } else { "0" })
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let mut words = stdout.split_whitespace();
    assert_eq!(words.next(), Some("OK"), "{stdout}");
    let messages = words.next().unwrap().parse().unwrap();
    let parsed = words.next().unwrap().parse().unwrap();
    (messages, parsed, words.next().unwrap_or("").to_string())
}

#[test]
fn the_python_mcap_library_reads_the_files() {
    if !have("python3", &["-c", "import mcap.reader, zstandard"])
        && skip("python3 cannot import `mcap` (pip install mcap)", true)
    {
        return;
    }
    let dir = TempDir::new("python");
    let (complete, killed, kept) = traces(&dir);
    let total = TraceReader::open(&complete).unwrap().message_count();
    assert_eq!(python_reads(&complete, true), (total, total, "loch.urdf,loch.toml".to_string()));
    // The killed file: the same messages as this crate's reader recovers.
    assert_eq!(python_reads(&killed, false), (kept, kept, "loch.urdf,loch.toml".to_string()));
    assert!(kept > 0 && kept < total);
}

/// Reads a file with `@mcap/core`: the indexed reader (as Foxglove opens a complete file)
/// or the stream reader (a file without a summary).
const NODE_CHECK: &str = r#"
const fs = require("fs/promises");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");
const { FileHandleReadable } = require("@mcap/nodejs");
(async () => {
  const [path, complete] = [process.argv[1], process.argv[2] === "1"];
  const decompressHandlers = await loadDecompressHandlers();
  const text = (bytes) => new TextDecoder().decode(bytes);
  let messages = 0;
  const attachments = [];
  if (complete) {
    const handle = await fs.open(path, "r");
    const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle), decompressHandlers });
    for (const schema of reader.schemasById.values()) {
      if (schema.encoding !== "jsonschema" || JSON.parse(text(schema.data)).type !== "object") {
        throw new Error("schema " + schema.name);
      }
    }
    for await (const m of reader.readMessages()) { JSON.parse(text(m.data)); messages++; }
    if (reader.statistics.messageCount !== BigInt(messages)) throw new Error("statistics");
    for await (const a of reader.readAttachments()) attachments.push(a.name);
    await handle.close();
  } else {
    const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
    reader.append(await fs.readFile(path));
    try {
      for (let r; (r = reader.nextRecord()); ) {
        if (r.type === "Message") { JSON.parse(text(r.data)); messages++; }
        if (r.type === "Attachment") attachments.push(r.name);
      }
    } catch (e) { console.error("stopped:", e.message); }
  }
  console.log("OK", messages, attachments.join(","));
})().catch((e) => { console.error(e); process.exit(1); });
"#;

fn node_reads(path: &Path, complete: bool) -> (u64, String) {
    let out = Command::new("node")
        .arg("-e")
        .arg(NODE_CHECK)
        .arg(path)
        .arg(if complete { "1" } else { "0" })
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let mut words = stdout.split_whitespace();
    assert_eq!(words.next(), Some("OK"), "{stdout}");
    (words.next().unwrap().parse().unwrap(), words.next().unwrap_or("").to_string())
}

#[test]
fn foxglove_s_typescript_reader_reads_the_files() {
    let probe = "require('@mcap/core'); require('@mcap/support'); require('@mcap/nodejs')";
    if !have("node", &["-e", probe])
        && skip("node cannot require @mcap/core, @mcap/support and @mcap/nodejs (see NODE_PATH)", true)
    {
        return;
    }
    let dir = TempDir::new("node");
    let (complete, killed, kept) = traces(&dir);
    let total = TraceReader::open(&complete).unwrap().message_count();
    assert_eq!(node_reads(&complete, true), (total, "loch.urdf,loch.toml".to_string()));
    assert_eq!(node_reads(&killed, false), (kept, "loch.urdf,loch.toml".to_string()));
}
