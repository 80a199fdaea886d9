//! The control tick: read -> update -> write, with time and period passed in.
//!
//! Read: the newest sensor sample and joint feedback, validated. Update: the phase clock and
//! the planning at phase ends (loch-gait), the landing controller and the contact that ends a
//! landing (with the imaginary-foot re-plan), the balance controller, the inverse kinematics,
//! the limits. Write: the joint command and the status. Nothing here allocates, locks or
//! calls the system; every buffer is part of the struct, built at start-up.

use crate::balance::BalancePi;
use crate::config::{ControlConfig, LandingConfig};
use crate::error::{ControlError, Fault};
use crate::landing::{LandingControl, LandingState, LandingStep, SwingReading};
use crate::supervisor::{JointFeedback, SensorSample, check_joints, check_sensor, limit_command};
use crate::zmp::measured_zmp;
use loch_gait::evaluate::{joint_angles, support_polygon};
use loch_gait::zmp::STANDARD_GRAVITY_M_S2;
use loch_gait::{
    CheckReport, GaitLimits, GaitPlanner, GaitSample, Landing, Phase, PlannerConfig, WalkCheck, WalkParams,
    WalkState,
};
use loch_model::{JointVector, RobotModel, Rpy, Side, rot_from_rpy, rpy_from_rot};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlState {
    /// Standing still.
    Standing,
    /// Walking.
    Walking,
    /// Closing step or stop phase under way.
    Stopping,
    /// Safe stop: holding the last valid posture.
    Fault,
}

impl ControlState {
    /// "standing", "walking", "stopping" or "fault".
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ControlState::Standing => "standing",
            ControlState::Walking => "walking",
            ControlState::Stopping => "stopping",
            ControlState::Fault => "fault",
        }
    }
}

/// The status written every tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStatus {
    /// Tick time (s).
    pub t_s: f64,
    /// State.
    pub state: ControlState,
    /// Phase.
    pub phase: Phase,
    /// Time into the phase over its planned duration: 0 at the start, 1 at the planned end,
    /// above 1 while a landing waits for contact; 0 while standing.
    pub phase_progress: f64,
    /// Steps done in this walk.
    pub steps_done: u32,
    /// Desired (cart-table) ZMP in the plan frame (m).
    pub zmp_ref_m: Vector2<f64>,
    /// Measured ZMP in the plan frame (m); NaN when no foot carries load.
    pub zmp_meas_m: Vector2<f64>,
    /// Planned centre of mass in the plan frame (m).
    pub com_m: Vector3<f64>,
    /// The plan frame in {W} this tick: the ZMPs and the centre of mass above in {W} are
    /// `w_from_plan` times them.
    pub w_from_plan: Isometry3<f64>,
    /// The base foot (its ankle frame) in the plan frame, as planned.
    pub plan_from_base: Isometry3<f64>,
    /// The other foot (swinging in single support) in the plan frame, as planned.
    pub plan_from_other: Isometry3<f64>,
    /// Where the plan lands the other foot, in the plan frame: the swing's target in single
    /// support, where it stands otherwise ([`loch_gait::GaitSample::plan_from_target`]).
    pub plan_from_target: Isometry3<f64>,
    /// Signed distance of the measured ZMP to the support polygon's edge (m); NaN if unknown.
    pub zmp_margin_m: f64,
    /// Balance controller output (m).
    pub balance_offset_m: Vector2<f64>,
    /// Landing controller output (Δγ, Δβ) (rad).
    pub landing_rad: [f64; 2],
    /// Landing controller active this tick.
    pub landing_active: bool,
    /// Joints the limits clamped this tick (bit k = joint k).
    pub clamped_joints: u16,
    /// Why the controller is in safe stop.
    pub fault: Option<Fault>,
}

/// The output of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Joint command (rad): finite, inside the limits, within the velocity limits of the last.
    pub q: JointVector,
    /// Status.
    pub status: ControlStatus,
}

