//! Bus load of a configuration: frames per cycle times the worst-case (fully bit-stuffed)
//! length of each frame, over the bitrate. See the crate README for the formulas and their
//! sources.
//!
//! Per bus and control cycle: one SYNC (0 bytes), one RPDO1 and one TPDO1 (6 bytes each) per
//! node, and each node's heartbeat (1 byte, classic) amortised over the cycles of its
//! producer period. On a CAN FD bus SYNC and the PDOs are FD frames with bit rate switch;
//! heartbeats stay classic. NMT, SDO and EMCY are not cyclic and are not counted.

use crate::cia402::PDO1_LEN;
use crate::config::{BusSplit, CanConfig, CanSetup, ConfigError};
use std::fmt::{self, Write as _};

/// The control rate the actuation runs at by default (Hz).
pub const DEFAULT_RATE_HZ: f64 = 200.0;
/// Rates of the README table (Hz).
pub const TABLE_RATES_HZ: [f64; 4] = [100.0, 200.0, 500.0, 1000.0];

/// Bits of one frame in each phase, worst-case stuffed, interframe space included.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameBits {
    /// Bits without stuffing, at the nominal bitrate.
    pub nominal_unstuffed: u32,
    /// Worst-case stuff bits at the nominal bitrate.
    pub nominal_stuff: u32,
    /// Bits without stuffing, at the data bitrate (0 for classic frames).
    pub data_unstuffed: u32,
    /// Worst-case stuff bits (dynamic and fixed) at the data bitrate (0 for classic frames).
    pub data_stuff: u32,
}

impl FrameBits {
    /// Transmission time of the frame (s).
    #[must_use]
    pub fn time_s(&self, bitrate_bps: u32, data_bitrate_bps: u32) -> f64 {
        f64::from(self.nominal_unstuffed + self.nominal_stuff) / f64::from(bitrate_bps.max(1))
            + f64::from(self.data_unstuffed + self.data_stuff) / f64::from(data_bitrate_bps.max(1))
    }

    /// All bits.
    #[must_use]
    pub const fn total(&self) -> u32 {
        self.nominal_unstuffed + self.nominal_stuff + self.data_unstuffed + self.data_stuff
    }
}

fn len_u32(data_len: usize) -> u32 {
    u32::try_from(data_len.min(64)).unwrap_or(64)
}

/// A classic CAN data frame of `data_len` (0..=8) bytes, worst case (Davis et al. 2007):
/// `g + 8n + 13 + floor((g + 8n - 1) / 4)` bits, `g` = 34 (11-bit ID) or 54 (29-bit ID):
/// 44 + 8n (or 64 + 8n) frame bits, worst-case stuff bits over the `g + 8n` bits from SOF to
/// the end of the CRC, and 3 bits interframe space.
#[must_use]
pub fn classic_frame_bits(data_len: usize, extended: bool) -> FrameBits {
    let n = len_u32(data_len.min(8));
    let g = if extended { 54 } else { 34 };
    FrameBits {
        nominal_unstuffed: g + 8 * n + 13,
        nominal_stuff: (g + 8 * n - 1) / 4,
        data_unstuffed: 0,
        data_stuff: 0,
    }
}

/// A CAN FD data frame of `data_len` bytes with bit rate switch, worst case (ISO 11898-1:2015
/// frame format; see the README):
///
/// - nominal phase: arbitration field from SOF to BRS (17 bits, 11-bit ID; 36, 29-bit ID),
///   its worst-case stuff bits `floor((a - 1) / 4)`, then CRC delimiter, ACK slot, ACK
///   delimiter, EOF and interframe space (1 + 1 + 1 + 7 + 3 bits);
/// - data phase: ESI, DLC, data (5 + 8n bits), the dynamic stuff bits of the whole
///   stuffed region `floor((a + 5 + 8n - 1) / 4)` less those counted in the nominal phase,
///   the stuff count (4), the CRC (17 bits up to 16 data bytes, else 21) and its fixed
///   stuff bits (6 or 7).
///
/// Counting the boundary bits (BRS, CRC delimiter) and as many stuff bits as possible at the
/// slower nominal bitrate makes this an upper bound.
#[must_use]
pub fn fd_frame_bits(data_len: usize, extended: bool) -> FrameBits {
    let n = len_u32(crate::bus::fd_len_at_least(data_len).unwrap_or(64));
    let a = if extended { 36 } else { 17 };
    let nominal_stuff = (a - 1) / 4;
    let dynamic_stuff = (a + 5 + 8 * n - 1) / 4;
    let (crc, fixed_stuff) = if n <= 16 { (17, 6) } else { (21, 7) };
    FrameBits {
        nominal_unstuffed: a + 13,
        nominal_stuff,
        data_unstuffed: 5 + 8 * n + 4 + crc,
        data_stuff: dynamic_stuff.saturating_sub(nominal_stuff) + fixed_stuff,
    }
}

