//! Offline evaluation of a walk (Section III.C): plan it tick by tick, turn it into joint
//! angles and the whole-body centre of mass, then the cart-table ZMP, the costs J1..J4 and the
//! ZMP's margin to the edge of the support polygon.

use crate::error::GaitError;
use crate::params::{GaitLimits, PlannerConfig, SwingLanding, WalkParams};
use crate::phase::{Phase, PhaseKind};
use crate::planner::{GaitPlanner, GaitSample, WalkState, planar};
use crate::support::{PlanarPose, Sole, SupportPolygon};
use crate::zmp::{CostAccumulator, PhaseCost, ZmpSamples};
use loch_model::{JointVector, RobotModel, Side, set_leg_angles};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

/// One control tick of a planned walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord {
    /// Time (s).
    pub t_s: f64,
    /// Phase.
    pub phase: Phase,
    /// Walking state.
    pub state: WalkState,
    /// Steps completed.
    pub steps_done: u32,
    /// The 14 joint angles (rad).
    pub q: JointVector,
    /// Pelvis in {W}.
    pub w_from_pv: Isometry3<f64>,
    /// Left ankle in {W}.
    pub w_from_lf: Isometry3<f64>,
    /// Right ankle in {W}.
    pub w_from_rf: Isometry3<f64>,
    /// Centre of mass in {W} (m).
    pub com_w_m: Vector3<f64>,
    /// Centre of mass in the plan frame (m).
    pub com_plan_m: Vector3<f64>,
    /// Cart-table ZMP in {W}, on the floor (m).
    pub zmp_w_m: Vector2<f64>,
    /// Cart-table ZMP in the plan frame (m).
    pub zmp_plan_m: Vector2<f64>,
    /// Signed distance of the ZMP to the support polygon's edge, positive inside (m).
    pub margin_m: f64,
    /// The plan frame in {W}.
    pub w_from_plan: Isometry3<f64>,
}

/// One planned phase of a walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseReport {
    /// Index in the walk, from 0.
    pub index: usize,
    /// The phase.
    pub phase: Phase,
    /// Start time (s).
    pub t0_s: f64,
    /// End time (s): the start of the next phase.
    pub t1_s: f64,
    /// J1..J4 of Eqs 5-7 for this phase (m² s).
    pub cost_m2_s: f64,
    /// Smallest ZMP margin in the phase (m).
    pub min_margin_m: f64,
}

/// A whole walk, evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkEvaluation {
    /// The parameters.
    pub params: WalkParams,
    /// Sample period (s).
    pub dt_s: f64,
    /// One record per tick, evenly spaced.
    pub ticks: Vec<TickRecord>,
    /// The phases in order.
    pub phases: Vec<PhaseReport>,
    /// Smallest margin over the walk (m).
    pub min_margin_m: f64,
    /// The ZMP stayed strictly inside the support polygon throughout.
    pub stable: bool,
}

/// Longest walk the evaluation plans (s): a guard against a walk that never stops.
pub const MAX_WALK_S: f64 = 3600.0;

/// Joint angles for a sample, or the reason there are none.
pub fn joint_angles(model: &RobotModel, sample: &GaitSample) -> Result<JointVector, GaitError> {
    let feet = sample.feet();
    let mut q = JointVector::zeros();
    for side in Side::BOTH {
        let leg = model
            .leg_ik(side, feet.pv_from_foot(side))
            .map_err(|ik| GaitError::Unreachable { t_s: sample.t_s, ik })?;
        set_leg_angles(&mut q, side, &leg);
    }
    Ok(q)
}

/// The standing posture a planner with these settings starts in (the posture the
/// planning-and-control core commands first, where the simulated robot and drives start).
pub fn standing_posture(
    model: &RobotModel,
    config: PlannerConfig,
    params: WalkParams,
) -> Result<JointVector, GaitError> {
    let mut planner = GaitPlanner::new(GaitLimits::from_model(model), config, params, 0.0)?;
    joint_angles(model, &planner.sample(0.0))
}

