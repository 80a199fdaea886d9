//! The control tick with a kinematic plant: walking, balance, landing on a slope, faults,
//! determinism.

mod common;

use common::{Floor, Plant};
use loch_control::{ControlConfig, ControlOutput, ControlState, Controller, Fault, LandingConfig};
use loch_gait::{PhaseKind, PlannerConfig, WalkParams};
use loch_model::Side;
use nalgebra::Vector3;

const DT: f64 = 0.005;

fn setup(config: ControlConfig) -> (Controller, Plant) {
    setup_with(config, LandingConfig::default())
}

fn setup_with(config: ControlConfig, landing: LandingConfig) -> (Controller, Plant) {
    let model = loch_model::nominal().expect("model");
    let params = WalkParams::default();
    let c = Controller::new(model.clone(), config, landing, PlannerConfig::default(), params, DT, 0.0)
        .expect("controller");
    let plant = Plant::new(model, *c.last_command(), params.step_width_m);
    (c, plant)
}

/// One closed-loop tick at tick index `k`.
fn step(c: &mut Controller, plant: &mut Plant, k: u64) -> ControlOutput {
    let t = k as f64 * DT;
    let dsp = c.status().phase.kind() == PhaseKind::Dsp;
    let (s, j) = plant.sense(t, DT, dsp);
    let out = c.tick(t, &s, &j);
    plant.apply(&out);
    out
}

#[test]
fn walks_and_stops_with_every_controller_on() {
    let (mut c, mut plant) = setup(ControlConfig::default());
    let mut k = 0;
    for _ in 0..100 {
        step(&mut c, &mut plant, k);
        k += 1;
    }
    c.walk(k as f64 * DT, Some(4), None).expect("walk");
    let mut last = None;
    for _ in 0..4000 {
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert!(out.q.iter().all(|v| v.is_finite()));
        assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
        last = Some(out);
        if out.status.state == ControlState::Standing && out.status.steps_done == 4 {
            break;
        }
    }
    let last = last.expect("ticks");
    assert_eq!(last.status.state, ControlState::Standing);
    assert_eq!(last.status.steps_done, 4);
    assert!(plant.max_penetration_m < 0.005, "foot {} m into the floor", plant.max_penetration_m);
    let advance =
        (plant.w_from_foot(Side::Left).translation.x + plant.w_from_foot(Side::Right).translation.x) / 2.0;
    assert!((advance - 3.0 * WalkParams::default().step_length_m).abs() < 0.01, "advance {advance}");
}

#[test]
fn balance_removes_a_constant_model_offset() {
    for balance in [true, false] {
        // A faster integral than the configured 0.2 1/s (5 s a time constant), so that the
        // offset is gone within the run.
        let config = ControlConfig { balance, balance_ki_per_s: 0.5, ..ControlConfig::default() };
        let (mut c, mut plant) = setup(config);
        // The real centre of mass sits 2 cm ahead of and 1 cm left of the model's.
        plant.com_offset_m = Vector3::new(0.02, 0.01, 0.0);
        let mut errors = Vec::new();
        for k in 0..4000 {
            let out = step(&mut c, &mut plant, k);
            assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
            errors.push((out.status.zmp_ref_m - out.status.zmp_meas_m).norm());
        }
        let steady = errors[3000..].iter().copied().fold(0.0, f64::max);
        if balance {
            assert!(steady < 1e-4, "steady-state ZMP error {steady} m with the balance controller");
            assert!(c.status().balance_offset_m.x < -0.015, "{:?}", c.status().balance_offset_m);
        } else {
            assert!((steady - 0.02236).abs() < 1e-3, "without it the offset stays: {steady}");
        }
    }
}

