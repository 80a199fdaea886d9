#![doc = include_str!("../README.md")]

use loch_config::LochConfig;
use loch_control::{
    ControlError, ControlOutput, ControlState, Controller, Fault, JointFeedback, SensorSample,
};
use loch_gait::WalkParams;
use loch_model::RobotModel;
use loch_model::{JOINT_COUNT, JointVector};
use loch_msg::{
    JointCommand, JointState, ParamChanges, PlannerState, PlannerStatus, Request, SensorFrame, WalkRequest,
    command_flags, status_known,
};
use nalgebra::{Point3, Vector3, Vector6};

pub use loch_msg::{nanos, seconds};

/// Why a walk request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// The request did not pass validation at the boundary.
    #[error("invalid walk request: {0}")]
    Invalid(loch_msg::MsgError),
    /// The controller refused it (parameters out of range, not standing, in safe stop, a
    /// plan that is not stable).
    #[error(transparent)]
    Refused(#[from] ControlError),
    /// Before the core's first tick: the planner has not yet read a sensor frame and a joint
    /// state, so it cannot know whether the robot stands.
    #[error("the planner has not ticked yet (no sensor frame and joint state so far): try again")]
    NotReady,
    /// After SIGTERM: the planner holds the safe stop until it exits.
    #[error("the planner is shutting down: it holds the safe stop until it exits")]
    ShuttingDown,
    /// Refused as not stable, with the nearest allowed parameters that are.
    #[error("{reason}; {hint}")]
    Unstable {
        /// The refusal.
        reason: ControlError,
        /// What to try instead ("try --ssp 0.9 --dsp 0.7 ...").
        hint: String,
    },
}

/// The planning-and-control core: a plain struct stepped with injected time. It turns a
/// sensor frame and a joint state into a joint command and a status, and serves walk
/// requests. The planner daemon's `main` only moves messages and keeps time; the lockstep run
/// and the replay step the same core.
#[derive(Debug, Clone)]
pub struct PlannerCore {
    controller: Controller,
    params: WalkParams,
    command_seq: u64,
    status_seq: u64,
    last_fault_text: Option<String>,
    refusal: Option<String>,
    sets: loch_gait::ParamSets,
    suggested_sets: loch_gait::ParamSets,
    started_from_drives: bool,
    /// The `t_ns` of the last request served, and whether it was refused.
    last_request: (u64, bool),
    /// Requests served (accepted or refused): every command says how many came before it.
    walks_served: u64,
    /// The `t_ns` of the last request served (0: none yet).
    last_walk_t_ns: u64,
    /// When the core was made (ns).
    t0_ns: u64,
    /// Stopped safely for a shutdown, not on a request.
    shutting_down: bool,
    /// The last tick's output (the lockstep run reads all of it); None before the first tick,
    /// when the core takes no walk request yet.
    last_output: Option<ControlOutput>,
}

impl PlannerCore {
    /// A core made at `t0_s` (the time `controller` was made at) with the given controller.
    #[must_use]
    pub fn new(controller: Controller, params: WalkParams, t0_s: f64) -> Self {
        Self {
            walks_served: 0,
            last_walk_t_ns: 0,
            t0_ns: nanos(t0_s),
            shutting_down: false,
            last_output: None,
            controller,
            params,
            command_seq: 0,
            status_seq: 0,
            last_fault_text: None,
            refusal: None,
            started_from_drives: false,
            sets: loch_gait::ParamSets::default(),
            suggested_sets: loch_gait::ParamSets::default(),
            last_request: (0, false),
        }
    }

    /// The core of `config` for `model`, made at `t0_ns` on the caller's clock: the
    /// controller with the configured gains, landing, planner, walking parameters and walk
    /// check, ticking every `period_s`. The planner daemon, the lockstep run and the replay
    /// all make their core here.
    ///
    /// # Errors
    /// A setting the controller refuses.
    pub fn from_config(
        model: RobotModel,
        config: &LochConfig,
        period_s: f64,
        t0_ns: u64,
    ) -> Result<Self, ControlError> {
        let t0_s = seconds(t0_ns);
        let controller = Controller::new(
            model,
            config.control,
            config.landing,
            config.planner,
            config.walk.params,
            period_s,
            t0_s,
        )?
        .with_min_zmp_margin(config.walk.min_zmp_margin_m)?;
        let mut core = Self::new(controller, config.walk.params, t0_s);
        core.t0_ns = t0_ns;
        Ok(core)
    }

