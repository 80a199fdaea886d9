//! The messages over real iceoryx2 shared memory, in one process (and a crashing child).
//!
//! Every test uses its own [`IpcConfig::isolated`] prefix and root, so parallel tests never
//! share a service; loops that wait on another process are bounded; no test asserts a duration.

use std::fs;
use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use loch_model::JOINT_COUNT;
use loch_msg::{
    COMMAND_SERVICE, CanFrameMsg, DriveStateCode, IpcConfig, IpcError, IpcSetupError, IsolatedIpc,
    JOINT_STATE_SERVICE, JointCommand, JointState, PlannerState, PlannerStatus, Problem, SENSOR_SERVICE,
    STATUS_SERVICE, SensorFrame, SensorSource, Side, WALK_SERVICE, WalkKind, WalkParam, WalkRequest,
    can_flags, can_service_name, cleanup_dead_nodes, list_nodes, open_node, remove_leftovers, sensor_flags,
};

fn sensor(seq: u64) -> SensorFrame {
    SensorFrame {
        seq,
        t_ns: 1_000_000 * seq,
        ft_left_lf: [1.0, -2.0, -400.0 - seq as f64, 0.5, -0.25, 0.0],
        ft_right_rf: [0.0, 0.0, -380.0, 0.0, 0.0, 0.125],
        sole_left_n: [100.0, 101.0, 99.0, 98.0],
        sole_right_n: [95.0, 96.0, 97.0, 94.0],
        gyro_rpy_w_rad: [0.01, -0.02, 1.5],
        gyro_rate_rad_s: [0.0, 0.1, -0.2],
        source: SensorSource::Replay.code(),
        flags: sensor_flags::ALL_VALID,
        ..SensorFrame::default()
    }
}

fn command(seq: u64) -> JointCommand {
    let mut q = [0.0; JOINT_COUNT];
    for (i, v) in q.iter_mut().enumerate() {
        *v = 0.01 * i as f64 + 1e-6 * seq as f64;
    }
    JointCommand { seq, t_ns: 5_000_000 * seq, q_rad: q, sensor_seq: 10 * seq, ..JointCommand::default() }
}

fn status(seq: u64) -> PlannerStatus {
    let mut s = PlannerStatus {
        seq,
        t_ns: 20_000_000 * seq,
        zmp_ref_w_m: [0.01, -0.02],
        zmp_meas_w_m: [0.012, -0.018],
        com_w_m: [0.0, 0.0, 0.92],
        zmp_margin_m: 0.04,
        actuation_period_s: 0.005,
        period_jitter_s: 1e-4,
        deadline_misses: 2,
        sensor_seq_used: 99,
        steps_done: 3,
        buffer_fill: 4,
        state: PlannerState::Walking.code(),
        phase: 3,
        base_foot: Side::Left.code(),
        ..PlannerStatus::default()
    };
    s.set_last_fault("sensor frame 17 stale (12 ms)");
    s
}

