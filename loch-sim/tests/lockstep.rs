//! Lockstep runs: flat floor, the paper's hump with and without the controllers.

use loch_control::ControlConfig;
use loch_gait::{PlannerConfig, WalkParams};
use loch_sim::{Floor, RunOptions, SimConfig, Summary, run};

fn options(floor: &str, control: ControlConfig, imaginary: bool) -> RunOptions {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    RunOptions {
        steps: 6,
        params,
        control,
        planner: PlannerConfig { imaginary_foot: imaginary, ..PlannerConfig::default() },
        sim: SimConfig::default(),
        period_s: 0.005,
        floor: Floor::by_name(floor, params.step_length_m, params.step_width_m).expect("floor"),
        settle_s: 0.5,
        max_duration_s: 30.0,
    }
}

fn go(opts: &RunOptions) -> Summary {
    let model = loch_model::nominal().expect("model");
    let s = run(&model, opts, |_| {}).expect("runs");
    eprintln!("{}: {s:?}", opts.floor.name());
    s
}

#[test]
fn flat_floor_walk() {
    let s = go(&options("flat", ControlConfig::default(), true));
    assert!(!s.fell && s.fault.is_none(), "{s:?}");
    assert_eq!(s.steps_completed, 6);
    assert!(s.min_zmp_margin_m > 0.0);
}

#[test]
fn hump_with_and_without_controllers() {
    let on = go(&options("hump", ControlConfig::default(), true));
    assert!(!on.fell && on.fault.is_none(), "controllers on: {on:?}");
    assert_eq!(on.steps_completed, 6);
    let off = go(&options(
        "hump",
        ControlConfig { balance: false, landing: false, ..ControlConfig::default() },
        false,
    ));
    assert!(off.fell, "controllers off: {off:?}");
}
