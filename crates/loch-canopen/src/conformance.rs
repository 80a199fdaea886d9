//! The [`CanBus`] contract as one test suite, generic over the backend: run it for every
//! implementation ([`Loopback`](crate::Loopback) in this crate's tests, SocketCAN on `vcan`
//! in a VM, the simulator's bus in `loch-sim`).
//!
//! ```
//! use loch_canopen::{Loopback, conformance};
//! let report = conformance::run_all(|| Loopback::pair(64), &conformance::Options::in_process(64)).unwrap();
//! assert!(report.passed.contains(&"round_trip"));
//! ```
//!
//! `make_pair` returns two endpoints on the same, otherwise quiet, bus. Each check gets a
//! fresh pair. A check fails with a [`Failure`] that says which and why; it never panics.
//!
//! The checks: `empty_is_none`, `round_trip` (standard and extended IDs, 0 and 8 bytes, both
//! directions), `ordering_and_integrity` (a stream of frames of varied IDs, lengths and
//! contents arrives complete, in order, bit for bit), `fd_frames` (every FD length, with and
//! without bit rate switch, when both ends support FD; otherwise an FD frame is refused with
//! [`BusError::FdNotSupported`]), and `queue_full` (a flood either reports
//! [`SendStatus::QueueFull`] or is taken; what arrives is an in-order, uncorrupted
//! subsequence; with back-pressure nothing is lost and sending works again after draining).

use crate::bus::{BusError, CanBus, CanFrame, CanId, SendStatus, is_valid_fd_len};
use std::time::{Duration, Instant};

/// How the backend is expected to behave where backends may differ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// How long to wait for a frame that must arrive (0 for in-process backends). A watchdog,
    /// not a timing requirement.
    pub recv_timeout: Duration,
    /// Frames sent in the `queue_full` flood at most.
    pub flood: usize,
    /// `Some(capacity)`: the backend back-pressures: `QueueFull` must come after exactly
    /// `capacity` unread frames, and nothing is lost. `None`: a real bus, which may drop
    /// frames at a full receiver instead.
    pub backpressure_capacity: Option<usize>,
    /// Test FD frames when both ends say they support FD.
    pub fd: bool,
}

impl Options {
    /// For an in-process backend whose queues hold `capacity` frames.
    #[must_use]
    pub const fn in_process(capacity: usize) -> Self {
        Self {
            recv_timeout: Duration::ZERO,
            flood: capacity + 8,
            backpressure_capacity: Some(capacity),
            fd: true,
        }
    }

    /// For a SocketCAN interface (vcan or real, quiet).
    #[must_use]
    pub const fn socket() -> Self {
        Self { recv_timeout: Duration::from_secs(2), flood: 20_000, backpressure_capacity: None, fd: true }
    }
}

/// A failed check.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("conformance check {check} failed: {message}")]
pub struct Failure {
    /// The check's name.
    pub check: &'static str,
    /// What went wrong.
    pub message: String,
}

/// What ran.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Report {
    /// Checks that passed.
    pub passed: Vec<&'static str>,
    /// Checks skipped, with the reason.
    pub skipped: Vec<(&'static str, &'static str)>,
}

type Check<B> = fn(&mut B, &mut B, &Options) -> Result<Outcome, String>;

