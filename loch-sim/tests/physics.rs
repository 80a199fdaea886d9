//! The whole walk closed loop in rigid-body physics (MuJoCo), in lockstep: deterministic.
#![cfg(feature = "mujoco")]

use loch_control::{ControlConfig, LandingConfig};
use loch_gait::{PlannerConfig, WalkParams};
use loch_sim::{Engine, Floor, RunOptions, SimConfig, Summary, run};

fn options(engine: Engine, floor: Floor, params: WalkParams, steps: u32, on: bool) -> RunOptions {
    loch_sim::physics::install();
    RunOptions {
        steps,
        params,
        control: ControlConfig { balance: on, ..ControlConfig::default() },
        landing: LandingConfig { enabled: on, ..LandingConfig::default() },
        planner: PlannerConfig { imaginary_foot: on, ..PlannerConfig::default() },
        sim: SimConfig::default(),
        period_s: 0.005,
        floor,
        settle_s: 0.5,
        max_duration_s: 10.0 + 2.0 * f64::from(steps) * (params.ssp_s + params.dsp_s),
        actuation_delay_periods: 0,
        min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
        engine,
        urdf: loch_model::NOMINAL_URDF.to_string(),
    }
}

fn go(opts: &RunOptions) -> Summary {
    let model = loch_model::nominal().expect("model");
    let s = run(&model, opts, |_| {}).expect("runs");
    eprintln!("{:?} {}: {s:?}", opts.engine, opts.floor.name());
    s
}

/// A hump like the paper's (a raised block with a tilted top) `height_m` high at its centre.
fn hump(height_m: f64, roll_deg: f64, step_length_m: f64) -> Floor {
    let Floor::Hump { x0_m, x1_m, y0_m, y1_m, pitch_slope, .. } = Floor::paper_hump(step_length_m, 0.18)
    else {
        unreachable!("the paper's hump is a hump")
    };
    Floor::Hump { x0_m, x1_m, y0_m, y1_m, height_m, roll_slope: roll_deg.to_radians().tan(), pitch_slope }
}

#[test]
#[ignore = "a sweep, run by hand"]
fn sweep_the_smallest_hump_that_fells_the_open_loop_walk() {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for roll_deg in [0.0, 1.5, 3.0] {
        for mm in [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0] {
            let floor = hump(mm / 1000.0, roll_deg, params.step_length_m);
            let off = go(&options(Engine::Mujoco, floor.clone(), params, 6, false));
            let on = go(&options(Engine::Mujoco, floor, params, 6, true));
            println!(
                "hump {mm} mm, roll {roll_deg} deg: off fell {} ({:?}, tilt {:.1}), on fell {} ({} steps, tilt {:.1})",
                off.fell,
                off.fall_reason,
                off.max_trunk_tilt_deg,
                on.fell,
                on.steps_completed,
                on.max_trunk_tilt_deg
            );
        }
    }
}

/// The paper's two walks (Figs 8, 9: steps of 0.10 m and 0.30 m, SSP 0.9 s, DSP 0.7 s, four
/// steps) on the flat floor in physics: no fall, the pelvis covers the planned distance within
/// 5 %.
#[test]
fn the_papers_walks_on_the_flat_floor() {
    for step_length_m in [0.10, 0.30] {
        let params = WalkParams { step_length_m, ssp_s: 0.9, dsp_s: 0.7, ..WalkParams::default() };
        let s = go(&options(Engine::Mujoco, Floor::Flat, params, 4, true));
        assert!(!s.fell && s.fault.is_none() && s.steps_completed == 4, "{step_length_m} m: {s:?}");
        let ratio = s.pelvis_travel_m / s.planned_travel_m;
        assert!(
            (ratio - 1.0).abs() < 0.05,
            "{step_length_m} m: {} of {} m",
            s.pelvis_travel_m,
            s.planned_travel_m
        );
    }
}

