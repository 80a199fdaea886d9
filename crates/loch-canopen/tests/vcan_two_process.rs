//! The master and the 14 emulated drives in two processes over a real SocketCAN interface
//! (vcan in a VM): `LOCH_VCAN_IFACE=vcan0 [LOCH_VCAN_FD=1]`. Skipped with a note when unset,
//! failed when `LOCH_REQUIRE_VCAN=1`.
//!
//! The test re-executes its own binary (`--exact <this test>`, `LOCH_VCAN_ROLE=drives`) as
//! the drive process: a `DriveBank` on the interface, stepped on its own clock, until its
//! parent is gone or its step / time limit. The parent runs the master on the same interface
//! at a 5 ms cycle and a third socket that watches the wire. It checks that the master brings
//! all 14 drives to Operation enabled and that the positions read back (TPDO1) reach two
//! successive targets; then it kills the drive process and checks that every node's
//! heartbeat times out and is flagged while SYNC keeps going out on the wire.
//!
//! Both processes use real (monotonic) time: each side's timeouts run on its own clock, as on
//! a real bus. Every loop is bounded in cycles and in time; no duration is asserted.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)] // test code; index loops over joints read best

mod common;

use loch_canopen::cia301::Cob;
use loch_canopen::cia402::DriveState;
use loch_canopen::master::{CommandStatus, CycleReport};
use loch_canopen::{CanBus, CanSetup, DriveBank, DriveParams, Master, SocketCanBus};
use loch_model::JOINT_COUNT;
use std::io::{BufRead, BufReader};
use std::os::unix::process::ExitStatusExt;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// This test's name, as `--exact` wants it for the re-executed drive process.
const TEST_NAME: &str = "master_and_drives_in_two_processes";
/// Set to `drives` in the drive process.
const ROLE_VAR: &str = "LOCH_VCAN_ROLE";
/// The line the drive process prints once its socket is open and its drives have booted.
const READY: &str = "LOCH_DRIVES_READY";

/// The master's cycle.
const PERIOD: Duration = Duration::from_millis(5);
/// The drive process steps its bank about this often.
const DRIVE_STEP: Duration = Duration::from_millis(1);
/// Limits of one phase of the master side (cycles, wall time).
const PHASE_MAX_CYCLES: usize = 2000;
const PHASE_MAX_TIME: Duration = Duration::from_secs(30);
/// Limit on the wait for the drive process to come up.
const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// Limits of the drive process, in case its parent neither kills it nor goes away.
const DRIVES_MAX_STEPS: u64 = 200_000;
const DRIVES_MAX_TIME: Duration = Duration::from_secs(180);
/// Cycles the master keeps running after every heartbeat is flagged.
const AFTER_LOSS_CYCLES: usize = 40;
/// Cycles each target is held once reached.
const HOLD_CYCLES: usize = 60;
/// Position tolerance against the target once settled (rad); the drives' lag is 10 ms.
const TOLERANCE_RAD: f64 = 1e-3;
/// Frames read from the watching socket per cycle at most.
const WIRE_BUDGET: usize = 4096;

#[test]
fn master_and_drives_in_two_processes() {
    let Some((iface, fd)) = common::vcan("SocketCAN two-process test") else { return };
    if std::env::var(ROLE_VAR).as_deref() == Ok("drives") {
        drive_process(&iface, fd);
    } else {
        master_process(&iface, fd);
    }
}

fn setup(iface: &str, fd: bool) -> CanSetup {
    common::vm_setup(iface, fd)
}

/// Seconds since `t0`.
fn secs(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64()
}

// ------------------------------------------------------------------------------ drive process

