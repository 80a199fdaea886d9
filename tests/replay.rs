//! Trace replay: the recorded traces in `tests/data` (made by `scripts/record-test-traces`)
//! are replayed through `loch-sim replay`, and the planning-and-control core reproduces every
//! recorded command bit for bit. The hump is crossed with the controllers on; without them
//! the same walk falls.

use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn loch_sim() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary");
    let path = exe.parent().and_then(Path::parent).expect("target dir").join("loch-sim");
    assert!(path.exists(), "{} is not built: run `cargo build --workspace --bins` first", path.display());
    path
}

fn replay(name: &str) -> serde_json::Value {
    let out =
        Command::new(loch_sim()).args(["replay", "--json"]).arg(data(name)).output().expect("loch-sim runs");
    assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("json")
}

fn summary(name: &str) -> serde_json::Value {
    let reader = loch_trace::TraceReader::open(data(name)).expect("trace");
    let meta = reader.metadata().iter().find(|m| m.name == "summary").expect("summary metadata");
    serde_json::from_str(meta.entries.get("json").expect("json entry")).expect("summary json")
}

#[test]
fn replays_reproduce_the_recorded_commands() {
    for name in ["flat.mcap", "hump.mcap", "hump-off.mcap"] {
        let size = std::fs::metadata(data(name)).expect("trace").len();
        assert!(size < 2 << 20, "{name} is {size} bytes; keep test traces under 2 MB");
        let r = replay(name);
        assert!(r["commands_compared"].as_u64().expect("count") > 200, "{name}: {r}");
        assert_eq!(r["max_deviation_rad"], 0.0, "{name}: {r}");
        assert!(r["first_divergence_t_s"].is_null(), "{name}: {r}");
    }
}

#[test]
fn the_hump_needs_the_controllers() {
    let on = summary("hump.mcap");
    assert_eq!(on["fell"], false, "{on}");
    assert_eq!(on["steps_completed"], on["steps_requested"], "{on}");
    let off = summary("hump-off.mcap");
    assert_eq!(off["fell"], true, "{off}");
}

#[test]
fn broken_traces_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("loch-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let bytes = std::fs::read(data("flat.mcap")).expect("trace");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").expect("write");
    for (file, what) in [(&cut, "cut.mcap"), (&junk, "junk.mcap")] {
        let out = Command::new(loch_sim()).args(["replay", "--json"]).arg(file).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{what}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(what) && !err.contains("panicked"), "{what}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A copy of `name`, each message through `edit` (None: left out).
fn rewritten(name: &str, out: &Path, edit: impl Fn(loch_trace::Record) -> Option<loch_trace::Record>) {
    let reader = loch_trace::TraceReader::open(data(name)).expect("trace");
    let options = loch_trace::TraceOptions { overwrite: true, ..loch_trace::TraceOptions::default() };
    let mut w = loch_trace::TraceWriter::create(out, options).expect("writer");
    for a in reader.attachments() {
        w.attach(&a.name, &a.media_type, &a.data).expect("attach");
    }
    for m in reader.messages().expect("messages") {
        let m = m.expect("decodes");
        if let Some(record) = edit(m.record) {
            w.write(m.topic, m.log_time_ns, m.publish_time_ns, &record).expect("write");
        }
    }
    w.finish().expect("finish");
}

/// A trace with a sensor frame removed (a recorder that dropped one): the replay names the
/// frame and the commands it could not check, and exits 1; what came before is checked.
#[test]
fn a_missing_sensor_frame_is_named_not_a_divergence() {
    let dir = std::env::temp_dir().join(format!("loch-replay-gap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let gap = dir.join("gap.mcap");
    rewritten("flat.mcap", &gap, |r| match r {
        loch_trace::Record::Sensor(s) if s.seq == 300 => None,
        r => Some(r),
    });
    let out = Command::new(loch_sim()).args(["replay", "--json"]).arg(&gap).output().expect("runs");
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let all = replay("flat.mcap")["commands_compared"].as_u64().expect("count");
    // In lockstep every tick reads its own frame: command 300 needed frame 300.
    assert_eq!(r["commands_compared"], 299, "{r}");
    assert_eq!(r["commands_unchecked"].as_u64(), Some(all - 299), "{r}");
    assert_eq!(r["max_deviation_rad"], 0.0, "{r}");
    assert!(r["first_divergence_t_s"].is_null(), "a gap is not a divergence: {r}");
    assert_eq!(r["missing"]["what"], "sensor frame", "{r}");
    assert_eq!((r["missing"]["seq"].as_u64(), r["missing"]["command_seq"].as_u64()), (Some(300), Some(300)));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sensor frame 300 of command 300") && err.contains(&format!("{} command(s)", all - 299)),
        "{err}"
    );
    // A walk request the planner never served in place of the one it did (the recorder got
    // a request the planner did not): named, not replayed as if it were the same.
    let other = dir.join("other-walk.mcap");
    rewritten("flat.mcap", &other, |r| match r {
        loch_trace::Record::Walk(w) => {
            Some(loch_trace::Record::Walk(loch_trace::WalkRecord { t_ns: w.t_ns + 1, ..w }))
        }
        r => Some(r),
    });
    let out = Command::new(loch_sim()).args(["replay", "--json"]).arg(&other).output().expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(r["missing"]["what"], "walk request", "{r}");
    assert!(r["first_divergence_t_s"].is_null(), "{r}");
    // A trace from before commands said what their tick read: reported as such, nothing
    // compared.
    let old = dir.join("old.mcap");
    rewritten("flat.mcap", &old, |r| match r {
        loch_trace::Record::Command(c) => {
            Some(loch_trace::Record::Command(loch_trace::CommandRecord { joint_seq: None, ..c }))
        }
        r => Some(r),
    });
    let out = Command::new(loch_sim()).args(["replay", "--json"]).arg(&old).output().expect("runs");
    assert_eq!(out.status.code(), Some(1));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!((r["commands_compared"].as_u64(), r["commands_unchecked"].as_u64()), (Some(0), Some(all)));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not say what its tick read"));
    std::fs::remove_dir_all(&dir).ok();
}