/// Steps of 8 to 30 cm on the flat floor in physics, four each: the balance controller's
/// integral gain of before (0.5 1/s) rocks the robot heel to toe on its stance foot until it
/// falls, in the closing step, in several of them; the configured one (0.2 1/s) walks them all.
#[test]
fn flat_walks_do_not_rock_the_robot_over() {
    let mut fell_before = Vec::new();
    for step_length_m in [0.08, 0.09, 0.10, 0.11, 0.12, 0.14, 0.20, 0.25, 0.30] {
        let params = WalkParams { step_length_m, ..WalkParams::default() };
        let s = go(&options(Engine::Mujoco, Floor::Flat, params, 4, true));
        assert!(!s.fell && s.fault.is_none() && s.steps_completed == 4, "{step_length_m} m: {s:?}");
        let mut before = options(Engine::Mujoco, Floor::Flat, params, 4, true);
        before.control.balance_ki_per_s = 0.5;
        if go(&before).fell {
            fell_before.push(step_length_m);
        }
    }
    assert!(fell_before.len() >= 2, "with k_i 0.5 only {fell_before:?} fell");
}

/// A curved walk (0.1 rad a step to the left) in physics.
#[test]
fn a_curved_walk() {
    let params = WalkParams { step_length_m: 0.10, turn_rad: 0.1, ..WalkParams::default() };
    let s = go(&options(Engine::Mujoco, Floor::Flat, params, 6, true));
    assert!(!s.fell && s.fault.is_none() && s.steps_completed == 6, "{s:?}");
}

/// The `steps` floor (two 1 cm steps up) and the 3 degree slope, six steps each, in physics.
#[test]
fn steps_and_slope() {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for name in ["steps", "slope"] {
        let floor = Floor::by_name(name, params.step_length_m, params.step_width_m).expect("floor");
        let s = go(&options(Engine::Mujoco, floor, params, 6, true));
        assert!(!s.fell && s.fault.is_none() && s.steps_completed == 6, "{name}: {s:?}");
    }
}

/// A hump under the foot that takes the first step (1 cm, the paper's tilt, the landing heel
/// 2 cm over its back edge): the walk goes on over it in physics.
#[test]
fn starting_on_a_hump() {
    let (params, first, _) = start_stop_humps();
    let s = go(&options(Engine::Mujoco, first, params, 4, true));
    assert!(!s.fell && s.fault.is_none() && s.steps_completed == 4, "{s:?}");
}

/// A height map (2 cm cells) in both engines: all zeros walks as the flat floor does, and a
/// smooth 1 cm rise across the path (a Gaussian ridge 8 cm wide at x = 0.45 m, under the
/// third landing) is crossed.
#[test]
fn height_maps() {
    let map = |ridge_m: f64| {
        let (x0_m, y0_m, cell_m) = (-0.5, -0.6, 0.02);
        let heights_m = (0..126)
            .map(|i| {
                let x = x0_m + f64::from(i) * cell_m;
                let h = ridge_m * (-(x - 0.45f64).powi(2) / (2.0 * 0.08f64.powi(2))).exp();
                vec![if (0.2..0.7).contains(&x) { h } else { 0.0 }; 61]
            })
            .collect();
        Floor::HeightMap { x0_m, y0_m, cell_m, heights_m }
    };
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for engine in [Engine::Kinematic, Engine::Mujoco] {
        for (name, ridge_m) in [("zeros", 0.0), ("1 cm ridge", 0.01)] {
            let s = go(&options(engine, map(ridge_m), params, 6, true));
            assert!(!s.fell && s.fault.is_none() && s.steps_completed == 6, "{engine:?}, {name}: {s:?}");
        }
    }
}

/// Humps under the first left landing and under the closing right landing (either foot), in
/// both engines: the walk starts and stops on them without a fall or a safe stop. (Before the
/// balance's integral gain went to 0.2 1/s, the swing lifted first and two opposite corners
/// counted as firm contact, the kinematic engine's ZMP left the support polygon after the
/// landing on the first hump's edge, its closing foot went 7 mm into the last, and in physics
/// the closing landing on the last found no firm contact.)
#[test]
fn starting_and_stopping_on_a_hump() {
    for (engine, what, s) in stop_on_humps(|_| {}) {
        assert!(!s.fell && s.fault.is_none() && s.steps_completed == 4, "{engine:?}, {what}: {s:?}");
    }
}

