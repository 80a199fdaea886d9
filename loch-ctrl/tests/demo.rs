//! `loch-ctrl demo --lockstep` end to end: the simulated robot crosses the paper's hump with
//! the controllers on, and falls without them.

use std::process::Command;

fn demo(out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["demo", "--lockstep", "--out", out.to_str().expect("utf8")];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_loch-ctrl")).args(&args).output().expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&String::from_utf8_lossy(&o.stdout)).ok(),
        serde_json::from_str(&text).ok()
    );
    let trace = loch_trace::TraceReader::open(out.join("trace.mcap")).expect("trace.mcap");
    trace.require_complete().expect("a complete trace");
    assert!(trace.attachment("loch.urdf").is_some() && trace.attachment("loch.toml").is_some());
    let svg = std::fs::read_to_string(out.join("gait.svg")).expect("gait.svg");
    assert!(svg.contains("<path"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("phase 2"), "progress lines");
    serde_json::from_str(&text).expect("json")
}

#[test]
fn hump_with_and_without_the_controllers() {
    let dir = std::env::temp_dir().join(format!("loch-demo-{}", std::process::id()));
    let on = demo(&dir.join("on"), &[]);
    for key in [
        "steps_requested",
        "steps_completed",
        "fell",
        "fall_reason",
        "floor",
        "duration_s",
        "min_zmp_margin_m",
        "max_zmp_error_m",
        "max_penetration_m",
        "deadline_misses",
        "buffer_underruns",
        "cycles",
    ] {
        assert!(on.get(key).is_some(), "summary.json has {key}");
    }
    assert_eq!(on["floor"], "hump");
    assert_eq!(on["steps_requested"], 6);
    assert_eq!(on["steps_completed"], 6, "{on}");
    assert_eq!(on["fell"], false, "{on}");
    assert!(on["fall_reason"].is_null());
    assert!(on["max_penetration_m"].as_f64().expect("number") < 0.005);
    let off = demo(&dir.join("off"), &["--no-balance", "--no-landing", "--no-imaginary-foot"]);
    assert_eq!(off["fell"], true, "{off}");
    assert!(off["fall_reason"].as_str().expect("reason").contains("floor"), "{off}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The same walk with the modules as separate processes (the daemons built beside
/// loch-ctrl): on the flat floor, two steps, recorded.
#[test]
fn demo_as_separate_processes() {
    let dir = std::env::temp_dir().join(format!("loch-demo-mp-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_loch-ctrl"))
        .args(["demo", "--floor", "flat", "--steps", "2", "--out", dir.to_str().expect("utf8")])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(s["steps_completed"], 2, "{s}");
    assert_eq!(s["fell"], false, "{s}");
    assert!(s["fault"].is_null(), "{s}");
    let trace = loch_trace::TraceReader::open(dir.join("trace.mcap")).expect("trace.mcap");
    trace.require_complete().expect("complete");
    let channels: Vec<String> = trace.channels().iter().map(|c| c.name.clone()).collect();
    for ch in ["loch/sensor", "loch/command", "loch/joint_state", "loch/status", "loch/walk"] {
        assert!(channels.iter().any(|c| c == ch), "{ch} recorded: {channels:?}");
    }
    assert!(dir.join("gait.svg").exists());
    std::fs::remove_dir_all(&dir).ok();
}
