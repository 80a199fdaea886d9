//! The on-line gait planner (Section III.B).
//!
//! Each phase is planned at its start, from the state the previous phase ended in (so the
//! commanded trajectories are continuous in position and velocity), the walking parameters in
//! force at that boundary and the floor estimate, in the frame of the base foot (or of its
//! imaginary foot, III.D). The planner is a plain struct stepped with injected time: no clock,
//! no allocation, no I/O.
//!
//! Frames: the *plan frame* is the base foot's frame, or its level imaginary foot after a
//! landing on a tilted floor. `plan_from_pv` is the pelvis in it, `plan_from_other` the other
//! foot, `plan_from_base` the real base foot (a pure rotation, identity on a flat floor).
//! `w_from_plan` places the plan frame in {W} for output.

use crate::error::GaitError;
use crate::imaginary::foot_rot_imaginary;
use crate::params::{GaitLimits, PlannerConfig, SwingLanding, WalkParams};
use crate::phase::{Phase, PhaseKind};
use crate::spline::{CubicSpline, SplineSample};
use loch_model::{FeetPoses, Rpy, Side, iso_from_vec6, rot_from_rpy, rpy_from_rot, vec6_from_iso};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3, Vector6};

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WalkState {
    /// Both feet side by side, pelvis centred, holding still.
    Standing,
    /// Walking.
    Walking,
    /// The closing step or the stop phase is under way.
    Stopping,
}

impl WalkState {
    /// "standing", "walking" or "stopping".
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            WalkState::Standing => "standing",
            WalkState::Walking => "walking",
            WalkState::Stopping => "stopping",
        }
    }
}

/// The planned pose of the robot at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSample {
    /// Time (s).
    pub t_s: f64,
    /// The phase.
    pub phase: Phase,
    /// Time since the phase began (s).
    pub phase_time_s: f64,
    /// Planned duration of the phase (s); infinite while standing.
    pub phase_duration_s: f64,
    /// Walking state.
    pub state: WalkState,
    /// Steps (landings) completed since the walk began.
    pub steps_done: u32,
    /// Pelvis pose in the plan frame.
    pub plan_from_pv: Isometry3<f64>,
    /// Pelvis 6-vector (x, y, z, roll, pitch, yaw) and its first and second derivatives.
    pub pelvis: SplineSample,
    /// The base foot in the plan frame (a rotation: identity unless planning on an imaginary
    /// foot).
    pub plan_from_base: Isometry3<f64>,
    /// The other foot in the plan frame (swinging in single support).
    pub plan_from_other: Isometry3<f64>,
    /// Where the other foot is planned to land, in the plan frame: in single support the
    /// step's target (the end of the swing, the landing approach included); otherwise where
    /// it stands, as `plan_from_other`.
    pub plan_from_target: Isometry3<f64>,
    /// The plan frame in {W}.
    pub w_from_plan: Isometry3<f64>,
    /// Single support past its planned end, the foot still descending for contact.
    pub landing_overdue: bool,
}

impl GaitSample {
    /// The foot on the floor (the base link).
    #[must_use]
    pub fn base(&self) -> Side {
        self.phase.base()
    }

    /// Both ankles relative to the pelvis: what the inverse kinematics takes.
    #[must_use]
    pub fn feet(&self) -> FeetPoses {
        let pv_from_plan = self.plan_from_pv.inverse();
        let base = pv_from_plan * self.plan_from_base;
        let other = pv_from_plan * self.plan_from_other;
        match self.base() {
            Side::Left => FeetPoses { pv_from_lf: base, pv_from_rf: other },
            Side::Right => FeetPoses { pv_from_lf: other, pv_from_rf: base },
        }
    }

    /// The pelvis in {W}.
    #[must_use]
    pub fn w_from_pv(&self) -> Isometry3<f64> {
        self.w_from_plan * self.plan_from_pv
    }

    /// A foot in {W}.
    #[must_use]
    pub fn w_from_foot(&self, side: Side) -> Isometry3<f64> {
        if side == self.base() {
            self.w_from_plan * self.plan_from_base
        } else {
            self.w_from_plan * self.plan_from_other
        }
    }
}

/// The pelvis trajectory of the current phase.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PelvisPath {
    Hold(Vector6<f64>),
    Dsp(CubicSpline<2>),
    Ssp(CubicSpline<3>),
}

