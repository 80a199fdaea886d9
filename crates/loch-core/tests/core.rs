//! `PlannerCore` in lockstep: walk requests, refusals, the parameter sets, a missing peer.

use loch_control::Controller;
use loch_core::{PlannerCore, RequestError, nanos};
use loch_gait::{ParamSet, ParamSets, PlannerConfig, WalkParams};
use loch_msg::{JointState, ParamChanges, PlannerState, SensorFrame, WalkKind, WalkParam, WalkRequest};

fn core() -> PlannerCore {
    let model = loch_model::nominal().expect("model");
    let c = Controller::new(
        model,
        loch_control::ControlConfig::default(),
        loch_control::LandingConfig::default(),
        PlannerConfig::default(),
        WalkParams::default(),
        0.005,
        0.0,
    )
    .expect("controller");
    PlannerCore::new(c, WalkParams::default(), 0.0)
}

/// A standing robot's sensors: half the weight on each foot under the ankle.
fn standing_inputs(core: &PlannerCore, t: f64) -> (SensorFrame, JointState) {
    let mut f = SensorFrame { seq: 1, t_ns: nanos(t), source: 1, ..SensorFrame::default() };
    f.ft_left_lf[2] = 392.0;
    f.ft_right_rf[2] = 392.0;
    f.sole_left_n = [98.0; 4];
    f.sole_right_n = [98.0; 4];
    let mut j = JointState { seq: 1, t_ns: nanos(t), ..JointState::default() };
    j.q_rad.copy_from_slice(core.controller().last_command().as_slice());
    j.state = [6; 14];
    (f, j)
}

/// The core after its first tick at `t` (it takes requests only from then on).
fn ticked(mut c: PlannerCore, t: f64) -> PlannerCore {
    let (f, j) = standing_inputs(&c, t);
    c.step(nanos(t), Some(&f), Some(&j));
    c
}

#[test]
fn requests_wait_for_the_first_tick_and_commands_say_what_they_read() {
    let mut c = core();
    let early = WalkRequest::walk(1, nanos(0.05), 2);
    assert!(matches!(c.handle(nanos(0.05), &early), Err(RequestError::NotReady)));
    let (f, mut j) = standing_inputs(&c, 0.1);
    j.seq = 17;
    let (cmd, status) = c.step(nanos(0.1), Some(&f), Some(&j));
    assert_eq!(status.state(), Ok(PlannerState::Standing), "the early walk was not taken");
    assert_eq!((cmd.sensor_seq, cmd.joint_seq, cmd.walks_served, cmd.core_t0_ns), (1, 17, 1, 0));
    assert_eq!((cmd.t_ns, cmd.walk_t_ns), (nanos(0.1), nanos(0.05)), "the tick's time unchanged");
    assert_eq!(cmd.flags, 0);
    c.handle(nanos(0.1), &WalkRequest::walk(2, nanos(0.1), 2)).expect("taken after the first tick");
    let (cmd, status) = c.step(nanos(0.105), Some(&f), Some(&j));
    assert_eq!((cmd.walks_served, status.state()), (2, Ok(PlannerState::Walking)));
    // The safe stop of a shutdown is no request: the commands say so.
    c.shut_down();
    let (cmd, status) = c.step(nanos(0.11), Some(&f), Some(&j));
    assert_eq!(status.state(), Ok(PlannerState::Fault));
    assert_eq!((cmd.walks_served, cmd.flags), (2, loch_msg::command_flags::SHUTDOWN));
    assert!(cmd.validate().is_ok());
    // Nothing lifts it before the exit, a clear-fault neither (counted all the same).
    let clear = WalkRequest::new(3, nanos(0.111), WalkKind::ClearFault);
    assert!(matches!(c.handle(nanos(0.115), &clear), Err(RequestError::ShuttingDown)));
    let (cmd, status) = c.step(nanos(0.115), Some(&f), Some(&j));
    assert_eq!((status.state(), cmd.walks_served, cmd.walk_t_ns), (Ok(PlannerState::Fault), 3, nanos(0.111)));
}