/// Plans a walk of `steps` swings from standing at period `dt_s`, the swing foot coming down
/// as `landing` says (its phases end on time: no sole reports a contact here), and evaluates
/// it. Errors when a parameter is out of range or a planned pose cannot be reached.
pub fn evaluate_walk(
    model: &RobotModel,
    config: PlannerConfig,
    landing: SwingLanding,
    params: WalkParams,
    steps: u32,
    dt_s: f64,
) -> Result<WalkEvaluation, GaitError> {
    check_period(dt_s)?;
    let limits = GaitLimits::from_model(model);
    let mut planner = GaitPlanner::new(limits, config, params, 0.0)?;
    planner.set_landing(SwingLanding { on_contact: false, ..landing })?;
    planner.start_walk(0.0, Some(steps), None)?;
    let mut ticks = Vec::new();
    plan_ticks(model, &mut planner, 0.0, dt_s, None, &mut ticks)?;
    let phases = score(model, &mut ticks, dt_s)?;
    let min_margin_m = phases.iter().map(|p| p.min_margin_m).fold(f64::INFINITY, f64::min);
    Ok(WalkEvaluation { params, dt_s, ticks, phases, min_margin_m, stable: min_margin_m > 0.0 })
}

fn check_period(dt_s: f64) -> Result<(), GaitError> {
    if dt_s > 0.0 && dt_s.is_finite() {
        Ok(())
    } else {
        Err(GaitError::NonPositiveDuration { name: "dt_s", value_s: dt_s })
    }
}

/// Samples `planner` every `dt_s` from `t0_s` until it stands, appending one record per tick
/// to `ticks`. With `max_swings`, a walk that would swing more often is closed after that
/// many swings from now (the closing step counted), so the plan stays bounded. A pose the legs
/// cannot take (reach, joint position limits) or a joint faster than its limit is an error.
fn plan_ticks(
    model: &RobotModel,
    planner: &mut GaitPlanner,
    t0_s: f64,
    dt_s: f64,
    max_swings: Option<u32>,
    ticks: &mut Vec<TickRecord>,
) -> Result<(), GaitError> {
    let stop_after = max_swings.map(|n| planner.steps_done().saturating_add(n.saturating_sub(1)));
    let mut k: u64 = 0;
    loop {
        let t_s = t0_s + k as f64 * dt_s;
        if t_s - t0_s > MAX_WALK_S {
            return Err(GaitError::NonPositiveDuration { name: "walk (did not stop)", value_s: t_s - t0_s });
        }
        if stop_after.is_some_and(|n| planner.steps_done() >= n) {
            planner.request_stop();
        }
        let sample = planner.sample(t_s);
        let record = tick_record(model, &sample)?;
        if let Some(prev) = ticks.last() {
            check_speed(model, prev, &record, dt_s)?;
        }
        ticks.push(record);
        if sample.state == WalkState::Standing {
            return Ok(());
        }
        k += 1;
    }
}

/// Refuses a joint that moves faster than its velocity limit between two ticks.
fn check_speed(model: &RobotModel, prev: &TickRecord, next: &TickRecord, dt_s: f64) -> Result<(), GaitError> {
    for (joint, lim) in model.limits.iter().enumerate() {
        let speed_rad_s = (next.q[joint] - prev.q[joint]).abs() / dt_s;
        if speed_rad_s > lim.velocity_rad_s {
            return Err(GaitError::JointSpeed {
                t_s: next.t_s,
                joint,
                speed_rad_s,
                limit_rad_s: lim.velocity_rad_s,
            });
        }
    }
    Ok(())
}

/// The joint angles, centre of mass and support polygon of one planned sample; the ZMP and
/// the margin are filled in by [`score`].
pub fn tick_record(model: &RobotModel, sample: &GaitSample) -> Result<TickRecord, GaitError> {
    // The IK's own sines and cosines give the centre of mass without recomputing them.
    let feet = sample.feet();
    let mut q = JointVector::zeros();
    let mut trig = [[(1.0, 0.0); loch_model::LEG_JOINTS]; 2];
    for side in Side::BOTH {
        let (leg, t) = model
            .leg_ik_trig(side, feet.pv_from_foot(side))
            .map_err(|ik| GaitError::Unreachable { t_s: sample.t_s, ik })?;
        set_leg_angles(&mut q, side, &leg);
        trig[side.index()] = t;
    }
    let com_pv = model.com_pv_from_trig(&trig, [0.0, 0.0]);
    let com_plan = sample.plan_from_pv * Point3::from(com_pv);
    let w_from_pv = sample.w_from_pv();
    Ok(TickRecord {
        t_s: sample.t_s,
        phase: sample.phase,
        state: sample.state,
        steps_done: sample.steps_done,
        q,
        w_from_pv,
        w_from_lf: sample.w_from_foot(Side::Left),
        w_from_rf: sample.w_from_foot(Side::Right),
        com_w_m: (w_from_pv * Point3::from(com_pv)).coords,
        com_plan_m: com_plan.coords,
        zmp_w_m: Vector2::zeros(),
        zmp_plan_m: Vector2::zeros(),
        margin_m: 0.0,
        w_from_plan: sample.w_from_plan,
    })
}

