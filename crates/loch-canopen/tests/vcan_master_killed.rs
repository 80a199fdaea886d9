//! A master process killed with SIGKILL under enabled drives, on a real SocketCAN interface
//! (vcan in a VM): `LOCH_VCAN_IFACE=vcan0 [LOCH_VCAN_FD=1]`. Skipped with a note when unset,
//! failed when `LOCH_REQUIRE_VCAN=1`.
//!
//! The test re-executes its own binary twice: as the drive process (14 emulated drives on the
//! interface) and as the master process (the master on the interface at a 5 ms cycle,
//! commanding each drive where it stands). Watching the wire from a third socket, it waits for
//! every drive to report Operation enabled, kills the master process with SIGKILL, and checks
//! that every drive notices on its own (EMCY 0x8130: the master's heartbeat, 0x1016; or 0x8700:
//! its SYNC, 0x1006) and ends switched off after its quick stop (0x6007 = 3), read by SDO from
//! the watching socket. How long each took is printed; no duration is asserted (the VM stalls).

#![allow(clippy::unwrap_used)] // test code

mod common;

use loch_canopen::cia301::{
    Cob, EMCY_HEARTBEAT_ERROR, EMCY_SYNC_LOST, NodeId, OdAddress, SdoRequest, SdoResponse, decode_emcy,
    decode_sdo_response, encode_sdo_request,
};
use loch_canopen::cia402::{DriveState, OD_STATUSWORD, decode_tpdo1};
use loch_canopen::{CanBus, CanSetup, DriveBank, DriveParams, Master, SocketCanBus};
use loch_model::JOINT_COUNT;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// This test's name, as `--exact` wants it for the re-executed processes.
const TEST_NAME: &str = "a_killed_master_process_leaves_no_drive_enabled";
/// `drives` or `master` in the re-executed processes.
const ROLE_VAR: &str = "LOCH_VCAN_KILL_ROLE";
/// The master's cycle.
const PERIOD: Duration = Duration::from_millis(5);
/// Limit of each child process, in case its parent neither kills it nor goes away.
const CHILD_MAX_TIME: Duration = Duration::from_secs(120);
/// Limit of each wait of the test.
const WAIT_MAX: Duration = Duration::from_secs(60);

#[test]
fn a_killed_master_process_leaves_no_drive_enabled() {
    let Some((iface, fd)) = common::vcan("SocketCAN killed-master test") else { return };
    match std::env::var(ROLE_VAR).as_deref() {
        Ok("drives") => drive_process(&iface, fd),
        Ok("master") => master_process(&iface, fd),
        _ => watch(&iface, fd),
    }
}

fn setup(iface: &str, fd: bool) -> CanSetup {
    common::vm_setup(iface, fd)
}

fn start_positions() -> [f64; JOINT_COUNT] {
    common::mid_positions(&common::urdf_limits())
}

/// A child process of this test: killed when dropped.
struct ChildProcess(Child);