impl PelvisPath {
    fn sample(&self, tau_s: f64) -> SplineSample {
        match self {
            PelvisPath::Hold(p) => {
                SplineSample { position: *p, velocity: Vector6::zeros(), acceleration: Vector6::zeros() }
            }
            PelvisPath::Dsp(s) => s.sample(tau_s),
            PelvisPath::Ssp(s) => s.sample(tau_s),
        }
    }
}

/// A landing reported by the controller: where the swing foot came down, and how it sits in
/// {W} (for the imaginary foot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// The landed foot in the plan frame, as measured (forward kinematics).
    pub plan_from_foot: Isometry3<f64>,
    /// The landed foot's orientation in {W} (Eq 8), when known.
    pub w_rot_foot: Option<Rotation3<f64>>,
}

/// The on-line gait planner.
#[derive(Debug, Clone)]
pub struct GaitPlanner {
    limits: GaitLimits,
    config: PlannerConfig,
    params: WalkParams,
    pending: Option<WalkParams>,
    state: WalkState,
    /// Swings still to plan, the closing step included; `None` walks until a stop.
    swings_left: Option<u32>,
    stop_requested: bool,
    steps_done: u32,
    phase: Phase,
    phase_t0_s: f64,
    phase_duration_s: f64,
    closing: bool,
    pelvis: PelvisPath,
    swing: Option<CubicSpline<3>>,
    /// The landing approach of the current swing: the phase time it begins (the swing
    /// spline's end) and the speed of the descent from there (m/s; 0: no approach).
    approach: (f64, f64),
    plan_from_other: Isometry3<f64>,
    plan_from_base: Isometry3<f64>,
    w_from_plan: Isometry3<f64>,
    /// How the swing foot comes down ([`GaitPlanner::set_landing`]).
    landing: SwingLanding,
    /// See [`GaitPlanner::set_landing_step_limit`].
    landing_step_limit_s: Option<f64>,
    last_sample_s: Option<f64>,
}

/// Key states of the steady gait in the base frame.
#[derive(Debug, Clone, Copy)]
struct Steady {
    /// Pelvis distance behind (DSP end) and ahead of (SSP end) the base ankle (m).
    x_e: f64,
    /// Pelvis forward speed at the phase boundaries (m/s).
    v_e: f64,
    /// Pelvis lateral offset from the base ankle at the phase boundaries (m).
    y_e: f64,
    /// Pelvis lateral speed at the phase boundaries (m/s).
    u: f64,
    /// Yaw rate when turning (rad/s).
    yaw_rate: f64,
}

/// Clamp of the pelvis extrapolation while the swing foot waits for contact (s).
const MAX_OVERDUE_S: f64 = 1.0;

impl GaitPlanner {
    /// A planner standing at time `now_s` with both feet side by side on a flat floor, {W}
    /// midway between them. The parameters and the configuration are validated.
    pub fn new(
        limits: GaitLimits,
        config: PlannerConfig,
        params: WalkParams,
        now_s: f64,
    ) -> Result<Self, GaitError> {
        params.validate(&limits)?;
        config.validate()?;
        let w = params.step_width_m;
        let mut planner = Self {
            limits,
            config,
            params,
            pending: None,
            state: WalkState::Standing,
            swings_left: Some(0),
            stop_requested: false,
            steps_done: 0,
            phase: Phase::Stop(Side::Right),
            phase_t0_s: now_s,
            phase_duration_s: f64::INFINITY,
            closing: false,
            pelvis: PelvisPath::Hold(Vector6::zeros()),
            swing: None,
            approach: (0.0, 0.0),
            plan_from_other: Isometry3::translation(0.0, w, 0.0),
            plan_from_base: Isometry3::identity(),
            w_from_plan: Isometry3::translation(0.0, -w / 2.0, limits.ankle_height_m),
            landing: SwingLanding::default(),
            landing_step_limit_s: None,
            last_sample_s: None,
        };
        planner.pelvis = PelvisPath::Hold(planner.standing_pelvis());
        Ok(planner)
    }

    /// The limits the parameters are checked against.
    #[must_use]
    pub fn limits(&self) -> &GaitLimits {
        &self.limits
    }

    /// The parameters of the phase under way.
    #[must_use]
    pub fn params(&self) -> &WalkParams {
        &self.params
    }