#[test]
fn balance_anti_windup() {
    let config =
        ControlConfig { balance_max_offset_m: 0.02, balance_ki_per_s: 0.5, ..ControlConfig::default() };
    let (mut c, mut plant) = setup(config);
    // An offset larger than the controller may correct: the output saturates, the integral
    // does not wind up beyond the bound.
    plant.com_offset_m = Vector3::new(0.05, 0.0, 0.0);
    let mut k = 0;
    for _ in 0..3000 {
        step(&mut c, &mut plant, k);
        k += 1;
    }
    let sat = c.status().balance_offset_m.x;
    assert!((sat + 0.02).abs() < 1e-3, "saturated at the bound: {sat}");
    // Remove the offset: without windup the correction leaves the bound at once and the
    // error is back under 1 mm within 5 s.
    let mut recovered = None;
    for n in 0..3000 {
        // The mismatch goes away smoothly over 2 s (a step would be an impossible COM jump).
        let s = f64::from(n.min(400)) / 400.0;
        plant.com_offset_m = Vector3::new(0.05 * 0.5 * (1.0 + (std::f64::consts::PI * s).cos()), 0.0, 0.0);
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
        if recovered.is_none() && (out.status.zmp_ref_m - out.status.zmp_meas_m).norm() < 1e-3 && n > 400 {
            recovered = Some(n);
        }
    }
    let n = recovered.expect("recovers");
    // From the end of the ramp, ki = 0.5/s: about three time constants and the filter; a
    // wound-up integral would first have to unwind its excess.
    assert!((n as f64) * DT < 2.0 + 9.0, "took {} s", n as f64 * DT);
}

#[test]
fn lands_flat_on_a_five_degree_slope() {
    let (mut c, mut plant) = setup(ControlConfig::default());
    // The floor under the first landing (the left foot, 0.30 m ahead) is a plane rising
    // 5 degrees forward, level with the flat floor under the landing ankle.
    let params = WalkParams { step_length_m: 0.30, ..WalkParams::default() };
    let land = nalgebra::Vector2::new(params.step_length_m, params.step_width_m / 2.0);
    let slope = 5.0f64.to_radians().tan();
    plant.floor = Floor { from_x_m: 0.15, origin_m: land, slope: nalgebra::Vector2::new(slope, 0.0) };
    let floor_at = plant.floor.height_m(land.x, land.y);
    c.set_params(0.0, params).expect("params");
    c.walk(0.0, Some(2), None).expect("walk");
    let mut k = 0;
    let mut landed = None;
    while k < 2000 {
        let before = c.status().phase;
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
        if before == loch_gait::Phase::Two && out.status.phase == loch_gait::Phase::Three {
            landed = Some(out);
            break;
        }
    }
    let out = landed.expect("the left foot landed");
    // Landing ended on contact, not on a timeout: the phase changed while the landing
    // controller was active (the last tick of phase 2 saw contact).
    let lf = plant.w_from_foot(Side::Left);
    let rpy = loch_model::rpy_from_rot(&lf.rotation.to_rotation_matrix());
    let tilt_deg = -rpy.pitch_rad.to_degrees();
    assert!((tilt_deg - 5.0).abs() < 1.0, "sole at {tilt_deg} degrees on a 5 degree slope");
    assert!(rpy.roll_rad.abs().to_degrees() < 1.0);
    assert!(plant.max_penetration_m < 0.005, "{} m into the floor", plant.max_penetration_m);
    assert!((lf.translation.z - c.model().sole(Side::Left).ankle_height_m() - floor_at).abs() < 0.01);
    // The next phase starts from the landed pose: the base foot of phase 3 is where the
    // plant's left foot is, and it does not move in the following ticks.
    assert_eq!(out.status.phase.base(), Side::Left);
    let held = plant.w_from_foot(Side::Left);
    for _ in 0..50 {
        step(&mut c, &mut plant, k);
        k += 1;
    }
    let after = plant.w_from_foot(Side::Left);
    assert!((held.translation.vector - after.translation.vector).norm() < 1e-9);
}

fn run_until_fault(
    mut corrupt: impl FnMut(&mut loch_control::SensorSample, &mut loch_control::JointFeedback, u64),
) -> (Vec<ControlOutput>, Controller) {
    let (mut c, mut plant) = setup(ControlConfig::default());
    c.walk(0.0, None, None).expect("walk");
    let mut outs = Vec::new();
    for k in 0..800u64 {
        let t = k as f64 * DT;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (mut s, mut j) = plant.sense(t, DT, dsp);
        corrupt(&mut s, &mut j, k);
        let out = c.tick(t, &s, &j);
        plant.apply(&out);
        outs.push(out);
    }
    (outs, c)
}