#[test]
fn round_trip_of_every_message_type() {
    let cfg = IsolatedIpc::new("round_trip");
    let node = open_node(&cfg, "round-trip").unwrap();

    let mut s_sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut s_pub = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    s_pub.publish_copy(&sensor(1)).unwrap();
    assert_eq!(s_sub.try_latest().unwrap(), Some(sensor(1)));

    let mut c_sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
    let mut c_pub = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    assert_eq!(c_pub.publish_copy(&command(2)).unwrap(), 1, "delivered to one subscriber");
    assert_eq!(c_sub.try_latest().unwrap(), Some(command(2)));

    let state = JointState {
        seq: 3,
        t_ns: 33,
        q_rad: [0.25; JOINT_COUNT],
        actuation_period_s: 0.004_9,
        buffer_underruns: 7,
        fault_code: [0x2310; JOINT_COUNT],
        state: [DriveStateCode::OperationEnabled.code(); JOINT_COUNT],
        bus_flags: loch_msg::bus_flags::ENABLED,
        buffer_fill: 5,
    };
    let mut j_sub = node.subscriber::<JointState>(JOINT_STATE_SERVICE).unwrap();
    let mut j_pub = node.publisher::<JointState>(JOINT_STATE_SERVICE).unwrap();
    j_pub.publish_copy(&state).unwrap();
    assert_eq!(j_sub.try_latest().unwrap(), Some(state));

    let walk =
        WalkRequest::walk(4, 44, 6).with_param(WalkParam::StepLengthM, 0.3).with_param(WalkParam::SspS, 0.9);
    let mut w_sub = node.subscriber::<WalkRequest>(WALK_SERVICE).unwrap();
    let mut w_pub = node.publisher::<WalkRequest>(WALK_SERVICE).unwrap();
    w_pub.publish_copy(&walk).unwrap();
    let got = w_sub.try_latest().unwrap().unwrap();
    // NaN != NaN, so compare field by field.
    assert_eq!((got.seq, got.kind, got.steps), (4, WalkKind::Walk.code(), 6));
    assert_eq!(got.param(WalkParam::StepLengthM), Some(0.3));
    assert_eq!(got.param(WalkParam::DspS), None);
    assert!(got.params[WalkParam::DspS.index()].is_nan());

    let mut p_sub = node.subscriber::<PlannerStatus>(STATUS_SERVICE).unwrap();
    let mut p_pub = node.publisher::<PlannerStatus>(STATUS_SERVICE).unwrap();
    p_pub.publish_copy(&status(5)).unwrap();
    let got = p_sub.try_latest().unwrap().unwrap();
    assert_eq!(got, status(5));
    assert_eq!(got.last_fault(), "sensor frame 17 stale (12 ms)");

    let bus = can_service_name("sim0").unwrap();
    let frame = CanFrameMsg::new(6, 66, 0x201, can_flags::FD | can_flags::BRS, &[0xAB; 12]).unwrap();
    let mut f_sub = node.subscriber::<CanFrameMsg>(&bus).unwrap();
    let mut f_pub = node.publisher::<CanFrameMsg>(&bus).unwrap();
    f_pub.publish_copy(&frame).unwrap();
    let got = f_sub.try_latest().unwrap().unwrap();
    assert_eq!(got, frame);
    assert_eq!(got.data(), &[0xAB; 12]);

    // Nothing more.
    assert_eq!(s_sub.try_latest().unwrap(), None);
    assert_eq!(f_sub.try_latest().unwrap(), None);
}

/// A publisher that announces its samples wakes a reader waiting on the arrival event; without
/// a sample the wait ends at its timeout with nothing announced.
#[test]
fn announced_samples_wake_the_waiting_reader() {
    let cfg = IsolatedIpc::new("arrivals");
    let node = open_node(&cfg, "arrivals").unwrap();
    let arrivals = loch_msg::Arrivals::open(&node, SENSOR_SERVICE).unwrap();
    assert_eq!(arrivals.service(), SENSOR_SERVICE);
    let mut sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut publ = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap().announcing(&node).unwrap();
    assert_eq!(arrivals.wait(Duration::from_millis(1)).unwrap(), 0, "nothing sent yet");
    publ.publish_copy(&sensor(1)).unwrap();
    publ.publish_copy(&sensor(2)).unwrap();
    assert!(arrivals.wait(Duration::from_secs(5)).unwrap() >= 1, "announced");
    assert_eq!(sub.try_latest().unwrap(), Some(sensor(2)));
    // A publisher that does not announce wakes nobody.
    drop(publ);
    let mut quiet = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    quiet.publish_copy(&sensor(3)).unwrap();
    assert_eq!(arrivals.wait(Duration::from_millis(1)).unwrap(), 0);
    assert_eq!(sub.try_latest().unwrap(), Some(sensor(3)));
}

#[test]
fn the_poll_window_sleeps_polls_and_sleeps_up_to_the_deadline() {
    use loch_msg::{PollPhase, PollWindow};
    let w = PollWindow::around(1000, 100, 100, 5000);
    assert_eq!(w.phase(0), PollPhase::SleepUntil(900));
    assert_eq!(w.phase(900), PollPhase::Poll);
    assert_eq!(w.phase(1099), PollPhase::Poll);
    assert_eq!(w.phase(1100), PollPhase::SleepUntil(5000));
    assert_eq!(w.phase(5000), PollPhase::Done);
    // No window: sleep to the deadline; a window past the deadline is cut at it.
    assert_eq!(PollWindow::none(5000).phase(0), PollPhase::SleepUntil(5000));
    // An empty window is none: no wake-up at the expected time.
    assert_eq!(PollWindow::around(1000, 0, 0, 5000), PollWindow::none(5000));
    assert_eq!(PollWindow::around(1000, 0, 0, 5000).phase(0), PollPhase::SleepUntil(5000));
    let cut = PollWindow::around(4950, 100, 100, 5000);
    assert_eq!(cut.phase(4800), PollPhase::SleepUntil(4850));
    assert_eq!(cut.phase(4900), PollPhase::Poll);
    assert_eq!(cut.phase(4999), PollPhase::Poll);
    assert_eq!(cut.phase(5000), PollPhase::Done);
    // Longer after than before.
    let late = PollWindow::around(1000, 100, 400, 5000);
    assert_eq!(late.phase(899), PollPhase::SleepUntil(900));
    assert_eq!(late.phase(1399), PollPhase::Poll);
    assert_eq!(late.phase(1400), PollPhase::SleepUntil(5000));
    // Expected long ago: the window has passed.
    assert_eq!(PollWindow::around(10, 100, 100, 5000).phase(200), PollPhase::SleepUntil(5000));
}