/// The planning-and-control core.
#[derive(Debug, Clone)]
pub struct Controller {
    model: RobotModel,
    config: ControlConfig,
    planner_config: PlannerConfig,
    period_s: f64,
    planner: GaitPlanner,
    balance: BalancePi,
    landing: LandingControl,
    last_q: JointVector,
    fault: Option<Fault>,
    last_w_from_plan: Isometry3<f64>,
    last_state: WalkState,
    status: ControlStatus,
    /// The check of every walk and parameter change before the planner takes it.
    walk_check: WalkCheck,
}

impl Controller {
    /// A controller standing at `now_s` in the nominal stance of `params`.
    pub fn new(
        model: RobotModel,
        config: ControlConfig,
        landing: LandingConfig,
        planner_config: PlannerConfig,
        params: WalkParams,
        period_s: f64,
        now_s: f64,
    ) -> Result<Self, ControlError> {
        config.validate().map_err(|(name, value, min, max)| ControlError::OutOfRange {
            section: "control",
            name,
            value,
            min,
            max,
        })?;
        landing.validate().map_err(|(name, value, min, max)| ControlError::OutOfRange {
            section: "landing",
            name,
            value,
            min,
            max,
        })?;
        if !(period_s > 0.0 && period_s.is_finite()) {
            return Err(ControlError::BadPeriod { period_s });
        }
        let mut planner = GaitPlanner::new(GaitLimits::from_model(&model), planner_config, params, now_s)?;
        let walk_check = WalkCheck::new(
            period_s,
            loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
            &planner_config,
            &params,
        )?;
        planner.set_landing(landing.swing())?;
        planner.set_landing_step_limit(period_s);
        let sample = planner.sample(now_s);
        let last_q = joint_angles(&model, &sample)?;
        let status = ControlStatus {
            t_s: now_s,
            state: ControlState::Standing,
            phase: sample.phase,
            phase_progress: 0.0,
            steps_done: 0,
            zmp_ref_m: Vector2::zeros(),
            zmp_meas_m: Vector2::new(f64::NAN, f64::NAN),
            com_m: Vector3::zeros(),
            w_from_plan: sample.w_from_plan,
            plan_from_base: sample.plan_from_base,
            plan_from_other: sample.plan_from_other,
            plan_from_target: sample.plan_from_target,
            zmp_margin_m: f64::NAN,
            balance_offset_m: Vector2::zeros(),
            landing_rad: [0.0; 2],
            landing_active: false,
            clamped_joints: 0,
            fault: None,
        };
        Ok(Self {
            balance: BalancePi::new(
                config.balance_kp,
                config.balance_ki_per_s,
                config.zmp_filter_s,
                config.balance_max_offset_m,
            ),
            landing: LandingControl::new(landing),
            model,
            config,
            planner_config,
            period_s,
            planner,
            last_q,
            fault: None,
            last_w_from_plan: sample.w_from_plan,
            last_state: WalkState::Standing,
            status,
            walk_check,
        })
    }

    /// The same controller refusing walks whose planned ZMP comes closer than `min_margin_m`
    /// to the support polygon's edge (`[walk] min_zmp_margin_m`; the default is
    /// [`loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M`]).
    pub fn with_min_zmp_margin(mut self, min_margin_m: f64) -> Result<Self, ControlError> {
        self.walk_check =
            WalkCheck::new(self.period_s, min_margin_m, &self.planner_config, self.planner.params())?;
        Ok(self)
    }

    /// The robot model.
    #[must_use]
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The planner (read-only).
    #[must_use]
    pub fn planner(&self) -> &GaitPlanner {
        &self.planner
    }

    /// The control period (s).
    #[must_use]
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The last status.
    #[must_use]
    pub fn status(&self) -> &ControlStatus {
        &self.status
    }

    /// The last command.
    #[must_use]
    pub fn last_command(&self) -> &JointVector {
        &self.last_q
    }

