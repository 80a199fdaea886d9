//! The on-line planner: continuity, phase order and base switching, start and stop, parameter
//! changes at the next boundary, turning, landings on contact and the imaginary foot.

use loch_gait::{
    GaitLimits, GaitPlanner, GaitSample, Landing, Phase, PlannerConfig, SwingLanding, WalkParams, WalkState,
};
use loch_model::{Rpy, Side, rot_from_rpy};
use nalgebra::{Isometry3, Vector3};

const DT: f64 = 0.001;

fn limits() -> GaitLimits {
    GaitLimits::from_model(&loch_model::nominal().expect("nominal"))
}

fn planner(params: WalkParams) -> GaitPlanner {
    GaitPlanner::new(limits(), PlannerConfig::default(), params, 0.0).expect("planner")
}

/// Runs until standing (or `max_s`), returning every sample.
fn run(p: &mut GaitPlanner, from_s: f64, max_s: f64) -> Vec<GaitSample> {
    let mut out = Vec::new();
    let mut k = 0u64;
    loop {
        let t = from_s + k as f64 * DT;
        let s = p.sample(t);
        out.push(s);
        if (s.state == WalkState::Standing && k > 0) || t > max_s {
            return out;
        }
        k += 1;
    }
}

fn pelvis_w(s: &GaitSample) -> Vector3<f64> {
    s.w_from_pv().translation.vector
}

#[test]
fn world_poses_are_c1_across_phases_and_c2_inside() {
    let mut p = planner(WalkParams { step_length_m: 0.25, ..WalkParams::default() });
    p.start_walk(0.0, Some(5), None).expect("start");
    let samples = run(&mut p, 0.0, 60.0);
    assert_eq!(samples.last().map(|s| s.state), Some(WalkState::Standing));
    // In {W} the pelvis and both feet move continuously through every base switch: the
    // largest step between ticks is bounded by a speed, and the velocity (by differences)
    // does not jump more than an acceleration allows (the swing foot, which lifts before it
    // moves forward, accelerates at up to about 6 m/s^2 with these 0.25 m steps; a jump of
    // the velocity by 0.01 m/s would read as 10).
    let mut max_jump = 0.0f64;
    let mut max_dv = 0.0f64;
    for w in samples.windows(3) {
        for f in [
            pelvis_w as fn(&GaitSample) -> Vector3<f64>,
            |s: &GaitSample| s.w_from_foot(Side::Left).translation.vector,
            |s: &GaitSample| s.w_from_foot(Side::Right).translation.vector,
        ] {
            let (a, b, c) = (f(&w[0]), f(&w[1]), f(&w[2]));
            max_jump = max_jump.max((b - a).norm());
            max_dv = max_dv.max(((c - b) - (b - a)).norm() / DT);
        }
    }
    assert!(max_jump < 1.5 * DT, "position jumps by {max_jump} m in one tick");
    assert!(max_dv < 8.0 * DT, "velocity jumps by {max_dv} m/s in one tick");
    // Inside a phase the pelvis acceleration (analytic) is continuous: C2.
    for w in samples.windows(2) {
        if w[0].phase == w[1].phase
            && w[0].w_from_plan == w[1].w_from_plan
            && w[1].state != WalkState::Standing
        {
            let da = (w[1].pelvis.acceleration - w[0].pelvis.acceleration).norm();
            assert!(da < 50.0 * DT, "acceleration jumps by {da} inside phase {:?}", w[0].phase);
        }
    }
}