fn drive_process(iface: &str, fd: bool) {
    let setup = setup(iface, fd);
    let start = common::mid_positions(&common::urdf_limits());
    let mut bus = SocketCanBus::open(iface, fd).unwrap_or_else(|e| panic!("drives: {e}"));
    // The SYNC supervised as widely as the master's timeouts (0.5 s at 5 ms) for the VM's stalls.
    let params = DriveParams { sync_loss_periods: 100.0, ..DriveParams::default() };
    let mut bank =
        DriveBank::for_bus(&setup, 0, params, |j| setup.joints[j].transmission.to_counts(start[j]).unwrap());
    let parent = std::os::unix::process::parent_id();
    let t0 = Instant::now();
    bank.step(0.0, &mut bus); // boot: every drive sends its boot-up message
    println!("{READY} pid {} parent {parent} on {iface} (fd: {fd})", std::process::id());
    let mut steps = 0u64;
    let why = loop {
        if steps >= DRIVES_MAX_STEPS {
            break "step limit";
        }
        if t0.elapsed() > DRIVES_MAX_TIME {
            break "time limit";
        }
        if std::os::unix::process::parent_id() != parent {
            break "parent gone";
        }
        bank.step(secs(t0), &mut bus);
        steps += 1;
        std::thread::sleep(DRIVE_STEP);
    };
    let states: Vec<_> = bank.drives().iter().map(|d| d.state()).collect();
    println!(
        "drives: stopped ({why}) after {steps} steps, {:?} lost (queue full, errors): {states:?}",
        bank.tx_lost()
    );
}

/// The drive process, seen from the master's side: killed when dropped (a failed assertion
/// must not leave it running).
struct DriveProcess {
    child: Child,
    ready: mpsc::Receiver<()>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl DriveProcess {
    /// Re-executes this test binary as the drive process; its output is shown as `[drives] ...`.
    fn spawn() -> Self {
        let exe = std::env::current_exe().unwrap();
        let mut child = Command::new(&exe)
            .args([TEST_NAME, "--exact", "--nocapture", "--test-threads=1"])
            .env(ROLE_VAR, "drives")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start the drive process {}: {e}", exe.display()));
        let stdout = child.stdout.take().unwrap();
        let (tx, ready) = mpsc::channel();
        // Ends at end of file, that is when the drive process is gone.
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if line.contains(READY) {
                    let _ = tx.send(());
                }
                println!("[drives] {line}");
            }
        });
        Self { child, ready, reader: Some(reader) }
    }

    /// Waits (bounded) for the ready line.
    fn wait_ready(&mut self) {
        match self.ready.recv_timeout(READY_TIMEOUT) {
            Ok(()) => {}
            Err(mpsc::RecvTimeoutError::Timeout) => {
                panic!("the drive process did not report ready within {READY_TIMEOUT:?}")
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let status = self.child.wait();
                panic!("the drive process ended before it was ready: {status:?}")
            }
        }
    }

    /// Whether it still runs.
    fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// SIGKILL, then reaps it; its exit status.
    fn kill(&mut self) -> ExitStatus {
        self.child.kill().unwrap();
        let status = self.child.wait().unwrap();
        if let Some(reader) = self.reader.take() {
            let _ = reader.join(); // its stdout is closed now: the reader is at end of file
        }
        status
    }
}

