//! The paper's runs (Section VI, Figs 8-9): step length 0.10 m and 0.30 m, SSP 0.9 s, DSP
//! 0.7 s. The cart-table ZMP stays inside the support polygon throughout, margin reported.

use loch_gait::{PlannerConfig, SwingLanding, WalkParams, evaluate_walk};

fn run(step_length_m: f64) -> loch_gait::WalkEvaluation {
    let model = loch_model::nominal().expect("nominal model");
    let params = WalkParams { step_length_m, ssp_s: 0.9, dsp_s: 0.7, ..WalkParams::default() };
    evaluate_walk(&model, PlannerConfig::default(), SwingLanding::default(), params, 6, 0.001)
        .expect("the walk plans")
}

fn check(step_length_m: f64) {
    let e = run(step_length_m);
    for p in &e.phases {
        eprintln!(
            "l_s {step_length_m}: phase #{} ({}) {:.3}-{:.3} s  J {:.3e}  margin {:.4} m",
            p.index,
            p.phase.number(),
            p.t0_s,
            p.t1_s,
            p.cost_m2_s,
            p.min_margin_m
        );
    }
    assert!(e.stable, "min margin {} m", e.min_margin_m);
    assert!(e.min_margin_m > 0.01, "margin {} m is thin", e.min_margin_m);
    // Six swings: start, then 2 3 4 1 2 3 4 1 2 3 4 with the 6th swing closing, then stop.
    let numbers: Vec<u8> = e.phases.iter().map(|p| p.phase.number()).collect();
    assert_eq!(numbers, [0, 2, 3, 4, 1, 2, 3, 4, 1, 2, 3, 4, 0]);
    let last = e.ticks.last().expect("ticks");
    assert_eq!(last.steps_done, 6);
    // Five steps forward of l_s each (the first and the last are half steps).
    let advance = (last.w_from_lf.translation.x + last.w_from_rf.translation.x) / 2.0;
    assert!((advance - 5.0 * step_length_m).abs() < 1e-9, "advance {advance}");
}

#[test]
fn step_length_0_10() {
    check(0.10);
}

#[test]
fn step_length_0_30() {
    check(0.30);
}