/// The load of one bus at one rate.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoad {
    /// Bus name.
    pub name: String,
    /// Nominal bitrate (bit/s).
    pub bitrate_bps: u32,
    /// CAN FD.
    pub fd: bool,
    /// Data bitrate (bit/s), equal to `bitrate_bps` on classic buses.
    pub data_bitrate_bps: u32,
    /// Drives on the bus.
    pub nodes: usize,
    /// Frames per cycle: SYNC, RPDO1 and TPDO1 per node, amortised heartbeats.
    pub frames_per_cycle: f64,
    /// Of which heartbeats (amortised).
    pub heartbeats_per_cycle: f64,
    /// Unstuffed bits per cycle at the nominal bitrate.
    pub nominal_bits: f64,
    /// Worst-case stuff bits per cycle at the nominal bitrate.
    pub nominal_stuff_bits: f64,
    /// Unstuffed bits per cycle at the data bitrate (0 on classic buses).
    pub data_bits: f64,
    /// Worst-case stuff bits per cycle at the data bitrate.
    pub data_stuff_bits: f64,
    /// Worst-case bus time per cycle (s).
    pub time_per_cycle_s: f64,
    /// Worst-case load: bus time per cycle times rate (fraction; above 1 cannot work at all).
    pub load: f64,
}

/// The load of every bus of a configuration at one rate.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadReport {
    /// The control rate (Hz).
    pub rate_hz: f64,
    /// The configured limit (fraction).
    pub max_load: f64,
    /// Per bus, in config order.
    pub buses: Vec<BusLoad>,
}

impl LoadReport {
    /// The highest load of any bus.
    #[must_use]
    pub fn worst_load(&self) -> f64 {
        self.buses.iter().map(|b| b.load).fold(0.0, f64::max)
    }

    /// Whether any bus is above the limit.
    #[must_use]
    pub fn over_limit(&self) -> bool {
        self.buses.iter().any(|b| b.load > self.max_load)
    }
}

/// Why `check` refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// The config itself is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The rate is not a finite positive number.
    #[error("rate {0} Hz must be finite and > 0")]
    InvalidRate(f64),
    /// A bus is loaded above the limit; the report has the numbers.
    #[error("{}", Refusal(.0))]
    Overloaded(LoadReport),
}

struct Refusal<'a>(&'a LoadReport);

impl fmt::Display for Refusal<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.0;
        write!(f, "bus load refused at {} Hz:", r.rate_hz)?;
        for b in r.buses.iter().filter(|b| b.load > r.max_load) {
            write!(
                f,
                " {} at {:.1} % worst case > limit {:.1} % ({:.1} us per {:.1} us cycle);",
                b.name,
                100.0 * b.load,
                100.0 * r.max_load,
                1e6 * b.time_per_cycle_s,
                1e6 / r.rate_hz
            )?;
        }
        f.write_str(" use fewer joints per bus, a lower rate or CAN FD")
    }
}