/// The support polygon of a sample in its plan frame: the base sole in single support, the
/// hull of both soles in double support.
pub fn support_polygon(model: &RobotModel, sample: &GaitSample) -> Result<SupportPolygon, GaitError> {
    support_of(model, sample.phase, &sample.plan_from_base, &sample.plan_from_other)
}

fn support_of(
    model: &RobotModel,
    phase: Phase,
    plan_from_base: &Isometry3<f64>,
    plan_from_other: &Isometry3<f64>,
) -> Result<SupportPolygon, GaitError> {
    let sole_pose = |side: Side, iso: &Isometry3<f64>| {
        let s = model.sole(side);
        let centre = iso * Point3::new(s.centre_in_foot_m[0], s.centre_in_foot_m[1], 0.0);
        let (_, yaw) = planar(iso);
        (Sole::new(s.length_m, s.width_m), PlanarPose::new(centre.x, centre.y, yaw))
    };
    let base = phase.base();
    let (base_sole, base_pose) = sole_pose(base, plan_from_base);
    match phase.kind() {
        PhaseKind::Ssp => SupportPolygon::single_support(&base_sole?, &base_pose),
        PhaseKind::Dsp => {
            let (other_sole, other_pose) = sole_pose(base.other(), plan_from_other);
            SupportPolygon::double_support(&base_sole?, &base_pose, &other_sole?, &other_pose)
        }
    }
}

/// Fills in the ZMP and the margins of the records, phase by phase, and returns the phases
/// with their costs.
pub fn score(model: &RobotModel, ticks: &mut [TickRecord], dt_s: f64) -> Result<Vec<PhaseReport>, GaitError> {
    let mut phases = Vec::new();
    score_into(model, ticks, dt_s, &mut Vec::new(), &mut phases)?;
    Ok(phases)
}

/// [`score`] into buffers of the caller's (cleared first): no allocation while they have the
/// capacity.
fn score_into(
    model: &RobotModel,
    ticks: &mut [TickRecord],
    dt_s: f64,
    com_sole: &mut Vec<Vector3<f64>>,
    phases: &mut Vec<PhaseReport>,
) -> Result<(), GaitError> {
    let ankle_m = model.sole(Side::Left).ankle_height_m();
    phases.clear();
    let mut start = 0;
    while start < ticks.len() {
        let phase = ticks[start].phase;
        let mut end = start + 1;
        while end < ticks.len()
            && ticks[end].phase == phase
            && ticks[end].w_from_plan == ticks[start].w_from_plan
        {
            end += 1;
        }
        let seg = &mut ticks[start..end];
        // The feet on the floor do not move within a phase: one polygon for the phase.
        let plan_from_w = seg[0].w_from_plan.inverse();
        let (base_w, other_w) = match phase.base() {
            Side::Left => (seg[0].w_from_lf, seg[0].w_from_rf),
            Side::Right => (seg[0].w_from_rf, seg[0].w_from_lf),
        };
        let support = support_of(model, phase, &(plan_from_w * base_w), &(plan_from_w * other_w))?;
        com_sole.clear();
        com_sole.extend(seg.iter().map(|r| r.com_plan_m + Vector3::new(0.0, 0.0, ankle_m)));
        let cost = match phase.kind() {
            PhaseKind::Ssp => PhaseCost::single_support(),
            PhaseKind::Dsp => {
                let other = if phase.base() == Side::Left { seg[0].w_from_rf } else { seg[0].w_from_lf };
                let other_plan = seg[0].w_from_plan.inverse() * other;
                let t = other_plan.translation.vector;
                PhaseCost::double_support(Vector2::new(t.x, t.y))?
            }
        };
        let mut acc = CostAccumulator::new(cost, dt_s)?;
        let mut min_margin = f64::INFINITY;
        if seg.len() > crate::zmp::MIN_DIFFERENTIATOR_SAMPLES {
            for (r, zmp) in seg.iter_mut().zip(ZmpSamples::new(com_sole, dt_s)?) {
                acc.push(zmp);
                r.zmp_plan_m = zmp;
                let floor = r.w_from_plan * Point3::new(zmp.x, zmp.y, -ankle_m);
                r.zmp_w_m = Vector2::new(floor.x, floor.y);
                r.margin_m = support.signed_distance_m(zmp)?;
                min_margin = min_margin.min(r.margin_m);
            }
        } else {
            // Too short to differentiate (the last standing tick): the ZMP is the COM.
            for r in seg.iter_mut() {
                r.zmp_plan_m = r.com_plan_m.xy();
                let w = r.com_w_m;
                r.zmp_w_m = Vector2::new(w.x, w.y);
                r.margin_m = support.signed_distance_m(r.zmp_plan_m)?;
                min_margin = min_margin.min(r.margin_m);
            }
        }
        let t1_s = if end < ticks.len() { ticks[end].t_s } else { ticks[end - 1].t_s };
        phases.push(PhaseReport {
            index: phases.len(),
            phase,
            t0_s: ticks[start].t_s,
            t1_s,
            cost_m2_s: acc.value_m2_s(),
            min_margin_m: min_margin,
        });
        start = end;
    }
    Ok(())
}