    /// The parameters that take effect at the next phase boundary, if any.
    #[must_use]
    pub fn pending_params(&self) -> Option<&WalkParams> {
        self.pending.as_ref()
    }

    /// The walking state.
    #[must_use]
    pub fn state(&self) -> WalkState {
        self.state
    }

    /// The current phase.
    #[must_use]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Landings completed since the walk began.
    #[must_use]
    pub fn steps_done(&self) -> u32 {
        self.steps_done
    }

    /// How the swing foot comes down from now on: the landing approach, and whether single
    /// support ends on firm contact ([`SwingLanding::on_contact`]: the swing foot keeps
    /// descending past its planned landing until [`Self::land`] reports it) or on time at the
    /// planned landing (the default). The approach applies from the next swing planned.
    pub fn set_landing(&mut self, landing: SwingLanding) -> Result<(), GaitError> {
        landing.validate()?;
        self.landing = landing;
        Ok(())
    }

    /// How the swing foot comes down.
    #[must_use]
    pub fn landing(&self) -> &SwingLanding {
        &self.landing
    }

    /// While a landing waits for contact past its planned end, a sample more than 1.5 `step_s`
    /// after the previous one advances the landing by `step_s` only (its phase's clock is held
    /// back by the rest): a caller woken late, who could not sense on the way, does not send
    /// the swing foot down blind by the time it missed. `step_s` is the caller's period; the
    /// default is no limit.
    pub fn set_landing_step_limit(&mut self, step_s: f64) {
        self.landing_step_limit_s = (step_s.is_finite() && step_s > 0.0).then_some(step_s);
    }

    /// [`Self::set_landing_step_limit`]: holds the phase's clock back after a late sample in an
    /// overdue landing.
    fn hold_back_blind_landing(&mut self, now_s: f64) {
        let last = self.last_sample_s.replace(now_s);
        let (Some(last_s), Some(step_s)) = (last, self.landing_step_limit_s) else { return };
        if !self.landing.on_contact || self.phase.kind() != PhaseKind::Ssp {
            return;
        }
        // The part of the gap past the planned landing.
        let overdue_in_gap_s = now_s - last_s.max(self.phase_t0_s + self.phase_duration_s);
        if overdue_in_gap_s > 1.5 * step_s {
            self.phase_t0_s += overdue_in_gap_s - step_s;
        }
    }

    /// Asks for new walking parameters; they take effect at the next phase boundary.
    pub fn set_params(&mut self, params: WalkParams) -> Result<(), GaitError> {
        params.validate(&self.limits)?;
        self.pending = Some(params);
        Ok(())
    }

    /// Starts walking from standing: `steps` swings in all, the last of which brings the feet
    /// together (None: walk until [`Self::request_stop`]).
    pub fn start_walk(
        &mut self,
        now_s: f64,
        steps: Option<u32>,
        params: Option<WalkParams>,
    ) -> Result<(), GaitError> {
        if self.state != WalkState::Standing {
            return Err(GaitError::BadState { action: "start a walk", state: self.state.name() });
        }
        if steps == Some(0) {
            return Ok(());
        }
        if let Some(p) = params {
            p.validate(&self.limits)?;
            self.params = p;
            self.pending = None;
        }
        self.swings_left = steps;
        self.stop_requested = false;
        self.steps_done = 0;
        self.state = WalkState::Walking;
        // Re-express the stance with the right foot as base, as Table I starts.
        if self.phase.base() == Side::Left {
            self.switch_base_to_other(None);
        }
        self.begin(Phase::Start, now_s);
        Ok(())
    }

    /// Asks to stop: the next single support phase that starts becomes the closing step.
    pub fn request_stop(&mut self) {
        if self.state == WalkState::Walking {
            self.stop_requested = true;
        }
    }

    /// The swing foot has firm contact: end the single support phase now, with the foot where
    /// it is, and plan the next phase from the landed pose. Ignored outside single support.
    pub fn land(&mut self, now_s: f64, landing: Landing) {
        if self.phase.kind() != PhaseKind::Ssp {
            return;
        }
        let end = self.pelvis_at(now_s);
        self.finish_ssp(now_s, end, landing.plan_from_foot, landing.w_rot_foot);
    }