/// The load of every bus of a validated configuration at `rate_hz`.
///
/// # Errors
/// [`LoadError::InvalidRate`].
pub fn bus_load(config: &CanConfig, setup: &CanSetup, rate_hz: f64) -> Result<LoadReport, LoadError> {
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(LoadError::InvalidRate(rate_hz));
    }
    let hb_per_s = 1000.0 / f64::from(setup.heartbeat_producer_ms.max(1));
    let buses = config
        .buses
        .iter()
        .zip(setup.buses.iter())
        .map(|(bc, b)| {
            let (sync, pdo) = if b.fd {
                (fd_frame_bits(0, false), fd_frame_bits(PDO1_LEN, false))
            } else {
                (classic_frame_bits(0, false), classic_frame_bits(PDO1_LEN, false))
            };
            let hb = classic_frame_bits(1, false);
            let nodes = b.nodes as f64;
            let hb_frames = nodes * hb_per_s / rate_hz;
            let pdos = 2.0 * nodes;
            let sum = |f: fn(&FrameBits) -> u32| {
                f64::from(f(&sync)) + pdos * f64::from(f(&pdo)) + hb_frames * f64::from(f(&hb))
            };
            let time = sync.time_s(b.bitrate_bps, b.data_bitrate_bps)
                + pdos * pdo.time_s(b.bitrate_bps, b.data_bitrate_bps)
                + hb_frames * hb.time_s(b.bitrate_bps, b.data_bitrate_bps);
            BusLoad {
                name: bc.name.clone(),
                bitrate_bps: b.bitrate_bps,
                fd: b.fd,
                data_bitrate_bps: b.data_bitrate_bps,
                nodes: b.nodes,
                frames_per_cycle: 1.0 + pdos + hb_frames,
                heartbeats_per_cycle: hb_frames,
                nominal_bits: sum(|f| f.nominal_unstuffed),
                nominal_stuff_bits: sum(|f| f.nominal_stuff),
                data_bits: sum(|f| f.data_unstuffed),
                data_stuff_bits: sum(|f| f.data_stuff),
                time_per_cycle_s: time,
                load: time * rate_hz,
            }
        })
        .collect();
    Ok(LoadReport { rate_hz, max_load: setup.max_load, buses })
}

/// Validates `config`, computes its load at `rate_hz` and refuses it when a bus is above
/// `max_load`.
///
/// # Errors
/// [`LoadError::Config`], [`LoadError::InvalidRate`], [`LoadError::Overloaded`] with the
/// numbers.
pub fn check(config: &CanConfig, rate_hz: f64) -> Result<LoadReport, LoadError> {
    let setup = config.validate()?;
    let report = bus_load(config, &setup, rate_hz)?;
    if report.over_limit() { Err(LoadError::Overloaded(report)) } else { Ok(report) }
}

impl fmt::Display for LoadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "bus load at {} Hz (cycle {} us), limit {} % worst case",
            self.rate_hz,
            1e6 / self.rate_hz,
            100.0 * self.max_load
        )?;
        for b in &self.buses {
            if b.fd {
                writeln!(
                    f,
                    "{}: CAN FD, {} bit/s nominal, {} bit/s data, {} nodes",
                    b.name, b.bitrate_bps, b.data_bitrate_bps, b.nodes
                )?;
            } else {
                writeln!(f, "{}: classic CAN, {} bit/s, {} nodes", b.name, b.bitrate_bps, b.nodes)?;
            }
            writeln!(
                f,
                "  frames per cycle: {:.3} (1 SYNC + {} RPDO1 + {} TPDO1 + {:.3} heartbeats)",
                b.frames_per_cycle, b.nodes, b.nodes, b.heartbeats_per_cycle
            )?;
            writeln!(
                f,
                "  bits per cycle at {} bit/s: {:.1} + {:.1} worst-case stuff bits",
                b.bitrate_bps, b.nominal_bits, b.nominal_stuff_bits
            )?;
            if b.fd {
                writeln!(
                    f,
                    "  bits per cycle at {} bit/s: {:.1} + {:.1} worst-case stuff bits",
                    b.data_bitrate_bps, b.data_bits, b.data_stuff_bits
                )?;
            }
            let verdict = if b.load > self.max_load { "REFUSED" } else { "ok" };
            writeln!(
                f,
                "  bus time per cycle {:.1} us: load {:.1} % worst case: {verdict}",
                1e6 * b.time_per_cycle_s,
                100.0 * b.load
            )?;
        }
        Ok(())
    }
}

