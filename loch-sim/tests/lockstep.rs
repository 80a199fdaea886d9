//! Lockstep runs: flat floor, the paper's hump with and without the controllers.

use loch_control::ControlConfig;
use loch_gait::{PlannerConfig, WalkParams};
use loch_sim::{ContactModel, Floor, RunOptions, SimConfig, Summary, run};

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

/// The robot resting on the floor under its own weight (the model of the simulated robot
/// process) crosses the hump too when the swing foot makes its last 2 cm slowly: the foot that
/// meets the tilted top on an edge pivots there (it does not become the base) while the landing
/// controller lays it flat. The same walk landing at the spline's speed goes deeper into the
/// hump than with the approach.
#[test]
fn settled_robot_crosses_the_hump_with_a_slow_landing_approach() {
    let settled = |approach_m: f64| {
        let mut opts =
            options("hump", ControlConfig { landing_fraction: 0.55, ..ControlConfig::default() }, true);
        // As configs/sim-robot.toml has the simulated robot process.
        opts.sim =
            SimConfig { contact: ContactModel::Settled, force_bandwidth_hz: 3.0, ..SimConfig::default() };
        opts.planner = PlannerConfig {
            landing_approach_m: approach_m,
            landing_descent_m_s: 0.04,
            ..PlannerConfig::default()
        };
        go(&opts)
    };
    let slow = settled(0.02);
    assert!(!slow.fell && slow.fault.is_none(), "with the approach: {slow:?}");
    assert_eq!(slow.steps_completed, 6);
    let fast = settled(0.0);
    assert!(
        fast.fell || fast.max_penetration_m > slow.max_penetration_m,
        "without the approach: {fast:?}, with it: {slow:?}"
    );
}