fn assert_safe_stop(outs: &[ControlOutput], at: usize, expected: impl Fn(&Fault) -> bool) {
    assert_ne!(outs[at - 1].status.state, ControlState::Fault);
    let f = outs[at].status.fault.expect("fault reported");
    assert!(expected(&f), "{f:?}");
    for o in &outs[at..] {
        assert_eq!(o.status.state, ControlState::Fault);
        // Hold the last valid posture, exactly.
        assert_eq!(o.q, outs[at - 1].q);
    }
}

#[test]
fn each_fault_ends_in_the_safe_stop() {
    let at = 500u64;
    let (outs, mut c) = run_until_fault(|s, _, k| {
        if k >= at {
            s.t_s = at as f64 * DT - 1.0;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::StaleSensor { .. }));
    assert!(c.walk(5.0, Some(2), None).is_err(), "no walk while in safe stop");
    c.clear_fault(5.0).expect("clears");

    let (outs, _) = run_until_fault(|s, _, k| {
        if k == at {
            s.ft[0][2] = f64::NAN;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::InvalidSensor { field: "ft.fz", .. }));

    let (outs, _) = run_until_fault(|s, _, k| {
        if k == at {
            s.sole_n[1][2] = 1e7;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::InvalidSensor { field: "sole", .. }));

    let (outs, _) = run_until_fault(|_, j, k| {
        if k >= at {
            j.fault_code[3] = 0x8130;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::DriveFault { joint: 3, code: 0x8130 }));

    let (outs, _) = run_until_fault(|_, j, k| {
        if k >= at {
            j.q[7] = f64::INFINITY;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::InvalidJointState { .. }));

    let (outs, _) = run_until_fault(|s, _, k| {
        if k >= at {
            s.gyro_rpy_rad[0] = 0.6;
        }
    });
    assert_safe_stop(&outs, at as usize, |f| matches!(f, Fault::Tilt { .. }));

    // No floor where the foot comes down (a hole): the landing never finds contact.
    let (mut c, mut plant) = setup(ControlConfig::default());
    c.walk(0.0, Some(3), None).expect("walk");
    let mut fault = None;
    for k in 0..2000 {
        // The swing sole never meets anything.
        let t = k as f64 * DT;
        let dsp = c.status().phase.kind() == PhaseKind::Dsp;
        let (mut s, j) = plant.sense(t, DT, dsp);
        if !dsp {
            let swing = c.status().phase.base().other().index();
            s.sole_n[swing] = [0.0; 4];
            s.ft[swing] = nalgebra::Vector6::zeros();
        }
        let out = c.tick(t, &s, &j);
        plant.apply(&out);
        if out.status.state == ControlState::Fault {
            fault = out.status.fault;
            break;
        }
    }
    assert!(matches!(fault, Some(Fault::NoContact { .. })), "{fault:?}");
}

#[test]
fn ik_failure_is_refused_at_the_edge_or_a_safe_stop_in_the_tick() {
    // A robot whose knees bend at most 1 rad: it stands with the pelvis high, but lifting the
    // swing foot by 8 cm needs more knee than it has: the check refuses the walk.
    let urdf = loch_model::NOMINAL_URDF.replace(
        r#"<limit lower="0.0" upper="2.3" effort="250" velocity="8.0"/>"#,
        r#"<limit lower="0.0" upper="1.0" effort="250" velocity="8.0"/>"#,
    );
    let model = loch_model::RobotModel::from_urdf_str(&urdf, "stiff-knees.urdf").expect("loads");
    let params = WalkParams { pelvis_height_m: 0.76, step_height_m: 0.08, ..WalkParams::default() };
    let mut c = Controller::new(
        model,
        ControlConfig::default(),
        LandingConfig::default(),
        PlannerConfig::default(),
        params,
        DT,
        0.0,
    )
    .expect("stands");
    let err = c.walk(0.0, Some(2), None).expect_err("unreachable");
    assert!(
        matches!(
            err,
            loch_control::ControlError::Gait(loch_gait::GaitError::Unreachable {
                ik: loch_model::IkError::JointLimit { joint: 3 | 9, .. },
                ..
            })
        ),
        "{err}"
    );
    assert_eq!(c.status().state, ControlState::Standing);

    // A pose the plan reaches and the tick does not: a hole 8 cm deep under the first
    // landing, into which the swing foot goes on down looking for the floor until the leg,
    // under a high pelvis, no longer reaches.
    let model = loch_model::nominal().expect("model");
    let params = WalkParams { pelvis_height_m: 0.80, ..WalkParams::default() };
    let landing = LandingConfig { max_extra_m: 0.1, ..LandingConfig::default() };
    let mut c = Controller::new(
        model.clone(),
        ControlConfig::default(),
        landing,
        PlannerConfig::default(),
        params,
        DT,
        0.0,
    )
    .expect("stands");
    let mut plant = Plant::new(model, *c.last_command(), params.step_width_m);
    let land = nalgebra::Vector2::new(params.step_length_m, params.step_width_m / 2.0);
    plant.floor = Floor {
        from_x_m: 0.15,
        origin_m: land + nalgebra::Vector2::new(0.0, 800.0),
        slope: nalgebra::Vector2::new(0.0, 1e-4),
    };
    c.walk(0.0, Some(2), None).expect("walk");
    let mut outs = Vec::new();
    for k in 0..2000 {
        let out = step(&mut c, &mut plant, k);
        outs.push(out);
        if out.status.state == ControlState::Fault {
            break;
        }
    }
    let at = outs.len() - 1;
    assert!(matches!(outs[at].status.fault, Some(Fault::Ik(_))), "{:?}", outs[at].status.fault);
    assert_eq!(outs[at].q, outs[at - 1].q, "holds the last valid posture");
}

#[test]
fn same_inputs_give_bit_identical_outputs() {
    let run = || {
        let (mut c, mut plant) = setup(ControlConfig::default());
        plant.com_offset_m = Vector3::new(0.01, -0.005, 0.0);
        c.walk(0.0, Some(3), None).expect("walk");
        (0..1500).map(|k| step(&mut c, &mut plant, k)).collect::<Vec<_>>()
    };
    let (a, b) = (run(), run());
    for (x, y) in a.iter().zip(&b) {
        for k in 0..14 {
            assert_eq!(x.q[k].to_bits(), y.q[k].to_bits());
        }
        assert_eq!(x.status.zmp_meas_m.x.to_bits(), y.status.zmp_meas_m.x.to_bits());
    }
}

#[test]
fn controllers_can_be_switched_off() {
    let config = ControlConfig { balance: false, ..ControlConfig::default() };
    let (mut c, mut plant) = setup_with(config, LandingConfig { enabled: false, ..LandingConfig::default() });
    c.walk(0.0, Some(2), None).expect("walk");
    let mut k = 0;
    loop {
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert!(!out.status.landing_active && out.status.balance_offset_m == nalgebra::Vector2::zeros());
        if out.status.state == ControlState::Standing && out.status.steps_done == 2 {
            break;
        }
        assert!(k < 4000);
    }
}

/// Behind an actuation path that holds 80 ms of commands, a landing that waits for contact
/// past its planned end is never commanded more than `[landing] lead_m` below where the plant's
/// foot is; unbounded, the commands run 0.08 s x 0.05 m/s = 4 mm ahead of it.
#[test]
fn behind_a_slow_actuation_path_a_late_landing_is_not_driven_far_below_the_foot() {
    const IN_FLIGHT: usize = 16;
    let run = |lead_m: f64| -> (f64, u32) {
        let (mut c, mut plant) =
            setup_with(ControlConfig::default(), LandingConfig { lead_m, ..LandingConfig::default() });
        let model = c.model().clone();
        c.walk(0.0, Some(2), None).expect("walk");
        let relative_z = |q: &loch_model::JointVector, base: Side| {
            let pv_from_base = model.leg_fk(base, &loch_model::leg_angles(q, base));
            let pv_from_swing = model.leg_fk(base.other(), &loch_model::leg_angles(q, base.other()));
            (pv_from_base.inverse() * pv_from_swing).translation.z
        };
        let mut in_flight = std::collections::VecDeque::new();
        let mut applied_dsp = true;
        let mut deepest_lead_m = 0.0f64;
        let mut steps = 0;
        for k in 0..1600u64 {
            let t = k as f64 * DT;
            let (s, j) = plant.sense(t, DT, applied_dsp);
            let out = c.tick(t, &s, &j);
            steps = out.status.steps_done;
            let base = out.status.phase.base();
            let commanded_z = relative_z(&out.q, base);
            if out.status.landing_active && commanded_z < -0.0005 {
                deepest_lead_m = deepest_lead_m.max(relative_z(&plant.q, base) - commanded_z);
            }
            in_flight.push_back(out);
            if in_flight.len() > IN_FLIGHT
                && let Some(applied) = in_flight.pop_front()
            {
                applied_dsp = applied.status.phase.kind() == PhaseKind::Dsp;
                plant.apply(&applied);
            }
        }
        (deepest_lead_m, steps)
    };
    let (bounded_m, steps) = run(LandingConfig::default().lead_m);
    assert!(steps >= 1, "no landing");
    assert!(bounded_m <= LandingConfig::default().lead_m + 1e-6, "{bounded_m} m ahead");
    let (unbounded_m, _) = run(0.05);
    assert!(unbounded_m > 0.003, "{unbounded_m} m ahead without the bound");
}

/// The first left landing of a walk with `in_flight` commands between the controller and the
/// plant (the actuation buffer), on a floor whose part under that landing is the paper's
/// hump-like top: 1 cm above the plan at the foot's centre and tilted 3 degrees across it, so
/// the outer edge meets it first, 14 mm early. Returns the deepest any sole point went into
/// the floor and whether the landing ended on contact without a fault.
fn land_early_behind(in_flight: usize, landing: LandingConfig) -> (f64, bool) {
    let model = loch_model::nominal().expect("model");
    // 0.27 m steps: with the 2 cm landing approach, the planner refuses 0.30 m steps as not
    // stable (the approach leaves less time for the swing forward); and, as the lift before the
    // swing moves forward would leave still less, this landing is measured with the swing
    // moving forward at once (the walks of loch-sim's tests land with the lift).
    let params = WalkParams { step_length_m: 0.27, ..WalkParams::default() };
    let mut c = Controller::new(
        model.clone(),
        ControlConfig::default(),
        landing,
        PlannerConfig { swing_lift_fraction: 0.0, ..PlannerConfig::default() },
        params,
        DT,
        0.0,
    )
    .expect("controller");
    let mut plant = Plant::new(model, *c.last_command(), params.step_width_m);
    let roll = 3.0f64.to_radians().tan();
    let land = nalgebra::Vector2::new(params.step_length_m, params.step_width_m / 2.0);
    plant.floor = Floor {
        from_x_m: 0.15,
        origin_m: land - nalgebra::Vector2::new(0.0, 0.01 / roll),
        slope: nalgebra::Vector2::new(0.0, roll),
    };
    // The joint feedback reports the commands in flight, as loch-can's buffer fill does.
    let latency_s = in_flight as f64 * DT;
    c.walk(0.0, Some(2), None).expect("walk");
    let mut queue = std::collections::VecDeque::new();
    let mut applied_dsp = true;
    for k in 0..1200u64 {
        let t = k as f64 * DT;
        let (s, mut j) = plant.sense(t, DT, applied_dsp);
        j.command_latency_s = latency_s;
        let out = c.tick(t, &s, &j);
        if out.status.state == ControlState::Fault {
            return (plant.max_penetration_m, false);
        }
        if out.status.phase == loch_gait::Phase::Three {
            // Landed; the commands still in flight go on to the plant.
            for applied in queue.drain(..) {
                plant.apply(&applied);
                plant.sense(t, DT, false);
            }
            return (plant.max_penetration_m, true);
        }
        queue.push_back(out);
        if queue.len() > in_flight
            && let Some(applied) = queue.pop_front()
        {
            applied_dsp = applied.status.phase.kind() == PhaseKind::Dsp;
            plant.apply(&applied);
        }
    }
    (plant.max_penetration_m, false)
}

/// Behind 60 and 80 ms of commands in flight, a foot meeting the tilted top early lands less
/// than 5 mm deep (the simulator's fall) only with both the touch hold and the landing gains
/// scaled down by the latency the joint feedback reports; without either it goes deeper.
/// Without commands in flight neither is needed: the foot lands less than 2 mm deep without
/// either.
#[test]
fn behind_the_buffer_an_early_touch_holds_the_foot_and_the_landing_gains_shrink() {
    let config =
        LandingConfig { fraction: 0.55, approach_m: 0.02, descent_m_s: 0.04, ..LandingConfig::default() };
    let no_hold = LandingConfig { touch_hold: false, ..config };
    let unscaled = LandingConfig { latency_ref_s: 1.0, ..config };
    for variant in [config, no_hold, unscaled] {
        let direct = land_early_behind(0, variant);
        assert!(direct.1 && direct.0 < 0.002, "nothing in flight: {direct:?}");
    }
    for in_flight in [12, 16] {
        let (deepest_m, landed) = land_early_behind(in_flight, config);
        assert!(landed && deepest_m < 0.005, "{in_flight} in flight: {deepest_m} m deep");
        let (without_hold_m, _) = land_early_behind(in_flight, no_hold);
        assert!(without_hold_m > 0.005, "{in_flight} in flight, no hold: {without_hold_m} m");
        let (unscaled_m, _) = land_early_behind(in_flight, unscaled);
        assert!(unscaled_m > 0.005, "{in_flight} in flight, gains as set: {unscaled_m} m");
    }
}

/// A walk the cart-table evaluation calls unstable is refused before a step: the robot keeps
/// standing; new parameters while walking are checked from the next boundary on: unstable
/// ones are refused and the walk goes on unchanged, stable ones take effect at the next
/// phase boundary.
#[test]
fn unstable_walks_and_changes_are_refused_stable_changes_take_effect_at_the_boundary() {
    let (mut c, mut plant) = setup(ControlConfig::default());
    let hurried = WalkParams { step_length_m: 0.29, ssp_s: 0.5, dsp_s: 0.1, ..WalkParams::default() };
    let err = c.walk(0.0, Some(4), Some(hurried)).expect_err("unstable").to_string();
    assert!(err.contains("ZMP margin -5.71") && err.contains("min_zmp_margin_m = 0.01 m"), "{err}");
    let mut k = 0;
    for _ in 0..100 {
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert_eq!(out.status.state, ControlState::Standing, "refused: the robot keeps standing");
    }
    let paper = WalkParams { step_length_m: 0.10, ..WalkParams::default() };
    let report = c.walk(k as f64 * DT, None, Some(paper)).expect("the paper's walk");
    assert!(report.worst.min_margin_m > 0.05, "{report:?}");
    // Into the first single support; then ask for the unstable parameters.
    while c.status().phase != loch_gait::Phase::Two {
        step(&mut c, &mut plant, k);
        k += 1;
    }
    let err = c.set_params(k as f64 * DT, hurried).expect_err("unstable change").to_string();
    assert!(err.contains("ZMP margin") && err.contains("min_zmp_margin_m"), "{err}");
    assert_eq!(*c.planner().params(), paper);
    assert!(c.planner().pending_params().is_none(), "nothing pending");
    // The walk goes on with its parameters, through the next boundary.
    while c.status().phase == loch_gait::Phase::Two {
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
    }
    assert_eq!(*c.planner().params(), paper);
    // A stable change is taken, pending until the next boundary, then in force.
    let longer = WalkParams { step_length_m: 0.15, ..paper };
    c.set_params(k as f64 * DT, longer).expect("stable change");
    assert_eq!((*c.planner().params(), c.planner().pending_params().copied()), (paper, Some(longer)));
    let phase = c.status().phase;
    while c.status().phase == phase {
        let out = step(&mut c, &mut plant, k);
        k += 1;
        assert_ne!(out.status.state, ControlState::Fault, "{:?}", out.status.fault);
    }
    assert_eq!(*c.planner().params(), longer, "in force from the boundary on");
    assert!(c.planner().pending_params().is_none());
}