/// The README table: worst bus load of the built-in LOCH configurations at 100, 200, 500 and
/// 1000 Hz, one and two buses, classic (1 Mbit/s) and CAN FD (1 / 5 Mbit/s), with the default
/// 80 % limit.
#[must_use]
pub fn readme_table() -> String {
    let mut out = String::new();
    out.push_str("| configuration | frames per cycle (busiest bus) |");
    for r in TABLE_RATES_HZ {
        let _ = write!(out, " {r} Hz |");
    }
    out.push_str("\n|---|---|");
    for _ in TABLE_RATES_HZ {
        out.push_str("---|");
    }
    out.push('\n');
    for (fd, kind) in [(false, "classic 1 Mbit/s"), (true, "CAN FD 1 / 5 Mbit/s")] {
        for (split, buses) in
            [(BusSplit::OneBus, "one bus (14 nodes)"), (BusSplit::TwoBuses, "two buses (7 + 7)")]
        {
            let config = CanConfig::loch(split, fd);
            let _ = write!(out, "| {buses}, {kind} |");
            let Ok(setup) = config.validate() else { continue };
            let mut frames_written = false;
            for rate in TABLE_RATES_HZ {
                let Ok(report) = bus_load(&config, &setup, rate) else { continue };
                if !frames_written {
                    let pdo = report.buses.iter().map(|b| 1 + 2 * b.nodes).max().unwrap_or(0);
                    let _ = write!(out, " {pdo} + heartbeats |");
                    frames_written = true;
                }
                let load = report.worst_load();
                let verdict = if report.over_limit() { "refused" } else { "ok" };
                let _ = write!(out, " {:.1} % {verdict} |", 100.0 * load);
            }
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classic_frame_lengths_match_davis() {
        // 8 bytes, 11-bit ID: 135 bits worst case; 29-bit ID: 160 bits (Davis et al. 2007).
        assert_eq!(classic_frame_bits(8, false).total(), 135);
        assert_eq!(classic_frame_bits(8, true).total(), 160);
        assert_eq!(classic_frame_bits(0, false).total(), 55);
        assert_eq!(classic_frame_bits(6, false).total(), 115);
        assert_eq!(classic_frame_bits(1, false).total(), 65);
        assert_eq!(classic_frame_bits(6, false).nominal_unstuffed, 44 + 48 + 3);
    }

    #[test]
    fn fd_frame_lengths() {
        let f = fd_frame_bits(6, false);
        assert_eq!((f.nominal_unstuffed, f.nominal_stuff), (30, 4));
        // ESI + DLC + 48 data + 4 stuff count + 17 CRC = 74; stuff floor(69/4) - 4 = 13, + 6 fixed.
        assert_eq!((f.data_unstuffed, f.data_stuff), (74, 19));
        let long = fd_frame_bits(64, false);
        assert_eq!(long.data_unstuffed, 5 + 512 + 4 + 21);
        // A 7-byte payload is sent in an 8-byte frame, 9 in 12.
        assert_eq!(fd_frame_bits(9, false), fd_frame_bits(12, false));
        // Faster than classic at 1/5 Mbit/s.
        assert!(f.time_s(1_000_000, 5_000_000) < classic_frame_bits(6, false).time_s(1_000_000, 1_000_000));
    }

    #[test]
    fn one_classic_bus_at_1khz_is_refused_and_200hz_passes() {
        let config = CanConfig::default();
        match check(&config, 1000.0) {
            Err(LoadError::Overloaded(report)) => {
                assert!(report.worst_load() > 3.0, "{report}");
                let msg = LoadError::Overloaded(report).to_string();
                assert!(msg.contains("can0") && msg.contains("328."), "{msg}");
            }
            other => panic!("expected refusal, got {other:?}"),
        }
        let ok = check(&config, 200.0).unwrap();
        let load = ok.worst_load();
        // (55 + 28 * 115) bits * 200 Hz + 14 * 10 heartbeats/s * 65 bits = 664 100 bit/s.
        assert!((load - 0.6641).abs() < 1e-9, "{load}");
        assert!(ok.to_string().contains("ok"));
    }

    #[test]
    fn two_buses_and_fd_raise_the_rate() {
        let two = CanConfig::loch(BusSplit::TwoBuses, false);
        assert!(check(&two, 200.0).is_ok());
        assert!(check(&two, 500.0).is_err());
        let fd_one = CanConfig::loch(BusSplit::OneBus, true);
        assert!(check(&fd_one, 500.0).is_ok());
        assert!(check(&fd_one, 1000.0).is_err());
        let fd_two = CanConfig::loch(BusSplit::TwoBuses, true);
        assert!(check(&fd_two, 1000.0).is_ok());
    }

    #[test]
    fn bad_rate_is_refused() {
        assert!(matches!(check(&CanConfig::default(), f64::NAN), Err(LoadError::InvalidRate(_))));
        assert!(matches!(check(&CanConfig::default(), 0.0), Err(LoadError::InvalidRate(_))));
    }

    #[test]
    fn readme_carries_the_table() {
        let readme = include_str!("../README.md");
        let table = readme_table();
        assert!(readme.contains(&table), "README table is stale; regenerate with `loch-can table`:\n{table}");
    }
}