/// Default of `[walk] min_zmp_margin_m`: the smallest distance of the planned cart-table ZMP
/// to the support polygon's edge that the planner accepts (m).
pub const DEFAULT_MIN_ZMP_MARGIN_M: f64 = 0.01;
/// The range of `[walk] min_zmp_margin_m` (m): 0 accepts any walk whose ZMP stays inside the
/// polygon; the paper's walks keep about 5 cm.
pub const MIN_ZMP_MARGIN_RANGE_M: (f64, f64) = (0.0, 0.05);
/// Swings a [`WalkCheck`] plans at most, the closing step counted: the first step, the steady
/// steps and the closing step, after which a longer walk only repeats the steady step.
pub const CHECK_SWINGS: u32 = 4;

/// What a [`WalkCheck`] found in the phases it judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckReport {
    /// The phase with the smallest ZMP margin, its times from the start of the plan checked.
    pub worst: PhaseReport,
    /// J1..J4 summed over the phases judged (m² s).
    pub cost_m2_s: f64,
    /// Phases judged.
    pub phases: usize,
}

/// The check the planner makes before it takes a walk or new walking parameters: the same
/// evaluation as [`evaluate_walk`] (the planned poses through the inverse kinematics, with the
/// joints' position and speed limits, the cart-table ZMP, J1..J4 and the ZMP's margin to the
/// support polygon), run on a copy of the planner from its current state, at most
/// [`CHECK_SWINGS`] swings ahead. A plan whose margin falls below the limit is
/// [`GaitError::Unstable`].
///
/// It holds its buffers, sized at construction for walks with the given parameters: checks
/// of walks as long allocate nothing (a slower walk grows them once).
#[derive(Debug, Clone)]
pub struct WalkCheck {
    dt_s: f64,
    min_margin_m: f64,
    ticks: Vec<TickRecord>,
    com_sole: Vec<Vector3<f64>>,
    phases: Vec<PhaseReport>,
}

impl WalkCheck {
    /// A check at the control period `dt_s` with the smallest accepted margin `min_margin_m`
    /// (m, in [`MIN_ZMP_MARGIN_RANGE_M`]), its buffers sized for walks with `params` planned
    /// with `config`.
    pub fn new(
        dt_s: f64,
        min_margin_m: f64,
        config: &PlannerConfig,
        params: &WalkParams,
    ) -> Result<Self, GaitError> {
        check_period(dt_s)?;
        let (min, max) = MIN_ZMP_MARGIN_RANGE_M;
        if !(min..=max).contains(&min_margin_m) {
            return Err(GaitError::ParamOutOfRange {
                name: "min_zmp_margin_m",
                value: min_margin_m,
                min,
                max,
                unit: "m",
            });
        }
        // The phase under way, the start, the swings and double supports, the stop; twice.
        let cycle_s = params.ssp_s + params.dsp_s;
        let walk_s = config.start_s + config.stop_s + (f64::from(CHECK_SWINGS) + 1.0) * cycle_s;
        let ticks = (2.0 * walk_s / dt_s).ceil().min(MAX_WALK_S / dt_s) as usize;
        let phases = 2 * (2 * CHECK_SWINGS as usize + 4);
        Ok(Self {
            dt_s,
            min_margin_m,
            ticks: Vec::with_capacity(ticks),
            com_sole: Vec::with_capacity(ticks),
            phases: Vec::with_capacity(phases),
        })
    }

