//! The robot's sensors: the sensor hub's packet stream.
//!
//! A microcontroller board in the trunk samples the two 6-axis ankle force/torque sensors, the
//! four sole pressure sensors of each foot and the trunk gyro, and streams one packet per sample
//! over a USB serial line (CDC-ACM, e.g. `/dev/ttyACM0`, in raw mode: `stty -F DEV raw`).
//! Packet, little-endian, 116 bytes:
//!
//! | bytes | field |
//! |---|---|
//! | 0..4 | magic `LOCH` |
//! | 4 | version, 1 |
//! | 5 | flags (bit 0: a sensor reported a fault) |
//! | 6..8 | the hub's sequence number (u16, wraps) |
//! | 8..112 | 26 `f32`: `ft_left[6]`, `ft_right[6]` (N, N m, the floor on the foot, foot frame at the sensor), `sole_left[4]`, `sole_right[4]` (N; front left, front right, rear left, rear right), `gyro_rpy[3]` (rad, the pelvis in {W}), `gyro_rate[3]` (rad/s) |
//! | 112..116 | CRC-32 (IEEE) of bytes 0..112 |
//!
//! The source reads whatever bytes are there without blocking, finds packets by their magic,
//! drops those whose CRC, version or values are wrong (counted), and gives the newest good one.

use crate::{FrameSource, SourceError, nanos};
use loch_msg::{SensorFrame, SensorSource};
use std::fs::File;
use std::io::{ErrorKind, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Bytes of one packet.
pub const PACKET_LEN: usize = 116;
/// The packet's first four bytes.
pub const MAGIC: [u8; 4] = *b"LOCH";
/// The protocol version this source reads.
pub const VERSION: u8 = 1;
const BUFFER: usize = 4 * PACKET_LEN;

/// Packets and bytes the source had to throw away.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HubCounters {
    /// Good packets.
    pub packets: u64,
    /// Packets with a wrong CRC.
    pub crc_errors: u64,
    /// Packets of another version.
    pub version_errors: u64,
    /// Bytes skipped while looking for a packet's start.
    pub skipped_bytes: u64,
    /// Good packets whose values failed validation.
    pub invalid: u64,
}

/// The sensor hub on a serial device (or any byte stream: a FIFO, a file).
pub struct HardwareSource {
    device: File,
    buf: [u8; BUFFER],
    len: usize,
    seq: u64,
    counters: HubCounters,
}

impl HardwareSource {
    /// Opens the device for non-blocking reads.
    pub fn open(path: &Path) -> Result<Self, std::io::Error> {
        let device = std::fs::OpenOptions::new().read(true).custom_flags(libc_nonblock()).open(path)?;
        Ok(Self { device, buf: [0; BUFFER], len: 0, seq: 0, counters: HubCounters::default() })
    }

    /// What was thrown away so far.
    #[must_use]
    pub fn counters(&self) -> HubCounters {
        self.counters
    }

    /// Takes the newest good packet out of the buffer, if any.
    fn parse(&mut self) -> Option<[f32; 26]> {
        let mut newest = None;
        let mut start = 0;
        while self.len - start >= PACKET_LEN {
            let p = &self.buf[start..start + PACKET_LEN];
            if p[..4] != MAGIC {
                start += 1;
                self.counters.skipped_bytes += 1;
                continue;
            }
            let crc = u32::from_le_bytes([p[112], p[113], p[114], p[115]]);
            if crc32fast::hash(&p[..112]) != crc {
                self.counters.crc_errors += 1;
                start += 1;
                continue;
            }
            if p[4] != VERSION {
                self.counters.version_errors += 1;
                start += PACKET_LEN;
                continue;
            }
            let mut values = [0f32; 26];
            for (k, v) in values.iter_mut().enumerate() {
                let o = 8 + 4 * k;
                *v = f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]);
            }
            self.counters.packets += 1;
            newest = Some(values);
            start += PACKET_LEN;
        }
        self.buf.copy_within(start..self.len, 0);
        self.len -= start;
        newest
    }
}

/// `O_NONBLOCK`, without a libc dependency here.
const fn libc_nonblock() -> i32 {
    0o4000
}

