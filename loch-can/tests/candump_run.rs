//! `loch-can run --candump FILE`: every frame sent and received on the bus, with its direction
//! and real time, in a file that an independent candump reader (python-can's) reads frame for
//! frame as this crate's reader does.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use loch_canopen::candump::{Direction, parse_line};
use loch_canopen::cia301::{Cob, NmtCommand, SdoRequest, decode_nmt, decode_sdo_request};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A scratch directory of this test, removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A child process, killed when dropped (a failed assertion must not leave it running).
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `loch-can run --bus loopback --candump FILE` until the file shows all 14 drives set
/// up and started and a second of their TPDO1s (nothing commands them here, so they stay
/// switched on), then `during(pid)`, a little longer, then SIGTERM; returns the file's text.
fn record(dir: &Path, during: impl FnOnce(u32)) -> String {
    let file = dir.join("can.log");
    let mut child = Killed(
        Command::new(env!("CARGO_BIN_EXE_loch-can"))
            .args(["run", "--bus", "loopback", "--candump"])
            .arg(&file)
            .env("LOCH_IPC_PREFIX", format!("loch_candump_{}_", std::process::id()))
            .env("LOCH_IPC_ROOT", dir.join("ipc"))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join("loch-can.log")).unwrap())
            .spawn()
            .unwrap(),
    );
    let log = || std::fs::read_to_string(dir.join("loch-can.log")).unwrap_or_default();
    let start = Instant::now();
    let started = || {
        let text = std::fs::read_to_string(&file).unwrap_or_default();
        let entries = text.lines().filter_map(|l| parse_line(l).ok());
        let (mut nmt_start, mut tpdo_after) = (0, 0);
        for e in entries {
            match Cob::of(e.frame.id()) {
                Cob::Nmt if decode_nmt(&e.frame).is_ok_and(|(c, _)| c == NmtCommand::Start) => nmt_start += 1,
                Cob::Tpdo1(_) if nmt_start == 14 => tpdo_after += 1,
                _ => {}
            }
        }
        nmt_start == 14 && tpdo_after >= 14 * 200
    };
    while !started() {
        assert!(start.elapsed() < Duration::from_secs(30), "drives not started: {}", log());
        assert!(child.0.try_wait().unwrap().is_none(), "loch-can exited: {}", log());
        std::thread::sleep(Duration::from_millis(50));
    }
    during(child.0.id());
    std::thread::sleep(Duration::from_millis(300));
    let _ = Command::new("kill").arg("-TERM").arg(child.0.id().to_string()).status();
    let status = child.0.wait().unwrap();
    assert!(status.success(), "{status}: {}", log());
    assert!(log().contains("candump: ") && log().contains(" frames in "), "{}", log());
    assert!(!log().contains("the writer fell behind"), "{}", log());
    std::fs::read_to_string(&file).unwrap()
}

/// python-can, from the place scripts/setup installs it (or the interpreter's own).
fn python_can() -> Option<Command> {
    let deps = concat!(env!("CARGO_MANIFEST_DIR"), "/../.deps/python");
    let probe = Command::new("python3").args(["-c", "import can"]).env("PYTHONPATH", deps).output();
    if probe.is_ok_and(|o| o.status.success()) {
        let mut c = Command::new("python3");
        c.env("PYTHONPATH", deps);
        return Some(c);
    }
    assert!(
        std::env::var("LOCH_REQUIRE_TOOLS").as_deref() != Ok("1"),
        "python-can not found in {deps} (scripts/setup installs it) and LOCH_REQUIRE_TOOLS=1"
    );
    None
}

const READER: &str = r#"
import json, sys
from can.io.canutils import CanutilsLogReader
for m in CanutilsLogReader(sys.argv[1]):
    print(json.dumps([m.timestamp, m.channel, m.arbitration_id, m.is_extended_id, m.is_fd,
                      m.bitrate_switch, m.data.hex().upper(), m.is_rx]))
"#;