enum Outcome {
    Passed,
    Skipped(&'static str),
}

/// Runs every check, each on a fresh pair from `make_pair`.
///
/// # Errors
/// The first [`Failure`].
pub fn run_all<B: CanBus>(
    mut make_pair: impl FnMut() -> (B, B),
    options: &Options,
) -> Result<Report, Failure> {
    let checks: [(&'static str, Check<B>); 5] = [
        ("empty_is_none", empty_is_none),
        ("round_trip", round_trip),
        ("ordering_and_integrity", ordering_and_integrity),
        ("fd_frames", fd_frames),
        ("queue_full", queue_full),
    ];
    let mut report = Report::default();
    for (name, check) in checks {
        let (mut a, mut b) = make_pair();
        match check(&mut a, &mut b, options) {
            Ok(Outcome::Passed) => report.passed.push(name),
            Ok(Outcome::Skipped(why)) => report.skipped.push((name, why)),
            Err(message) => return Err(Failure { check: name, message }),
        }
    }
    Ok(report)
}

/// The suite as a test: runs [`run_all`] and prints what passed and what was skipped.
///
/// # Panics
/// On a [`Failure`] (naming `name` and the check), or when fewer than four checks ran.
pub fn assert_conforms<B: CanBus>(name: &str, make_pair: impl FnMut() -> (B, B), options: &Options) {
    match run_all(make_pair, options) {
        Ok(report) => {
            println!("{name}: passed {:?}, skipped {:?}", report.passed, report.skipped);
            assert!(report.passed.len() >= 4, "{name}: too few checks ran: {report:?}");
        }
        Err(failure) => panic!("{name}: {failure}"),
    }
}

fn std_id(raw: u16) -> Result<CanId, String> {
    CanId::standard(raw).ok_or_else(|| format!("bad test id {raw}"))
}

fn ext_id(raw: u32) -> Result<CanId, String> {
    CanId::extended(raw).ok_or_else(|| format!("bad test id {raw}"))
}

fn frame(id: CanId, data: &[u8]) -> Result<CanFrame, String> {
    CanFrame::new(id, data).map_err(|e| e.to_string())
}

fn send<B: CanBus>(bus: &mut B, f: &CanFrame) -> Result<(), String> {
    let deadline = Instant::now() + Duration::from_secs(2);
    loop {
        match bus.try_send(f) {
            Ok(SendStatus::Sent) => return Ok(()),
            Ok(SendStatus::QueueFull) if Instant::now() < deadline => {
                std::thread::sleep(Duration::from_micros(100))
            }
            Ok(SendStatus::QueueFull) => return Err(format!("{f:?}: queue stayed full")),
            Err(e) => return Err(format!("send {f:?}: {e}")),
        }
    }
}

/// The next frame, waiting up to the options' timeout.
fn recv<B: CanBus>(bus: &mut B, options: &Options) -> Result<Option<CanFrame>, String> {
    let deadline = Instant::now() + options.recv_timeout;
    loop {
        match bus.try_recv() {
            Ok(Some(f)) => return Ok(Some(f)),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_micros(50)),
            Ok(None) => return Ok(None),
            Err(e) => return Err(format!("receive: {e}")),
        }
    }
}

fn expect_frame<B: CanBus>(bus: &mut B, expected: &CanFrame, options: &Options) -> Result<(), String> {
    match recv(bus, options)? {
        Some(f) if f == *expected => Ok(()),
        Some(f) => Err(format!("received {f:?}, expected {expected:?}")),
        None => Err(format!("nothing received, expected {expected:?}")),
    }
}

fn expect_empty<B: CanBus>(bus: &mut B) -> Result<(), String> {
    match bus.try_recv() {
        Ok(None) => Ok(()),
        Ok(Some(f)) => Err(format!("unexpected frame {f:?}")),
        Err(e) => Err(format!("receive on an idle bus: {e}")),
    }
}

fn empty_is_none<B: CanBus>(a: &mut B, b: &mut B, _: &Options) -> Result<Outcome, String> {
    for _ in 0..3 {
        expect_empty(a)?;
        expect_empty(b)?;
    }
    Ok(Outcome::Passed)
}

fn round_trip<B: CanBus>(a: &mut B, b: &mut B, options: &Options) -> Result<Outcome, String> {
    let frames = [
        frame(std_id(0x000)?, &[])?,
        frame(std_id(0x7FF)?, &[0xFF; 8])?,
        frame(std_id(0x123)?, &[0x01, 0x80, 0x00])?,
        frame(ext_id(0x1FFF_FFFF)?, &[0x55; 8])?,
        frame(ext_id(0)?, &[0xAA])?,
        // Same raw value, standard and extended: different frames.
        frame(ext_id(0x123)?, &[0x01, 0x80, 0x00])?,
    ];
    for f in &frames {
        send(a, f)?;
        expect_frame(b, f, options)?;
        send(b, f)?;
        expect_frame(a, f, options)?;
    }
    expect_empty(a)?;
    expect_empty(b)?;
    Ok(Outcome::Passed)
}

/// Frame `seq` of a test stream: ID, length and bytes all depend on `seq`.
fn stream_frame(seq: u32) -> Result<CanFrame, String> {
    let mut x = seq.wrapping_mul(2_654_435_761).wrapping_add(0x9E37_79B9);
    let mut data = [0u8; 8];
    let [s0, s1, s2, s3] = seq.to_le_bytes();
    data[..4].copy_from_slice(&[s0, s1, s2, s3]);
    for d in data.iter_mut().skip(4) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *d = x.to_le_bytes()[0];
    }
    let len = 4 + (seq % 5) as usize;
    let id = if seq.is_multiple_of(3) {
        ext_id(0x1000_0000 | (seq & 0xFFFF))?
    } else {
        std_id((0x100 + (seq % 0x600)) as u16)?
    };
    frame(id, &data[..len])
}