    /// The smallest accepted margin (m).
    #[must_use]
    pub fn min_margin_m(&self) -> f64 {
        self.min_margin_m
    }

    /// Checks the walk that `planner`, standing, would start at `now_s` with these arguments
    /// of [`GaitPlanner::start_walk`]. The planner is not changed.
    pub fn check_start(
        &mut self,
        model: &RobotModel,
        planner: &GaitPlanner,
        now_s: f64,
        steps: Option<u32>,
        params: Option<WalkParams>,
    ) -> Result<CheckReport, GaitError> {
        let mut copy = planner.clone();
        copy.start_walk(now_s, steps, params)?;
        self.run(model, copy, now_s, 0)
    }

    /// Checks new parameters for `planner`, walking: the rest of the phase under way, then
    /// the phases the parameters take effect in, from the next boundary on (the phase under
    /// way is planned already and is not judged). The planner is not changed.
    pub fn check_change(
        &mut self,
        model: &RobotModel,
        planner: &GaitPlanner,
        now_s: f64,
        params: WalkParams,
    ) -> Result<CheckReport, GaitError> {
        let mut copy = planner.clone();
        copy.set_params(params)?;
        self.run(model, copy, now_s, 1)
    }

    fn run(
        &mut self,
        model: &RobotModel,
        mut planner: GaitPlanner,
        now_s: f64,
        skip: usize,
    ) -> Result<CheckReport, GaitError> {
        // Phases end at their planned times here: no sole will report a contact.
        planner.set_landing(SwingLanding { on_contact: false, ..*planner.landing() })?;
        self.ticks.clear();
        plan_ticks(model, &mut planner, now_s, self.dt_s, Some(CHECK_SWINGS), &mut self.ticks)?;
        score_into(model, &mut self.ticks, self.dt_s, &mut self.com_sole, &mut self.phases)?;
        let judged = self.phases.get(skip..).unwrap_or(&[]);
        let Some(worst) = worst_of(judged) else {
            // Nothing to judge: standing, or the change comes after the walk's last phase.
            let standing = PhaseReport {
                index: 0,
                phase: planner.phase(),
                t0_s: 0.0,
                t1_s: 0.0,
                cost_m2_s: 0.0,
                min_margin_m: f64::INFINITY,
            };
            return Ok(CheckReport { worst: standing, cost_m2_s: 0.0, phases: 0 });
        };
        let worst = PhaseReport { t0_s: worst.t0_s - now_s, t1_s: worst.t1_s - now_s, ..*worst };
        judge(worst, self.min_margin_m)?;
        Ok(CheckReport { worst, cost_m2_s: judged.iter().map(|p| p.cost_m2_s).sum(), phases: judged.len() })
    }
}

/// The phase with the smallest margin.
fn worst_of(phases: &[PhaseReport]) -> Option<&PhaseReport> {
    phases.iter().min_by(|a, b| a.min_margin_m.total_cmp(&b.min_margin_m))
}

/// [`GaitError::Unstable`] when the smallest margin of `worst` is below `min_margin_m` (or
/// not a number).
pub fn judge(worst: PhaseReport, min_margin_m: f64) -> Result<(), GaitError> {
    if worst.min_margin_m >= min_margin_m {
        return Ok(());
    }
    Err(GaitError::Unstable {
        phase: worst.phase,
        t0_s: worst.t0_s,
        t1_s: worst.t1_s,
        margin_m: worst.min_margin_m,
        limit_m: min_margin_m,
    })
}

impl WalkEvaluation {
    /// The phase with the smallest margin (None: no phase).
    #[must_use]
    pub fn worst_phase(&self) -> Option<&PhaseReport> {
        worst_of(&self.phases)
    }

    /// Whether the planner would take this walk with the limit `min_margin_m`: the same
    /// judgement as [`WalkCheck`].
    pub fn judge(&self, min_margin_m: f64) -> Result<(), GaitError> {
        self.worst_phase().map_or(Ok(()), |w| judge(*w, min_margin_m))
    }
}