#[test]
fn phase_order_base_switching_start_and_stop() {
    let params = WalkParams::default();
    let mut p = planner(params);
    assert_eq!(p.state(), WalkState::Standing);
    p.start_walk(0.0, Some(4), None).expect("start");
    let samples = run(&mut p, 0.0, 60.0);
    let mut phases = vec![samples[0].phase];
    for s in &samples {
        if *phases.last().expect("one") != s.phase {
            phases.push(s.phase);
        }
    }
    // Four swings: left (phase 2), right (4), left (2), right (4, the closing one).
    assert_eq!(
        phases,
        [
            Phase::Start,
            Phase::Two,
            Phase::Three,
            Phase::Four,
            Phase::One,
            Phase::Two,
            Phase::Three,
            Phase::Four,
            Phase::Stop(Side::Right)
        ]
    );
    for s in &samples {
        // The base foot stays put on the floor: its frame in {W} does not move within a phase.
        assert_eq!(s.base(), s.phase.base());
        let base_w = s.w_from_foot(s.base());
        assert!(base_w.translation.vector.z.abs() - limits().ankle_height_m < 1e-12);
    }
    let last = samples.last().expect("samples");
    assert_eq!(last.steps_done, 4);
    // Standing again: feet together side by side, pelvis centred between them, at rest.
    let (l, r) =
        (last.w_from_foot(Side::Left).translation.vector, last.w_from_foot(Side::Right).translation.vector);
    assert!((l.x - r.x).abs() < 1e-12, "feet together: {l:?} {r:?}");
    assert!(((l.y - r.y) - params.step_width_m).abs() < 1e-12);
    let pv = pelvis_w(last);
    assert!((pv.x - (l.x + r.x) / 2.0).abs() < 1e-9 && (pv.y - (l.y + r.y) / 2.0).abs() < 1e-9, "{pv:?}");
    assert!(last.pelvis.velocity.norm() < 1e-9);
    // A standing robot can start again.
    p.start_walk(last.t_s, Some(2), None).expect("restart");
    assert_eq!(p.state(), WalkState::Walking);
}

#[test]
fn walk_until_stop() {
    let mut p = planner(WalkParams::default());
    p.start_walk(0.0, None, None).expect("start");
    let mut t = 0.0;
    while t < 8.0 {
        p.sample(t);
        t += DT;
    }
    assert_eq!(p.state(), WalkState::Walking);
    let before = p.steps_done();
    p.request_stop();
    let samples = run(&mut p, t, 60.0);
    let last = samples.last().expect("samples");
    assert_eq!(last.state, WalkState::Standing);
    // At most the swing under way, then the closing swing.
    assert!(last.steps_done > before && last.steps_done <= before + 2, "{before} -> {}", last.steps_done);
    assert!(p.start_walk(last.t_s, None, None).is_ok());
    assert!(p.start_walk(last.t_s, None, None).is_err(), "already walking");
}

#[test]
fn parameter_change_takes_effect_at_the_next_boundary() {
    let mut p = planner(WalkParams { step_length_m: 0.10, ..WalkParams::default() });
    p.start_walk(0.0, Some(6), None).expect("start");
    // Run into the middle of the first single support phase.
    let mut t = 0.0;
    while p.phase() != Phase::Two || t < 1.5 {
        p.sample(t);
        t += DT;
    }
    let during = p.sample(t);
    let end_of_phase = during.t_s - during.phase_time_s + during.phase_duration_s;
    let before = p.sample(end_of_phase - 0.01).plan_from_other;
    let longer = WalkParams { step_length_m: 0.30, ..WalkParams::default() };
    p.set_params(longer).expect("feasible");
    assert_eq!(p.params().step_length_m, 0.10, "not before the boundary");
    // The phase under way is unchanged: same swing foot pose as planned.
    let after = p.sample(end_of_phase - 0.01).plan_from_other;
    assert_eq!(before, after);
    // From the next phase on, the new step length is in force.
    p.sample(end_of_phase + 0.001);
    assert_eq!(p.params().step_length_m, 0.30);
    // An infeasible change is refused and changes nothing.
    let bad = WalkParams { step_length_m: 0.9, ..WalkParams::default() };
    assert!(p.set_params(bad).is_err());
    assert_eq!(p.params().step_length_m, 0.30);
}

#[test]
fn turning_changes_the_heading_per_step() {
    let turn = 0.2;
    let mut p = planner(WalkParams { turn_rad: turn, ..WalkParams::default() });
    p.start_walk(0.0, Some(5), None).expect("start");
    let samples = run(&mut p, 0.0, 60.0);
    let last = samples.last().expect("samples");
    let yaw = |side| loch_model::rpy_from_rot(&last.w_from_foot(side).rotation.to_rotation_matrix()).yaw_rad;
    // Four turning swings (the closing swing comes alongside without turning).
    let expected = 4.0 * turn;
    for side in Side::BOTH {
        let y = yaw(side);
        assert!((y - expected).abs() < turn / 2.0 + 1e-9, "{side}: yaw {y} vs {expected}");
    }
}