    /// When the core was made (ns, the caller's clock).
    #[must_use]
    pub fn t0_ns(&self) -> u64 {
        self.t0_ns
    }

    /// Walk requests served so far.
    #[must_use]
    pub fn walks_served(&self) -> u64 {
        self.walks_served
    }

    /// The last tick's full output (None before the first tick).
    #[must_use]
    pub fn last_output(&self) -> Option<&ControlOutput> {
        self.last_output.as_ref()
    }

    /// The safe stop of a shutdown (SIGTERM): the joints hold, every request from now on is
    /// refused, and every command carries [`command_flags::SHUTDOWN`], so a replay knows the
    /// stop was not a request.
    pub fn shut_down(&mut self) {
        self.controller.emergency_stop();
        self.shutting_down = true;
    }

    /// The allowed parameter sets of the offline search (`loch-ctrl tune`): a request takes
    /// the pelvis offset, pelvis height and phase times of the set nearest its step.
    #[must_use]
    pub fn with_parameter_sets(mut self, sets: loch_gait::ParamSets) -> Self {
        self.suggested_sets = sets.clone();
        self.sets = sets;
        self
    }

    /// Allowed parameter sets that a walk refused as not stable is pointed to (`try --ssp
    /// 0.9 --dsp 0.7`), without applying them to every request as
    /// [`Self::with_parameter_sets`] does.
    #[must_use]
    pub fn with_suggested_sets(mut self, sets: loch_gait::ParamSets) -> Self {
        self.suggested_sets = sets;
        self
    }

    /// The controller.
    #[must_use]
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The last refused request, for the log and the status.
    #[must_use]
    pub fn last_refusal(&self) -> Option<&str> {
        self.refusal.as_deref()
    }

    /// The walking parameters of a request: the configured ones, with every value the request
    /// changes.
    #[must_use]
    pub fn request_params(&self, changes: &ParamChanges) -> WalkParams {
        let mut p = self.params;
        for (param, v) in changes.given() {
            *p.get_mut(param) = v;
        }
        self.sets.choose(&p)
    }

    /// Serves one walk request at `now_ns` (the caller's clock, as the ticks').
    pub fn handle(&mut self, now_ns: u64, req: &WalkRequest) -> Result<(), RequestError> {
        self.walks_served += 1;
        self.last_walk_t_ns = req.t_ns;
        let result = if self.shutting_down {
            Err(RequestError::ShuttingDown)
        } else if self.last_output.is_some() {
            self.handle_inner(seconds(now_ns), req)
        } else {
            Err(RequestError::NotReady)
        };
        self.refusal = result.as_ref().err().map(|e| e.to_string());
        self.last_request = (req.t_ns, result.is_err());
        result
    }

    fn handle_inner(&mut self, now_s: f64, req: &WalkRequest) -> Result<(), RequestError> {
        let request = req.parse().map_err(RequestError::Invalid)?;
        match request {
            Request::Walk { params: changes, .. } | Request::SetParams(changes) => {
                let params = self.request_params(&changes);
                let steps = match request {
                    Request::Walk { steps, .. } => (steps > 0).then_some(steps),
                    _ => None,
                };
                let start = matches!(request, Request::Walk { .. })
                    && self.controller.status().state == ControlState::Standing;
                let result = if start {
                    self.controller.walk(now_s, steps, Some(params))
                } else {
                    self.controller.set_params(now_s, params)
                };
                if let Err(e) = result {
                    return Err(match self.suggestion(now_s, start.then_some(steps), &params, &e) {
                        Some(hint) => RequestError::Unstable { reason: e, hint },
                        None => RequestError::Refused(e),
                    });
                }
            }
            Request::Stop => self.controller.stop(),
            Request::EmergencyStop => self.controller.emergency_stop(),
            Request::ClearFault => self.controller.clear_fault(now_s)?,
        }
        Ok(())
    }

    /// For a walk refused as unstable: the parameters of the nearest allowed set (the
    /// suggested sets, `configs/gait_sets.toml`) as options to try, if the planner would take
    /// them. `start`: the walk's steps, for a walk from standing; None for a change while
    /// walking.
    fn suggestion(
        &mut self,
        now_s: f64,
        start: Option<Option<u32>>,
        requested: &WalkParams,
        refusal: &ControlError,
    ) -> Option<String> {
        if !matches!(refusal, ControlError::Gait(loch_gait::GaitError::Unstable { .. })) {
            return None;
        }
        let controller = &mut self.controller;
        self.suggested_sets.suggest(requested, |tried| {
            match start {
                Some(steps) => controller.check_walk(now_s, steps, Some(*tried)),
                None => controller.check_params(now_s, *tried),
            }
            .is_ok()
        })
    }