/// A wait that expects its sample polls around the expected time: a sample sent from another
/// thread while it polls is seen, as is one announced while it sleeps before or after; with
/// nothing sent it ends at its deadline, and the announcement of a sample already read does
/// not end it.
#[test]
fn a_wait_expecting_a_sample_returns_it_whenever_it_comes() {
    let cfg = IsolatedIpc::new("expecting");
    let node = open_node(&cfg, "expecting").unwrap();
    let arrivals = loch_msg::Arrivals::open(&node, SENSOR_SERVICE).unwrap();
    let mut sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let now = loch_msg::monotonic_ns;
    let ms = 1_000_000u64;
    let window = |expected, poll, deadline| loch_msg::PollWindow::around(expected, poll, poll, deadline);
    assert!(
        !arrivals.wait_expecting(window(now(), ms / 2, now() + ms), || sub.has_samples()).unwrap(),
        "nothing sent"
    );
    // Sent 20 ms from now: polled for (the window holds it), slept before (the window is
    // later), slept after (the window has passed).
    for (expected_in, poll) in [(20 * ms, 30 * ms), (40 * ms, ms), (0, ms)] {
        let start = now();
        let (tx, rx) = std::sync::mpsc::channel();
        let cfg2 = cfg.config().clone();
        let sender = std::thread::spawn(move || {
            let node = open_node(&cfg2, "expecting-sender").unwrap();
            let mut publ = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap().announcing(&node).unwrap();
            tx.send(()).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            publ.publish_copy(&sensor(7)).unwrap();
            std::thread::sleep(Duration::from_millis(200));
        });
        rx.recv().unwrap();
        let waiting = arrivals
            .wait_expecting(window(start + expected_in, poll, start + 5000 * ms), || sub.has_samples());
        assert!(waiting.unwrap(), "sent (expected in {expected_in} ns, window {poll} ns)");
        assert_eq!(sub.try_latest().unwrap().map(|f| f.seq), Some(7));
        sender.join().unwrap();
    }
    // The last announcement is still pending (the sample was read while polling or on it):
    // a wait that polls at once and then sleeps ends only at its deadline.
    let start = now();
    assert!(!arrivals.wait_expecting(window(start, ms, start + 30 * ms), || sub.has_samples()).unwrap());
    assert!(now() >= start + 30 * ms, "ended at its deadline");
}

#[test]
fn try_latest_returns_the_newest_and_drops_older() {
    let cfg = IsolatedIpc::new("latest");
    let node = open_node(&cfg, "latest").unwrap();
    let mut sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut publ = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    for seq in 1..=10 {
        publ.publish_copy(&sensor(seq)).unwrap();
    }
    assert_eq!(sub.try_latest().unwrap().map(|f| f.seq), Some(10));
    assert_eq!(sub.try_latest().unwrap(), None, "the older ones are gone");
    let c = sub.counters();
    assert_eq!((c.received, c.superseded, c.rejected, c.seq_gaps), (10, 9, 0, 0));
    // More than the queue holds: still the newest, older ones overwritten (safe overflow), and
    // the publisher neither blocked nor failed.
    let buffer = sub.buffer_size() as u64;
    for seq in 11..=(10 + 3 * buffer) {
        publ.publish_copy(&sensor(seq)).unwrap();
    }
    assert_eq!(sub.try_latest().unwrap().map(|f| f.seq), Some(10 + 3 * buffer));
    assert_eq!(sub.counters().seq_gaps, 2 * buffer, "the overwritten samples show as seq gaps");
}