/// A change to a run's options.
type Change = fn(&mut RunOptions);

fn stop_on_humps(f: Change) -> Vec<(Engine, &'static str, Summary)> {
    let (params, first, last) = start_stop_humps();
    [
        (Engine::Kinematic, "first", first),
        (Engine::Kinematic, "last", last.clone()),
        (Engine::Mujoco, "last", last),
    ]
    .into_iter()
    .map(|(engine, what, floor)| {
        let mut opts = options(engine, floor, params, 4, true);
        opts.sim.contact = loch_sim::ContactModel::Planned;
        f(&mut opts);
        (engine, what, go(&opts))
    })
    .collect()
}

#[test]
#[ignore = "a sweep, run by hand: what the start and stop on humps needs"]
fn sweep_the_start_and_stop_on_humps() {
    let variants: [(&str, Change); 4] = [
        ("as configured", |_| {}),
        ("ki 0.5", |o| o.control.balance_ki_per_s = 0.5),
        ("no lift", |o| o.planner.swing_lift_fraction = 0.0),
        ("no diagonal contact", |o| o.landing.contact_load_n = 0.0),
    ];
    for (name, f) in variants {
        for (engine, what, s) in stop_on_humps(f) {
            println!(
                "{name}, {engine:?}, {what}: fell {} steps {} fault {:?} fall {:?}",
                s.fell, s.steps_completed, s.fault, s.fall_reason
            );
        }
    }
}

/// 0.25 m steps, a hump under the first left landing and one under the closing right landing.
fn start_stop_humps() -> (WalkParams, Floor, Floor) {
    let params = WalkParams { step_length_m: 0.25, ..WalkParams::default() };
    let l = params.step_length_m;
    // The left foot lands at 1 and 3 step lengths, the right closes at 3: humps 1 cm high with
    // the paper's tilt under those soles (0.24 m long, the ankle 0.12 m from either end); the
    // first starts 3 cm in front of the left toe at the start.
    let tilted = |x: f64, y0_m: f64, y1_m: f64, roll_slope: f64| Floor::Hump {
        x0_m: (x - 0.125).max(0.15),
        x1_m: x + 0.14,
        y0_m,
        y1_m,
        height_m: 0.01,
        roll_slope,
        pitch_slope: 1.0f64.to_radians().tan(),
    };
    let roll = 3.0f64.to_radians().tan();
    (params, tilted(l, 0.0, 0.21, roll), tilted(3.0 * l, -0.21, 0.0, -roll))
}

/// The paper's hump, and the smallest hump found on which the walk without the controllers
/// falls (2 mm with the paper's tilt; the sweep above): with balance, landing and the
/// imaginary foot on, the walk crosses both; with all three off it falls on both. On the
/// paper's hump the landing controller and the imaginary-foot re-plan are the ones needed:
/// without either the walk falls; without balance it crosses.
#[test]
fn the_hump_needs_the_controllers() {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for (name, floor) in [("paper's", Floor::paper_hump(0.15, 0.18)), ("2 mm", hump(0.002, 3.0, 0.15))] {
        let on = go(&options(Engine::Mujoco, floor.clone(), params, 6, true));
        assert!(!on.fell && on.fault.is_none() && on.steps_completed == 6, "{name}, controllers on: {on:?}");
        let off = go(&options(Engine::Mujoco, floor, params, 6, false));
        assert!(off.fell, "{name}, controllers off: {off:?}");
        assert!(off.fall_reason.as_deref().is_some_and(|r| r.contains("tilted")), "{off:?}");
    }
    let paper = |f: &dyn Fn(&mut RunOptions)| {
        let mut o = options(Engine::Mujoco, Floor::paper_hump(0.15, 0.18), params, 6, true);
        f(&mut o);
        go(&o)
    };
    assert!(paper(&|o| o.landing.enabled = false).fell, "without the landing controller");
    assert!(paper(&|o| o.planner.imaginary_foot = false).fell, "without the imaginary foot");
    let s = paper(&|o| o.control.balance = false);
    assert!(!s.fell && s.steps_completed == 6, "without balance: {s:?}");
}

