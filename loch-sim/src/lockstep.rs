//! The planning-and-control core and the simulated robot in one process, in simulated time:
//! sense -> tick -> actuate, one control period at a time.

use crate::error::SimError;
use crate::floor::Floor;
use crate::plant::{ControllerView, Engine, PlantSpec, make_plant};
use crate::robot::{SimConfig, Truth};
use loch_control::{ControlConfig, ControlOutput, ControlState, LandingConfig};
use loch_core::PlannerCore;
use loch_gait::{PhaseKind, PlannerConfig, WalkParams};
use loch_model::RobotModel;
use loch_msg::{
    DriveStateCode, JointCommand, JointState, PlannerStatus, SensorFrame, WalkParam, WalkRequest,
};
use serde::Serialize;

/// How long a run goes on after the controller's safe stop, the robot holding its posture (s).
pub const FAULT_HOLD_S: f64 = 1.0;

/// What to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Steps (swings) to walk, the last bringing the feet together.
    pub steps: u32,
    /// Walking parameters.
    pub params: WalkParams,
    /// The balance controller and the supervisor.
    pub control: ControlConfig,
    /// The landing.
    pub landing: LandingConfig,
    /// Planner settings.
    pub planner: PlannerConfig,
    /// The simulated robot.
    pub sim: SimConfig,
    /// Control period (s).
    pub period_s: f64,
    /// The floor.
    pub floor: Floor,
    /// Standing time before the walk starts (s).
    pub settle_s: f64,
    /// Longest run (s).
    pub max_duration_s: f64,
    /// Control periods between a command leaving the controller and reaching the drives: the
    /// actuation buffer of the multi-process set-up (its fill) in lockstep. 0: the next period.
    pub actuation_delay_periods: u32,
    /// The smallest planned ZMP margin of a walk the controller takes (m; `[walk]
    /// min_zmp_margin_m`): a walk below it is refused, and the run returns the refusal.
    pub min_zmp_margin_m: f64,
    /// The engine that moves the robot.
    pub engine: Engine,
    /// The URDF text of the model (the physics engine builds its robot from it).
    pub urdf: String,
}

impl RunOptions {
    /// The configuration of the planning core the run steps: the defaults with this run's
    /// control, landing, planner and walk. A trace of the run carries it (and a replay makes
    /// the same core from it).
    #[must_use]
    pub fn core_config(&self, base: &loch_config::LochConfig) -> loch_config::LochConfig {
        loch_config::LochConfig {
            control: self.control,
            landing: self.landing,
            planner: self.planner,
            walk: loch_config::WalkSection { params: self.params, min_zmp_margin_m: self.min_zmp_margin_m },
            ..base.clone()
        }
    }

    /// The walk request of the run: its steps, every parameter given.
    #[must_use]
    pub fn walk_request(&self, t_ns: u64) -> WalkRequest {
        WalkParam::ALL
            .into_iter()
            .fold(WalkRequest::walk(1, t_ns, self.steps), |r, p| r.with_param(p, self.params.get(p)))
    }
}

/// The run's outcome: `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The engine that moved the robot.
    pub engine: Engine,
    /// Steps asked for.
    pub steps_requested: u32,
    /// Steps (landings) done.
    pub steps_completed: u32,
    /// The robot fell.
    pub fell: bool,
    /// Why, if it fell.
    pub fall_reason: Option<String>,
    /// The controller's safe stop, if it went there.
    pub fault: Option<String>,
    /// The floor's name.
    pub floor: String,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Smallest margin of the true ZMP to the support polygon of the feet in contact (m).
    pub min_zmp_margin_m: f64,
    /// Largest distance between the desired and the measured ZMP while walking (m).
    pub max_zmp_error_m: f64,
    /// Deepest any foot went into the floor (m).
    pub max_penetration_m: f64,
    /// Largest tilt of the trunk from vertical (degrees).
    pub max_trunk_tilt_deg: f64,
    /// How far the pelvis went in {W}, from where it stood when the walk began to where it
    /// ended (m, straight line).
    pub pelvis_travel_m: f64,
    /// The same for the planned walk (m).
    pub planned_travel_m: f64,
    /// Control periods that missed their deadline (none in lockstep).
    pub deadline_misses: u64,
    /// Actuation periods without a fresh command (none in lockstep).
    pub buffer_underruns: u64,
    /// Control ticks run.
    pub cycles: u64,
}

