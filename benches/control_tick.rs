//! One control tick while walking: median (target at most 10 µs) and p99 (at most 25 µs),
//! also as a fraction of the control period. Each tick is timed on its own over a long walk
//! with every controller on; the plant that makes the sensor data is not timed.
//! Run with `cargo bench --bench control_tick`.

#[path = "../crates/loch-control/tests/common/mod.rs"]
mod plant;

use loch_control::{ControlConfig, Controller};
use loch_gait::{PhaseKind, PlannerConfig, WalkParams};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let dt = 0.005;
    let model = loch_model::nominal().expect("model");
    let params = WalkParams { step_length_m: 0.2, ..WalkParams::default() };
    let mut c =
        Controller::new(model.clone(), ControlConfig::default(), PlannerConfig::default(), params, dt, 0.0)
            .expect("controller");
    let mut plant = plant::Plant::new(model, *c.last_command(), params.step_width_m);
    c.walk(0.0, None, None).expect("walk");
    let ticks = 40_000u64;
    let warm_up = 2_000u64;
    let mut times_ns = Vec::with_capacity(ticks as usize);
    for k in 0..ticks {
        let t = k as f64 * dt;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (s, j) = plant.sense(t, dt, dsp);
        let start = Instant::now();
        let out = black_box(c.tick(black_box(t), &s, &j));
        let elapsed = start.elapsed();
        plant.apply(&out);
        assert!(out.status.fault.is_none(), "{:?}", out.status.fault);
        if k >= warm_up {
            times_ns.push(elapsed.as_nanos() as f64);
        }
    }
    times_ns.sort_by(f64::total_cmp);
    let q = |p: f64| times_ns[((times_ns.len() - 1) as f64 * p).round() as usize];
    let period_ns = dt * 1e9;
    println!("control_tick ({} ticks of walking, period {} ms)", times_ns.len(), dt * 1e3);
    for (name, v) in [("median", q(0.5)), ("p99", q(0.99)), ("p99.9", q(0.999)), ("max", q(1.0))] {
        println!("  {name:>6}: {:8.2} µs  ({:.4} % of the period)", v / 1e3, 100.0 * v / period_ns);
    }
}