fn stream_seq(f: &CanFrame) -> Option<u32> {
    match f.data() {
        [a, b, c, d, ..] => Some(u32::from_le_bytes([*a, *b, *c, *d])),
        _ => None,
    }
}

fn ordering_and_integrity<B: CanBus>(a: &mut B, b: &mut B, options: &Options) -> Result<Outcome, String> {
    let count = options.backpressure_capacity.map_or(48, |c| c.min(48)) as u32;
    for seq in 0..count {
        send(a, &stream_frame(seq)?)?;
    }
    for seq in 0..count {
        expect_frame(b, &stream_frame(seq)?, options)?;
    }
    expect_empty(b)?;
    expect_empty(a)?;
    Ok(Outcome::Passed)
}

fn fd_frames<B: CanBus>(a: &mut B, b: &mut B, options: &Options) -> Result<Outcome, String> {
    let probe = CanFrame::new_fd(std_id(0x321)?, &[0x5A; 12], true).map_err(|e| e.to_string())?;
    if !(a.supports_fd() && b.supports_fd()) {
        return match a.try_send(&probe) {
            Err(BusError::FdNotSupported) => {
                Ok(Outcome::Skipped("classic-only backend: FD frames refused as required"))
            }
            other => {
                Err(format!("a classic-only end must refuse FD frames with FdNotSupported, got {other:?}"))
            }
        };
    }
    if !options.fd {
        return Ok(Outcome::Skipped("FD checks disabled in the options"));
    }
    let mut payload = [0u8; 64];
    for (i, p) in payload.iter_mut().enumerate() {
        *p = u8::try_from(i).unwrap_or(0).wrapping_mul(37).wrapping_add(11);
    }
    for len in (0..=64).filter(|&l| is_valid_fd_len(l)) {
        for brs in [false, true] {
            let id =
                if len % 2 == 0 { std_id(0x400 + len as u16)? } else { ext_id(0x0ABC_0000 + len as u32)? };
            let f = CanFrame::new_fd(id, &payload[..len], brs).map_err(|e| e.to_string())?;
            send(a, &f)?;
            expect_frame(b, &f, options)?;
        }
    }
    // Classic frames still pass on an FD bus, and stay classic.
    let classic = frame(std_id(0x10)?, &[1, 2, 3])?;
    send(b, &classic)?;
    expect_frame(a, &classic, options)?;
    expect_empty(a)?;
    expect_empty(b)?;
    Ok(Outcome::Passed)
}

fn queue_full<B: CanBus>(a: &mut B, b: &mut B, options: &Options) -> Result<Outcome, String> {
    let mut sent = 0u32;
    let mut saw_full = false;
    for seq in 0..options.flood as u32 {
        match a.try_send(&stream_frame(seq)?) {
            Ok(SendStatus::Sent) => sent += 1,
            Ok(SendStatus::QueueFull) => {
                saw_full = true;
                break;
            }
            Err(e) => {
                return Err(format!("flood send {seq}: {e} (a full queue must be QueueFull, not an error)"));
            }
        }
    }
    if let Some(capacity) = options.backpressure_capacity {
        if !saw_full || sent as usize != capacity {
            return Err(format!(
                "expected QueueFull after exactly {capacity} unread frames, sent {sent}, full: {saw_full}"
            ));
        }
        // Still full until the receiver reads.
        if a.try_send(&stream_frame(sent)?) != Ok(SendStatus::QueueFull) {
            return Err("a full queue accepted a frame before anything was read".into());
        }
    }
    // What arrives is in order and intact; with back-pressure, all of it.
    let mut next_expected = 0u32;
    let mut received = 0u32;
    while let Some(f) =
        recv(b, &Options { recv_timeout: options.recv_timeout.min(Duration::from_millis(200)), ..*options })?
    {
        let seq = stream_seq(&f).ok_or_else(|| format!("foreign frame {f:?}"))?;
        if seq < next_expected || seq >= sent {
            return Err(format!("frame {seq} out of order (expected >= {next_expected}, sent {sent})"));
        }
        if f != stream_frame(seq)? {
            return Err(format!("frame {seq} corrupted: {f:?}"));
        }
        next_expected = seq + 1;
        received += 1;
    }
    if options.backpressure_capacity.is_some() && received != sent {
        return Err(format!("back-pressured backend lost frames: sent {sent}, received {received}"));
    }
    if received == 0 {
        return Err(format!("sent {sent} frames, received none"));
    }
    // After draining, sending works again.
    let f = frame(std_id(0x7AA)?, &[0xC3])?;
    send(a, &f)?;
    expect_frame(b, &f, options)?;
    Ok(Outcome::Passed)
}
