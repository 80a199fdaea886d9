//! The check of a walk before the planner takes it: the same evaluation as `loch-ctrl plan`
//! (`evaluate_walk`), on a copy of the planner, for a walk from standing and for new
//! parameters while walking.

use loch_gait::evaluate::{CHECK_SWINGS, DEFAULT_MIN_ZMP_MARGIN_M};
use loch_gait::{
    GaitError, GaitLimits, GaitPlanner, Phase, PlannerConfig, SwingLanding, WalkCheck, WalkParams, WalkState,
    evaluate_walk,
};
use loch_model::RobotModel;

const DT: f64 = 0.005;

fn model() -> RobotModel {
    loch_model::nominal().expect("nominal")
}

fn planner(model: &RobotModel, now_s: f64) -> GaitPlanner {
    GaitPlanner::new(GaitLimits::from_model(model), PlannerConfig::default(), WalkParams::default(), now_s)
        .expect("planner")
}

fn check() -> WalkCheck {
    WalkCheck::new(DT, DEFAULT_MIN_ZMP_MARGIN_M, &PlannerConfig::default(), &WalkParams::default())
        .expect("check")
}

/// The walk of the issue that `plan` calls unstable: 0.29 m steps with a 0.5 s single and a
/// 0.1 s double support.
fn hurried() -> WalkParams {
    WalkParams { step_length_m: 0.29, ssp_s: 0.5, dsp_s: 0.1, ..WalkParams::default() }
}

fn slow_short_dsp() -> WalkParams {
    WalkParams { step_length_m: 0.25, ssp_s: 1.2, dsp_s: 0.4, ..WalkParams::default() }
}

fn paper(step_length_m: f64) -> WalkParams {
    WalkParams { step_length_m, ssp_s: 0.9, dsp_s: 0.7, ..WalkParams::default() }
}

#[test]
fn a_walk_from_standing_is_judged_as_plan_judges_it() {
    let model = model();
    let mut check = check();
    // At 0 the check samples the walk on the very ticks of `plan`; at another time (the
    // daemon's clock) a phase boundary may fall a tick apart, and the margins with it.
    for (now_s, tol_m) in [(0.0, 0.0), (1234.5, 1e-3)] {
        let standing = planner(&model, now_s);
        for (params, stable) in
            [(paper(0.10), true), (paper(0.30), true), (hurried(), false), (slow_short_dsp(), false)]
        {
            let eval =
                evaluate_walk(&model, PlannerConfig::default(), SwingLanding::default(), params, 4, DT)
                    .expect("plans");
            let worst = *eval.worst_phase().expect("phases");
            let got = check.check_start(&model, &standing, now_s, Some(4), Some(params));
            assert_eq!(got.is_ok(), stable, "{params:?}: {got:?}");
            assert_eq!(eval.judge(DEFAULT_MIN_ZMP_MARGIN_M).is_ok(), stable);
            let (phase, t0_s, margin_m) = match got {
                Ok(report) => {
                    assert_eq!(report.phases, eval.phases.len());
                    (report.worst.phase, report.worst.t0_s, report.worst.min_margin_m)
                }
                Err(GaitError::Unstable { phase, t0_s, margin_m, limit_m, .. }) => {
                    assert_eq!(limit_m, DEFAULT_MIN_ZMP_MARGIN_M);
                    let text = got.expect_err("refused").to_string();
                    if now_s == 0.0 {
                        // The message of `plan` and of the planner, word for word.
                        assert_eq!(text, eval.judge(DEFAULT_MIN_ZMP_MARGIN_M).expect_err("no").to_string());
                    }
                    assert!(text.contains(&format!("ZMP margin {margin_m:.4} m")), "{text}");
                    assert!(text.contains("is below [walk] min_zmp_margin_m = 0.01 m"), "{text}");
                    assert!(
                        text.contains(&format!("in {phase}, ")) && text.contains("into the plan"),
                        "{text}"
                    );
                    (phase, t0_s, margin_m)
                }
                Err(e) => panic!("{params:?}: {e}"),
            };
            let what = format!("{params:?} at {now_s}: {phase:?} {t0_s} {margin_m} against {worst:?}");
            assert!((margin_m - worst.min_margin_m).abs() <= tol_m, "{what}");
            if now_s == 0.0 {
                // Times from the request. (Elsewhere two phases of the same margin, left and
                // right, may swap places.)
                assert_eq!((phase, t0_s), (worst.phase, worst.t0_s), "{what}");
            }
        }
        // Checking changed nothing: the planner still stands.
        assert_eq!(standing.state(), WalkState::Standing);
    }
}