impl FrameSource for HardwareSource {
    fn name(&self) -> &'static str {
        "hardware"
    }

    fn read(&mut self, now_s: f64) -> Result<Option<SensorFrame>, SourceError> {
        loop {
            if self.len == BUFFER {
                // Full of bytes that hold no packet: keep the last packet's worth.
                self.buf.copy_within(BUFFER - PACKET_LEN.., 0);
                self.counters.skipped_bytes += (BUFFER - PACKET_LEN) as u64;
                self.len = PACKET_LEN;
            }
            match self.device.read(&mut self.buf[self.len..]) {
                Ok(0) => break,
                Ok(n) => self.len += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => break,
                Err(e) => return Err(SourceError::Device(e.to_string())),
            }
        }
        let Some(v) = self.parse() else { return Ok(None) };
        let f = |k: usize| f64::from(v[k]);
        let mut frame = SensorFrame {
            seq: 0,
            t_ns: nanos(now_s),
            ft_left_lf: std::array::from_fn(f),
            ft_right_rf: std::array::from_fn(|k| f(6 + k)),
            sole_left_n: std::array::from_fn(|k| f(12 + k)),
            sole_right_n: std::array::from_fn(|k| f(16 + k)),
            gyro_rpy_w_rad: std::array::from_fn(|k| f(20 + k)),
            gyro_rate_rad_s: std::array::from_fn(|k| f(23 + k)),
            source: SensorSource::Hardware as u8,
            ..SensorFrame::default()
        };
        if let Err(e) = frame.validate() {
            self.counters.invalid += 1;
            return Err(SourceError::Invalid(e));
        }
        self.seq += 1;
        frame.seq = self.seq;
        Ok(Some(frame))
    }
}

/// Encodes a packet (for tests and for a hub emulator).
#[must_use]
pub fn encode_packet(hub_seq: u16, flags: u8, values: &[f32; 26]) -> [u8; PACKET_LEN] {
    let mut p = [0u8; PACKET_LEN];
    p[..4].copy_from_slice(&MAGIC);
    p[4] = VERSION;
    p[5] = flags;
    p[6..8].copy_from_slice(&hub_seq.to_le_bytes());
    for (k, v) in values.iter().enumerate() {
        p[8 + 4 * k..12 + 4 * k].copy_from_slice(&v.to_le_bytes());
    }
    let crc = crc32fast::hash(&p[..112]);
    p[112..].copy_from_slice(&crc.to_le_bytes());
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(fz: f32) -> [f32; 26] {
        let mut v = [0f32; 26];
        v[2] = fz;
        v[8] = fz;
        v[12..20].fill(fz / 4.0);
        v[20] = 0.01;
        v
    }

    #[test]
    fn reads_packets_resyncs_and_refuses_bad_ones() {
        let dir = std::env::temp_dir().join(format!("loch-hub-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("hub.bin");
        let mut bytes = Vec::new();
        bytes.extend_from_slice(b"noise");
        bytes.extend_from_slice(&encode_packet(1, 0, &values(300.0)));
        let mut bad = encode_packet(2, 0, &values(310.0));
        bad[50] ^= 0xFF; // CRC no longer matches
        bytes.extend_from_slice(&bad);
        bytes.extend_from_slice(&encode_packet(3, 0, &values(320.0)));
        std::fs::write(&path, &bytes).expect("write");
        let mut src = HardwareSource::open(&path).expect("open");
        let frame = src.read(1.0).expect("reads").expect("a frame");
        assert_eq!(frame.ft_left_lf[2], 320.0, "the newest good packet");
        assert_eq!(frame.source, SensorSource::Hardware as u8);
        let c = src.counters();
        assert_eq!((c.packets, c.crc_errors), (2, 1));
        assert!(c.skipped_bytes >= 5);
        assert!(src.read(1.1).expect("reads").is_none(), "nothing new");
        // A packet with a NaN is refused at the boundary.
        let mut v = values(300.0);
        v[3] = f32::NAN;
        std::fs::write(&path, encode_packet(4, 0, &v)).expect("write");
        let mut src = HardwareSource::open(&path).expect("open");
        assert!(matches!(src.read(2.0), Err(SourceError::Invalid(_))));
        std::fs::remove_dir_all(&dir).ok();
        assert!(HardwareSource::open(Path::new("/nonexistent/ttyACM0")).is_err());
    }
}
