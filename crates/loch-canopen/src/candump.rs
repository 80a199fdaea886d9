//! candump log format (`candump -l`, read by `canplayer`, `log2asc`, `cansequence` ...):
//!
//! ```text
//! (1700000000.000100) can0 080#
//! (1700000000.000200) can0 201#0F0000100000
//! (1700000000.000300) can0 12345678#DEADBEEF
//! (1700000000.000400) can1 181##1370200000100
//! ```
//!
//! One line per frame: `(seconds.microseconds) interface ID#DATA`, the ID as 3 hex digits
//! (11-bit) or 8 (29-bit), the data as hex bytes without separators; a CAN FD frame is
//! `ID##F DATA` with one hex digit of flags (bit 0 bit rate switch, bit 1 ESI) before the
//! data. [`CandumpLine`] formats one line without allocating; [`CandumpWriter`] writes them;
//! [`LoggingBus`] wraps any [`CanBus`] and logs what it sends and receives; [`parse_line`]
//! reads one back.

use crate::bus::{BusError, CanBus, CanFrame, CanId, MAX_FD_LEN, SendStatus};
use std::fmt;
use std::io;
use std::time::Duration;

/// Which way a logged frame went, from the logging side: ` T` (sent) or ` R` (received) at
/// the end of the line, as python-can's candump reader and writer have it (can-utils' tools
/// ignore it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Sent (queued for the bus).
    Sent,
    /// Received.
    Received,
}

/// One candump log line (without the newline), formatted by `Display`.
#[derive(Debug, Clone, Copy)]
pub struct CandumpLine<'a> {
    /// Time stamp (since the Unix epoch for candump's own logs; any origin works for tools).
    pub timestamp: Duration,
    /// Interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: &'a CanFrame,
    /// Its direction, when known.
    pub dir: Option<Direction>,
}

/// A candump line read back ([`parse_line`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CandumpEntry<'a> {
    /// Time stamp.
    pub timestamp: Duration,
    /// Interface name.
    pub iface: &'a str,
    /// The frame.
    pub frame: CanFrame,
    /// Its direction, when the line says it.
    pub dir: Option<Direction>,
}

impl fmt::Display for CandumpLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "({}.{:06}) {} {}",
            self.timestamp.as_secs(),
            self.timestamp.subsec_micros(),
            self.iface,
            self.frame.id()
        )?;
        if self.frame.is_fd() {
            write!(f, "##{:X}", u8::from(self.frame.brs()))?;
        } else {
            f.write_str("#")?;
        }
        for b in self.frame.data() {
            write!(f, "{b:02X}")?;
        }
        match self.dir {
            Some(Direction::Sent) => f.write_str(" T"),
            Some(Direction::Received) => f.write_str(" R"),
            None => Ok(()),
        }
    }
}

/// Writes candump lines to `out` (use a `BufWriter` for files).
#[derive(Debug)]
pub struct CandumpWriter<W: io::Write> {
    out: W,
}

impl<W: io::Write> CandumpWriter<W> {
    /// A writer to `out`.
    pub const fn new(out: W) -> Self {
        Self { out }
    }

    /// Writes one line.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn write(
        &mut self,
        timestamp: Duration,
        iface: &str,
        frame: &CanFrame,
        dir: Option<Direction>,
    ) -> io::Result<()> {
        writeln!(self.out, "{}", CandumpLine { timestamp, iface, frame, dir })
    }

    /// Flushes the underlying writer.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// A [`CanBus`] that logs every frame it sends (when queued) and receives, in candump format.
///
/// Time is injected: call [`set_time`](Self::set_time) once per cycle. A failed log write
/// never fails the bus; it is counted in [`log_errors`](Self::log_errors).
#[derive(Debug)]
pub struct LoggingBus<B, W: io::Write> {
    bus: B,
    iface: String,
    writer: CandumpWriter<W>,
    now: Duration,
    log_errors: u64,
}

impl<B: CanBus, W: io::Write> LoggingBus<B, W> {
    /// Wraps `bus`, logging as interface `iface` to `out`.
    pub fn new(bus: B, iface: impl Into<String>, out: W) -> Self {
        Self { bus, iface: iface.into(), writer: CandumpWriter::new(out), now: Duration::ZERO, log_errors: 0 }
    }