#[test]
fn walk_request_refusal_and_sets() {
    let mut c = ticked(core(), 0.095);
    // Out of range: refused with the reason, still standing.
    let bad = WalkRequest::walk(1, nanos(0.1), 2).with_param(WalkParam::StepLengthM, 0.9);
    let err = c.handle(nanos(0.1), &bad).expect_err("refused").to_string();
    assert!(err.contains("step_length_m = 0.9"), "{err}");
    assert!(c.last_refusal().expect("kept").contains("step_length_m"));
    let (f, j) = standing_inputs(&c, 0.1);
    let (_, status) = c.step(nanos(0.1), Some(&f), Some(&j));
    assert_eq!(status.state(), Ok(PlannerState::Standing));
    assert!(status.last_fault().contains("step_length_m"), "the refusal is in the status");
    // With parameter sets, a request takes the nearest set's pelvis parameters.
    let set = ParamSet {
        cost_m2_s: 0.0,
        min_margin_m: 0.05,
        params: WalkParams {
            step_length_m: 0.2,
            pelvis_height_m: 0.66,
            pelvis_lateral_m: 0.016,
            ..WalkParams::default()
        },
    };
    let mut c = ticked(core().with_parameter_sets(ParamSets { sets: vec![set] }), 0.095);
    let req = WalkRequest::walk(2, nanos(0.1), 4).with_param(WalkParam::StepLengthM, 0.18);
    let p = c.request_params(&req.parse().expect("valid").params());
    assert_eq!((p.step_length_m, p.pelvis_height_m, p.pelvis_lateral_m), (0.18, 0.66, 0.016));
    c.handle(nanos(0.1), &req).expect("accepted");
    let (f, j) = standing_inputs(&c, 0.105);
    let (cmd, status) = c.step(nanos(0.105), Some(&f), Some(&j));
    assert_eq!(status.state(), Ok(PlannerState::Walking));
    assert!(cmd.q_rad.iter().all(|v| v.is_finite()));
    assert_eq!(cmd.sensor_seq, 1);
}

#[test]
fn missing_peer_is_a_safe_stop() {
    let mut c = core();
    let (f, _) = standing_inputs(&c, 0.1);
    let (_, status) = c.step(nanos(0.1), Some(&f), None);
    assert_eq!(status.state(), Ok(PlannerState::Fault));
    assert!(status.last_fault().contains("joint state"), "{}", status.last_fault());
    // Clear the fault once the peer is back.
    c.handle(nanos(0.2), &WalkRequest::new(3, nanos(0.2), WalkKind::ClearFault)).expect("cleared");
    let (f, j) = standing_inputs(&c, 0.205);
    let (_, status) = c.step(nanos(0.205), Some(&f), Some(&j));
    assert_eq!(status.state(), Ok(PlannerState::Standing));
}

#[test]
fn the_first_commands_start_from_where_the_drives_are() {
    let mut c = core();
    let standing = *c.controller().last_command();
    let (f, mut j) = standing_inputs(&c, 0.1);
    // The left knee 0.3 rad away from the standing posture, as the drives report it.
    j.q_rad[3] += 0.3;
    let reported = j.q_rad[3];
    // While a drive has not reported, nothing is taken from the joint state.
    let mut unknown = j;
    unknown.state[5] = loch_msg::DriveStateCode::Unknown as u8;
    let (cmd, _) = c.step(nanos(0.1), Some(&f), Some(&unknown));
    assert!((cmd.q_rad[3] - standing[3]).abs() < 0.01, "no position known yet: {}", cmd.q_rad[3]);
    let mut c = core();
    let (cmd, _) = c.step(nanos(0.1), Some(&f), Some(&j));
    let step = c.controller().model().limits[3].velocity_rad_s * 0.005;
    assert!(
        (cmd.q_rad[3] - reported).abs() <= step + 1e-12,
        "from the drive: {} vs {reported}",
        cmd.q_rad[3]
    );
    // ... and on to the standing posture at the velocity limit.
    let mut q = cmd.q_rad[3];
    for k in 1..400 {
        let t = 0.1 + 0.005 * f64::from(k);
        let (f, mut j) = standing_inputs(&c, t);
        j.q_rad[3] = q;
        let (cmd, _) = c.step(nanos(t), Some(&f), Some(&j));
        assert!((cmd.q_rad[3] - q).abs() <= step + 1e-12);
        q = cmd.q_rad[3];
    }
    assert!((q - standing[3]).abs() < 0.01, "standing again: {q} vs {}", standing[3]);
}