#[test]
fn a_late_subscriber_gets_the_newest_sample() {
    let cfg = IsolatedIpc::new("history");
    let node = open_node(&cfg, "history").unwrap();
    let mut publ = node.publisher::<PlannerStatus>(STATUS_SERVICE).unwrap();
    for seq in 1..=3 {
        publ.publish_copy(&status(seq)).unwrap();
    }
    let mut sub = node.subscriber::<PlannerStatus>(STATUS_SERVICE).unwrap();
    publ.update_connections().unwrap();
    assert_eq!(sub.try_latest().unwrap().map(|s| s.seq), Some(3));

    // Commands and walk requests keep no history: a restarted actuation or planner must not
    // act on what was sent before it started.
    let mut cmd_pub = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    cmd_pub.publish_copy(&command(1)).unwrap();
    let mut cmd_sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
    cmd_pub.update_connections().unwrap();
    assert_eq!(cmd_sub.try_latest().unwrap(), None);
}

#[test]
fn nothing_is_lost_with_try_recv_all_under_the_buffer() {
    let cfg = IsolatedIpc::new("recv_all");
    let node = open_node(&cfg, "recv-all").unwrap();
    let mut sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
    let mut publ = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    let buffer = sub.buffer_size();
    assert_eq!(buffer, <JointCommand as loch_msg::Message>::QOS.buffer);

    let mut got = Vec::new();
    let mut seq = 0;
    // Bursts of 1, 2, .. up to the full buffer, drained after each.
    for burst in (1..=buffer).step_by(7).chain([buffer]) {
        for _ in 0..burst {
            seq += 1;
            publ.publish_copy(&command(seq)).unwrap();
        }
        let drained = sub.try_recv_all(|c| got.push(c)).unwrap();
        assert_eq!((drained.delivered, drained.rejected), (burst, 0));
    }
    assert_eq!(got.len() as u64, seq);
    for (i, c) in got.iter().enumerate() {
        assert_eq!(*c, command(i as u64 + 1), "in order, intact");
    }
    assert_eq!(sub.counters().seq_gaps, 0);
    assert_eq!(sub.try_recv_all(|_| panic!("nothing left")).unwrap().delivered, 0);

    // Past the buffer the oldest are overwritten, the loss is visible, the publisher goes on.
    for _ in 0..(buffer + 10) {
        seq += 1;
        publ.publish_copy(&command(seq)).unwrap();
    }
    let mut tail = Vec::new();
    sub.try_recv_all(|c| tail.push(c.seq)).unwrap();
    assert_eq!(tail.len(), buffer);
    assert_eq!(tail.last(), Some(&seq));
    assert_eq!(sub.counters().seq_gaps, 10);
}

#[test]
fn walk_requests_from_several_clients_all_arrive() {
    let cfg = IsolatedIpc::new("walk");
    let planner = open_node(&cfg, "planner").unwrap();
    let mut sub = planner.subscriber::<WalkRequest>(WALK_SERVICE).unwrap();
    let ctrl_a = open_node(&cfg, "ctrl-a").unwrap();
    let ctrl_b = open_node(&cfg, "ctrl-b").unwrap();
    let mut a = ctrl_a.publisher::<WalkRequest>(WALK_SERVICE).unwrap();
    let mut b = ctrl_b.publisher::<WalkRequest>(WALK_SERVICE).unwrap();
    a.publish_copy(&WalkRequest::walk(1, 10, 0)).unwrap();
    b.publish_copy(&WalkRequest::new(1, 11, WalkKind::Stop)).unwrap();
    a.publish_copy(&WalkRequest::new(2, 12, WalkKind::EmergencyStop)).unwrap();
    let mut got = Vec::new();
    sub.try_recv_all(|r| got.push((r.t_ns, r.kind().unwrap()))).unwrap();
    // Every request arrives, in order per publisher; iceoryx2 does not order samples across
    // publishers (a subscriber reads them connection by connection), t_ns does.
    assert_eq!(got.len(), 3);
    let from_a: Vec<_> = got.iter().filter(|(t, _)| *t != 11).map(|(_, k)| *k).collect();
    assert_eq!(from_a, [WalkKind::Walk, WalkKind::EmergencyStop]);
    assert!(got.contains(&(11, WalkKind::Stop)));
    got.sort_by_key(|(t, _)| *t);
    assert_eq!(
        got.iter().map(|(_, k)| *k).collect::<Vec<_>>(),
        [WalkKind::Walk, WalkKind::Stop, WalkKind::EmergencyStop]
    );
    assert_eq!(sub.counters().seq_gaps, 0, "seq is per publisher");
}