    /// The time stamp of the lines that follow.
    pub fn set_time(&mut self, now: Duration) {
        self.now = now;
    }

    /// Log lines that could not be written.
    #[must_use]
    pub const fn log_errors(&self) -> u64 {
        self.log_errors
    }

    /// The wrapped bus.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// Flushes the log.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn flush(&mut self) -> io::Result<()> {
        self.writer.flush()
    }

    /// The bus and the log writer.
    pub fn into_parts(self) -> (B, W) {
        (self.bus, self.writer.into_inner())
    }

    fn log(&mut self, frame: &CanFrame, dir: Direction) {
        if self.writer.write(self.now, &self.iface, frame, Some(dir)).is_err() {
            self.log_errors += 1;
        }
    }
}

impl<B: CanBus, W: io::Write> CanBus for LoggingBus<B, W> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        let status = self.bus.try_send(frame)?;
        if status == SendStatus::Sent {
            self.log(frame, Direction::Sent);
        }
        Ok(status)
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        let frame = self.bus.try_recv()?;
        if let Some(f) = &frame {
            self.log(f, Direction::Received);
        }
        Ok(frame)
    }

    fn supports_fd(&self) -> bool {
        self.bus.supports_fd()
    }
}

/// A frame on its way to the candump file: when it went out or came in (real time, since the
/// Unix epoch), on which bus, which way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tapped {
    /// Real time (since the Unix epoch) it was queued or read.
    pub at: Duration,
    /// Index of its bus (config order).
    pub bus: u8,
    /// Which way.
    pub dir: Direction,
    /// The frame.
    pub frame: CanFrame,
}

/// A [`CanBus`] that copies every frame it sends (when queued) and receives into a bounded
/// channel, for a [`CandumpRecorder`] thread to write: nothing in the cycle writes a file,
/// allocates or blocks. A full channel drops the copy and counts it. Without a recorder it
/// only passes frames through.
#[derive(Debug)]
pub struct TapBus<B> {
    bus: B,
    index: u8,
    tap: Option<TapSender>,
}

/// One end of a [`CandumpRecorder`]'s channel ([`CandumpRecorder::sender`]).
#[derive(Debug, Clone)]
pub struct TapSender {
    tx: std::sync::mpsc::SyncSender<Tapped>,
    dropped: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// The monotonic clock and the real time read together when the recorder started: each
    /// frame's real time is that plus the monotonic time since, so the log never goes back
    /// when the wall clock is stepped.
    origin: (std::time::Instant, Duration),
}

impl<B: CanBus> TapBus<B> {
    /// Wraps bus number `index` (config order); `tap` `None` logs nothing.
    pub fn new(bus: B, index: usize, tap: Option<TapSender>) -> Self {
        Self { bus, index: u8::try_from(index).unwrap_or(u8::MAX), tap }
    }