    /// The drives are at `q` (their first reported positions, rad): the next commands start
    /// from there and reach the planned posture at the joints' velocity limits, instead of
    /// jumping to it. Only while standing without a fault; returns whether it was taken (a
    /// non-finite angle is refused, an angle outside its limits is clamped).
    pub fn start_from(&mut self, q: &JointVector) -> bool {
        if self.fault.is_some()
            || self.status.state != ControlState::Standing
            || q.iter().any(|v| !v.is_finite())
        {
            return false;
        }
        for (k, lim) in self.model.limits.iter().enumerate() {
            self.last_q[k] = q[k].clamp(lim.lower_rad, lim.upper_rad);
        }
        true
    }

    /// Starts a walk from standing (None: until [`Self::stop`]), once [`Self::check_walk`] has
    /// found it stable; a refused walk leaves the robot standing.
    pub fn walk(
        &mut self,
        now_s: f64,
        steps: Option<u32>,
        params: Option<WalkParams>,
    ) -> Result<CheckReport, ControlError> {
        let report = self.check_walk(now_s, steps, params)?;
        self.planner.start_walk(now_s, steps, params)?;
        // The balance integrator starts afresh with each walk.
        self.balance.reset();
        Ok(report)
    }

    /// Checks the walk that [`Self::walk`] would start now, changing nothing: the planned
    /// walk's ZMP margins, reach and joint limits ([`WalkCheck`]).
    pub fn check_walk(
        &mut self,
        now_s: f64,
        steps: Option<u32>,
        params: Option<WalkParams>,
    ) -> Result<CheckReport, ControlError> {
        if let Some(f) = self.fault {
            return Err(ControlError::InFault(f));
        }
        Ok(self.walk_check.check_start(&self.model, &self.planner, now_s, steps, params)?)
    }

    /// New walking parameters from the next phase boundary on, once [`Self::check_params`]
    /// has found the phases they make stable; refused, the walk goes on as it was.
    pub fn set_params(&mut self, now_s: f64, params: WalkParams) -> Result<CheckReport, ControlError> {
        let report = self.check_params(now_s, params)?;
        self.planner.set_params(params)?;
        Ok(report)
    }

    /// Checks new walking parameters as [`Self::set_params`] would take them now, changing
    /// nothing. Standing, only their ranges: the walk that uses them is checked when it
    /// starts.
    pub fn check_params(&mut self, now_s: f64, params: WalkParams) -> Result<CheckReport, ControlError> {
        Ok(self.walk_check.check_change(&self.model, &self.planner, now_s, params)?)
    }

    /// A planned stop: the next single support becomes the closing step.
    pub fn stop(&mut self) {
        self.planner.request_stop();
    }

    /// Safe stop now: hold the posture.
    pub fn emergency_stop(&mut self) {
        self.enter_fault(Fault::Operator);
    }

    /// Leaves the safe stop: the planner starts again standing in its nominal stance; the
    /// limits bring the joints there from the held posture at their velocity limits.
    pub fn clear_fault(&mut self, now_s: f64) -> Result<(), ControlError> {
        if self.fault.is_none() {
            return Ok(());
        }
        let params = *self.planner.params();
        let mut planner =
            GaitPlanner::new(GaitLimits::from_model(&self.model), self.planner_config, params, now_s)?;
        planner.set_landing(self.landing.config().swing())?;
        planner.set_landing_step_limit(self.period_s);
        self.last_w_from_plan = planner.sample(now_s).w_from_plan;
        self.planner = planner;
        self.balance.reset();
        self.landing.reset();
        self.fault = None;
        Ok(())
    }

    fn enter_fault(&mut self, fault: Fault) {
        if self.fault.is_none() {
            self.fault = Some(fault);
            // On a fault the integrator resets: the held posture has no balance correction
            // to keep up.
            self.balance.reset();
            self.landing.reset();
        }
    }