    /// The plan at `now_s`, planning the phases that begin on the way there. Time must not go
    /// backwards; a time before the current phase began is treated as its start.
    pub fn sample(&mut self, now_s: f64) -> GaitSample {
        self.hold_back_blind_landing(now_s);
        let mut guard = 0;
        while guard < 16 && now_s >= self.phase_t0_s + self.phase_duration_s {
            guard += 1;
            let end_s = self.phase_t0_s + self.phase_duration_s;
            if self.phase.kind() == PhaseKind::Ssp {
                if self.landing.on_contact {
                    break;
                }
                let end = self.pelvis.sample(self.phase_duration_s);
                let foot = self.swing_pose(self.phase_duration_s);
                self.finish_ssp(end_s, end, foot, None);
            } else {
                self.finish_dsp(end_s);
            }
        }
        let tau = (now_s - self.phase_t0_s).max(0.0);
        let overdue = self.phase.kind() == PhaseKind::Ssp && tau > self.phase_duration_s;
        let pelvis = self.pelvis_at(now_s);
        let (plan_from_other, plan_from_target) = match self.phase.kind() {
            PhaseKind::Ssp => (self.swing_pose(tau), self.swing_pose(self.phase_duration_s)),
            PhaseKind::Dsp => (self.plan_from_other, self.plan_from_other),
        };
        GaitSample {
            t_s: now_s,
            phase: self.phase,
            phase_time_s: tau,
            phase_duration_s: self.phase_duration_s,
            state: self.state,
            steps_done: self.steps_done,
            plan_from_pv: iso_from_vec6(&pelvis.position),
            pelvis,
            plan_from_base: self.plan_from_base,
            plan_from_other,
            plan_from_target,
            w_from_plan: self.w_from_plan,
            landing_overdue: overdue,
        }
    }

    /// Pelvis state at `now_s`, extrapolated at the end velocity while a landing is overdue.
    fn pelvis_at(&self, now_s: f64) -> SplineSample {
        let tau = (now_s - self.phase_t0_s).max(0.0);
        let mut s = self.pelvis.sample(tau);
        if self.phase.kind() == PhaseKind::Ssp && tau > self.phase_duration_s {
            let extra = (tau - self.phase_duration_s).min(MAX_OVERDUE_S);
            s.position += s.velocity * extra;
            s.acceleration = Vector6::zeros();
        }
        s
    }

    /// The swing foot at phase time `tau_s`: the swing spline, its horizontal part (x, y, yaw)
    /// held back until the foot has lifted (`PlannerConfig::swing_lift_fraction`), then the
    /// landing approach straight down (if any), then the continued descent below its target
    /// once overdue.
    fn swing_pose(&self, tau_s: f64) -> Isometry3<f64> {
        let Some(swing) = &self.swing else { return self.plan_from_other };
        let (approach_t0_s, approach_m_s) = self.approach;
        let spline_s = if approach_m_s > 0.0 { tau_s.min(approach_t0_s) } else { tau_s };
        let mut p = swing.sample(spline_s).position;
        let lift_s = self.config.swing_lift_fraction * approach_t0_s;
        if lift_s > 0.0 {
            // The horizontal part runs on a clock that starts after the lift and reaches the
            // spline's end with it; the spline is at rest at both ends, so the foot's speed
            // stays continuous.
            let late_s = ((spline_s - lift_s) / (approach_t0_s - lift_s)).clamp(0.0, 1.0) * approach_t0_s;
            let horizontal = swing.sample(late_s).position;
            for k in [0, 1, 5] {
                p[k] = horizontal[k];
            }
        }
        if approach_m_s > 0.0 && tau_s > approach_t0_s {
            p[2] -= (tau_s.min(self.phase_duration_s) - approach_t0_s) * approach_m_s;
        }
        if tau_s > self.phase_duration_s {
            let extra =
                ((tau_s - self.phase_duration_s) * self.landing.descent_m_s).min(self.landing.max_extra_m);
            p[2] -= extra;
        }
        iso_from_vec6(&p)
    }

    fn standing_pelvis(&self) -> Vector6<f64> {
        let other = self.plan_from_other.translation.vector;
        let yaw = rpy_from_rot(&self.plan_from_other.rotation.to_rotation_matrix()).yaw_rad / 2.0;
        Vector6::new(other.x / 2.0, other.y / 2.0, self.params.pelvis_height_m, 0.0, 0.0, yaw)
    }

    /// The lateral sign of the other foot: +1 when it is on the left of the base.
    fn sigma(&self) -> f64 {
        self.phase.base().other().sign()
    }

