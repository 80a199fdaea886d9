//! The simulated robot as a process of its own (`loch-sim run`): emulated CiA 402 drives on the
//! simulator's CAN buses and the robot whose joints they move (in either engine), with its
//! sensors. [`SimCore`] is a plain struct stepped with injected time; the binary
//! moves the frames and keeps the clock.
//!
//! The drives answer the master at every [`SimCore::poll`] (call it often: at the sensor
//! rate), each tracking its target through its lag. The robot is stepped on its own fixed clock
//! (the sensor period) by [`SimCore::step`]: when the process was scheduled late it takes the
//! missed steps at once, with the joints moved evenly from where they were to where the drives
//! are now, so a late wake-up is not an acceleration spike in the synthesised forces.

use crate::SimError;
use crate::plant::{ControllerView, Engine, Plant, PlantSpec, make_plant};
use crate::robot::{SimConfig, Truth};
use loch_canopen::{CanBus, CanSetup, DriveBank, DriveParams};
use loch_control::SensorSample;
use loch_model::{JOINT_COUNT, JointVector, Side};
use loch_msg::{SensorFrame, SensorSource, SimCommand, SimCommandKind, SimState, nanos};

/// Most robot steps taken in one [`SimCore::step`] after a stall; past that the clock starts
/// again from now.
pub const MAX_CATCH_UP_STEPS: u32 = 200;

/// What one [`SimCore::step`] produced: the sensors and the truth of the newest robot step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOutput {
    /// The raw sensor frame (no `seq`: the reader numbers what it publishes); `None` while the
    /// sensors are stopped on demand.
    pub sensors: Option<SensorFrame>,
    /// The ground truth.
    pub state: SimState,
}

/// The simulated robot: drives on buses of type `B`, the robot, the sensors.
pub struct SimCore<B: CanBus> {
    robot: Box<dyn Plant>,
    setup: CanSetup,
    banks: Vec<(DriveBank, B)>,
    period_s: f64,
    last_step_s: Option<f64>,
    sensors_on: bool,
    state_seq: u64,
    latest: Option<(SensorSample, Truth)>,
    /// How many drives had lost the master when it was last told ([`SimCore::master_lost`]).
    master_lost_told: usize,
}

impl<B: CanBus> SimCore<B> {
    /// The robot of `robot` in `engine`, its drives (one [`DriveBank`] per bus of `setup`,
    /// answering on `buses` in config order) tracking with the robot's `drive_lag_s`; the robot
    /// is stepped every `period_s` ([1e-4, 0.1] s).
    ///
    /// # Errors
    /// A `[sim]` value out of range, a bus missing, or a start position no transmission encodes.
    pub fn new(
        engine: Engine,
        robot: &PlantSpec<'_>,
        setup: CanSetup,
        buses: Vec<B>,
        period_s: f64,
    ) -> Result<Self, SimError> {
        let (sim, start_q) = (robot.config, robot.q);
        sim.validate()?;
        if buses.len() != setup.bus_count {
            return Err(SimError::Setup(format!(
                "{} CAN bus(es) given, the CAN configuration has {}",
                buses.len(),
                setup.bus_count
            )));
        }
        if !(1e-4..=0.1).contains(&period_s) {
            return Err(SimError::OutOfRange { name: "period_s", value: period_s, min: 1e-4, max: 0.1 });
        }
        let mut counts = [0i32; JOINT_COUNT];
        for (j, c) in counts.iter_mut().enumerate() {
            *c = setup.joints[j]
                .transmission
                .to_counts(start_q[j])
                .map_err(|e| SimError::Setup(format!("joint {j}: start position {} rad: {e}", start_q[j])))?;
        }
        let params = DriveParams { lag_tau_s: sim.drive_lag_s, ..DriveParams::default() };
        let banks = buses
            .into_iter()
            .enumerate()
            .map(|(b, bus)| (DriveBank::for_bus(&setup, b, params, |j| counts[j]), bus))
            .collect();
        // The drives lag; the robot follows their positions at once.
        let spec = PlantSpec { config: SimConfig { drive_lag_s: 0.0, ..sim }, ..robot.clone() };
        Ok(Self {
            robot: make_plant(engine, &spec)?,
            setup,
            banks,
            period_s,
            last_step_s: None,
            sensors_on: true,
            state_seq: 0,
            latest: None,
            master_lost_told: 0,
        })
    }

    /// How many drives lost their master (its SYNC stopped, 0x1006, or its heartbeat timed
    /// out, 0x1016) and reacted (0x6007), and that reaction, when the count changed since the
    /// last call: for the log.
    pub fn master_lost(&mut self) -> Option<(usize, i16)> {
        let banks = &self.banks;
        let lost = || banks.iter().flat_map(|(b, _)| b.drives()).filter(|d| d.master_lost() || d.sync_lost());
        let count = lost().count();
        if count == self.master_lost_told {
            return None;
        }
        let option = lost().next().map_or(0, loch_canopen::EmulatedDrive::abort_option);
        self.master_lost_told = count;
        Some((count, option))
    }

    /// The simulated robot.
    #[must_use]
    pub fn robot(&self) -> &dyn Plant {
        self.robot.as_ref()
    }