#[test]
#[ignore = "a sweep, run by hand"]
fn sweep_servo_gains_on_the_long_walk() {
    let params = WalkParams { step_length_m: 0.30, ssp_s: 0.9, dsp_s: 0.7, ..WalkParams::default() };
    for kp in [5000.0, 20000.0, 60000.0] {
        for kv in [100.0, 300.0, 1000.0] {
            for lag in [0.0, 0.01] {
                let mut o = options(Engine::Mujoco, Floor::Flat, params, 4, true);
                o.sim.mujoco.servo_kp_nm_per_rad = kp;
                o.sim.mujoco.servo_kv_nms_per_rad = kv;
                o.sim.drive_lag_s = lag;
                let s = go(&o);
                println!(
                    "kp {kp} kv {kv} lag {lag}: fell {} steps {} tilt {:.1} travel {:.3}/{:.3} fault {:?}",
                    s.fell,
                    s.steps_completed,
                    s.max_trunk_tilt_deg,
                    s.pelvis_travel_m,
                    s.planned_travel_m,
                    s.fault
                );
            }
        }
    }
}

/// A change to the landing's configuration.
type Variant = fn(&mut LandingConfig);

#[test]
#[ignore = "a sweep, run by hand: the landing's special cases in physics"]
fn sweep_the_landing_special_cases() {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    let approach = LandingConfig { approach_m: 0.02, descent_m_s: 0.04, ..LandingConfig::default() };
    for in_flight in [0u32, 12] {
        for (name, landing) in [("no approach", LandingConfig::default()), ("approach", approach)] {
            let variants: [(&str, Variant); 6] = [
                ("all", |_| {}),
                ("no diagonal contact", |c| c.contact_load_n = 0.0),
                ("no touch hold", |c| c.touch_hold = false),
                ("gains unscaled", |c| c.latency_ref_s = 1.0),
                ("lead unbounded", |c| c.lead_m = 0.05),
                ("press 0.1", |c| c.press_m_s = 0.1),
            ];
            for (what, f) in variants {
                let mut o = options(Engine::Mujoco, Floor::paper_hump(0.15, 0.18), params, 6, true);
                o.landing = LandingConfig { fraction: 0.55, ..landing };
                f(&mut o.landing);
                o.actuation_delay_periods = in_flight;
                let s = go(&o);
                println!(
                    "in flight {in_flight}, {name}, {what}: fell {} steps {} tilt {:.1} pen {:.1} mm fault {:?}",
                    s.fell,
                    s.steps_completed,
                    s.max_trunk_tilt_deg,
                    s.max_penetration_m * 1e3,
                    s.fault
                );
            }
        }
    }
}

#[test]
#[ignore = "a sweep, run by hand: how long the swing foot lifts before it moves, in physics"]
fn sweep_the_swing_lift() {
    let walks = [
        ("paper 0.10", Floor::Flat, WalkParams { step_length_m: 0.10, ..WalkParams::default() }, 4),
        ("paper 0.30", Floor::Flat, WalkParams { step_length_m: 0.30, ..WalkParams::default() }, 4),
        (
            "curved",
            Floor::Flat,
            WalkParams { step_length_m: 0.10, turn_rad: 0.1, ..WalkParams::default() },
            6,
        ),
        (
            "hump",
            Floor::paper_hump(0.15, 0.18),
            WalkParams { step_length_m: 0.15, ..WalkParams::default() },
            6,
        ),
        (
            "steps",
            Floor::by_name("steps", 0.15, 0.18).expect("floor"),
            WalkParams { step_length_m: 0.15, ..WalkParams::default() },
            6,
        ),
    ];
    for lift in [0.0, 0.05, 0.1, 0.15, 0.2] {
        for (name, floor, params, steps) in &walks {
            for engine in [Engine::Kinematic, Engine::Mujoco] {
                let mut o = options(engine, floor.clone(), *params, *steps, true);
                o.planner.swing_lift_fraction = lift;
                let s = go(&o);
                println!(
                    "lift {lift}, {name}, {engine:?}: fell {} steps {} tilt {:.1} pen {:.1} mm travel {:.3}/{:.3} fault {:?}",
                    s.fell,
                    s.steps_completed,
                    s.max_trunk_tilt_deg,
                    s.max_penetration_m * 1e3,
                    s.pelvis_travel_m,
                    s.planned_travel_m,
                    s.fault
                );
            }
        }
    }
}