    /// The key states of the steady gait, from the linear inverted pendulum (cart-table)
    /// with the pelvis over the carry ankle at mid single support (Eq 2) and the ZMP there.
    fn steady(&self) -> Steady {
        let p = &self.params;
        let w = p.omega_rad_s(&self.limits);
        let half = w * p.ssp_s / 2.0;
        let (c, s) = (half.cosh(), half.sinh());
        // Sagittal: x(τ) = (v_m / ω) sinh(ω τ) about t2, and a constant speed v_e = v_m c in
        // double support, so that one step covers l_s = 2 x_e + v_e t_dsp.
        let v_mid = p.step_length_m / (2.0 * s / w + c * p.dsp_s);
        Steady {
            x_e: v_mid * s / w,
            v_e: v_mid * c,
            y_e: p.pelvis_lateral_m * c,
            u: p.pelvis_lateral_m * w * s,
            yaw_rate: p.turn_rad / (p.dsp_s + p.ssp_s),
        }
    }

    /// A pelvis key state in the plan frame: the planar offset and velocity turned by the
    /// pelvis yaw at that instant, at the pelvis height.
    fn pelvis_key(
        &self,
        x_m: f64,
        y_m: f64,
        vx: f64,
        vy: f64,
        yaw: f64,
        yaw_rate: f64,
    ) -> (Vector6<f64>, Vector6<f64>) {
        let r = rot_from_rpy(Rpy::new(0.0, 0.0, yaw));
        let xy = r * Vector3::new(x_m, y_m, 0.0);
        let v = r * Vector3::new(vx, vy, 0.0);
        (
            Vector6::new(xy.x, xy.y, self.params.pelvis_height_m, 0.0, 0.0, yaw),
            Vector6::new(v.x, v.y, 0.0, 0.0, 0.0, yaw_rate),
        )
    }

    fn apply_pending(&mut self) {
        if let Some(p) = self.pending.take() {
            self.params = p;
        }
    }

    /// Plans `phase` beginning at `t0_s` from the current pelvis state.
    fn begin(&mut self, phase: Phase, t0_s: f64) {
        let end = self.pelvis.sample(self.phase_duration_s);
        self.begin_from(phase, t0_s, end.position, end.velocity);
    }

    fn begin_from(&mut self, phase: Phase, t0_s: f64, p0: Vector6<f64>, v0: Vector6<f64>) {
        self.apply_pending();
        self.phase = phase;
        self.phase_t0_s = t0_s;
        let p = self.params;
        let sigma = self.sigma();
        let k = self.steady();
        let half_turn = p.turn_rad / 2.0;
        let cycle = p.dsp_s + p.ssp_s;
        let yaw_at = |t: f64| -half_turn + p.turn_rad * t / cycle;
        let closing = self.swings_left == Some(1) || self.stop_requested;
        let result = match phase {
            Phase::Start => {
                let d = self.config.start_s;
                let (p1, v1) = self.pelvis_key(0.0, sigma * k.y_e, 0.0, -sigma * k.u, 0.0, 0.0);
                self.swing = None;
                CubicSpline::new([0.0, d], [p0, p1], v0, v1).map(|s| (PelvisPath::Dsp(s), d))
            }
            Phase::One | Phase::Three => {
                let d = p.dsp_s;
                let (p1, v1) =
                    self.pelvis_key(-k.x_e, sigma * k.y_e, k.v_e, -sigma * k.u, yaw_at(d), k.yaw_rate);
                self.swing = None;
                CubicSpline::new([0.0, d], [p0, p1], v0, v1).map(|s| (PelvisPath::Dsp(s), d))
            }
            Phase::Two | Phase::Four => {
                self.closing = closing;
                if let Some(n) = self.swings_left.as_mut() {
                    *n = n.saturating_sub(1);
                }
                if closing {
                    self.state = WalkState::Stopping;
                }
                let t = p.ssp_s;
                let (pe, ve) = if closing {
                    // Come to rest: decelerate uniformly along the path over the closing
                    // step; laterally as in the steady gait, the stop phase centres the pelvis.
                    let (mut pe, mut ve) = self.pelvis_key(0.0, sigma * k.y_e, 0.0, sigma * k.u, 0.0, 0.0);
                    pe[0] = p0[0] + v0[0] * t / 2.0;
                    pe[5] = p0[5] + v0[5] * t / 2.0;
                    ve[0] = 0.0;
                    ve[5] = 0.0;
                    (pe, ve)
                } else {
                    self.pelvis_key(k.x_e, sigma * k.y_e, k.v_e, sigma * k.u, half_turn, k.yaw_rate)
                };
                // Via point at t2 (Eq 2): the pelvis at the lateral offset m_p and height h_p;
                // along the path and in yaw it takes the cubic's own midpoint.
                let mut pm = (p0 + pe) / 2.0 + (v0 - ve) * (t / 8.0);
                pm[1] = sigma * p.pelvis_lateral_m;
                pm[2] = p.pelvis_height_m;
                pm[3] = 0.0;
                pm[4] = 0.0;
                let (swing, approach) = self.plan_swing(closing, sigma);
                self.swing = swing.ok();
                self.approach = approach;
                CubicSpline::new([0.0, t / 2.0, t], [p0, pm, pe], v0, ve).map(|s| (PelvisPath::Ssp(s), t))
            }
            Phase::Stop(_) => {
                let target = self.standing_pelvis();
                self.swing = None;
                CubicSpline::new([0.0, self.config.stop_s], [p0, target], v0, Vector6::zeros())
                    .map(|s| (PelvisPath::Dsp(s), self.config.stop_s))
            }
        };
        match result {
            Ok((path, duration)) => {
                self.pelvis = path;
                self.phase_duration_s = duration;
            }
            // Only non-finite states can fail here; hold what we have rather than guess.
            Err(_) => {
                self.pelvis = PelvisPath::Hold(p0);
                self.phase_duration_s = f64::INFINITY;
                self.state = WalkState::Standing;
            }
        }
    }