    /// One control tick at `now_s`.
    pub fn tick(&mut self, now_s: f64, sensor: &SensorSample, joints: &JointFeedback) -> ControlOutput {
        let max_age = self.period_s * f64::from(self.config.stale_periods);
        if self.fault.is_none()
            && let Err(f) =
                check_sensor(sensor, now_s, max_age).and_then(|()| check_joints(joints, now_s, max_age))
        {
            self.enter_fault(f);
        }
        if self.fault.is_none() {
            let tilt = sensor.gyro_rpy_rad[0].hypot(sensor.gyro_rpy_rad[1]);
            if tilt > self.config.max_tilt_rad {
                self.enter_fault(Fault::Tilt { tilt_rad: tilt, limit_rad: self.config.max_tilt_rad });
            }
        }
        if self.fault.is_none()
            && let Err(f) = self.update(now_s, sensor, joints)
        {
            self.enter_fault(f);
        }
        if let Some(f) = self.fault {
            // Safe stop: the last valid command, again.
            self.status.t_s = now_s;
            self.status.state = ControlState::Fault;
            self.status.fault = Some(f);
            self.status.landing_active = false;
            self.status.clamped_joints = 0;
        }
        ControlOutput { q: self.last_q, status: self.status }
    }

    fn update(&mut self, now_s: f64, sensor: &SensorSample, joints: &JointFeedback) -> Result<(), Fault> {
        let dt = self.period_s;
        let mut s = self.planner.sample(now_s);
        self.on_frame_change(&s);

        // Landing (Section V): in the rear part of single support, comply and watch the sole.
        let body = self.model.body_fk(&joints.q);
        let mut feet = measured_feet(&s, &body.feet);
        let swing = s.base().other();
        let reading = SwingReading {
            torque_nm: [sensor.ft[swing.index()][3], sensor.ft[swing.index()][4]],
            sole_n: &sensor.sole_n[swing.index()],
            measured_z_m: feet[swing.index()].translation.z,
            command_latency_s: joints.command_latency_s,
        };
        let step = self.landing.update(&s, &reading, dt)?;
        if step == LandingStep::Landed {
            // The landed pose is where the foot is, from the measured joints.
            let plan_from_foot = feet[swing.index()];
            let w_rot_foot = w_rot_foot(sensor, body.feet.pv_from_foot(swing));
            self.planner.land(now_s, Landing { plan_from_foot, w_rot_foot: Some(w_rot_foot) });
            s = self.planner.sample(now_s);
            self.on_frame_change(&s);
            feet = measured_feet(&s, &body.feet);
        }

        // The plan as such: joint angles, centre of mass, desired (cart-table) ZMP.
        let q_plan = joint_angles(&self.model, &s).map_err(|e| match e {
            loch_gait::GaitError::Unreachable { ik, .. } => Fault::Ik(ik),
            _ => Fault::Ik(loch_model::IkError::NonFinite { side: Side::Left }),
        })?;
        let ankle = self.model.sole(Side::Left).ankle_height_m();
        let com = s.plan_from_pv * Point3::from(self.model.com_pv(&q_plan));
        let z_h = com.z + ankle;
        let acc = s.pelvis.acceleration;
        let zmp_ref =
            Vector2::new(com.x, com.y) - Vector2::new(acc[0], acc[1]) * (z_h / STANDARD_GRAVITY_M_S2);

        // Measured ZMP from the ankle sensors, with the feet placed by the measured joints.
        let meas = measured_zmp(
            [&sensor.ft[0], &sensor.ft[1]],
            [&feet[0], &feet[1]],
            self.config.ft_height_m,
            ankle,
            self.config.min_foot_load_n,
        );

        // Balance (Section IV): pelvis offset from the ZMP error.
        let mut offset = Vector2::zeros();
        if self.config.balance
            && let Some(m) = &meas
        {
            offset = self.balance.update(zmp_ref, m.zmp_m, dt);
        }
        let mut commanded: GaitSample = s;
        commanded.plan_from_pv.translation.vector += Vector3::new(offset.x, offset.y, 0.0);
        let mut correction = [0.0; 2];
        if let LandingStep::Comply { plan_from_other, correction_rad } = step {
            commanded.plan_from_other = plan_from_other;
            correction = correction_rad;
        }
        let mut q = joint_angles(&self.model, &commanded).map_err(|e| match e {
            loch_gait::GaitError::Unreachable { ik, .. } => Fault::Ik(ik),
            _ => Fault::Ik(loch_model::IkError::NonFinite { side: Side::Left }),
        })?;
        q[loch_model::WAIST_YAW] = 0.0;
        q[loch_model::WAIST_PITCH] = 0.0;
        let clamped = limit_command(&mut q, &self.last_q, &self.model.limits, dt);
        self.last_q = q;

        // Status.
        let (zmp_meas, margin) = match &meas {
            Some(m) => {
                let margin = support_polygon(&self.model, &s)
                    .and_then(|p| p.signed_distance_m(m.zmp_m))
                    .unwrap_or(f64::NAN);
                (m.zmp_m, margin)
            }
            None => (Vector2::new(f64::NAN, f64::NAN), f64::NAN),
        };
        if self.last_state != WalkState::Standing && s.state == WalkState::Standing {
            // Stopped: the integrator resets so the next walk starts from zero.
            self.balance.reset();
        }
        self.last_state = s.state;
        self.status = ControlStatus {
            t_s: now_s,
            state: match s.state {
                WalkState::Standing => ControlState::Standing,
                WalkState::Walking => ControlState::Walking,
                WalkState::Stopping => ControlState::Stopping,
            },
            phase: s.phase,
            phase_progress: if s.phase_duration_s.is_finite() {
                s.phase_time_s / s.phase_duration_s
            } else {
                0.0
            },
            steps_done: s.steps_done,
            zmp_ref_m: zmp_ref,
            zmp_meas_m: zmp_meas,
            com_m: com.coords,
            w_from_plan: s.w_from_plan,
            plan_from_base: s.plan_from_base,
            plan_from_other: s.plan_from_other,
            plan_from_target: s.plan_from_target,
            zmp_margin_m: margin,
            balance_offset_m: offset,
            landing_rad: correction,
            landing_active: self.landing.state() != LandingState::Idle,
            clamped_joints: clamped,
            fault: None,
        };
        Ok(())
    }