    /// One control tick at `now_ns` (the caller's clock; the command and the status carry it
    /// unchanged) with the newest sensor frame and joint state (None: none
    /// has arrived: the tick sees stale data and goes to the safe stop, which is what must
    /// happen when a peer is gone).
    pub fn step(
        &mut self,
        now_ns: u64,
        sensor: Option<&SensorFrame>,
        joints: Option<&JointState>,
    ) -> (JointCommand, PlannerStatus) {
        let now_s = seconds(now_ns);
        let sample = match sensor {
            Some(f) => sensor_sample(f),
            None => stale_sample(),
        };
        // The first joint state in which every drive has reported its position: start from
        // there, not from the nominal posture (no jump of the drives at start).
        if !self.started_from_drives
            && let Some(j) = joints
            && j.state.iter().all(|s| {
                loch_msg::DriveStateCode::try_from(*s).is_ok_and(|c| c != loch_msg::DriveStateCode::Unknown)
            })
        {
            self.started_from_drives = self.controller.start_from(&JointVector::from(j.q_rad));
        }
        let feedback = match joints {
            Some(j) => joint_feedback(j),
            None => JointFeedback {
                t_s: f64::NEG_INFINITY,
                q: *self.controller.last_command(),
                fault_code: [0; JOINT_COUNT],
                command_latency_s: 0.0,
            },
        };
        let out = self.controller.tick(now_s, &sample, &feedback);
        self.last_output = Some(out);
        if let Some(f) = out.status.fault {
            self.last_fault_text.get_or_insert_with(|| f.to_string());
        } else if out.status.state != ControlState::Fault {
            self.last_fault_text = None;
        }
        self.command_seq += 1;
        self.status_seq += 1;
        let command = JointCommand {
            seq: self.command_seq,
            t_ns: now_ns,
            q_rad: out.q.into(),
            sensor_seq: sensor.map_or(0, |f| f.seq),
            joint_seq: joints.map_or(0, |j| j.seq),
            walks_served: self.walks_served,
            walk_t_ns: self.last_walk_t_ns,
            core_t0_ns: self.t0_ns,
            flags: if self.shutting_down { command_flags::SHUTDOWN } else { 0 },
            ..JointCommand::default()
        };
        let status = self.status_message(now_ns, &out, sensor.map_or(0, |f| f.seq), joints);
        (command, status)
    }