    /// The swing spline and its landing approach (see `approach`): with an approach the spline
    /// ends that high above the landing, sooner, already descending at the approach speed.
    fn plan_swing(&self, closing: bool, sigma: f64) -> (Result<CubicSpline<3>, GaitError>, (f64, f64)) {
        let p = &self.params;
        let start = vec6_from_iso(&self.plan_from_other);
        let (theta, length) = if closing { (0.0, 0.0) } else { (p.turn_rad, p.step_length_m) };
        let land_xy = rot_from_rpy(Rpy::new(0.0, 0.0, theta / 2.0)) * Vector3::new(length, 0.0, 0.0)
            + rot_from_rpy(Rpy::new(0.0, 0.0, theta)) * Vector3::new(0.0, sigma * p.step_width_m, 0.0);
        let mut target = Vector6::new(land_xy.x, land_xy.y, 0.0, 0.0, 0.0, theta);
        let mut via = (start + target) / 2.0;
        via[2] = start[2].max(target[2]) + p.step_height_m;
        // The foot leaves the floor without turning about its edges (a foot that landed on a
        // tilted floor would otherwise dig an edge in) and levels on its way down.
        via[3] = start[3];
        via[4] = start[4];
        let t = p.ssp_s;
        let approach_m = self.landing.approach_m;
        let (t_end, speed) = if approach_m > 0.0 {
            let approach_s = (approach_m / self.landing.descent_m_s).min(t / 2.0);
            (t - approach_s, approach_m / approach_s)
        } else {
            (t, 0.0)
        };
        let mut end_velocity = Vector6::zeros();
        if speed > 0.0 {
            target[2] += approach_m;
            end_velocity[2] = -speed;
        }
        let spline =
            CubicSpline::new([0.0, t_end / 2.0, t_end], [start, via, target], Vector6::zeros(), end_velocity);
        (spline, (t_end, speed))
    }

    fn finish_dsp(&mut self, end_s: f64) {
        match self.phase {
            Phase::Stop(side) => {
                let end = self.pelvis.sample(self.phase_duration_s).position;
                self.pelvis = PelvisPath::Hold(end);
                self.phase = Phase::Stop(side);
                self.phase_t0_s = end_s;
                self.phase_duration_s = f64::INFINITY;
                self.state = WalkState::Standing;
                self.apply_pending();
            }
            phase => self.begin(phase.next_walking(), end_s),
        }
    }