#[test]
fn the_daemons_candump_has_every_frame_both_ways_and_reads_with_python_can() {
    let dir = std::env::temp_dir().join(format!("loch-can-candump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scratch = Scratch(dir);
    let text = record(&scratch.0, |_| {});
    let entries: Vec<_> =
        text.lines().map(|l| parse_line(l).unwrap_or_else(|e| panic!("{l}: {e}"))).collect();
    assert!(entries.len() > 1000, "{} lines", entries.len());
    // Real time, in order, on the configured interface.
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap();
    for w in entries.windows(2) {
        assert!(w[0].timestamp <= w[1].timestamp, "{:?} after {:?}", w[1], w[0]);
    }
    assert!(now - entries[0].timestamp < Duration::from_secs(120), "{:?}", entries[0]);
    assert!(entries.iter().all(|e| e.iface == "can0" && e.dir.is_some()));
    // Each kind of frame, each its way: SYNC, NMT, RPDO1, SDO requests out; boot-up,
    // heartbeats, SDO replies, TPDO1 in.
    let dir_of = |e: &loch_canopen::candump::CandumpEntry<'_>| e.dir.unwrap();
    let mut sync = 0;
    let mut tpdo = 0;
    let mut mapping_writes = 0;
    let mut nmt_start = 0;
    for e in &entries {
        let cob = Cob::of(e.frame.id());
        let expected = match cob {
            Cob::Sync | Cob::Nmt | Cob::Rpdo1(_) | Cob::SdoRx(_) => Direction::Sent,
            Cob::Heartbeat(n) if n.get() == 127 => Direction::Sent,
            _ => Direction::Received,
        };
        assert_eq!(dir_of(e), expected, "{e:?}");
        match cob {
            Cob::Sync => sync += 1,
            Cob::Tpdo1(_) => tpdo += 1,
            Cob::SdoRx(_) => {
                if let Ok((_, SdoRequest::Download { addr, .. })) = decode_sdo_request(&e.frame)
                    && matches!(addr.index, 0x1600 | 0x1A00)
                {
                    mapping_writes += 1;
                }
            }
            Cob::Nmt if decode_nmt(&e.frame).is_ok_and(|(c, _)| c == NmtCommand::Start) => nmt_start += 1,
            _ => {}
        }
    }
    assert!(sync > 100 && tpdo > 14 * 50, "{sync} SYNC, {tpdo} TPDO1");
    // Each of the 14 drives: both mappings cleared, two entries each, counted.
    assert_eq!(mapping_writes, 14 * 2 * 4);
    assert_eq!(nmt_start, 14);

    let Some(mut python) = python_can() else {
        eprintln!("python-can not installed: the independent reader was not run (scripts/setup installs it)");
        return;
    };
    let out = python.args(["-c", READER]).arg(scratch.0.join("can.log")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let theirs: Vec<serde_json::Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(theirs.len(), entries.len());
    for (t, ours) in theirs.iter().zip(&entries) {
        let data: String = ours.frame.data().iter().map(|b| format!("{b:02X}")).collect();
        let expected = serde_json::json!([
            ours.timestamp.as_secs_f64(),
            "can0",
            ours.frame.id().raw(),
            ours.frame.id().is_extended(),
            ours.frame.is_fd(),
            ours.frame.brs(),
            data,
            dir_of(ours) == Direction::Received,
        ]);
        let ts = |v: &serde_json::Value| v[0].as_f64().unwrap();
        assert!((ts(t) - ts(&expected)).abs() < 1e-6, "{t} vs {expected}");
        assert_eq!(t.as_array().unwrap()[1..], expected.as_array().unwrap()[1..], "{t} vs {expected}");
    }
}

/// The master's loop stalled (SIGSTOP, then SIGCONT after 1 to 23 ms, some just short of a
/// period): the SYNCs on the wire keep their grid, never two closer than 0.9 of a period (each
/// SYNC is an interpolation period to the drives), and the stalls did happen (some intervals
/// span several periods).
#[test]
fn a_stalled_master_sends_no_two_syncs_closer_than_0_9_of_a_period() {
    let dir = std::env::temp_dir().join(format!("loch-can-stall-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scratch = Scratch(dir);
    let text = record(&scratch.0, |pid| {
        for stall_us in [4_800u64, 1_000, 23_000, 4_500, 9_700, 3_000, 14_900, 4_950, 7_000] {
            let signal = |s: &str| Command::new("kill").arg(s).arg(pid.to_string()).status().unwrap();
            assert!(signal("-STOP").success());
            std::thread::sleep(Duration::from_micros(stall_us));
            assert!(signal("-CONT").success());
            std::thread::sleep(Duration::from_millis(37));
        }
    });
    let syncs: Vec<Duration> = text
        .lines()
        .map(|l| parse_line(l).unwrap())
        .filter(|e| e.frame.id().raw() == 0x080)
        .map(|e| e.timestamp)
        .collect();
    assert!(syncs.len() > 100, "{} SYNCs", syncs.len());
    let period = Duration::from_millis(5);
    let intervals: Vec<Duration> = syncs.windows(2).map(|w| w[1] - w[0]).collect();
    // The stamps are whole microseconds: one may be short by one.
    let min = period.mul_f64(0.9) - Duration::from_micros(1);
    let short: Vec<_> = intervals.iter().filter(|&&d| d < min).collect();
    assert!(short.is_empty(), "SYNC intervals under 0.9 of a period: {short:?}");
    assert!(intervals.iter().any(|&d| d >= 3 * period), "no stall seen: {:?}", intervals.iter().max());
}
