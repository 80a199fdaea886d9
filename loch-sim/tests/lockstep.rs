//! Lockstep runs: flat floor, the paper's hump with and without the controllers.

use loch_control::{ControlConfig, LandingConfig};
use loch_gait::{PlannerConfig, WalkParams};
use loch_sim::{ContactModel, Floor, RunOptions, SimConfig, Summary, run};

fn options(floor: &str, control: ControlConfig, landing: LandingConfig, imaginary: bool) -> RunOptions {
    let params = WalkParams { step_length_m: 0.15, ..WalkParams::default() };
    RunOptions {
        steps: 6,
        params,
        control,
        landing,
        planner: PlannerConfig { imaginary_foot: imaginary, ..PlannerConfig::default() },
        sim: SimConfig::default(),
        period_s: 0.005,
        floor: Floor::by_name(floor, params.step_length_m, params.step_width_m).expect("floor"),
        settle_s: 0.5,
        max_duration_s: 30.0,
        actuation_delay_periods: 0,
        min_zmp_margin_m: loch_gait::evaluate::DEFAULT_MIN_ZMP_MARGIN_M,
        engine: loch_sim::Engine::Kinematic,
        urdf: loch_model::NOMINAL_URDF.to_string(),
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
    let s = go(&options("flat", ControlConfig::default(), LandingConfig::default(), true));
    assert!(!s.fell && s.fault.is_none(), "{s:?}");
    assert_eq!(s.steps_completed, 6);
    assert!(s.min_zmp_margin_m > 0.0);
}

#[test]
fn hump_with_and_without_controllers() {
    let on = go(&options("hump", ControlConfig::default(), LandingConfig::default(), true));
    assert!(!on.fell && on.fault.is_none(), "controllers on: {on:?}");
    assert_eq!(on.steps_completed, 6);
    let off = go(&options(
        "hump",
        ControlConfig { balance: false, ..ControlConfig::default() },
        LandingConfig { enabled: false, ..LandingConfig::default() },
        false,
    ));
    assert!(off.fell, "controllers off: {off:?}");
}

/// The robot resting on the floor under its own weight (the model of the simulated robot
/// process) crosses the hump too when the swing foot makes its last 2 cm slowly: the foot that
/// meets the tilted top on an edge pivots there (it does not become the base) while the landing
/// controller lays it flat. The same walk landing at the spline's speed goes deeper into the
/// hump than with the approach.
/// The simulated robot process's set-up in lockstep: the settled contact model and the force
/// sensing of configs/sim-robot.toml, the landing of configs/sim.toml, and `in_flight`
/// commands between the controller and the drives (configs/can/sim.toml keeps 3; it drops
/// commands older than 16 periods).
fn behind_the_buffer(in_flight: u32, landing: LandingConfig) -> Summary {
    let landing = LandingConfig { fraction: 0.55, approach_m: 0.02, descent_m_s: 0.04, ..landing };
    let mut opts = options("hump", ControlConfig::default(), landing, true);
    opts.sim = SimConfig { contact: ContactModel::Settled, force_bandwidth_hz: 3.0, ..SimConfig::default() };
    opts.actuation_delay_periods = in_flight;
    go(&opts)
}

#[test]
fn settled_robot_crosses_the_hump_behind_the_actuation_buffer() {
    for in_flight in [0, 12, 16] {
        let s = behind_the_buffer(in_flight, LandingConfig::default());
        assert!(!s.fell && s.fault.is_none(), "{in_flight} commands in flight: {s:?}");
        assert_eq!(s.steps_completed, 6);
    }
    // Behind 60 ms, what each part of the landing is for: without the touch hold, or with the
    // landing gains as set for a direct path, the foot goes on into the tilted top.
    for landing in [
        LandingConfig { touch_hold: false, ..LandingConfig::default() },
        LandingConfig { latency_ref_s: 1.0, ..LandingConfig::default() },
    ] {
        let s = behind_the_buffer(12, landing);
        assert!(s.fell && s.steps_completed < 6, "{landing:?}: {s:?}");
    }
}

/// The swing foot lifts before it moves forward: on the `steps` floor the rear foot's toe
/// starts 1 cm short of the first riser (0.15 m steps), and a swing that moves forward as it
/// lifts runs it into the riser's face (4 mm deep); lifting for the first tenth of the swing
/// first, it clears the riser (about 1 mm deep at most anywhere, as on the flat floor).
#[test]
fn on_the_steps_floor_the_toe_clears_the_riser() {
    let run_with = |lift: f64| {
        let mut o = options("steps", ControlConfig::default(), LandingConfig::default(), true);
        o.planner.swing_lift_fraction = lift;
        go(&o)
    };
    let lifted = run_with(PlannerConfig::default().swing_lift_fraction);
    assert!(!lifted.fell && lifted.steps_completed == 6, "{lifted:?}");
    assert!(lifted.max_penetration_m < 0.002, "lifting first: {lifted:?}");
    let dragged = run_with(0.0);
    assert!(dragged.max_penetration_m > 0.003, "moving forward at once: {dragged:?}");
}

#[test]
#[ignore = "a sweep, run by hand: the balance's integral gain and the swing's lift behind the buffer"]
fn sweep_behind_the_buffer() {
    for lift in [0.0, 0.1] {
        for ki in [0.05, 0.1, 0.15, 0.2, 0.3, 0.5] {
            for in_flight in [0, 12, 16] {
                let landing = LandingConfig {
                    fraction: 0.55,
                    approach_m: 0.02,
                    descent_m_s: 0.04,
                    ..LandingConfig::default()
                };
                let mut opts = options(
                    "hump",
                    ControlConfig { balance_ki_per_s: ki, ..ControlConfig::default() },
                    landing,
                    true,
                );
                opts.sim = SimConfig {
                    contact: ContactModel::Settled,
                    force_bandwidth_hz: 3.0,
                    ..SimConfig::default()
                };
                opts.actuation_delay_periods = in_flight;
                opts.planner.swing_lift_fraction = lift;
                let s = go(&opts);
                println!(
                    "lift {lift} ki {ki} in flight {in_flight}: fell {} steps {} reason {:?}",
                    s.fell, s.steps_completed, s.fall_reason
                );
            }
        }
    }
}

/// The planner's status holds its ZMPs and centre of mass in {W}, as its documentation says:
/// in a lockstep walk they stay close to the simulated robot's ground truth in {W} at every
/// tick, over steps that move the plan frame 0.15 m each (in the plan frame they would be off
/// by whole step lengths). The measured ZMP is unknown (not 0) while no foot carries load.
/// The planned base foot and the joint angles place the pelvis (the 3D view of the robot,
/// which has no ground truth) near the true one, and the controllers' outputs are there. The
/// footprint ahead (the swing's target) is where the foot then lands.
#[test]
fn the_status_is_in_the_world_frame() {
    let opts = options("flat", ControlConfig::default(), LandingConfig::default(), true);
    let model = loch_model::nominal().expect("model");
    let viz = loch_sim::viz::Viz::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").expect("urdf");
    let (mut com_err, mut zmp_err, mut walking_ticks, mut frames_apart) = (0.0f64, 0.0f64, 0, 0.0f64);
    let (mut pelvis_err, mut base_err, mut swing_top_m, mut offset_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut aiming, mut target_err, mut landings) = (None::<(usize, [f64; 3])>, 0.0f64, 0);
    let s = run(&model, &opts, |log| {
        let st = &log.status;
        assert!(st.validate().is_ok(), "{:?}", st.validate());
        if st.state() != Ok(loch_msg::PlannerState::Walking) {
            return;
        }
        let base = loch_msg::Side::try_from(st.base_foot).expect("a base foot");
        let base_k = usize::from(base == loch_msg::Side::Right);
        let truth_base = log.truth.w_from_foot[base_k].translation.vector;
        // The swing's target, then the foot where it landed (at the next double support).
        if matches!(st.phase, 2 | 4) {
            aiming = Some((1 - base_k, st.target_foot_w_m));
        } else if let Some((k, target)) = aiming.take() {
            let landed = log.truth.w_from_foot[k].translation.vector;
            target_err = target_err.max((nalgebra::Vector3::from(target) - landed).norm());
            landings += 1;
        }
        base_err = base_err.max((nalgebra::Vector3::from(st.base_foot_w_m) - truth_base).norm());
        let pelvis = viz.pelvis_on_base_foot(st, &log.joint_state.q_rad).expect("the pelvis");
        pelvis_err =
            pelvis_err.max((pelvis.translation.vector - log.truth.w_from_pv.translation.vector).norm());
        swing_top_m = swing_top_m.max(st.other_foot_w_m[2] - st.base_foot_w_m[2]);
        offset_max = offset_max.max(nalgebra::Vector2::from(st.balance_offset_m).norm());
        assert_eq!(st.balance_offset_m, <[f64; 2]>::from(log.output.status.balance_offset_m));
        assert_eq!(st.landing_rad, log.output.status.landing_rad);
        walking_ticks += 1;
        let com = st.com_w().expect("the planned COM is always known");
        let truth = log.truth.com_w_m;
        com_err = com_err.max((nalgebra::Vector3::from(com) - truth).norm());
        frames_apart = frames_apart.max((nalgebra::Vector3::from(com) - log.output.status.com_m).norm());
        if let (Some(z), true) = (st.zmp_meas_w(), log.truth.zmp_w_m.x.is_finite()) {
            zmp_err = zmp_err.max((nalgebra::Vector2::from(z) - log.truth.zmp_w_m).norm());
        }
    })
    .expect("runs");
    eprintln!("status against the ground truth: COM within {com_err:.4} m, ZMP within {zmp_err:.4} m");
    assert!(!s.fell && s.steps_completed == 6 && walking_ticks > 500, "{s:?}");
    assert!(com_err < 0.03, "the status COM is {com_err} m from the true one");
    assert!(frames_apart > 0.3, "the plan frame moved with the steps: {frames_apart} m");
    assert!(zmp_err < 0.05, "the status ZMP is {zmp_err} m from the true one");
    eprintln!(
        "base foot within {base_err:.4} m, pelvis within {pelvis_err:.4} m, swing up to {swing_top_m:.3} m"
    );
    assert!(base_err < 0.02, "the planned base foot is {base_err} m from the true one");
    eprintln!("{landings} landings within {target_err:.4} m of their targets");
    assert!(landings >= 5, "the swings' targets checked: {landings}");
    assert!(target_err < 0.02, "a foot landed {target_err} m from the footprint ahead");
    assert!(pelvis_err < 0.03, "the pelvis on the planned base foot is {pelvis_err} m from the true one");
    assert!(swing_top_m > 0.5 * opts.params.step_height_m, "the swing foot rises {swing_top_m} m");
    assert!(offset_max > 0.0, "the balance controller's offset is in the status");
}