impl ChildProcess {
    fn spawn(role: &str) -> Self {
        let exe = std::env::current_exe().unwrap();
        let child = Command::new(&exe)
            .args([TEST_NAME, "--exact", "--nocapture", "--test-threads=1"])
            .env(ROLE_VAR, role)
            .stdin(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start the {role} process {}: {e}", exe.display()));
        Self(child)
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `step(seconds since start)` every `every` until the parent is gone or the time limit.
fn run_child(every: Duration, mut step: impl FnMut(f64)) {
    let parent = std::os::unix::process::parent_id();
    let t0 = Instant::now();
    while std::os::unix::process::parent_id() == parent && t0.elapsed() < CHILD_MAX_TIME {
        step(t0.elapsed().as_secs_f64());
        std::thread::sleep(every);
    }
}

fn drive_process(iface: &str, fd: bool) {
    let setup = setup(iface, fd);
    let start = start_positions();
    let mut bus = SocketCanBus::open(iface, fd).unwrap_or_else(|e| panic!("drives: {e}"));
    // The SYNC supervised as widely as the master's timeouts (0.5 s at 5 ms) for the VM's
    // stalls: the heartbeat (250 ms) is then what the drives notice first.
    let params = DriveParams { sync_loss_periods: 100.0, ..DriveParams::default() };
    let mut bank =
        DriveBank::for_bus(&setup, 0, params, |j| setup.joints[j].transmission.to_counts(start[j]).unwrap());
    run_child(Duration::from_millis(1), |t| bank.step(t, &mut bus));
}

fn master_process(iface: &str, fd: bool) {
    let setup = setup(iface, fd);
    let start = start_positions();
    let mut master = Master::new(setup, common::urdf_limits()).unwrap();
    master.request_enable();
    let mut buses = [SocketCanBus::open(iface, fd).unwrap_or_else(|e| panic!("master: {e}"))];
    run_child(PERIOD, |t| {
        master.cycle(t, Some(&start), &mut buses);
    });
}

/// Reads every pending frame of the watching socket into `seen`.
fn drain(watch: &mut SocketCanBus, mut seen: impl FnMut(&loch_canopen::CanFrame)) {
    for _ in 0..4096 {
        match watch.try_recv() {
            Ok(Some(f)) => seen(&f),
            Ok(None) => break,
            Err(e) => panic!("watching socket: {e:?}"),
        }
    }
}

fn watch(iface: &str, fd: bool) {
    let setup = setup(iface, fd);
    let node_of = |j: usize| setup.joints[j].node;
    let joint_of = |n: NodeId| (0..JOINT_COUNT).find(|&j| node_of(j) == n);
    let mut watch = SocketCanBus::open(iface, fd).unwrap();
    let _drives = ChildProcess::spawn("drives");
    let mut master = ChildProcess::spawn("master");

    // 1. Every drive enabled, as its TPDO1 says.
    let mut state = [None; JOINT_COUNT];
    let t = Instant::now();
    while !state.iter().all(|s| *s == Some(DriveState::OperationEnabled)) {
        assert!(t.elapsed() < WAIT_MAX, "drives not all enabled: {state:?}");
        drain(&mut watch, |f| {
            if let Ok((n, pdo)) = decode_tpdo1(f, &setup.pdo)
                && let Some(j) = joint_of(n)
            {
                state[j] = DriveState::from_statusword(pdo.statusword).ok();
            }
        });
        std::thread::sleep(Duration::from_millis(2));
    }
    let enabled_after = t.elapsed();

    // 2. SIGKILL the master: each drive reports the loss (EMCY) on its own.
    master.0.kill().unwrap();
    let killed = Instant::now();
    let status = master.0.wait().unwrap();
    assert_eq!(std::os::unix::process::ExitStatusExt::signal(&status), Some(9), "{status}");
    let mut noticed: [Option<(u16, Duration)>; JOINT_COUNT] = [None; JOINT_COUNT];
    while !noticed.iter().all(Option::is_some) {
        assert!(killed.elapsed() < WAIT_MAX, "not every drive noticed the loss: {noticed:?}");
        drain(&mut watch, |f| {
            if let Cob::Emcy(n) = Cob::of(f.id())
                && let (Ok((_, e)), Some(j)) = (decode_emcy(f), joint_of(n))
                && matches!(e.code, EMCY_HEARTBEAT_ERROR | EMCY_SYNC_LOST)
                && noticed[j].is_none()
            {
                noticed[j] = Some((e.code, killed.elapsed()));
            }
        });
        std::thread::sleep(Duration::from_millis(1));
    }

    // 3. After their braking, every drive is switched off (read by SDO: no master sends SYNC,
    //    so no TPDO1 comes).
    std::thread::sleep(Duration::from_millis(200));
    for j in 0..JOINT_COUNT {
        let addr = OdAddress::new(OD_STATUSWORD, 0);
        let mut read = None;
        for _ in 0..5 {
            assert_eq!(
                watch.try_send(&encode_sdo_request(node_of(j), &SdoRequest::Upload { addr })),
                Ok(loch_canopen::SendStatus::Sent)
            );
            let asked = Instant::now();
            while read.is_none() && asked.elapsed() < Duration::from_millis(500) {
                drain(&mut watch, |f| {
                    if let (Cob::SdoTx(n), Ok((_, SdoResponse::Upload { addr: a, data }))) =
                        (Cob::of(f.id()), decode_sdo_response(f))
                        && n == node_of(j)
                        && a == addr
                    {
                        read = Some(u16::try_from(data.as_u32() & 0xFFFF).unwrap());
                    }
                });
                std::thread::sleep(Duration::from_millis(1));
            }
            if read.is_some() {
                break;
            }
        }
        let sw = read.unwrap_or_else(|| panic!("joint {j}: no reply to the statusword read"));
        assert_eq!(
            DriveState::from_statusword(sw),
            Ok(DriveState::SwitchOnDisabled),
            "joint {j}: statusword {sw:#06x}"
        );
    }
    let by = |code| noticed.iter().flatten().filter(|(c, _)| *c == code).count();
    let latest = noticed.iter().flatten().map(|(_, d)| *d).max().unwrap();
    println!(
        "master process killed under {JOINT_COUNT} enabled drives on {iface} (fd: {fd}; enabled {:.2} s after start): \
         every drive noticed within {:.0} ms of the SIGKILL (heartbeat 0x8130: {}, SYNC 0x8700: {}; consumer time {} ms) \
         and is switched off after its quick stop",
        enabled_after.as_secs_f64(),
        latest.as_secs_f64() * 1e3,
        by(EMCY_HEARTBEAT_ERROR),
        by(EMCY_SYNC_LOST),
        setup.master_timeout_ms
    );
}