#[test]
fn different_prefixes_or_roots_do_not_see_each_other() {
    let a = IsolatedIpc::new("iso_a");
    let b = IsolatedIpc::new("iso_b");
    // Same prefix as `a`, another root: iceoryx2 alone would share /dev/shm names here.
    let c = IsolatedIpc::adopt(IpcConfig::new(a.prefix(), b.root()).unwrap());
    let node_a = open_node(&a, "a").unwrap();
    let node_b = open_node(&b, "b").unwrap();
    let node_c = open_node(&c, "c").unwrap();
    let mut sub_b = node_b.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut sub_c = node_c.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut pub_a = node_a.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut sub_a = node_a.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    for seq in 1..=5 {
        assert_eq!(pub_a.publish_copy(&sensor(seq)).unwrap(), 1, "only a's own subscriber");
    }
    assert_eq!(sub_a.try_latest().unwrap().map(|f| f.seq), Some(5));
    assert_eq!(sub_b.try_latest().unwrap(), None);
    assert_eq!(sub_c.try_latest().unwrap(), None);
    // And b's and c's services work on their own.
    let mut pub_c = node_c.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    pub_c.publish_copy(&sensor(42)).unwrap();
    assert_eq!(sub_c.try_latest().unwrap().map(|f| f.seq), Some(42));
    assert_eq!(sub_b.try_latest().unwrap(), None);
}

#[test]
fn invalid_messages_are_refused_at_both_ends() {
    let cfg = IsolatedIpc::new("invalid");
    let node = open_node(&cfg, "invalid").unwrap();
    let mut sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
    let mut publ = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();

    // The publisher does not send a NaN.
    let mut bad = command(1);
    bad.q_rad[4] = f64::NAN;
    let err = publ.publish_copy(&bad).unwrap_err();
    let IpcError::Invalid { seq: 1, error } = err else { panic!("{err:?}") };
    assert_eq!((error.message, error.field, error.index), ("JointCommand", "q_rad", Some(4)));
    assert_eq!(sub.try_latest().unwrap(), None);

    // A process that bypasses the wrapper (raw iceoryx2 publisher on the same service) is
    // refused by the subscriber.
    let raw_service = node
        .iceoryx2()
        .service_builder(&"loch/sensor".try_into().unwrap())
        .publish_subscribe::<SensorFrame>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(<SensorFrame as loch_msg::Message>::QOS.buffer)
        .open_or_create()
        .unwrap();
    let raw = raw_service.publisher_builder().create().unwrap();
    let mut s_sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let mut nan_frame = sensor(7);
    nan_frame.gyro_rate_rad_s[2] = f64::INFINITY;
    raw.send_copy(nan_frame).unwrap();
    let err = s_sub.try_latest().unwrap_err();
    let IpcError::Invalid { seq: 7, error } = err else { panic!("{err:?}") };
    assert_eq!((error.field, error.index), ("gyro_rate_rad_s", Some(2)));
    assert!(matches!(error.problem, Problem::NotFinite(_)));

    // try_recv_all hands on the good ones and reports the bad one.
    raw.send_copy(sensor(8)).unwrap();
    let mut bad_source = sensor(9);
    bad_source.source = 0;
    raw.send_copy(bad_source).unwrap();
    raw.send_copy(sensor(10)).unwrap();
    let mut seqs = Vec::new();
    let drained = s_sub.try_recv_all(|f| seqs.push(f.seq)).unwrap();
    assert_eq!(seqs, [8, 10]);
    assert_eq!(drained.rejected, 1);
    let first = drained.first_rejected.unwrap();
    assert_eq!((first.seq, first.error.field), (9, "source"));
    assert_eq!(s_sub.counters().rejected, 2);
}

#[test]
fn a_second_commander_is_refused() {
    let cfg = IsolatedIpc::new("one_commander");
    let planner = open_node(&cfg, "planner").unwrap();
    let intruder = open_node(&cfg, "second-planner").unwrap();
    let _first = planner.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    let err = intruder.publisher::<JointCommand>(COMMAND_SERVICE).unwrap_err();
    assert!(matches!(err, IpcSetupError::Publisher { .. }), "{err}");
}