#[test]
#[ignore = "a sweep, run by hand: the balance gains against every floor, in both engines"]
fn sweep_the_balance_gains() {
    let variants: [(&str, Change); 10] = [
        ("as configured", |_| {}),
        ("no diagonal contact", |o| o.landing.contact_load_n = 0.0),
        ("ki 0.5 (kp 0.005)", |o| o.control.balance_ki_per_s = 0.5),
        ("balance off", |o| o.control.balance = false),
        ("ki 0", |o| o.control.balance_ki_per_s = 0.0),
        ("ki 0.1", |o| o.control.balance_ki_per_s = 0.1),
        ("ki 0.2", |o| o.control.balance_ki_per_s = 0.2),
        ("ki 0.3", |o| o.control.balance_ki_per_s = 0.3),
        ("kp 0.0075 ki 0.5", |o| {
            o.control.balance_kp = 0.0075;
            o.control.balance_ki_per_s = 0.5;
        }),
        ("kp 0.0075 ki 0", |o| {
            o.control.balance_kp = 0.0075;
            o.control.balance_ki_per_s = 0.0;
        }),
    ];
    let mut walks: Vec<(String, Floor, WalkParams, u32)> =
        [0.08, 0.09, 0.10, 0.11, 0.12, 0.14, 0.20, 0.25, 0.30]
            .into_iter()
            .map(|l| {
                (
                    format!("flat {l}"),
                    Floor::Flat,
                    WalkParams { step_length_m: l, ..WalkParams::default() },
                    4,
                )
            })
            .collect();
    let p15 = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    for name in ["hump", "steps", "slope"] {
        walks.push((name.into(), Floor::by_name(name, 0.15, 0.18).expect("floor"), p15, 6));
    }
    walks.push(("hump 2 mm".into(), hump(0.002, 3.0, 0.15), p15, 6));
    walks.push(("curved".into(), Floor::Flat, WalkParams { turn_rad: 0.1, ..WalkParams::default() }, 6));
    for (name, f) in variants {
        for engine in [Engine::Kinematic, Engine::Mujoco] {
            let mut falls = Vec::new();
            for (walk, floor, params, steps) in &walks {
                let mut o = options(engine, floor.clone(), *params, *steps, true);
                f(&mut o);
                let s = go(&o);
                if s.fell || s.fault.is_some() || s.steps_completed != *steps {
                    falls.push(walk.clone());
                }
            }
            println!(
                "variant {name}, {engine:?}: {} of {} fell or stopped: {falls:?}",
                falls.len(),
                walks.len()
            );
        }
    }
}

#[test]
#[ignore = "diagnosis"]
fn diagnose() {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    let o = options(Engine::Mujoco, hump(0.002, 3.0, 0.15), params, 6, true);
    let model = loch_model::nominal().expect("model");
    let mut k = 0;
    let s = run(&model, &o, |log| {
        k += 1;
        let st = &log.output.status;
        if k % 4 == 0 && st.landing_active {
            println!(
                "t {:.2} {:?} prog {:.2} sole L {:?} R {:?} rpy {:.3?} land {:.3?}",
                log.t_s,
                st.phase,
                st.phase_progress,
                log.sensor.sole_n[0].map(|v| v.round()),
                log.sensor.sole_n[1].map(|v| v.round()),
                log.sensor.gyro_rpy_rad,
                st.landing_rad,
            );
        }
    })
    .expect("runs");
    println!("{s:?}");
}
