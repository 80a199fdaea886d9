#![doc = include_str!("../README.md")]

pub mod hardware;
pub mod replay;

use loch_msg::{SIM_SENSOR_SERVICE, SensorFrame, SensorSource, Subscriber};

pub use loch_msg::nanos;

/// Why a source could not give a sample.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The simulator's sensor service could not be read.
    #[error("the simulator's sensors: {0}")]
    Sim(String),
    /// The source produced a sample that failed validation at the boundary.
    #[error("invalid sample: {0}")]
    Invalid(loch_msg::MsgError),
    /// The device could not be read.
    #[error("sensor device: {0}")]
    Device(String),
}

/// A sensor source: the simulator, a recorded trace, or the hardware. Non-blocking: `Ok(None)`
/// means nothing new yet.
pub trait FrameSource {
    /// The source's name, for logs.
    fn name(&self) -> &'static str;
    /// The next sample at `now_s`, if there is one.
    fn read(&mut self, now_s: f64) -> Result<Option<SensorFrame>, SourceError>;
    /// Where the source announces its samples, for a loop that reads each as it arrives;
    /// `None`: the loop polls on its own timer at the sensor rate.
    fn arrivals(&self) -> Option<&loch_msg::Arrivals> {
        None
    }
    /// For a source with [`arrivals`](Self::arrivals): whether a sample is waiting to be read,
    /// for a loop that polls for the next one around the time it is expected.
    fn pending(&self) -> bool {
        false
    }
}

/// The simulated robot's sensors: the raw frames `loch-sim run` synthesises and publishes on
/// `loch/sim/sensor`, read as the hardware source reads the sensor hub. Each frame keeps the
/// time the simulator sent it and each is published once (numbered by this source): a simulator that
/// stops shows up as no new frames (the planner's staleness check), never as fresh copies; a
/// frame that fails validation is refused. The simulator announces each frame, so the loop reads
/// it as it arrives ([`FrameSource::arrivals`]), polling for it around the time it is expected
/// ([`FrameSource::pending`]).
pub struct SimLinkSource {
    raw: Subscriber<SensorFrame>,
    arrivals: loch_msg::Arrivals,
    seq: u64,
}

impl SimLinkSource {
    /// Subscribes to the simulator's sensors through `node`.
    ///
    /// # Errors
    /// The service cannot be opened.
    pub fn open(node: &loch_msg::IpcNode) -> Result<Self, SourceError> {
        let raw = node
            .subscriber::<SensorFrame>(SIM_SENSOR_SERVICE)
            .map_err(|e| SourceError::Sim(e.to_string()))?;
        let arrivals = loch_msg::Arrivals::open(node, SIM_SENSOR_SERVICE)
            .map_err(|e| SourceError::Sim(e.to_string()))?;
        Ok(Self { raw, arrivals, seq: 0 })
    }
}

impl FrameSource for SimLinkSource {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn read(&mut self, _now_s: f64) -> Result<Option<SensorFrame>, SourceError> {
        let Some(raw) = self.raw.try_latest().map_err(|e| SourceError::Sim(e.to_string()))? else {
            return Ok(None);
        };
        let frame = SensorFrame { seq: self.seq + 1, source: SensorSource::Sim as u8, ..raw };
        frame.validate().map_err(SourceError::Invalid)?;
        self.seq += 1;
        Ok(Some(frame))
    }

    fn arrivals(&self) -> Option<&loch_msg::Arrivals> {
        Some(&self.arrivals)
    }

    fn pending(&self) -> bool {
        self.raw.has_samples()
    }
}