#[test]
fn the_target_is_where_each_swing_lands_and_holds_through_it() {
    let mut p = planner(WalkParams { turn_rad: 0.1, ..WalkParams::default() });
    p.start_walk(0.0, Some(4), None).expect("start");
    let samples = run(&mut p, 0.0, 60.0);
    let mut swings = 0;
    for pair in samples.windows(2) {
        let (s, next) = (&pair[0], &pair[1]);
        let target = |s: &GaitSample| s.w_from_plan * s.plan_from_target;
        if s.phase.kind() == loch_gait::PhaseKind::Dsp {
            assert_eq!(s.plan_from_target, s.plan_from_other, "in double support the foot stands");
            continue;
        }
        if next.phase == s.phase {
            let moved = (target(next).translation.vector - target(s).translation.vector).norm();
            assert!(moved < 1e-9, "the target moved by {moved} m within a swing at t = {} s", s.t_s);
            continue;
        }
        // The swing's last sample: the foot is where its target was, turned as it was.
        swings += 1;
        let (foot, aim) = (s.w_from_plan * s.plan_from_other, target(s));
        let off = (foot.translation.vector - aim.translation.vector).norm();
        let turn = foot.rotation.angle_to(&aim.rotation);
        assert!(off < 1e-3 && turn < 1e-3, "swing {swings}: landed {off} m, {turn} rad from its target");
        // And it starts the next phase there.
        let landed = next.w_from_foot(s.base().other()).translation.vector;
        assert!(
            (landed - aim.translation.vector).norm() < 1e-3,
            "swing {swings}: the next phase has it elsewhere"
        );
    }
    assert_eq!(swings, 4, "every swing checked");
}

/// A contact-landing walk of `steps` swings sampled every [`DT`] into its first single support
/// phase: the time reached and the phase's planned end.
fn into_first_swing(p: &mut GaitPlanner, steps: u32) -> (f64, f64) {
    p.set_landing(SwingLanding { on_contact: true, ..*p.landing() }).expect("in range");
    p.start_walk(0.0, Some(steps), None).expect("start");
    let mut t = 0.0;
    while p.phase() != Phase::Two {
        p.sample(t);
        t += DT;
    }
    let s = p.sample(t);
    (t, s.t_s - s.phase_time_s + s.phase_duration_s)
}

#[test]
fn landing_on_contact_early_and_late() {
    let mut p = planner(WalkParams::default());
    // Late: past the planned end the foot keeps descending and the phase does not end.
    let (_, end) = into_first_swing(&mut p, 3);
    let at_end = p.sample(end - 1e-6);
    let later = p.sample(end + 0.1);
    assert_eq!(later.phase, Phase::Two);
    assert!(later.landing_overdue && !at_end.landing_overdue);
    let dz = at_end.plan_from_other.translation.z - later.plan_from_other.translation.z;
    assert!((dz - 0.1 * SwingLanding::default().descent_m_s).abs() < 1e-6, "{dz}");
    // Contact reported: the landed pose is where the next phase starts from.
    let landed = later.plan_from_other;
    p.land(end + 0.1, Landing { plan_from_foot: landed, w_rot_foot: None });
    let next = p.sample(end + 0.1 + DT);
    assert_eq!(next.phase, Phase::Three);
    let landed_w = later.w_from_plan * landed;
    let base_w = next.w_from_foot(Side::Left);
    assert!((landed_w.translation.vector - base_w.translation.vector).norm() < 1e-12);
    assert!((pelvis_w(&next) - pelvis_w(&later)).norm() < 0.01);
}

#[test]
fn a_late_sample_in_a_landing_does_not_send_the_foot_down_blind() {
    let descent_m_s = SwingLanding::default().descent_m_s;
    for limited in [false, true] {
        let mut p = planner(WalkParams::default());
        if limited {
            p.set_landing_step_limit(DT);
        }
        let (mut t, end) = into_first_swing(&mut p, 3);
        // Sampled every period up to 20 ms past the planned landing, then 0.3 s late.
        while t < end + 0.02 {
            p.sample(t);
            t += DT;
        }
        let before = p.sample(t);
        let late = p.sample(t + 0.3);
        let dz = before.plan_from_other.translation.z - late.plan_from_other.translation.z;
        let expected = if limited { DT } else { 0.3 } * descent_m_s;
        assert!((dz - expected).abs() < 1e-9, "limited {limited}: {dz} m, not {expected}");
        // Sampling every period again goes on from there.
        let next = p.sample(t + 0.3 + DT);
        let dz = late.plan_from_other.translation.z - next.plan_from_other.translation.z;
        assert!((dz - DT * descent_m_s).abs() < 1e-9, "{dz}");
    }
}