    /// The drives answer every frame on their buses and advance to `now_s`.
    pub fn poll(&mut self, now_s: f64) {
        for (bank, bus) in &mut self.banks {
            bank.step(now_s, bus);
        }
    }

    /// The joint angles the drives are at now (rad).
    #[must_use]
    pub fn drive_positions(&self) -> JointVector {
        let mut q = *self.robot.q();
        for (j, joint) in self.setup.joints.iter().enumerate() {
            let bank = self.banks.get(joint.bus).map(|(b, _)| b);
            if let Some(d) = bank.and_then(|b| b.drive(joint.node)) {
                q[j] = joint.transmission.to_rad(d.position_counts());
            }
        }
        q
    }

    /// A fault on demand. Returns what was done, for the log.
    pub fn command(&mut self, cmd: &SimCommand) -> Result<String, SimError> {
        cmd.validate().map_err(|e| SimError::Setup(format!("simulator command refused: {e}")))?;
        let kind = cmd.kind().map_err(|e| SimError::Setup(e.to_string()))?;
        let j = usize::from(cmd.joint);
        let name = loch_model::JOINT_NAMES.get(j).copied().unwrap_or("?");
        let joint = self.setup.joints[j];
        let drive = self.banks.get_mut(joint.bus).and_then(|(b, _)| b.drive_mut(joint.node));
        Ok(match (kind, drive) {
            (SimCommandKind::SensorsStop, _) => {
                self.sensors_on = false;
                "the sensors stopped sending".into()
            }
            (SimCommandKind::SensorsResume, _) => {
                self.sensors_on = true;
                "the sensors send again".into()
            }
            (_, None) => return Err(SimError::Setup(format!("joint {j} ({name}) has no emulated drive"))),
            (SimCommandKind::DriveFault, Some(d)) => {
                d.inject_fault(cmd.code);
                format!("drive of joint {j} ({name}, node {}) faults with EMCY {:#06x}", joint.node, cmd.code)
            }
            (SimCommandKind::DriveSilent, Some(d)) => {
                d.set_silent(true);
                format!("drive of joint {j} ({name}, node {}) went silent", joint.node)
            }
            (SimCommandKind::DriveConnect, Some(d)) => {
                d.set_silent(false);
                format!("drive of joint {j} ({name}, node {}) is connected again", joint.node)
            }
        })
    }

    /// Advances the robot to `now_s` in steps of the period. `support` and `phase` are the
    /// planner's; with `contact = "planned"` the base switches to `support` and the feet share
    /// the load outside single support, with `"settled"` (the shipped `sim-robot.toml`) the
    /// robot goes by its own contact with the floor and ignores them. Returns the newest
    /// step's output, or `None` if no step was due.
    pub fn step(&mut self, now_s: f64, support: Side, phase: u8) -> Option<SimOutput> {
        let dt = self.period_s;
        let mut last = *self.last_step_s.get_or_insert(now_s - dt);
        // A step is due a period after the last; the tolerance keeps rounding from moving it.
        let due = ((now_s - last) / dt + 1e-6).floor();
        if due.is_nan() || due < 1.0 {
            return None;
        }
        let n = if due > f64::from(MAX_CATCH_UP_STEPS) { MAX_CATCH_UP_STEPS } else { due as u32 };
        let both = !matches!(phase, 2 | 4);
        let from = *self.robot.q();
        let to = self.drive_positions();
        for k in 1..=n {
            last += dt;
            let target = from + (to - from) * (f64::from(k) / f64::from(n));
            let view = ControllerView { support, both_loaded: both, contact_allowed: true };
            self.robot.step(&target, &view, dt);
            self.latest = Some({
                let (s, _, t) = self.robot.sense(last, dt, &view);
                (s, t)
            });
        }
        // Far behind (a long stall): the clock starts again from now.
        self.last_step_s = Some(if now_s - last >= dt * (1.0 - 1e-6) { now_s } else { last });
        let (s, truth) = self.latest?;
        Some(self.output(now_s, &s, &truth))
    }

    fn output(&mut self, now_s: f64, s: &SensorSample, truth: &Truth) -> SimOutput {
        // The frame's seq is the publisher's to set.
        let sensors = self.sensors_on.then(|| loch_core::sensor_frame(0, nanos(now_s), s, SensorSource::Sim));
        self.state_seq += 1;
        let p = truth.w_from_pv.translation;
        let margin = truth.zmp_margin_m;
        let mut state = SimState {
            seq: self.state_seq,
            t_ns: nanos(now_s),
            zmp_w_m: [truth.zmp_w_m.x, truth.zmp_w_m.y],
            com_w_m: truth.com_w_m.into(),
            pelvis_w_m: [p.x, p.y, p.z],
            zmp_margin_m: if margin.is_finite() { margin.clamp(-1.0, 1.0) } else { -1.0 },
            penetration_m: truth.penetration_m[0].max(truth.penetration_m[1]).max(0.0),
            max_penetration_m: self.robot.max_penetration_m().max(0.0),
            ..SimState::default()
        };
        if let Some(f) = self.robot.fall() {
            state.set_fall(&f.to_string());
        }
        SimOutput { sensors, state }
    }
}