#[test]
fn a_service_of_another_type_is_refused() {
    let cfg = IsolatedIpc::new("wrong_type");
    let node = open_node(&cfg, "wrong-type").unwrap();
    let _sensor = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let err = node.subscriber::<JointCommand>(SENSOR_SERVICE).unwrap_err();
    assert!(matches!(err, IpcSetupError::Service { .. }), "{err}");
}

#[test]
fn simulated_can_node_does_not_hear_itself() {
    let cfg = IsolatedIpc::new("can");
    let bus = can_service_name("sim0").unwrap();
    let master = open_node(&cfg, "master").unwrap();
    let drives = open_node(&cfg, "drives").unwrap();
    let mut m_pub = master.publisher::<CanFrameMsg>(&bus).unwrap();
    let mut m_sub = master.subscriber::<CanFrameMsg>(&bus).unwrap();
    m_sub.ignore_publisher(m_pub.id());
    let mut d_pub = drives.publisher::<CanFrameMsg>(&bus).unwrap();
    let mut d_sub = drives.subscriber::<CanFrameMsg>(&bus).unwrap();
    d_sub.ignore_publisher(d_pub.id());

    let sync = CanFrameMsg::new(1, 1, 0x080, 0, &[]).unwrap();
    m_pub.publish_copy(&sync).unwrap();
    let tpdo = CanFrameMsg::new(1, 2, 0x181, 0, &[1, 2, 3, 4, 0x37, 0x06]).unwrap();
    d_pub.publish_copy(&tpdo).unwrap();

    let mut at_master = Vec::new();
    m_sub.try_recv_all(|f| at_master.push(f)).unwrap();
    let mut at_drives = Vec::new();
    d_sub.try_recv_all(|f| at_drives.push(f)).unwrap();
    assert_eq!(at_master, [tpdo]);
    assert_eq!(at_drives, [sync]);
}

/// Every file iceoryx2 made for this config, under the root and in /dev/shm: none readable
/// or writable by other users.
#[test]
fn no_file_is_open_to_other_users() {
    let cfg = IsolatedIpc::new("perms");
    let node = open_node(&cfg, "perms").unwrap();
    let mut s_pub = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let _s_sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    s_pub.publish_copy(&sensor(1)).unwrap();
    let _c_pub = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();

    let mut checked = 0;
    let mut stack = vec![cfg.root().to_path_buf()];
    while let Some(dir) = stack.pop() {
        let meta = fs::symlink_metadata(&dir).unwrap();
        assert_eq!(meta.mode() & 0o007, 0, "{dir:?} is open to others: {:o}", meta.mode());
        assert_eq!(meta.mode() & 0o020, 0, "{dir:?} is group-writable: {:o}", meta.mode());
        for entry in fs::read_dir(&dir).unwrap() {
            let entry = entry.unwrap();
            let meta = entry.metadata().unwrap();
            if meta.is_dir() {
                stack.push(entry.path());
            } else {
                assert_eq!(meta.mode() & 0o077, 0, "{:?}: {:o}", entry.path(), meta.mode());
                checked += 1;
            }
        }
    }
    assert!(checked >= 4, "service, node and port files exist ({checked})");

    let prefix = cfg.effective_prefix();
    let mut segments = 0;
    for entry in fs::read_dir(Path::new(loch_msg::SHM_DIR)).unwrap() {
        let entry = entry.unwrap();
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            let mode = entry.metadata().unwrap().mode();
            assert_eq!(mode & 0o077, 0, "{:?}: {mode:o}", entry.path());
            segments += 1;
        }
    }
    assert!(segments >= 4, "data, dynamic config, connection and global management segments ({segments})");
}

// ---------------------------------------------------------------------------------------------
// A crashed predecessor
// ---------------------------------------------------------------------------------------------

const CRASH_PREFIX_ENV: &str = "LOCH_MSG_TEST_CRASH_PREFIX";
const CRASH_ROOT_ENV: &str = "LOCH_MSG_TEST_CRASH_ROOT";

/// Run only as the child of `a_crashed_node_is_cleaned_up`: opens the command publisher (the
/// service's only one), publishes, and aborts without any clean-up.
#[test]
#[ignore = "helper: run by a_crashed_node_is_cleaned_up in a child process"]
fn crash_child() {
    let (Some(prefix), Some(root)) = (std::env::var_os(CRASH_PREFIX_ENV), std::env::var_os(CRASH_ROOT_ENV))
    else {
        return;
    };
    let cfg = IpcConfig::new(prefix.to_str().unwrap(), root).unwrap();
    let node = open_node(&cfg, "doomed-planner").unwrap();
    let mut publ = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    let _sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    publ.publish_copy(&command(1)).unwrap();
    no_core_dump();
    std::process::abort();
}