    /// Ends single support at `end_s` with the swing foot landed at `plan_from_foot`.
    fn finish_ssp(
        &mut self,
        end_s: f64,
        end: SplineSample,
        plan_from_foot: Isometry3<f64>,
        w_rot_foot: Option<Rotation3<f64>>,
    ) {
        self.steps_done = self.steps_done.saturating_add(1);
        self.plan_from_other = plan_from_foot;
        self.pelvis = PelvisPath::Hold(end.position);
        let (p0, v0) = self.switch_base_to_other_state(end.position, end.velocity, w_rot_foot);
        let next =
            if self.closing { Phase::Stop(self.phase.base().other()) } else { self.phase.next_walking() };
        self.closing = false;
        self.begin_from(next, end_s, p0, v0);
    }

    /// Makes the other foot the base, re-expressing the stance (used when standing).
    fn switch_base_to_other(&mut self, w_rot_foot: Option<Rotation3<f64>>) {
        let pelvis = self.pelvis.sample(0.0).position;
        let (p0, _) = self.switch_base_to_other_state(pelvis, Vector6::zeros(), w_rot_foot);
        self.pelvis = PelvisPath::Hold(p0);
        self.phase = Phase::Stop(self.phase.base().other());
    }

    /// Moves the plan frame onto the other foot (or its imaginary foot) and returns the pelvis
    /// state in the new frame. `plan_from_other` must hold the other foot's pose.
    fn switch_base_to_other_state(
        &mut self,
        pelvis_pos: Vector6<f64>,
        pelvis_vel: Vector6<f64>,
        w_rot_foot: Option<Rotation3<f64>>,
    ) -> (Vector6<f64>, Vector6<f64>) {
        let old_plan_from_foot = self.plan_from_other;
        // The new base foot's frame relative to the new plan frame: the imaginary foot's
        // rotation when planning on it, else identity.
        let foot_rot_plan = match (self.config.imaginary_foot, w_rot_foot) {
            (true, Some(w_rot)) => foot_rot_imaginary(&w_rot),
            _ => Rotation3::identity(),
        };
        let foot_from_plan = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&foot_rot_plan),
        );
        let old_from_new = old_plan_from_foot * foot_from_plan;
        let new_from_old = old_from_new.inverse();
        self.plan_from_other = new_from_old * self.plan_from_base;
        self.plan_from_base = foot_from_plan.inverse();
        self.w_from_plan *= old_from_new;
        transform_state(&new_from_old, &pelvis_pos, &pelvis_vel)
    }
}

/// A pose 6-vector and its rate, re-expressed in another frame: `new_from_old * pose`.
#[must_use]
pub fn transform_state(
    new_from_old: &Isometry3<f64>,
    pos: &Vector6<f64>,
    vel: &Vector6<f64>,
) -> (Vector6<f64>, Vector6<f64>) {
    let pose = new_from_old * iso_from_vec6(pos);
    let mut p = vec6_from_iso(&pose);
    // Keep the yaw continuous with the old one (no jump by 2π).
    let expected = pos[5] + rpy_yaw(new_from_old);
    p[5] = expected + loch_model::frames::wrap_angle(p[5] - expected);
    let r = new_from_old.rotation.to_rotation_matrix();
    let lin = r * Vector3::new(vel[0], vel[1], vel[2]);
    let omega_old = rpy_rate_matrix(pos[3], pos[4], pos[5]) * Vector3::new(vel[3], vel[4], vel[5]);
    let omega_new = r * omega_old;
    let rates = rpy_rate_matrix(p[3], p[4], p[5]).try_inverse().map_or(Vector3::zeros(), |m| m * omega_new);
    (p, Vector6::new(lin.x, lin.y, lin.z, rates.x, rates.y, rates.z))
}

fn rpy_yaw(iso: &Isometry3<f64>) -> f64 {
    rpy_from_rot(&iso.rotation.to_rotation_matrix()).yaw_rad
}

/// ω = E(γ, β, α) (γ̇, β̇, α̇) for R = Rz(α) Ry(β) Rx(γ), angular velocity in the outer frame.
fn rpy_rate_matrix(_roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sb, cb) = pitch.sin_cos();
    let (sa, ca) = yaw.sin_cos();
    Matrix3::new(ca * cb, -sa, 0.0, sa * cb, ca, 0.0, -sb, 0.0, 1.0)
}

/// The planar pose (x, y, yaw) of a pose, for support polygons.
#[must_use]
pub fn planar(iso: &Isometry3<f64>) -> (Vector2<f64>, f64) {
    let t = iso.translation.vector;
    (Vector2::new(t.x, t.y), rpy_yaw(iso))
}