    fn copy(&self, frame: &CanFrame, dir: Direction) {
        let Some(tap) = &self.tap else { return };
        let at = tap.origin.1 + tap.origin.0.elapsed();
        if tap.tx.try_send(Tapped { at, bus: self.index, dir, frame: *frame }).is_err() {
            tap.dropped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

impl<B: CanBus> CanBus for TapBus<B> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<SendStatus, BusError> {
        let status = self.bus.try_send(frame)?;
        if status == SendStatus::Sent {
            self.copy(frame, Direction::Sent);
        }
        Ok(status)
    }

    fn try_recv(&mut self) -> Result<Option<CanFrame>, BusError> {
        let frame = self.bus.try_recv()?;
        if let Some(f) = &frame {
            self.copy(f, Direction::Received);
        }
        Ok(frame)
    }

    fn supports_fd(&self) -> bool {
        self.bus.supports_fd()
    }
}

/// Frames the channel between the cycle and the candump file holds: about 1.3 s of the
/// busiest configuration at 200 Hz (two buses, 30 frames each per cycle), allocated once.
pub const TAP_CAPACITY: usize = 16_384;

/// How often the recorder thread empties the channel into the file.
const RECORDER_PERIOD: Duration = Duration::from_millis(20);

/// What a [`CandumpRecorder`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderReport {
    /// Lines written.
    pub written: u64,
    /// Frames dropped because the channel was full (the file is missing them).
    pub dropped: u64,
}

/// Writes the frames of [`TapBus`]es to a candump file from its own thread, which polls the
/// channel (it never makes a sender wait or wake it). [`finish`](Self::finish) once every
/// sender is gone writes the rest and closes the file (dropping it does the same, without the
/// report). A write error is logged when it happens; the frames after it are counted as
/// dropped.
#[derive(Debug)]
pub struct CandumpRecorder {
    sender: Option<TapSender>,
    thread: Option<std::thread::JoinHandle<io::Result<u64>>>,
}

impl CandumpRecorder {
    /// Creates (truncates) `path` and starts the writer; `ifaces` names the buses by index.
    ///
    /// # Errors
    /// The file cannot be created; the thread cannot be started.
    pub fn create(path: &std::path::Path, ifaces: Vec<String>) -> io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Tapped>(TAP_CAPACITY);
        let dropped = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let lost = std::sync::Arc::clone(&dropped);
        let name = path.display().to_string();
        let origin = (
            std::time::Instant::now(),
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default(),
        );
        let thread = std::thread::Builder::new().name("candump".into()).spawn(move || {
            let mut out = CandumpWriter::new(io::BufWriter::new(file));
            let mut written = 0u64;
            let mut failed: Option<io::Error> = None;
            let fail = |e: io::Error, failed: &mut Option<io::Error>| {
                tracing::error!("candump {name}: {e}: the frames from now on are not logged");
                *failed = Some(e);
            };
            loop {
                let mut disconnected = false;
                loop {
                    match rx.try_recv() {
                        Ok(_) if failed.is_some() => {
                            lost.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                        Ok(t) => {
                            let iface = ifaces.get(usize::from(t.bus)).map_or("?", String::as_str);
                            match out.write(t.at, iface, &t.frame, Some(t.dir)) {
                                Ok(()) => written += 1,
                                Err(e) => fail(e, &mut failed),
                            }
                        }
                        Err(std::sync::mpsc::TryRecvError::Empty) => break,
                        Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                            disconnected = true;
                            break;
                        }
                    }
                }
                if failed.is_none()
                    && let Err(e) = out.flush()
                {
                    fail(e, &mut failed);
                }
                if disconnected {
                    return failed.map_or(Ok(written), Err);
                }
                std::thread::sleep(RECORDER_PERIOD);
            }
        })?;
        Ok(Self { sender: Some(TapSender { tx, dropped, origin }), thread: Some(thread) })
    }

    /// A sender for a [`TapBus`].
    #[must_use]
    pub fn sender(&self) -> Option<TapSender> {
        self.sender.clone()
    }

    /// Waits for every sender to be dropped, writes what is left, closes the file.
    ///
    /// # Errors
    /// A write error of the file (the lines up to it are in the file).
    pub fn finish(mut self) -> io::Result<RecorderReport> {
        let counter = self.sender.take().map(|s| s.dropped);
        let written = match self.thread.take().map(std::thread::JoinHandle::join) {
            Some(Ok(result)) => result?,
            Some(Err(_)) => return Err(io::Error::other("the candump writer thread panicked")),
            None => 0,
        };
        let dropped = counter.map_or(0, |c| c.load(std::sync::atomic::Ordering::Relaxed));
        Ok(RecorderReport { written, dropped })
    }
}