impl Drop for DriveProcess {
    fn drop(&mut self) {
        if self.running() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

// ----------------------------------------------------------------------------- master process

/// Frames seen on the wire by a third socket (the master's own socket does not receive what
/// it sends, the drive process's frames come from the other process).
#[derive(Debug, Clone, Copy)]
struct Wire {
    nmt: u64,
    sync: u64,
    sdo_requests: u64,
    sdo_replies: u64,
    rpdo1: u64,
    tpdo1: [u64; 128],
    heartbeats: [u64; 128],
    emcy: u64,
    other: u64,
}

impl Wire {
    const fn new() -> Self {
        Self {
            nmt: 0,
            sync: 0,
            sdo_requests: 0,
            sdo_replies: 0,
            rpdo1: 0,
            tpdo1: [0; 128],
            heartbeats: [0; 128],
            emcy: 0,
            other: 0,
        }
    }

    fn drain(&mut self, bus: &mut SocketCanBus) {
        for _ in 0..WIRE_BUDGET {
            let frame = match bus.try_recv() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => panic!("watching socket: {e:?}"),
            };
            match Cob::of(frame.id()) {
                Cob::Nmt => self.nmt += 1,
                Cob::Sync => self.sync += 1,
                Cob::SdoRx(_) => self.sdo_requests += 1,
                Cob::SdoTx(_) => self.sdo_replies += 1,
                Cob::Rpdo1(_) => self.rpdo1 += 1,
                Cob::Tpdo1(n) => self.tpdo1[usize::from(n.get())] += 1,
                Cob::Heartbeat(n) => self.heartbeats[usize::from(n.get())] += 1,
                Cob::Emcy(_) => self.emcy += 1,
                Cob::Other => self.other += 1,
            }
        }
    }

    /// Frames the drives sent (TPDO1, heartbeats, SDO replies, EMCY).
    /// The frames the drives sent: their TPDO1s, SDO replies, EMCYs and heartbeats (not the
    /// master's own heartbeat).
    fn drive_frames(&self) -> u64 {
        let master = usize::from(loch_canopen::config::DEFAULT_MASTER_NODE_ID);
        let heartbeats: u64 =
            self.heartbeats.iter().enumerate().filter(|(n, _)| *n != master).map(|(_, c)| c).sum();
        self.tpdo1.iter().sum::<u64>() + heartbeats + self.sdo_replies + self.emcy
    }
}

/// The master's side: the master on its socket at a fixed period, and the watching socket.
struct MasterSide {
    master: Master,
    buses: [SocketCanBus; 1],
    watch: SocketCanBus,
    wire: Wire,
    t0: Instant,
    next: Instant,
    last: Option<Instant>,
    cycles: u64,
    max_gap: Duration,
}

impl MasterSide {
    /// One cycle at the next period boundary (no catching up after a late one).
    fn cycle(&mut self, targets: Option<&[f64; JOINT_COUNT]>) -> CycleReport {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        }
        let now = Instant::now();
        self.next = (self.next + PERIOD).max(now);
        if let Some(last) = self.last {
            self.max_gap = self.max_gap.max(now - last);
        }
        self.last = Some(now);
        self.cycles += 1;
        let report = self.master.cycle(now.duration_since(self.t0).as_secs_f64(), targets, &mut self.buses);
        self.wire.drain(&mut self.watch);
        report
    }

    /// Cycles with `targets` until `done(report)`, at most [`PHASE_MAX_CYCLES`] cycles and
    /// [`PHASE_MAX_TIME`]: the number of cycles and the last report, `Err` on the limit.
    fn run_until(
        &mut self,
        targets: &[f64; JOINT_COUNT],
        mut done: impl FnMut(&CycleReport) -> bool,
    ) -> Result<(usize, CycleReport), Box<(usize, CycleReport)>> {
        let started = Instant::now();
        let mut report = self.cycle(Some(targets));
        for i in 1..=PHASE_MAX_CYCLES {
            if done(&report) {
                return Ok((i, report));
            }
            if started.elapsed() > PHASE_MAX_TIME {
                return Err(Box::new((i, report)));
            }
            report = self.cycle(Some(targets));
        }
        Err(Box::new((PHASE_MAX_CYCLES, report)))
    }
}

fn within(report: &CycleReport, targets: &[f64; JOINT_COUNT]) -> bool {
    report
        .joints
        .iter()
        .zip(targets)
        .all(|(j, q)| j.position_rad.is_some_and(|p| (p - q).abs() < TOLERANCE_RAD))
}

/// Every joint enabled, at its target, nothing that calls for a safe stop, targets applied.
fn assert_tracking(what: &str, report: &CycleReport, targets: &[f64; JOINT_COUNT]) {
    for j in 0..JOINT_COUNT {
        let js = &report.joints[j];
        assert_eq!(js.drive_state, Some(DriveState::OperationEnabled), "{what}: joint {j}: {js:?}");
        let p = js.position_rad.unwrap();
        assert!(
            (p - targets[j]).abs() < TOLERANCE_RAD,
            "{what}: joint {j} at {p}, target {}: {js:?}",
            targets[j]
        );
        assert!(!js.flags.needs_safe_stop(), "{what}: joint {j}: {:?}", js.flags);
    }
    assert_eq!(report.quick_stop, None, "{what}");
    assert_eq!(report.command, CommandStatus::Applied, "{what}");
    assert!(!report.safe_stop_required, "{what}");
}

