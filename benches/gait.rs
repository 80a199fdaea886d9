//! Hot paths of `loch-gait`: spline sampling, support polygon and margin, and the stability cost
//! of one walking cycle sampled at 1 kHz.
//!
//! Run with `cargo bench -p loch --bench gait`; the allocation columns must read 0.

use divan::{Bencher, black_box};
use loch_gait::nalgebra::{Vector2, Vector3, Vector6};
use loch_gait::spline::{CubicSpline, SspSpline};
use loch_gait::support::{PlanarPose, Sole, SupportPolygon};
use loch_gait::zmp::{CostAccumulator, PhaseCost, ZmpSamples, phase_cost};

#[global_allocator]
static ALLOC: divan::AllocProfiler = divan::AllocProfiler::system();

fn main() {
    divan::main();
}

/// Planner sample step: 1 kHz.
const DT_S: f64 = 1e-3;

/// Samples per phase in one cycle (DSP 0.7 s, SSP 0.9 s, DSP, SSP): 3.2 s = 3200 samples.
const PHASE_SAMPLES: [usize; 4] = [700, 900, 700, 900];

fn v6(a: [f64; 6]) -> Vector6<f64> {
    Vector6::from_column_slice(&a)
}

/// The swing foot of a 0.30 m step over a 0.05 m high via point (paper Phase 2, Eq 2).
fn ssp_swing() -> SspSpline {
    CubicSpline::new(
        [0.7, 1.15, 1.6],
        [
            v6([-0.3, 0.18, 0.0, 0.0, 0.0, 0.0]),
            v6([0.0, 0.18, 0.05, 0.0, 0.0, 0.0]),
            v6([0.3, 0.18, 0.0, 0.0, 0.0, 0.0]),
        ],
        Vector6::zeros(),
        Vector6::zeros(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// One spline sample (position, velocity, acceleration of the 6-vector), SSP with 3 knots.
#[divan::bench]
fn spline_sample_ssp(bencher: Bencher) {
    let spline = ssp_swing();
    let mut k = 0_u32;
    bencher.bench_local(|| {
        k = (k + 1) % 900;
        black_box(&spline).sample(black_box(0.7 + f64::from(k) * DT_S))
    });
}

/// One spline sample with 8 knots (binary search over 6 interior knots).
#[divan::bench]
fn spline_sample_8_knots(bencher: Bencher) {
    let times = [0.0, 0.2, 0.5, 0.7, 1.0, 1.2, 1.5, 1.6];
    let positions = times.map(|t: f64| v6([t, (3.0 * t).sin(), 0.85, 0.0, 0.1 * t, 0.0]));
    let spline = CubicSpline::new(times, positions, Vector6::zeros(), Vector6::zeros())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut k = 0_u32;
    bencher.bench_local(|| {
        k = (k + 1) % 1600;
        black_box(&spline).sample(black_box(f64::from(k) * DT_S))
    });
}

/// Building the SSP spline (validation and the C2 solve): once per phase.
#[divan::bench]
fn spline_build_ssp(bencher: Bencher) {
    let spline = ssp_swing();
    let (times, positions) = (*spline.times_s(), *spline.positions());
    bencher.bench_local(|| {
        CubicSpline::new(black_box(times), black_box(positions), Vector6::zeros(), Vector6::zeros())
    });
}

/// The double-support polygon: 8 sole corners and their convex hull.
#[divan::bench]
fn hull_double_support(bencher: Bencher) {
    let sole = Sole::new(0.24, 0.14).unwrap_or_else(|e| panic!("{e}"));
    let base = PlanarPose::default();
    let other = PlanarPose::new(0.3, 0.18, 0.1);
    bencher.bench_local(|| SupportPolygon::double_support(black_box(&sole), &base, &sole, black_box(&other)));
}

/// The ZMP margin: signed distance of one point to the 6-vertex double-support polygon.
#[divan::bench]
fn signed_distance_double_support(bencher: Bencher) {
    let sole = Sole::new(0.24, 0.14).unwrap_or_else(|e| panic!("{e}"));
    let polygon = SupportPolygon::double_support(
        &sole,
        &PlanarPose::default(),
        &sole,
        &PlanarPose::new(0.3, 0.18, 0.1),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let points = [Vector2::new(0.15, 0.09), Vector2::new(0.5, 0.0), Vector2::new(0.0, 0.0)];
    let mut k = 0;
    bencher.bench_local(|| {
        k = (k + 1) % points.len();
        black_box(&polygon).signed_distance_m(black_box(points[k]))
    });
}

/// Hull and one signed distance together, as when a phase's polygon is built on the fly.
#[divan::bench]
fn hull_and_signed_distance(bencher: Bencher) {
    let sole = Sole::new(0.24, 0.14).unwrap_or_else(|e| panic!("{e}"));
    let base = PlanarPose::default();
    let other = PlanarPose::new(0.3, 0.18, 0.1);
    bencher.bench_local(|| {
        SupportPolygon::double_support(black_box(&sole), &base, &sole, black_box(&other))
            .and_then(|p| p.signed_distance_m(black_box(Vector2::new(0.15, 0.09))))
    });
}

/// A COM trajectory for one cycle in the sole frame: forward progress, lateral sway between the
/// feet, constant height. Built once, outside the timed part.
fn cycle_com() -> Vec<Vector3<f64>> {
    let n: usize = PHASE_SAMPLES.iter().sum();
    (0..n)
        .map(|i| {
            let t = DT_S * i as f64;
            let sway = 0.09 * (std::f64::consts::PI * t / 1.6).sin();
            Vector3::new(0.1 * t, sway, 0.85)
        })
        .collect()
}

/// The cost of each phase of one cycle.
fn cycle_costs() -> [PhaseCost; 4] {
    let left = PhaseCost::double_support(Vector2::new(0.3, 0.18)).unwrap_or_else(|e| panic!("{e}"));
    let right = PhaseCost::double_support(Vector2::new(0.3, -0.18)).unwrap_or_else(|e| panic!("{e}"));
    [left, PhaseCost::single_support(), right, PhaseCost::single_support()]
}

/// J1 + J2 + J3 + J4 of one walking cycle, 3200 COM samples at 1 kHz: differentiation, ZMP and
/// trapezoid integration of each phase.
#[divan::bench]
fn cycle_cost_1khz(bencher: Bencher) {
    let com = cycle_com();
    let costs = cycle_costs();
    bencher.bench_local(|| {
        let mut start = 0;
        let mut total = 0.0;
        for (len, cost) in PHASE_SAMPLES.iter().zip(costs) {
            let phase = &black_box(&com)[start..start + len];
            total += phase_cost(phase, DT_S, cost).unwrap_or(f64::NAN);
            start += len;
        }
        total
    });
}

/// As `cycle_cost_1khz`, plus the smallest ZMP margin of each phase (signed distance to its
/// support polygon at every sample).
#[divan::bench]
fn cycle_cost_and_margin_1khz(bencher: Bencher) {
    let com = cycle_com();
    let costs = cycle_costs();
    let sole = Sole::new(0.24, 0.14).unwrap_or_else(|e| panic!("{e}"));
    let origin = PlanarPose::default();
    let dsp = SupportPolygon::double_support(&sole, &origin, &sole, &PlanarPose::new(0.3, 0.18, 0.0))
        .unwrap_or_else(|e| panic!("{e}"));
    let ssp = SupportPolygon::single_support(&sole, &origin).unwrap_or_else(|e| panic!("{e}"));
    let polygons = [dsp, ssp, dsp, ssp];
    bencher.bench_local(|| {
        let mut start = 0;
        let mut total = 0.0;
        let mut margin = f64::INFINITY;
        for ((len, cost), polygon) in PHASE_SAMPLES.iter().zip(costs).zip(&polygons) {
            let phase = &black_box(&com)[start..start + len];
            let Ok(mut acc) = CostAccumulator::new(cost, DT_S) else { return (f64::NAN, margin) };
            let Ok(zmps) = ZmpSamples::new(phase, DT_S) else { return (f64::NAN, margin) };
            for zmp in zmps {
                acc.push(zmp);
                margin = margin.min(polygon.signed_distance_m(zmp).unwrap_or(f64::NEG_INFINITY));
            }
            total += acc.value_m2_s();
            start += len;
        }
        (total, margin)
    });
}

/// A planner walking until stopped, run to just before the end of a steady phase 1.
fn planner_before_boundary() -> (loch_gait::GaitPlanner, f64) {
    let model = loch_model::nominal().expect("model");
    let limits = loch_gait::GaitLimits::from_model(&model);
    let mut p = loch_gait::GaitPlanner::new(
        limits,
        loch_gait::PlannerConfig::default(),
        loch_gait::WalkParams::default(),
        0.0,
    )
    .expect("planner");
    p.start_walk(0.0, None, None).expect("walk");
    let mut t = 0.0;
    let mut seen_one = false;
    loop {
        let s = p.sample(t);
        if s.phase == loch_gait::Phase::One {
            seen_one = true;
        }
        if seen_one && s.phase_duration_s - s.phase_time_s < 0.002 {
            return (p, s.t_s - s.phase_time_s + s.phase_duration_s + 0.0005);
        }
        t += 0.001;
    }
}

/// Planning one phase: the sample that crosses a phase boundary plans the next phase
/// (target at most 20 µs).
#[divan::bench]
fn plan_one_phase(bencher: Bencher) {
    let (planner, t_after) = planner_before_boundary();
    bencher
        .with_inputs(|| planner.clone())
        .bench_local_values(|mut p| black_box(p.sample(black_box(t_after))));
}

/// One control tick's worth of planning inside a phase: a sample of the current plan.
#[divan::bench]
fn plan_sample_in_phase(bencher: Bencher) {
    let (mut planner, t_after) = planner_before_boundary();
    planner.sample(t_after);
    bencher.bench_local(|| black_box(planner.sample(black_box(t_after + 0.1))));
}

/// One steady cycle (phases 1-4, 3.2 s) sampled at 1 kHz.
fn cycle_samples() -> (loch_model::RobotModel, Vec<loch_gait::GaitSample>) {
    let model = loch_model::nominal().expect("model");
    let (mut p, t0) = planner_before_boundary();
    let cycle = loch_gait::WalkParams::default().ssp_s * 2.0 + loch_gait::WalkParams::default().dsp_s * 2.0;
    let n = (cycle / 0.001).round() as usize;
    let samples = (0..n).map(|k| p.sample(t0 - 0.0005 + 0.7 + k as f64 * 0.001)).collect();
    (model, samples)
}

/// Evaluating J and the margin over one cycle sampled at 1 kHz from the planned poses: IK
/// of both legs, whole-body COM, support polygon, cart-table ZMP, J1..J4 and the margins
/// (target at most 2 ms).
#[divan::bench]
fn evaluate_cycle_1khz(bencher: Bencher) {
    let (model, samples) = cycle_samples();
    // The records' buffer is kept from one evaluation to the next, as a search loop would.
    let mut ticks = Vec::with_capacity(samples.len());
    bencher.bench_local(|| {
        ticks.clear();
        ticks.extend(samples.iter().map(|s| loch_gait::evaluate::tick_record(&model, s).expect("reachable")));
        black_box(loch_gait::evaluate::score(&model, &mut ticks, 0.001).expect("scored"))
    });
}

/// The per-sample half of [`evaluate_cycle_1khz`]: IK and centre of mass for 3200 samples.
#[divan::bench]
fn evaluate_cycle_records(bencher: Bencher) {
    let (model, samples) = cycle_samples();
    let mut ticks = Vec::with_capacity(samples.len());
    bencher.bench_local(|| {
        ticks.clear();
        ticks.extend(samples.iter().map(|s| loch_gait::evaluate::tick_record(&model, s).expect("reachable")));
        ticks.len()
    });
}