#[test]
fn each_request_parameter_lands_in_its_own_field() {
    let c = core();
    for p in WalkParam::ALL {
        let (lo, hi) = p.wire_range();
        let v = lo + 0.37 * (hi - lo);
        let got = c.request_params(&ParamChanges::NONE.with(p, v).expect("in range"));
        let field = match p {
            WalkParam::StepLengthM => got.step_length_m,
            WalkParam::StepWidthM => got.step_width_m,
            WalkParam::StepHeightM => got.step_height_m,
            WalkParam::PelvisHeightM => got.pelvis_height_m,
            WalkParam::PelvisLateralM => got.pelvis_lateral_m,
            WalkParam::SspS => got.ssp_s,
            WalkParam::DspS => got.dsp_s,
            WalkParam::TurnRad => got.turn_rad,
        };
        assert_eq!(field, v, "{}", p.name());
        assert_eq!(got.get(p), v, "{}: get", p.name());
    }
}

/// With the robot's configuration (configs/loch.toml), the planning core takes the paper's
/// two walks and refuses the walks that `loch-ctrl plan` calls unstable, naming the margin,
/// the limit, the phase and the nearest allowed set of configs/gait_sets.toml; the status
/// says the same and the robot keeps standing.
#[test]
fn unstable_walks_are_refused_with_the_nearest_allowed_set() {
    let loaded = loch_config::load(None).expect("configs/loch.toml");
    let new_core = || {
        let c = Controller::new(
            loaded.model.clone(),
            loaded.config.control,
            loaded.config.landing,
            loaded.config.planner,
            loaded.config.walk.params,
            0.005,
            0.0,
        )
        .and_then(|c| c.with_min_zmp_margin(loaded.config.walk.min_zmp_margin_m))
        .expect("controller");
        let c = PlannerCore::new(c, loaded.config.walk.params, 0.0)
            .with_suggested_sets(loch_config::built_in_param_sets().expect("shipped sets"));
        ticked(c, 0.095)
    };
    let walk = |l: f64, ssp: f64, dsp: f64| {
        WalkRequest::walk(7, nanos(0.1), 4)
            .with_param(WalkParam::StepLengthM, l)
            .with_param(WalkParam::SspS, ssp)
            .with_param(WalkParam::DspS, dsp)
    };
    for l in [0.10, 0.30] {
        let mut c = new_core();
        c.handle(nanos(0.1), &walk(l, 0.9, 0.7)).unwrap_or_else(|e| panic!("the paper's {l} m walk: {e}"));
        let (f, j) = standing_inputs(&c, 0.1);
        let (_, status) = c.step(nanos(0.1), Some(&f), Some(&j));
        assert_eq!(status.state(), Ok(PlannerState::Walking));
        assert_eq!((status.request_t_ns, status.request_refused), (nanos(0.1), 0));
    }
    for (l, ssp, dsp) in [(0.29, 0.5, 0.1), (0.25, 1.2, 0.4)] {
        let mut c = new_core();
        let err = c.handle(nanos(0.1), &walk(l, ssp, dsp)).expect_err("unstable").to_string();
        assert!(
            err.starts_with("ZMP margin -") && err.contains("is below [walk] min_zmp_margin_m = 0.01 m in ")
        );
        assert!(err.contains("--ssp 0.9 --dsp 0.7 (or add --from-sets configs/gait_sets.toml)"), "{err}");
        let (f, j) = standing_inputs(&c, 0.1);
        let (_, status) = c.step(nanos(0.1), Some(&f), Some(&j));
        assert_eq!(status.state(), Ok(PlannerState::Standing));
        assert_eq!((status.request_t_ns, status.request_refused), (nanos(0.1), 1));
        assert_eq!(status.last_fault(), err, "the status says the same, whole");
        // The suggestion is what `--from-sets` sends: taken.
        let sets = loch_config::built_in_param_sets().expect("sets");
        let chosen = sets.choose(&WalkParams {
            step_length_m: l,
            ssp_s: ssp,
            dsp_s: dsp,
            ..loaded.config.walk.params
        });
        let mut req = WalkRequest::walk(8, nanos(0.2), 4);
        for (param, v) in WalkParam::ALL.iter().zip(chosen.values()) {
            req = req.with_param(*param, v);
        }
        c.handle(nanos(0.2), &req).expect("the nearest allowed set");
    }
}