    /// A new plan frame (base switch): carry the balance state into it.
    fn on_frame_change(&mut self, s: &GaitSample) {
        if s.w_from_plan != self.last_w_from_plan {
            let new_from_old = s.w_from_plan.inverse() * self.last_w_from_plan;
            let yaw = rpy_from_rot(&new_from_old.rotation.to_rotation_matrix()).yaw_rad;
            self.balance.rotate(yaw);
            self.last_w_from_plan = s.w_from_plan;
        }
    }
}

/// Both feet in the plan frame, placed by the measured joints from the base foot where the
/// plan has it.
fn measured_feet(s: &GaitSample, pv: &loch_model::FeetPoses) -> [Isometry3<f64>; 2] {
    let plan_from_pv = s.plan_from_base * pv.pv_from_foot(s.base()).inverse();
    [plan_from_pv * pv.pv_from_lf, plan_from_pv * pv.pv_from_rf]
}

/// Eq 8: the foot's orientation in {W} from the gyro and the measured leg kinematics.
fn w_rot_foot(sensor: &SensorSample, pv_from_foot: &Isometry3<f64>) -> nalgebra::Rotation3<f64> {
    let [r, p, y] = sensor.gyro_rpy_rad;
    let w_rot_pv = rot_from_rpy(Rpy::new(r, p, y));
    loch_gait::imaginary::w_rot_foot(&w_rot_pv, &pv_from_foot.rotation.to_rotation_matrix())
}