#[test]
fn plans_on_the_imaginary_foot_after_a_tilted_landing() {
    let deg = std::f64::consts::PI / 180.0;
    let mut p = planner(WalkParams::default());
    let (_, end) = into_first_swing(&mut p, 4);
    let at_end = p.sample(end);
    // The left foot lands on a 5 degree slope rising forward (nose up) and stays there.
    let w_rot_lf = rot_from_rpy(Rpy::new(0.0, -5.0 * deg, 0.0));
    let plan_from_lf = Isometry3::from_parts(
        at_end.plan_from_other.translation,
        nalgebra::UnitQuaternion::from_rotation_matrix(&w_rot_lf),
    );
    p.land(end, Landing { plan_from_foot: plan_from_lf, w_rot_foot: Some(w_rot_lf) });
    let next = p.sample(end + DT);
    assert_eq!(next.phase, Phase::Three);
    // The plan frame is level (the imaginary foot), the real base foot sits tilted in it.
    let plan_rpy = loch_model::rpy_from_rot(&next.w_from_plan.rotation.to_rotation_matrix());
    assert!(plan_rpy.pitch_rad.abs() < 1e-12 && plan_rpy.roll_rad.abs() < 1e-12, "{plan_rpy:?}");
    assert!((next.plan_from_base.rotation.angle() - 5.0 * deg).abs() < 1e-9);
    // The pelvis stays upright in {W} while planned on the imaginary foot.
    let pv_rpy = loch_model::rpy_from_rot(&next.w_from_pv().rotation.to_rotation_matrix());
    assert!(pv_rpy.pitch_rad.abs() < 1e-6, "{pv_rpy:?}");
    // What goes to the IK is relative to the real foot: its pelvis is tilted back by 5 degrees.
    let lf_from_pv = next.feet().pv_from_lf.inverse();
    let rpy = loch_model::rpy_from_rot(&lf_from_pv.rotation.to_rotation_matrix());
    assert!((rpy.pitch_rad - 5.0 * deg).abs() < 1e-6, "{rpy:?}");
    // With the imaginary foot switched off the plan frame is the tilted foot itself.
    let config = PlannerConfig { imaginary_foot: false, ..PlannerConfig::default() };
    let mut q = GaitPlanner::new(limits(), config, WalkParams::default(), 0.0).expect("planner");
    q.set_landing(SwingLanding { on_contact: true, ..SwingLanding::default() }).expect("in range");
    q.start_walk(0.0, Some(4), None).expect("start");
    let mut t = 0.0;
    while q.phase() != Phase::Two {
        q.sample(t);
        t += DT;
    }
    q.land(end, Landing { plan_from_foot: plan_from_lf, w_rot_foot: Some(w_rot_lf) });
    let next = q.sample(end + DT);
    assert!(next.plan_from_base.rotation.angle() < 1e-12);
}

#[test]
fn a_landing_approach_brings_the_foot_down_its_last_centimetres_slowly() {
    let params = WalkParams::default();
    let mut p = GaitPlanner::new(limits(), PlannerConfig::default(), params, 0.0).expect("planner");
    let landing = SwingLanding { approach_m: 0.02, descent_m_s: 0.04, ..SwingLanding::default() };
    p.set_landing(landing).expect("in range");
    let (t0, end) = into_first_swing(&mut p, 3);
    let swing_z = |p: &mut GaitPlanner, t: f64| p.sample(t).plan_from_other.translation.z;
    // The approach takes 0.02 / 0.04 = 0.5 s, longer than half of single support: it is
    // clamped to half, and so a little faster.
    let approach_s = (0.02f64 / 0.04).min(params.ssp_s / 2.0);
    let speed_m_s = 0.02 / approach_s;
    let start = end - approach_s;
    assert!(start > t0);
    assert!((swing_z(&mut p, start) - 0.02).abs() < 1e-9);
    // Straight down at the approach speed, and in the landing's place.
    let mid = swing_z(&mut p, start + approach_s / 2.0);
    assert!((mid - 0.01).abs() < 1e-9, "{mid}");
    let before = p.sample(end - 0.1).plan_from_other;
    let after = p.sample(end - 0.05).plan_from_other;
    assert!((before.translation.vector.xy() - after.translation.vector.xy()).norm() < 1e-12);
    assert!(((before.translation.z - after.translation.z) - 0.05 * speed_m_s).abs() < 1e-9);
    // At the planned end the foot is at the landing height, and overdue it goes on descending
    // at descent_m_s.
    assert!(swing_z(&mut p, end).abs() < 1e-9);
    let late = swing_z(&mut p, end + 0.1);
    assert!((late + 0.1 * 0.04).abs() < 1e-9, "{late}");
    // On the way there the foot rises as high as without the approach and goes no lower than
    // the approach height before the approach.
    let mut highest = f64::NEG_INFINITY;
    let mut t = t0;
    while t < start {
        let z = swing_z(&mut p, t);
        highest = highest.max(z);
        if t > t0 + params.ssp_s / 4.0 {
            assert!(z >= 0.02 - 1e-9, "{z} m at {t} s");
        }
        t += DT;
    }
    assert!((highest - params.step_height_m).abs() < 0.005, "{highest}");
}

