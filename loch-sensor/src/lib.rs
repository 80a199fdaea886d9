#![doc = include_str!("../README.md")]

pub mod hardware;
pub mod replay;

use loch_model::{JointVector, RobotModel, Side};
use loch_msg::{JointState, PlannerStatus, SensorFrame, SensorSource as SourceCode};
use loch_sim::{Floor, SimConfig, SimRobot};

pub use loch_msg::nanos;

/// Why a source could not give a sample.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The simulator could not be set up.
    #[error(transparent)]
    Sim(#[from] loch_sim::SimError),
    /// The source produced a sample that failed validation at the boundary.
    #[error("invalid sample: {0}")]
    Invalid(loch_msg::MsgError),
    /// The device could not be read.
    #[error("sensor device: {0}")]
    Device(String),
}

/// What a source may use besides its own sensors: the simulated robot follows the drives.
#[derive(Debug, Clone, Copy, Default)]
pub struct SourceInputs {
    /// The newest joint state of the actuation.
    pub joints: Option<JointState>,
    /// The newest planner status (the support foot and the phase).
    pub status: Option<PlannerStatus>,
}

/// A sensor source: the simulator, a recorded trace, or the hardware. Non-blocking: `Ok(None)`
/// means nothing new yet.
pub trait SensorSource {
    /// The source's name, for logs.
    fn name(&self) -> &'static str;
    /// The next sample at `now_s`, if there is one.
    fn read(&mut self, now_s: f64, inputs: &SourceInputs) -> Result<Option<SensorFrame>, SourceError>;
    /// A simulated robot's fall, once it has fallen (real sensors cannot tell).
    fn fall(&self) -> Option<String> {
        None
    }
}

/// The simulated robot's sensors: a [`SimRobot`] whose joints follow the positions the drives
/// report in `JointState`, on a simulated floor.
///
/// The robot is stepped on its own fixed clock (`synth_period_s`, the control period), its
/// joints tracking the newest reported positions through the simulator's drive lag, and the
/// sensors are synthesised at each of those steps, with the cart-table ZMP from the centre of
/// mass; between steps the newest sample is published again at the sensor rate. Joint states
/// come in bursts when a process is scheduled late; differentiating their positions at their
/// own time stamps would turn each burst, and each count of encoder resolution, into an
/// acceleration spike.
pub struct SimSource {
    robot: SimRobot,
    synth_period_s: f64,
    last_synth_s: Option<f64>,
    latest: Option<loch_control::SensorSample>,
    seq: u64,
}

impl SimSource {
    /// The simulated robot standing at `q` on `floor`, stepped every `synth_period_s`.
    pub fn new(
        model: RobotModel,
        floor: Floor,
        config: SimConfig,
        q: JointVector,
        step_width_m: f64,
        synth_period_s: f64,
    ) -> Result<Self, SourceError> {
        Ok(Self {
            robot: SimRobot::new(model, floor, config, q, step_width_m)?,
            synth_period_s: synth_period_s.clamp(1e-4, 0.1),
            last_synth_s: None,
            latest: None,
            seq: 0,
        })
    }

    /// The simulated robot.
    #[must_use]
    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }
}

/// Most simulator steps taken in one read, when the process was scheduled late.
const MAX_STEPS_PER_READ: u32 = 20;

impl SensorSource for SimSource {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn fall(&self) -> Option<String> {
        self.robot.fall().map(|f| f.to_string())
    }

    fn read(&mut self, now_s: f64, inputs: &SourceInputs) -> Result<Option<SensorFrame>, SourceError> {
        let support =
            inputs.status.and_then(|s| loch_msg::Side::try_from(s.support).ok()).map_or(Side::Right, |s| {
                match s {
                    loch_msg::Side::Left => Side::Left,
                    loch_msg::Side::Right => Side::Right,
                }
            });
        let phase = inputs.status.map_or(0, |s| s.phase);
        let both = !matches!(phase, 2 | 4);
        let dt = self.synth_period_s;
        let mut last = *self.last_synth_s.get_or_insert(now_s - dt);
        let mut steps = 0;
        while now_s - last >= dt && steps < MAX_STEPS_PER_READ {
            last += dt;
            steps += 1;
            let target = inputs.joints.map_or(*self.robot.q(), |j| JointVector::from(j.q));
            self.robot.step(&target, support, dt);
            let (s, _, _) = self.robot.sense(last, dt, both, true);
            self.latest = Some(s);
        }
        // Far behind (a long stall): start the clock again from now.
        self.last_synth_s = Some(if now_s - last >= dt { now_s } else { last });
        if self.latest.is_none() {
            // Before the first joint state: the robot standing still.
            let (s, _, _) = self.robot.sense(now_s, 0.005, true, true);
            self.latest = Some(s);
        }
        let Some(s) = self.latest else { return Ok(None) };
        self.seq += 1;
        let frame = SensorFrame {
            seq: self.seq,
            t_ns: nanos(now_s),
            ft_left: s.ft[0].into(),
            ft_right: s.ft[1].into(),
            sole_left: s.sole_n[0],
            sole_right: s.sole_n[1],
            gyro_rpy: s.gyro_rpy_rad,
            gyro_rate: s.gyro_rate_rad_s,
            source: SourceCode::Sim as u8,
            ..SensorFrame::default()
        };
        frame.validate().map_err(SourceError::Invalid)?;
        Ok(Some(frame))
    }
}