#[test]
fn a_long_walk_is_checked_over_its_first_swings() {
    let model = model();
    let mut check = check();
    let standing = planner(&model, 0.0);
    // Walking until stopped, and a walk of 50 steps: planned CHECK_SWINGS swings ahead.
    for steps in [None, Some(50)] {
        let report = check.check_start(&model, &standing, 0.0, steps, Some(paper(0.20))).expect("stable");
        let short =
            check.check_start(&model, &standing, 0.0, Some(CHECK_SWINGS), Some(paper(0.20))).expect("ok");
        assert_eq!(report, short, "{steps:?}");
    }
    assert!(check.check_start(&model, &standing, 0.0, None, Some(hurried())).is_err());
}

#[test]
fn a_change_while_walking_is_judged_from_the_next_boundary() {
    let model = model();
    let mut check = check();
    let mut p = planner(&model, 0.0);
    p.set_landing(SwingLanding { on_contact: true, ..SwingLanding::default() }).expect("in range");
    p.start_walk(0.0, None, Some(paper(0.10))).expect("walk");
    // Into the first single support.
    let mut t = 0.0;
    while p.phase() != Phase::Two {
        t += DT;
        p.sample(t);
    }
    let before = p.clone();
    let err = check.check_change(&model, &p, t, hurried()).expect_err("unstable");
    assert!(matches!(err, GaitError::Unstable { .. }), "{err}");
    let report = check.check_change(&model, &p, t, paper(0.15)).expect("stable");
    // The phase under way is not judged: it is planned already.
    assert!(report.worst.t0_s > 0.0, "{report:?}");
    assert!(report.phases > 0);
    // Neither check touched the planner.
    assert_eq!(p.params(), before.params());
    assert!(p.pending_params().is_none());
    assert_eq!(p.phase(), Phase::Two);
    // Out of range is refused by name before any planning.
    let err = check.check_change(&model, &p, t, WalkParams { ssp_s: 0.01, ..paper(0.1) }).expect_err("range");
    assert!(err.to_string().contains("ssp_s"), "{err}");
}

#[test]
fn the_limit_has_a_range() {
    for bad in [-0.01, 0.2, f64::NAN] {
        let err =
            WalkCheck::new(DT, bad, &PlannerConfig::default(), &WalkParams::default()).expect_err("range");
        assert!(err.to_string().contains("min_zmp_margin_m"), "{err}");
    }
    // A limit of 0 takes any walk whose ZMP stays inside the polygon; 5 cm refuses 0.30 m steps.
    let model = model();
    let standing = planner(&model, 0.0);
    let mut zero = WalkCheck::new(DT, 0.0, &PlannerConfig::default(), &WalkParams::default()).expect("0");
    assert!(zero.check_start(&model, &standing, 0.0, Some(4), Some(paper(0.30))).is_ok());
    assert!(zero.check_start(&model, &standing, 0.0, Some(4), Some(slow_short_dsp())).is_err());
    let mut strict =
        WalkCheck::new(DT, 0.05, &PlannerConfig::default(), &WalkParams::default()).expect("5 cm");
    assert!(strict.check_start(&model, &standing, 0.0, Some(4), Some(paper(0.30))).is_err());
}