    fn status_message(
        &self,
        now_ns: u64,
        out: &ControlOutput,
        sensor_seq: u64,
        joints: Option<&JointState>,
    ) -> PlannerStatus {
        let st = &out.status;
        // The controller's estimates are in the plan frame; the status carries them in {W}.
        // One that could not be computed is 0 with its `known` bit clear.
        let mut known = 0;
        let mut in_w = |v: Vector3<f64>, bit: u8| {
            let p = st.w_from_plan * Point3::from(v);
            if p.iter().all(|x| x.is_finite()) {
                known |= bit;
                p.coords
            } else {
                Vector3::zeros()
            }
        };
        let zmp_ref = in_w(Vector3::new(st.zmp_ref_m.x, st.zmp_ref_m.y, 0.0), status_known::ZMP_REF);
        let zmp_meas = in_w(Vector3::new(st.zmp_meas_m.x, st.zmp_meas_m.y, 0.0), status_known::ZMP_MEAS);
        let com = in_w(st.com_m, status_known::COM);
        let margin = st.zmp_margin_m.is_finite().then_some(st.zmp_margin_m);
        // Where the plan has the feet, and the controllers' outputs; a number that is not
        // finite (never, for a controller that runs) goes out as 0.
        fn finite<const N: usize>(v: [f64; N]) -> [f64; N] {
            if v.iter().all(|x| x.is_finite()) { v } else { [0.0; N] }
        }
        let w_from_base = st.w_from_plan * st.plan_from_base;
        let w_from_other = st.w_from_plan * st.plan_from_other;
        let w_from_target = st.w_from_plan * st.plan_from_target;
        let rpy_of = |w_from: &nalgebra::Isometry3<f64>| {
            let rpy = loch_model::rpy_from_rot(&w_from.rotation.to_rotation_matrix());
            [rpy.roll_rad, rpy.pitch_rad, rpy.yaw_rad]
        };
        if margin.is_some() {
            known |= status_known::ZMP_MARGIN;
        }
        let mut s = PlannerStatus {
            seq: self.status_seq,
            t_ns: now_ns,
            zmp_ref_w_m: [zmp_ref.x, zmp_ref.y],
            zmp_meas_w_m: [zmp_meas.x, zmp_meas.y],
            com_w_m: com.into(),
            zmp_margin_m: margin.unwrap_or(0.0),
            base_foot_w_m: finite(w_from_base.translation.vector.into()),
            base_foot_w_rpy_rad: finite(rpy_of(&w_from_base)),
            other_foot_w_m: finite(w_from_other.translation.vector.into()),
            target_foot_w_m: finite(w_from_target.translation.vector.into()),
            target_foot_w_rpy_rad: finite(rpy_of(&w_from_target)),
            balance_offset_m: finite(st.balance_offset_m.into()),
            landing_rad: finite(st.landing_rad),
            known,
            actuation_period_s: joints.map_or(0.0, |j| j.actuation_period_s),
            sensor_seq_used: sensor_seq,
            steps_done: st.steps_done,
            buffer_fill: joints.map_or(0, |j| j.buffer_fill),
            state: match st.state {
                ControlState::Standing => PlannerState::Standing,
                ControlState::Walking => PlannerState::Walking,
                ControlState::Stopping => PlannerState::Stopping,
                ControlState::Fault => PlannerState::Fault,
            } as u8,
            phase: st.phase.number(),
            base_foot: match st.phase.base() {
                loch_model::Side::Left => loch_msg::Side::Left,
                loch_model::Side::Right => loch_msg::Side::Right,
            } as u8,
            request_t_ns: self.last_request.0,
            request_refused: u8::from(self.last_request.1),
            ..PlannerStatus::default()
        };
        let text = self.last_fault_text.as_deref().or(self.refusal.as_deref()).unwrap_or("");
        s.set_last_fault(text);
        s
    }

    /// The fault of the safe stop, if in it.
    #[must_use]
    pub fn fault(&self) -> Option<Fault> {
        self.controller.status().fault
    }
}

/// A sensor frame as the controller takes it.
#[must_use]
pub fn sensor_sample(f: &SensorFrame) -> SensorSample {
    SensorSample {
        t_s: seconds(f.t_ns),
        ft: [Vector6::from(f.ft_left_lf), Vector6::from(f.ft_right_rf)],
        sole_n: [f.sole_left_n, f.sole_right_n],
        gyro_rpy_rad: f.gyro_rpy_w_rad,
        gyro_rate_rad_s: f.gyro_rate_rad_s,
    }
}

/// The frame `seq` that carries a complete sample (every sensor read), sensed at `t_ns` by
/// `source`: the inverse of [`sensor_sample`].
#[must_use]
pub fn sensor_frame(seq: u64, t_ns: u64, s: &SensorSample, source: loch_msg::SensorSource) -> SensorFrame {
    SensorFrame {
        seq,
        t_ns,
        ft_left_lf: s.ft[0].into(),
        ft_right_rf: s.ft[1].into(),
        sole_left_n: s.sole_n[0],
        sole_right_n: s.sole_n[1],
        gyro_rpy_w_rad: s.gyro_rpy_rad,
        gyro_rate_rad_s: s.gyro_rate_rad_s,
        source: source.code(),
        flags: loch_msg::sensor_flags::ALL_VALID,
        ..SensorFrame::default()
    }
}

fn stale_sample() -> SensorSample {
    SensorSample {
        t_s: f64::NEG_INFINITY,
        ft: [Vector6::zeros(); 2],
        sole_n: [[0.0; 4]; 2],
        gyro_rpy_rad: [0.0; 3],
        gyro_rate_rad_s: [0.0; 3],
    }
}

/// Joint state as the controller takes it.
#[must_use]
pub fn joint_feedback(j: &JointState) -> JointFeedback {
    JointFeedback {
        t_s: seconds(j.t_ns),
        q: JointVector::from(j.q_rad),
        fault_code: j.fault_code,
        command_latency_s: f64::from(j.buffer_fill) * j.actuation_period_s,
    }
}
