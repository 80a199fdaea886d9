//! Locked memory covers the whole process, so it is tried in a child process: this test binary
//! again, running only the ignored `child_locks_memory`.

use loch_runtime::realtime::{RealtimeItem, RealtimeSettings, apply};
use std::process::Command;

/// The locked memory of this process (kB), from `/proc/self/status`.
fn locked_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmLck:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
#[ignore = "run in a child process by lock_memory_in_a_child_process"]
fn child_locks_memory() {
    let settings = RealtimeSettings { lock_memory: true, ..RealtimeSettings::default() };
    let report = apply(&settings);
    assert_eq!(report.applied.len() + report.warnings.len(), 1, "{report:?}");
    if report.was_applied(RealtimeItem::LockMemory) {
        assert!(locked_kb().is_some_and(|kb| kb > 0), "applied, so VmLck > 0");
        println!("RESULT applied: {}", report.applied[0]);
    } else {
        let w = &report.warnings[0];
        assert_eq!(w.item, RealtimeItem::LockMemory);
        assert!(w.to_string().contains("CAP_IPC_LOCK"), "{w}");
        println!("RESULT warning: {w}");
    }
}

#[test]
fn lock_memory_in_a_child_process() {
    let exe = std::env::current_exe().expect("test binary");
    let out = Command::new(exe)
        .args(["--ignored", "--exact", "child_locks_memory", "--nocapture", "--test-threads=1"])
        .output()
        .expect("child runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "child failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(stdout.matches("RESULT ").count(), 1, "the child ran and reported once: {stdout}");
    assert_eq!(locked_kb(), Some(0), "this process's memory stays unlocked");
}