fn master_process(iface: &str, fd: bool) {
    let setup = setup(iface, fd);
    let limits = common::urdf_limits();
    let start = common::mid_positions(&limits);
    let open = || SocketCanBus::open(iface, fd).unwrap_or_else(|e| panic!("master: {e}"));
    // Both sockets before the drive process starts, so that they see its boot-up messages.
    let mut side = MasterSide {
        master: Master::new(setup, limits).unwrap(),
        buses: [open()],
        watch: open(),
        wire: Wire::new(),
        t0: Instant::now(),
        next: Instant::now(),
        last: None,
        cycles: 0,
        max_gap: Duration::ZERO,
    };
    let mut drives = DriveProcess::spawn();
    drives.wait_ready();
    println!("master: drive process {} ready", drives.child.id());
    side.t0 = Instant::now();
    side.next = side.t0;

    // 1. Start-up (SDO 0x6060 and 0x1017, NMT start) and the switch-on sequence. The targets
    //    are the drives' power-on positions, so that the hold timer does not run out.
    side.master.request_enable();
    let (enable_cycles, r) = side.run_until(&start, |r| r.all_enabled).unwrap_or_else(|e| {
        panic!("drives not enabled over {iface} after {} cycles: {:#?}", e.0, e.1.joints)
    });
    let enabled_s = secs(side.t0);
    let w = side.wire;
    assert!(
        w.nmt >= 1 && w.sdo_requests >= 2 * JOINT_COUNT as u64 && w.sdo_replies >= 2 * JOINT_COUNT as u64,
        "{w:?}"
    );
    assert!(w.sync >= 1 && w.rpdo1 >= 1, "{w:?}");
    for j in 0..JOINT_COUNT {
        let node = usize::from(setup.joints[j].node.get());
        assert!(w.heartbeats[node] >= 1, "joint {j}: no boot-up or heartbeat seen on the wire: {w:?}");
        assert!(w.tpdo1[node] >= 1, "joint {j}: no TPDO1 seen on the wire: {w:?}");
        assert_eq!(r.joints[j].drive_state, Some(DriveState::OperationEnabled), "joint {j}");
    }

    // 2. Tracking: two targets in turn; each is reached within the drives' lag.
    let mut settle = [0usize; 2];
    let mut flagged_cycles = 0usize;
    for (k, offset) in [0.02, -0.02].into_iter().enumerate() {
        let targets = start.map(|q| q + offset);
        let (n, _) = side.run_until(&targets, |r| r.all_enabled && within(r, &targets)).unwrap_or_else(|e| {
            panic!("targets {offset:+} rad not reached after {} cycles: {:#?}", e.0, e.1.joints)
        });
        // Then held for a while: every position stays at its target; cycles with a flag
        // that calls for a safe stop (a late TPDO1, say) are counted and shown, the last
        // cycle must have none.
        let what = format!("targets {offset:+} rad");
        for i in 0..HOLD_CYCLES {
            let r = side.cycle(Some(&targets));
            assert!(r.all_enabled && within(&r, &targets), "{what}, hold cycle {i}: {:#?}", r.joints);
            flagged_cycles += usize::from(r.safe_stop_required);
            if i + 1 == HOLD_CYCLES {
                assert_tracking(&what, &r, &targets);
            }
        }
        settle[k] = n;
    }
    let targets = start.map(|q| q - 0.02);

    // 2b. The master falls silent for twice the drives' consumer time of its heartbeat
    //     (0x1016), longer than their SYNC supervision (0x1006) too: each drive quick-stops
    //     (0x6007 = 3) and switches off; the next cycles
    //     read "switch on disabled" from every TPDO1, and the master enables them again.
    let silent = Duration::from_millis(2 * u64::from(setup.master_timeout_ms));
    std::thread::sleep(silent);
    side.next = Instant::now();
    side.last = None;
    let mut seen = [None; JOINT_COUNT];
    for _ in 0..20 {
        let r = side.cycle(Some(&targets));
        for (j, js) in r.joints.iter().enumerate() {
            seen[j] = seen[j].or(js.drive_state.filter(|s| *s != DriveState::OperationEnabled));
        }
        if seen.iter().all(Option::is_some) {
            break;
        }
    }
    assert!(
        seen.iter().all(|s| *s == Some(DriveState::SwitchOnDisabled)),
        "after {silent:?} without the master's heartbeat: {seen:?}"
    );
    side.run_until(&targets, |r| r.all_enabled && within(r, &targets)).unwrap_or_else(|e| {
        panic!("not enabled again after the master's silence: {} cycles: {:#?}", e.0, e.1.joints)
    });
    let before_kill = side.wire;
    for j in 0..JOINT_COUNT {
        let node = usize::from(setup.joints[j].node.get());
        assert!(
            before_kill.heartbeats[node] >= 3,
            "joint {j}: fewer than a boot-up and two heartbeats on the wire before the kill: {before_kill:?}"
        );
    }
    let (exchange_cycles, exchange_max_gap) = (side.cycles, side.max_gap);

    // 3. Kill the drive process: every node's heartbeat times out, SYNC keeps going out.
    assert!(drives.running(), "the drive process ended by itself before the kill");
    let status = drives.kill();
    assert_eq!(status.signal(), Some(9), "drive process: {status:?}");
    let killed_s = secs(side.t0);
    (side.last, side.max_gap) = (None, Duration::ZERO); // the kill's own time is no cycle gap
    let sync_before = side.wire.sync;
    let mut sync_cycles = 0u64;
    let mut cycles_after_kill = 0u64;
    let (loss_cycles, r) = side
        .run_until(&targets, |r| {
            cycles_after_kill += 1;
            sync_cycles += u64::from(r.buses[0].sync_sent);
            r.joints.iter().all(|j| j.flags.heartbeat_lost)
        })
        .unwrap_or_else(|e| {
            panic!(
                "heartbeats not all flagged lost {} cycles after the kill: {:#?}",
                e.0,
                e.1.joints.map(|j| j.flags)
            )
        });
    let lost_s = secs(side.t0);
    assert!(r.safe_stop_required);
    // Long after its death: nothing more from the drive process from here on.
    let drive_frames_at_loss = side.wire.drive_frames();
    for _ in 0..AFTER_LOSS_CYCLES {
        let r = side.cycle(Some(&targets));
        cycles_after_kill += 1;
        sync_cycles += u64::from(r.buses[0].sync_sent);
        for j in 0..JOINT_COUNT {
            assert!(r.joints[j].flags.heartbeat_lost, "joint {j}: {:?}", r.joints[j].flags);
        }
        assert!(r.safe_stop_required);
    }
    std::thread::sleep(Duration::from_millis(20));
    side.wire.drain(&mut side.watch);
    let w = side.wire;
    assert_eq!(sync_cycles, cycles_after_kill, "SYNC not sent in every cycle after the kill");
    // Every one on the wire (the kernel delivers as it sends; one at either end of the phase
    // may fall to the other side of a count).
    let sync_after_kill = w.sync - sync_before;
    assert!(
        sync_after_kill + 1 >= cycles_after_kill,
        "{sync_after_kill} SYNC frames on the wire over {cycles_after_kill} cycles after the kill: {w:?}"
    );
    assert_eq!(w.drive_frames(), drive_frames_at_loss, "frames from the killed drive process: {w:?}");

    println!(
        "master + 14 drives in two processes over {iface} (fd: {fd}): enabled after {enable_cycles} \
         cycles ({enabled_s:.3} s), targets reached after {settle:?} cycles; drive process killed at \
         {killed_s:.3} s, all {JOINT_COUNT} heartbeats flagged lost after {loss_cycles} cycles ({:.3} s), \
         {sync_after_kill} SYNC on the wire over {cycles_after_kill} cycles after the kill; before the \
         kill {exchange_cycles} cycles, longest gap between cycles {exchange_max_gap:?} ({:?} after), \
         {flagged_cycles} held cycles with a safe-stop flag; wire: {} NMT, {} SYNC, {} SDO requests, \
         {} SDO replies, {} RPDO1, {} TPDO1, {} heartbeats, {} EMCY, {} other",
        lost_s - killed_s,
        side.max_gap,
        w.nmt,
        w.sync,
        w.sdo_requests,
        w.sdo_replies,
        w.rpdo1,
        w.tpdo1.iter().sum::<u64>(),
        w.heartbeats.iter().sum::<u64>(),
        w.emcy,
        w.other,
    );
}