#[allow(unsafe_code)]
fn no_core_dump() {
    let zero = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: setrlimit reads the struct passed by reference; it has no other precondition.
    unsafe {
        libc::setrlimit(libc::RLIMIT_CORE, &zero);
    }
}

#[test]
fn a_crashed_node_is_cleaned_up() {
    let cfg = IsolatedIpc::new("crash");
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .args(["--ignored", "--exact", "crash_child", "--nocapture", "--test-threads=1"])
        .env(CRASH_PREFIX_ENV, cfg.prefix())
        .env(CRASH_ROOT_ENV, cfg.root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Bounded wait: 60 s at most, then kill (a hang fails the test, it does not hang it).
    let mut status = None;
    for _ in 0..6000 {
        if let Some(s) = child.try_wait().unwrap() {
            status = Some(s);
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let Some(status) = status else {
        child.kill().ok();
        child.wait().ok();
        panic!("the crash child did not finish");
    };
    assert!(!status.success(), "the child aborted: {status:?}");

    let before = list_nodes(&cfg).unwrap();
    assert_eq!((before.dead, before.alive), (1, 0), "{before:?}");
    let leftovers = cfg.secure_shm(false).unwrap().segments;
    assert!(leftovers > 1, "the dead node left shared memory behind ({leftovers})");

    let report = cleanup_dead_nodes(&cfg).unwrap();
    assert_eq!((report.cleaned, report.failed), (1, 0), "{report:?}");
    let after = list_nodes(&cfg).unwrap();
    assert_eq!((after.dead, after.alive), (0, 0), "{after:?}");

    // The only command publisher slot is free again, and the service works.
    {
        let node = open_node(&cfg, "planner").unwrap();
        let mut sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
        let mut publ = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
        publ.publish_copy(&command(2)).unwrap();
        assert_eq!(sub.try_latest().unwrap(), Some(command(2)));
    }
    // With every node gone, only iceoryx2's persistent node counter segment remains.
    let remaining: Vec<String> = fs::read_dir(loch_msg::SHM_DIR)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&cfg.effective_prefix()) && !n.ends_with(".global_mgmt"))
        .collect();
    assert!(remaining.is_empty(), "{remaining:?}");
    assert!(remove_leftovers(&cfg).unwrap() >= 1);
    assert!(!cfg.root().exists(), "the root and its empty directories are removed");
    assert_eq!(cfg.secure_shm(false).unwrap().segments, 0);
}

// ---------------------------------------------------------------------------------------------
// Another local user
// ---------------------------------------------------------------------------------------------

const FOREIGN_PREFIX_ENV: &str = "LOCH_MSG_TEST_FOREIGN_PREFIX";
const FOREIGN_ROOT_ENV: &str = "LOCH_MSG_TEST_FOREIGN_ROOT";
const FOREIGN_FILES_ENV: &str = "LOCH_MSG_TEST_FOREIGN_FILES";
/// The user the foreign child runs as ("nobody" on Debian; no passwd entry is needed).
const FOREIGN_UID: u32 = 65534;

/// Run only as the child of `another_user_can_neither_read_nor_publish`, as another user:
/// every way in must fail.
#[test]
#[ignore = "helper: run by another_user_can_neither_read_nor_publish as another user"]
fn foreign_child() {
    use std::io::ErrorKind;
    let (Some(prefix), Some(root), Some(files)) = (
        std::env::var_os(FOREIGN_PREFIX_ENV),
        std::env::var_os(FOREIGN_ROOT_ENV),
        std::env::var(FOREIGN_FILES_ENV).ok(),
    ) else {
        return;
    };
    let cfg = IpcConfig::new(prefix.to_str().unwrap(), root).unwrap();
    let mut failures = Vec::new();
    // Through this crate.
    match open_node(&cfg, "intruder") {
        Ok(node) => {
            if node.publisher::<JointCommand>(COMMAND_SERVICE).is_ok() {
                failures.push("published on loch/command".to_owned());
            }
            if node.subscriber::<SensorFrame>(SENSOR_SERVICE).is_ok() {
                failures.push("subscribed to loch/sensor".to_owned());
            }
        }
        Err(e) => eprintln!("open_node refused: {e}"),
    }
    // Through iceoryx2 directly, without this crate's checks.
    let iox = cfg.iceoryx2_config().unwrap();
    if let Ok(node) = loch_msg::iceoryx2::prelude::NodeBuilder::new()
        .config(&iox)
        .create::<loch_msg::iceoryx2::prelude::ipc::Service>()
    {
        let service = node
            .service_builder(&SENSOR_SERVICE.try_into().unwrap())
            .publish_subscribe::<SensorFrame>()
            .enable_safe_overflow(true)
            .open();
        if service.is_ok() {
            failures.push("opened loch/sensor with raw iceoryx2".to_owned());
        }
    }
    // The files themselves.
    for path in files.lines().filter(|l| !l.is_empty()) {
        let read = fs::File::open(path);
        let write = fs::OpenOptions::new().write(true).open(path);
        for (what, r) in [("read", read), ("write", write)] {
            match r {
                Ok(_) => failures.push(format!("opened {path} to {what}")),
                Err(e) if e.kind() == ErrorKind::PermissionDenied => {}
                Err(e) if e.kind() == ErrorKind::NotFound => {}
                Err(e) => failures.push(format!("{path} ({what}): unexpected {e}")),
            }
        }
    }
    assert!(failures.is_empty(), "another user got in: {failures:#?}");
}

#[test]
fn another_user_can_neither_read_nor_publish() {
    use std::os::unix::fs::PermissionsExt;
    use std::os::unix::process::CommandExt;
    if fs::metadata("/proc/self").map(|m| m.uid()).unwrap_or(1) != 0 {
        eprintln!("skipped: needs root to run a child as another user");
        return;
    }
    let cfg = IsolatedIpc::new("foreign");
    let node = open_node(&cfg, "planner").unwrap();
    let mut s_pub = node.publisher::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let _s_sub = node.subscriber::<SensorFrame>(SENSOR_SERVICE).unwrap();
    let _c_pub = node.publisher::<JointCommand>(COMMAND_SERVICE).unwrap();
    let _c_sub = node.subscriber::<JointCommand>(COMMAND_SERVICE).unwrap();
    s_pub.publish_copy(&sensor(1)).unwrap();

    // Every file of the config, under the root and in /dev/shm.
    let mut files = Vec::new();
    let mut stack = vec![cfg.root().to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in fs::read_dir(&dir).unwrap() {
            let entry = entry.unwrap();
            if entry.file_type().unwrap().is_dir() {
                stack.push(entry.path());
            } else {
                files.push(entry.path());
            }
        }
    }
    for entry in fs::read_dir(loch_msg::SHM_DIR).unwrap() {
        let entry = entry.unwrap();
        if entry.file_name().to_string_lossy().starts_with(&cfg.effective_prefix()) {
            files.push(entry.path());
        }
    }
    assert!(files.len() >= 8, "{files:?}");

    // Make the root and its parent traversable (o+x) for the other user, so that the files'
    // own modes are the only barrier: the hardest case. Restored below.
    let parent = cfg.root().parent().unwrap().to_path_buf();
    let traversable = fs::Permissions::from_mode(0o711);
    let saved: Vec<_> = [&parent, &cfg.root().to_path_buf()]
        .iter()
        .map(|p| (p.to_path_buf(), fs::metadata(p).unwrap().permissions()))
        .collect();
    for (p, _) in &saved {
        fs::set_permissions(p, traversable.clone()).unwrap();
    }

    let list: String = files.iter().map(|p| format!("{}\n", p.display())).collect();
    let output = Command::new(std::env::current_exe().unwrap())
        .args(["--ignored", "--exact", "foreign_child", "--nocapture", "--test-threads=1"])
        .env(FOREIGN_PREFIX_ENV, cfg.prefix())
        .env(FOREIGN_ROOT_ENV, cfg.root())
        .env(FOREIGN_FILES_ENV, list)
        .uid(FOREIGN_UID)
        .gid(FOREIGN_UID)
        .stdin(Stdio::null())
        .output();
    for (p, perm) in saved {
        fs::set_permissions(p, perm).unwrap();
    }
    let output = output.unwrap();
    assert!(
        output.status.success(),
        "the other user's child failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    eprintln!("{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("1 passed"), "the child ran its checks: {stdout}");
}