#[test]
fn a_landing_approach_out_of_range_is_refused_by_name() {
    let mut p = planner(WalkParams::default());
    let err =
        p.set_landing(SwingLanding { approach_m: 0.06, ..SwingLanding::default() }).expect_err("refused");
    let text = err.to_string();
    assert!(text.contains("approach_m") && text.contains("0.06") && text.contains("0.05"), "{text}");
    assert_eq!(p.landing(), &SwingLanding::default(), "a refused landing changes nothing");
}

/// The swing foot lifts before it moves: in the first `swing_lift_fraction` of the swing it
/// only rises (so its toe clears a 1 cm riser before it moves toward it); then it goes
/// forward, reaching its landing at the same time as without the lift, its speed continuous.
#[test]
fn the_swing_foot_lifts_before_it_moves_forward() {
    let params = WalkParams { step_length_m: 0.15, turn_rad: 0.2, ..WalkParams::default() };
    let lift = 0.2;
    let config = PlannerConfig { swing_lift_fraction: lift, ..PlannerConfig::default() };
    let mut p = GaitPlanner::new(limits(), config, params, 0.0).expect("planner");
    p.start_walk(0.0, Some(3), None).expect("start");
    let mut t = 0.0;
    while p.phase() != Phase::Two {
        p.sample(t);
        t += DT;
    }
    let s = p.sample(t);
    let t0 = s.t_s - s.phase_time_s;
    let end = t0 + s.phase_duration_s;
    let start = p.sample(t0).plan_from_other;
    let mut last = start;
    let mut largest_step_m = 0.0f64;
    let mut tau = 0.0;
    while t0 + tau < end - DT / 2.0 {
        let foot = p.sample(t0 + tau).plan_from_other;
        let moved = (foot.translation.vector.xy() - start.translation.vector.xy()).norm();
        let turned = foot.rotation.angle_to(&start.rotation);
        if tau <= lift * params.ssp_s {
            assert!(moved < 1e-9 && turned < 1e-9, "moved {moved} m, turned {turned} rad at {tau} s");
        }
        largest_step_m = largest_step_m.max((foot.translation.vector - last.translation.vector).norm());
        last = foot;
        tau += DT;
    }
    let lifted = p.sample(t0 + lift * params.ssp_s).plan_from_other.translation.z - start.translation.z;
    assert!(lifted > 0.01, "{lifted} m up when it starts forward");
    // Continuous: no jump between two samples 1 ms apart larger than a brisk 1 m/s gives.
    assert!(largest_step_m < 1.0 * DT, "{largest_step_m} m in one sample");
    // And comes down where and when it does without the lift.
    let config = PlannerConfig { swing_lift_fraction: 0.0, ..PlannerConfig::default() };
    let mut q = GaitPlanner::new(limits(), config, params, 0.0).expect("planner");
    q.start_walk(0.0, Some(3), None).expect("start");
    let mut k = 0.0;
    while k < end - DT / 2.0 {
        q.sample(k);
        k += DT;
    }
    let with = p.sample(end - DT / 2.0).plan_from_other;
    let without = q.sample(end - DT / 2.0).plan_from_other;
    assert!((with.translation.vector - without.translation.vector).norm() < 1e-4, "{with} {without}");
}