impl Drop for CandumpRecorder {
    fn drop(&mut self) {
        self.sender.take();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Why a candump line could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum CandumpParseError {
    /// Not `(seconds.micros) iface frame`.
    #[error("not a candump line: expected '(seconds.micros) iface ID#DATA'")]
    Shape,
    /// The time stamp is not `digits.digits`.
    #[error("bad time stamp")]
    Timestamp,
    /// The identifier is not 3 or 8 hex digits in range.
    #[error("bad CAN identifier")]
    Id,
    /// The data is not hex bytes, or too long for the frame kind.
    #[error("bad frame data")]
    Data,
    /// Remote (`R`) and error frames are not data frames.
    #[error("remote and error frames are not supported")]
    Unsupported,
}

fn hex_digit(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

fn hex_u32(s: &str) -> Option<u32> {
    if s.is_empty() || s.len() > 8 {
        return None;
    }
    s.bytes().try_fold(0u32, |acc, c| Some((acc << 4) | u32::from(hex_digit(c)?)))
}

/// Reads one candump line back into time stamp, interface, frame and (when the line ends in
/// ` T` or ` R`) direction. Never panics.
///
/// # Errors
/// [`CandumpParseError`].
pub fn parse_line(line: &str) -> Result<CandumpEntry<'_>, CandumpParseError> {
    let line = line.trim_end_matches(['\n', '\r']);
    let rest = line.strip_prefix('(').ok_or(CandumpParseError::Shape)?;
    let (ts, rest) = rest.split_once(") ").ok_or(CandumpParseError::Shape)?;
    let (iface, frame) = rest.split_once(' ').ok_or(CandumpParseError::Shape)?;
    let (frame, dir) = match frame.split_once(' ') {
        None => (frame, None),
        Some((frame, "T")) => (frame, Some(Direction::Sent)),
        Some((frame, "R")) => (frame, Some(Direction::Received)),
        Some(_) => return Err(CandumpParseError::Shape),
    };
    if iface.is_empty() {
        return Err(CandumpParseError::Shape);
    }
    let (secs, micros) = ts.split_once('.').ok_or(CandumpParseError::Timestamp)?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit());
    if !digits(secs) || !digits(micros) || micros.len() != 6 {
        return Err(CandumpParseError::Timestamp);
    }
    let secs: u64 = secs.parse().map_err(|_| CandumpParseError::Timestamp)?;
    let micros: u32 = micros.parse().map_err(|_| CandumpParseError::Timestamp)?;
    let timestamp = Duration::from_secs(secs) + Duration::from_micros(u64::from(micros));

    let (id_text, data_text) = frame.split_once('#').ok_or(CandumpParseError::Shape)?;
    let raw = hex_u32(id_text).ok_or(CandumpParseError::Id)?;
    let id = match id_text.len() {
        3 => CanId::standard(u16::try_from(raw).map_err(|_| CandumpParseError::Id)?),
        8 if raw & 0x2000_0000 != 0 => return Err(CandumpParseError::Unsupported),
        8 => CanId::extended(raw),
        _ => None,
    }
    .ok_or(CandumpParseError::Id)?;
    let (fd, brs, data_text) = match data_text.strip_prefix('#') {
        Some(fd_rest) => {
            let mut chars = fd_rest.bytes();
            let flags = chars.next().and_then(hex_digit).ok_or(CandumpParseError::Data)?;
            (true, flags & 0x1 != 0, fd_rest.get(1..).unwrap_or(""))
        }
        None => (false, false, data_text),
    };
    if data_text.starts_with('R') {
        return Err(CandumpParseError::Unsupported);
    }
    let bytes = data_text.as_bytes();
    if bytes.len() % 2 != 0 || bytes.len() / 2 > MAX_FD_LEN {
        return Err(CandumpParseError::Data);
    }
    let mut data = [0u8; MAX_FD_LEN];
    for (d, pair) in data.iter_mut().zip(bytes.chunks_exact(2)) {
        let (hi, lo) = match pair {
            [h, l] => (hex_digit(*h), hex_digit(*l)),
            _ => (None, None),
        };
        *d = (hi.ok_or(CandumpParseError::Data)? << 4) | lo.ok_or(CandumpParseError::Data)?;
    }
    let data = data.get(..bytes.len() / 2).ok_or(CandumpParseError::Data)?;
    let frame = if fd { CanFrame::new_fd(id, data, brs) } else { CanFrame::new(id, data) }
        .map_err(|_| CandumpParseError::Data)?;
    Ok(CandumpEntry { timestamp, iface, frame, dir })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loopback::Loopback;

    fn line(ts_us: u64, iface: &str, frame: &CanFrame) -> String {
        CandumpLine { timestamp: Duration::from_micros(ts_us), iface, frame, dir: None }.to_string()
    }

    #[test]
    fn known_frames_format_like_candump() {
        let std = CanFrame::new(CanId::standard(0x123).unwrap(), &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap();
        assert_eq!(line(1_436_509_052_249_713, "vcan0", &std), "(1436509052.249713) vcan0 123#DEADBEEF");
        let sync = CanFrame::new(CanId::standard(0x80).unwrap(), &[]).unwrap();
        assert_eq!(line(1_000_001, "can0", &sync), "(1.000001) can0 080#");
        let ext = CanFrame::new(CanId::extended(0x1234_5678).unwrap(), &[0x11]).unwrap();
        assert_eq!(line(0, "can1", &ext), "(0.000000) can1 12345678#11");
        let fd = CanFrame::new_fd(CanId::standard(0x181).unwrap(), &[0x37, 0x02, 0, 0, 1, 0], true).unwrap();
        assert_eq!(line(2_500_000, "can0", &fd), "(2.500000) can0 181##1370200000100");
        let fd0 = CanFrame::new_fd(CanId::standard(0x7FF).unwrap(), &[0xAA; 12], false).unwrap();
        assert_eq!(line(0, "can0", &fd0), "(0.000000) can0 7FF##0AAAAAAAAAAAAAAAAAAAAAAAA");
    }

    #[test]
    fn parse_round_trips_and_refuses_garbage() {
        let fd = CanFrame::new_fd(CanId::standard(0x181).unwrap(), &[1, 2, 3, 4, 5, 6], true).unwrap();
        let text = line(12_345_678, "can0", &fd);
        let entry = CandumpEntry {
            timestamp: Duration::from_micros(12_345_678),
            iface: "can0",
            frame: fd,
            dir: None,
        };
        assert_eq!(parse_line(&text), Ok(entry));
        let sent = format!("{text} T");
        assert_eq!(parse_line(&sent), Ok(CandumpEntry { dir: Some(Direction::Sent), ..entry }));
        assert_eq!(parse_line(&format!("{text} R")).map(|e| e.dir), Ok(Some(Direction::Received)));
        assert_eq!(parse_line(&format!("{text} X")), Err(CandumpParseError::Shape));
        assert_eq!(parse_line("(1.000000) can0 123#R"), Err(CandumpParseError::Unsupported));
        assert_eq!(
            parse_line("(1.000000) can0 20000080#0000000000000000"),
            Err(CandumpParseError::Unsupported)
        );
        assert_eq!(parse_line("(1.000000) can0 800#"), Err(CandumpParseError::Id));
        assert_eq!(parse_line("(1.000000) can0 123#123"), Err(CandumpParseError::Data));
        assert_eq!(parse_line("(1.000000) can0 123#000000000000000000"), Err(CandumpParseError::Data));
        assert_eq!(parse_line("(1.0) can0 123#"), Err(CandumpParseError::Timestamp));
        assert_eq!(parse_line("can0 123#"), Err(CandumpParseError::Shape));
        assert_eq!(parse_line("(1.000000) can0 123##"), Err(CandumpParseError::Data));
        assert_eq!(parse_line("(1.000000) can0 123##1ZZ"), Err(CandumpParseError::Data));
    }

    #[test]
    fn logging_bus_logs_both_directions() {
        let (a, mut b) = Loopback::pair(8);
        let mut logged = LoggingBus::new(a, "can0", Vec::new());
        logged.set_time(Duration::from_millis(1500));
        let f = CanFrame::new(CanId::standard(0x201).unwrap(), &[0x0F, 0]).unwrap();
        assert_eq!(logged.try_send(&f), Ok(SendStatus::Sent));
        let g = CanFrame::new(CanId::standard(0x181).unwrap(), &[0x37, 0x02]).unwrap();
        assert_eq!(b.try_send(&g), Ok(SendStatus::Sent));
        assert_eq!(logged.try_recv(), Ok(Some(g)));
        assert_eq!(logged.try_recv(), Ok(None));
        let (_, out) = logged.into_parts();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "(1.500000) can0 201#0F00 T\n(1.500000) can0 181#3702 R\n"
        );
    }
}
