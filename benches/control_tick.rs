//! One control tick while walking: median (target at most 10 µs) and p99 (at most 25 µs),
//! also as a fraction of the control period. Each tick is timed on its own over a long walk
//! with every controller on; the plant that makes the sensor data is not timed.
//! The checks of walk requests (the cart-table evaluation of the next swings, which the
//! planner daemon runs between two ticks) are timed beside it: before a 4-step walk from
//! standing, and before a change of parameters while walking, one every 100 ticks of the same
//! walk, so the ticks' percentiles are those of a walk that takes requests.
//! Run with `cargo bench --bench control_tick`.

#[path = "../crates/loch-control/tests/common/mod.rs"]
mod plant;

use loch_control::{ControlConfig, Controller, LandingConfig};
use loch_gait::{PhaseKind, PlannerConfig, WalkParams};
use std::hint::black_box;
use std::time::Instant;

/// What one walk of 40 000 ticks measured.
struct Walk {
    ticks_ns: Vec<f64>,
    start_checks_ns: Vec<f64>,
    change_checks_ns: Vec<f64>,
    loop_max_ns: f64,
}

/// The walk, with a parameter change every `change_every` ticks (0: none).
fn walk(change_every: u64) -> Walk {
    let dt = 0.005;
    let model = loch_model::nominal().expect("model");
    let params = WalkParams { step_length_m: 0.2, ..WalkParams::default() };
    let mut c = Controller::new(
        model.clone(),
        ControlConfig::default(),
        LandingConfig::default(),
        PlannerConfig::default(),
        params,
        dt,
        0.0,
    )
    .expect("controller");
    let mut plant = plant::Plant::new(model, *c.last_command(), params.step_width_m);
    let mut start_checks_ns = Vec::new();
    for _ in 0..50 {
        let start = Instant::now();
        black_box(c.check_walk(0.0, Some(4), None)).expect("stable");
        start_checks_ns.push(start.elapsed().as_nanos() as f64);
    }
    c.walk(0.0, None, None).expect("walk");
    let ticks = 40_000u64;
    let warm_up = 2_000u64;
    let mut ticks_ns = Vec::with_capacity(ticks as usize);
    let mut change_checks_ns = Vec::new();
    let mut loop_max_ns = 0.0f64;
    for k in 0..ticks {
        let t = k as f64 * dt;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (s, j) = plant.sense(t, dt, dsp);
        let mut request_ns = 0.0;
        if change_every > 0 && k % change_every == change_every / 2 {
            let start = Instant::now();
            black_box(c.set_params(t, params)).expect("stable change");
            request_ns = start.elapsed().as_nanos() as f64;
            change_checks_ns.push(request_ns);
        }
        let start = Instant::now();
        let out = black_box(c.tick(black_box(t), &s, &j));
        let elapsed = start.elapsed();
        plant.apply(&out);
        assert!(out.status.fault.is_none(), "{:?}", out.status.fault);
        if k >= warm_up {
            ticks_ns.push(elapsed.as_nanos() as f64);
            loop_max_ns = loop_max_ns.max(request_ns + elapsed.as_nanos() as f64);
        }
    }
    Walk { ticks_ns, start_checks_ns, change_checks_ns, loop_max_ns }
}

fn main() {
    let period_ns = 0.005 * 1e9;
    let quiet = walk(0);
    let mut requests = walk(100);
    let mut ticks = quiet.ticks_ns;
    println!("control_tick ({} ticks of walking, period 5 ms)", ticks.len());
    print_quantiles(&mut ticks, period_ns, &["median", "p99", "p99.9", "max"]);
    println!("control_tick, the same walk with a parameter change every 100 ticks");
    print_quantiles(&mut requests.ticks_ns, period_ns, &["median", "p99", "p99.9", "max"]);
    println!("walk check from standing, 4 steps ({} checks)", requests.start_checks_ns.len());
    print_quantiles(&mut requests.start_checks_ns, period_ns, &["median", "max"]);
    println!("parameter-change check while walking ({} checks)", requests.change_checks_ns.len());
    print_quantiles(&mut requests.change_checks_ns, period_ns, &["median", "max"]);
    println!(
        "  longest request + tick: {:.2} µs ({:.2} % of the period)",
        requests.loop_max_ns / 1e3,
        100.0 * requests.loop_max_ns / period_ns
    );
}

fn print_quantiles(times_ns: &mut [f64], period_ns: f64, names: &[&str]) {
    times_ns.sort_by(f64::total_cmp);
    let q = |p: f64| times_ns[((times_ns.len() - 1) as f64 * p).round() as usize];
    for name in names {
        let p = match *name {
            "median" => 0.5,
            "p99" => 0.99,
            "p99.9" => 0.999,
            _ => 1.0,
        };
        let v = q(p);
        println!("  {name:>6}: {:8.2} µs  ({:.4} % of the period)", v / 1e3, 100.0 * v / period_ns);
    }
}
