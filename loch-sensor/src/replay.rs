//! A recorded trace as the sensor source: the sensor frames of an MCAP trace (`loch/sensor`),
//! published again at their recorded pace from the moment the replay starts.

use crate::{FrameSource, SourceError, nanos};
use loch_msg::{SensorFrame, SensorSource};
use loch_trace::{Record, TraceReader};
use std::path::Path;

/// The sensor frames of a trace, replayed in real time.
pub struct ReplaySource {
    frames: Vec<(u64, SensorFrame)>,
    next: usize,
    start: Option<(f64, u64)>,
}

impl ReplaySource {
    /// Reads the trace's sensor frames (the whole file, checked, before the replay starts).
    pub fn open(path: &Path) -> Result<Self, SourceError> {
        let reader = TraceReader::open(path).map_err(|e| SourceError::Device(e.to_string()))?;
        reader.require_complete().map_err(|e| SourceError::Device(e.to_string()))?;
        let mut frames = Vec::new();
        for m in reader.messages().map_err(|e| SourceError::Device(e.to_string()))? {
            let m = m.map_err(|e| SourceError::Device(e.to_string()))?;
            if let Record::Sensor(s) = m.record {
                let frame = SensorFrame {
                    seq: s.seq,
                    t_ns: s.t_ns,
                    ft_left_lf: s.ft_left_lf,
                    ft_right_rf: s.ft_right_rf,
                    sole_left_n: s.sole_left_n,
                    sole_right_n: s.sole_right_n,
                    gyro_rpy_w_rad: s.gyro_rpy_w_rad,
                    gyro_rate_rad_s: s.gyro_rate_rad_s,
                    source: SensorSource::Replay as u8,
                    ..SensorFrame::default()
                };
                frames.push((m.log_time_ns, frame));
            }
        }
        if frames.is_empty() {
            return Err(SourceError::Device(format!(
                "{}: no sensor frames (loch/sensor) in the trace",
                path.display()
            )));
        }
        Ok(Self { frames, next: 0, start: None })
    }

    /// Frames in the trace.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether the trace had no frames (never: `open` refuses that).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Whether every frame has been given out.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.next >= self.frames.len()
    }
}

impl FrameSource for ReplaySource {
    fn name(&self) -> &'static str {
        "replay"
    }

    fn read(&mut self, now_s: f64) -> Result<Option<SensorFrame>, SourceError> {
        let first = self.frames.first().map_or(0, |f| f.0);
        let (t0, trace0) = *self.start.get_or_insert((now_s, first));
        let due = trace0 + nanos(now_s - t0);
        let mut newest = None;
        while let Some((t, frame)) = self.frames.get(self.next) {
            if *t > due {
                break;
            }
            newest = Some(*frame);
            self.next += 1;
        }
        let Some(mut frame) = newest else { return Ok(None) };
        // Re-stamped on this clock: the frame is as fresh as its replay.
        frame.t_ns = nanos(now_s);
        frame.validate().map_err(SourceError::Invalid)?;
        Ok(Some(frame))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replays_a_recorded_trace_at_its_pace() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/flat.mcap");
        let mut src = ReplaySource::open(&path).expect("opens");
        assert!(src.len() > 500);
        let first = src.read(100.0).expect("reads").expect("the first frame");
        assert_eq!(first.source, SensorSource::Replay as u8);
        assert_eq!(first.t_ns, nanos(100.0));
        // Nothing more is due at the same instant; 0.1 s later about 20 frames (200 Hz) are.
        assert!(src.read(100.0).expect("reads").is_none());
        let later = src.read(100.1).expect("reads").expect("a frame");
        assert!(later.seq > first.seq + 15 && later.seq < first.seq + 25, "{} -> {}", first.seq, later.seq);
        assert!(src.read(1e6).expect("reads").is_some());
        assert!(src.finished());
        assert!(ReplaySource::open(Path::new("/nonexistent.mcap")).is_err());
    }
}
