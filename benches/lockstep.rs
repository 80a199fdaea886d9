//! Lockstep simulation speed as a multiple of real time: the demo's walk, 6 steps over the
//! paper's hump with every controller on, planning-and-control core and simulated robot in
//! one process, in each engine of the build: the kinematic engine (target at least 200x) and,
//! with the `mujoco` feature, rigid-body physics (target at least 25x). Run with
//! `cargo bench --features mujoco --bench lockstep`.

use loch_control::{ControlConfig, LandingConfig};
use loch_gait::{PlannerConfig, WalkParams};
use loch_sim::{Engine, Floor, RunOptions, SimConfig, run};
use std::time::Instant;

fn main() {
    #[cfg(feature = "mujoco")]
    loch_sim::physics::install();
    let model = loch_model::nominal().expect("model");
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for (engine, runs) in [(Engine::Kinematic, 10), (Engine::Mujoco, 5)] {
        if !engine.available() {
            println!("lockstep, {}: not in this build (the `mujoco` feature)", engine.name());
            continue;
        }
        let opts = RunOptions {
            steps: 6,
            params,
            control: ControlConfig::default(),
            landing: LandingConfig::default(),
            planner: PlannerConfig::default(),
            sim: SimConfig::default(),
            period_s: 0.005,
            floor: Floor::paper_hump(params.step_length_m, params.step_width_m),
            settle_s: 0.5,
            max_duration_s: 60.0,
            actuation_delay_periods: 0,
            min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
            engine,
            urdf: loch_model::NOMINAL_URDF.to_string(),
        };
        let mut walls = Vec::with_capacity(runs);
        let mut sim_s = 0.0;
        for _ in 0..runs {
            let start = Instant::now();
            let summary = run(&model, &opts, |_| {}).expect("runs");
            walls.push(start.elapsed().as_secs_f64());
            assert!(!summary.fell, "{summary:?}");
            sim_s = summary.duration_s;
        }
        walls.sort_by(f64::total_cmp);
        let (best, median) = (walls[0], walls[runs / 2]);
        // The best run is the code's speed; the median shows what the machine's load made of it.
        println!(
            "lockstep, {}: {sim_s:.2} s of walking (6 steps, hump) in {:.2} ms at best of {runs} \
             ({:.2} ms median): {:.0}x real time ({:.0}x median)",
            engine.name(),
            best * 1e3,
            median * 1e3,
            sim_s / best,
            sim_s / median
        );
    }
}