/// One tick of a run, for plots and traces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickLog {
    /// Time (s): `t_ns` in seconds.
    pub t_s: f64,
    /// Time (ns since the run began).
    pub t_ns: u64,
    /// The tick index.
    pub tick: u64,
    /// The control period (ns).
    pub period_ns: u64,
    /// Commands in flight to the drives ([`RunOptions::actuation_delay_periods`]).
    pub buffer_fill: u32,
    /// The walk request served before this tick, if any.
    pub request: Option<WalkRequest>,
    /// The sensor frame the planning core read.
    pub frame: SensorFrame,
    /// The joint state the planning core read.
    pub joint_state: JointState,
    /// The joint command it wrote.
    pub command: JointCommand,
    /// The status it wrote.
    pub status: PlannerStatus,
    /// The sensor sample the controller read.
    pub sensor: loch_control::SensorSample,
    /// The joint feedback the controller read.
    pub joints: loch_control::JointFeedback,
    /// What the controller did.
    pub output: ControlOutput,
    /// What the simulated robot did.
    pub truth: Truth,
}

/// Runs a walk in lockstep. `on_tick` sees every tick as it happens (progress, traces).
pub fn run(
    model: &RobotModel,
    opts: &RunOptions,
    mut on_tick: impl FnMut(&TickLog),
) -> Result<Summary, SimError> {
    // Times are whole nanoseconds, so that a trace of the run (which keeps nanoseconds) gives
    // the controller the very same f64 values again on replay.
    let period_ns = (opts.period_s * 1e9).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let config = opts.core_config(&loch_config::LochConfig::default());
    // The core ticks at the configured period, as the daemon's does; the clock runs in whole
    // nanoseconds.
    let mut core = PlannerCore::from_config(model.clone(), &config, opts.period_s, 0)?;
    let mut robot = make_plant(
        opts.engine,
        &PlantSpec {
            urdf: &opts.urdf,
            model,
            floor: &opts.floor,
            config: opts.sim,
            q: *core.controller().last_command(),
            step_width_m: opts.params.step_width_m,
        },
    )?;
    // The actuation buffer of the multi-process set-up, in lockstep: the commands in flight.
    let delay = opts.actuation_delay_periods as usize;
    let mut in_flight = std::collections::VecDeque::with_capacity(delay + 1);
    let mut min_margin = f64::INFINITY;
    let mut max_error = 0.0f64;
    let mut max_tilt_rad = 0.0f64;
    let mut pelvis_start: Option<nalgebra::Vector3<f64>> = None;
    let mut pelvis_now: nalgebra::Vector3<f64>;
    let mut started = false;
    let mut k: u64 = 0;
    let mut summary_fault = None;
    let mut fault_at_s: Option<f64> = None;
    loop {
        let t_ns = k * period_ns;
        let t = t_ns as f64 * 1e-9;
        let status = *core.controller().status();
        let both = status.phase.kind() == PhaseKind::Dsp;
        // The swing foot may touch the floor while it lifts off (the first fifth of single
        // support) and in the landing part; anywhere between, touching is a collision.
        let window = both
            || status.landing_active
            || status.phase_progress < 0.2
            || status.phase_progress >= 1.0 - opts.landing.fraction;
        let view =
            ControllerView { support: status.phase.base(), both_loaded: both, contact_allowed: window };
        let (sample, feedback, truth) = robot.sense(t, dt, &view);
        // What the daemons would publish: the frame and the joint state (the commands in
        // flight as the actuation buffer's fill), read by the same core as the daemon's.
        let frame = loch_core::sensor_frame(k + 1, t_ns, &sample, loch_msg::SensorSource::Sim);
        let joint_state = joint_state(k + 1, t_ns, &feedback, opts.actuation_delay_periods, dt);
        let mut request = None;
        // The core takes requests once it has ticked.
        if !started && k > 0 && t >= opts.settle_s {
            let req = opts.walk_request(t_ns);
            core.handle(t_ns, &req)?;
            started = true;
            request = Some(req);
        }
        let (command, planner_status) = core.step(t_ns, Some(&frame), Some(&joint_state));
        let out = *core.last_output().ok_or_else(|| SimError::Setup("the core did not tick".into()))?;
        let (sensor, joints) = (loch_core::sensor_sample(&frame), loch_core::joint_feedback(&joint_state));
        // The drives take the command `delay` periods old (the standing posture at first).
        in_flight.push_back(out.q);
        let q = if in_flight.len() > delay {
            in_flight.pop_front().unwrap_or(out.q)
        } else {
            *in_flight.front().unwrap_or(&out.q)
        };
        let view = ControllerView { support: out.status.phase.base(), ..view };
        robot.step(&q, &view, dt);
        on_tick(&TickLog {
            t_s: t,
            t_ns,
            tick: k,
            period_ns,
            buffer_fill: opts.actuation_delay_periods,
            request,
            frame,
            joint_state,
            command,
            status: planner_status,
            sensor,
            joints,
            output: out,
            truth,
        });
        if truth.zmp_margin_m.is_finite() {
            min_margin = min_margin.min(truth.zmp_margin_m);
        }
        pelvis_now = truth.w_from_pv.translation.vector;
        if started {
            pelvis_start.get_or_insert(pelvis_now);
        }
        let up = truth.w_from_pv.rotation.to_rotation_matrix()[(2, 2)];
        max_tilt_rad = max_tilt_rad.max(up.clamp(-1.0, 1.0).acos());
        if started && out.status.state != ControlState::Standing {
            let e = (out.status.zmp_ref_m - out.status.zmp_meas_m).norm();
            if e.is_finite() {
                max_error = max_error.max(e);
            }
        }
        k += 1;
        // After a safe stop the robot holds its posture; whether it stands so is the engine's
        // to say (in physics a robot held tilted falls): the run goes on a while.
        if let Some(f) = out.status.fault {
            let since = *fault_at_s.get_or_insert(t);
            summary_fault.get_or_insert_with(|| f.to_string());
            if t - since >= FAULT_HOLD_S {
                break;
            }
        }
        let done =
            started && out.status.state == ControlState::Standing && out.status.steps_done >= opts.steps;
        if robot.fall().is_some() || done || t >= opts.max_duration_s {
            break;
        }
    }
    let status = core.controller().status();
    let plan =
        loch_gait::evaluate_walk(model, opts.planner, opts.landing.swing(), opts.params, opts.steps, dt)?;
    let planned = |r: &loch_gait::TickRecord| r.w_from_pv.translation.vector.xy();
    let planned_travel_m = match (plan.ticks.first(), plan.ticks.last()) {
        (Some(a), Some(b)) => (planned(b) - planned(a)).norm(),
        _ => 0.0,
    };
    Ok(Summary {
        engine: robot.engine(),
        steps_requested: opts.steps,
        steps_completed: status.steps_done,
        fell: robot.fall().is_some(),
        fall_reason: robot.fall().map(|f| f.to_string()),
        fault: summary_fault,
        floor: opts.floor.name().to_string(),
        duration_s: k as f64 * dt,
        min_zmp_margin_m: min_margin,
        max_zmp_error_m: max_error,
        max_penetration_m: robot.max_penetration_m(),
        max_trunk_tilt_deg: max_tilt_rad.to_degrees(),
        pelvis_travel_m: pelvis_start.map_or(0.0, |a| (pelvis_now - a).xy().norm()),
        planned_travel_m,
        deadline_misses: 0,
        buffer_underruns: 0,
        cycles: k,
    })
}

/// The joint state `seq` of the simulated drives at `t_ns`, `fill` commands in flight at
/// `period_s`; a drive with a fault code is in Fault, the others in Operation enabled.
fn joint_state(seq: u64, t_ns: u64, j: &loch_control::JointFeedback, fill: u32, period_s: f64) -> JointState {
    let mut state = JointState {
        seq,
        t_ns,
        actuation_period_s: period_s,
        fault_code: j.fault_code,
        buffer_fill: fill,
        ..JointState::default()
    };
    state.q_rad.copy_from_slice(j.q.as_slice());
    state.state = j
        .fault_code
        .map(|c| if c == 0 { DriveStateCode::OperationEnabled } else { DriveStateCode::Fault }.code());
    state
}
