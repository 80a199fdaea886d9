//! One conformance suite for the simulation engines: each stands the robot under its own
//! weight, reports the sensors in the project's conventions (DESIGN.md: frames, signs, units,
//! joint order), tracks the drives with their lag and limits, and judges falls. It runs
//! against the kinematic engine always and against MuJoCo with the `mujoco` feature.

use loch_gait::zmp::STANDARD_GRAVITY_M_S2;
use loch_gait::{PlannerConfig, WalkParams};
use loch_model::{JointVector, Side};
use loch_sim::{ContactModel, ControllerView, Engine, Floor, Plant, PlantSpec, SimConfig, make_plant};

const DT: f64 = 0.005;

fn standing_q(model: &loch_model::RobotModel) -> JointVector {
    loch_gait::evaluate::standing_posture(model, PlannerConfig::default(), WalkParams::default())
        .expect("stands")
}

fn plant(engine: Engine, floor: &Floor, config: SimConfig) -> Box<dyn Plant> {
    let model = loch_model::nominal().expect("model");
    let spec = PlantSpec {
        urdf: loch_model::NOMINAL_URDF,
        model: &model,
        floor,
        config,
        q: standing_q(&model),
        step_width_m: WalkParams::default().step_width_m,
    };
    make_plant(engine, &spec).expect("plant")
}

const STANDING: ControllerView =
    ControllerView { support: Side::Right, both_loaded: true, contact_allowed: true };

/// Holds the standing posture for `seconds`; returns the last readings.
fn hold(
    p: &mut dyn Plant,
    seconds: f64,
) -> (loch_control::SensorSample, loch_control::JointFeedback, loch_sim::Truth) {
    let q = *p.q();
    let mut last = None;
    let mut t = 0.0;
    while t < seconds {
        last = Some(p.sense(t, DT, &STANDING));
        p.step(&q, &STANDING, DT);
        t += DT;
    }
    last.expect("sensed")
}

fn config_for(engine: Engine) -> SimConfig {
    match engine {
        Engine::Kinematic => SimConfig { contact: ContactModel::Settled, ..SimConfig::default() },
        Engine::Mujoco => SimConfig::default(),
    }
}

fn engines() -> Vec<Engine> {
    #[cfg(feature = "mujoco")]
    loch_sim::physics::install();
    [Engine::Kinematic, Engine::Mujoco].into_iter().filter(|e| e.available()).collect()
}

#[test]
fn each_engine_stands_under_its_own_weight_and_reports_in_the_conventions() {
    let weight = loch_model::nominal().expect("model").total_mass_kg * STANDARD_GRAVITY_M_S2;
    for engine in engines() {
        let mut p = plant(engine, &Floor::Flat, config_for(engine));
        assert_eq!(p.engine(), engine);
        let (s, j, truth) = hold(p.as_mut(), 1.0);
        let fz = s.ft[0][2] + s.ft[1][2];
        eprintln!(
            "{engine:?}: ft {:?} soles {:?} gyro {:?} truth zmp {:?} com {:?}",
            s.ft, s.sole_n, s.gyro_rpy_rad, truth.zmp_w_m, truth.com_w_m
        );
        assert!((fz - weight).abs() < 0.01 * weight, "{engine:?}: the feet carry {fz} N of {weight} N");
        for side in Side::BOTH {
            let i = side.index();
            let soles: f64 = s.sole_n[i].iter().sum();
            assert!(
                (soles - s.ft[i][2]).abs() < 0.02 * weight,
                "{engine:?} {side}: soles {soles} N, ankle {} N",
                s.ft[i][2]
            );
            assert!(
                s.sole_n[i].iter().all(|&f| f > 0.0),
                "{engine:?} {side}: every sole sensor loaded {:?}",
                s.sole_n[i]
            );
            // The moment about the ankle puts the foot's centre of pressure on its sole
            // (x = -t_y / f_z, y = t_x / f_z in the foot frame).
            let (x, y) = (-s.ft[i][4] / s.ft[i][2], s.ft[i][3] / s.ft[i][2]);
            assert!(x.abs() < 0.12 && y.abs() < 0.07, "{engine:?} {side}: {:?}", s.ft[i]);
        }
        // The left foot is on the left (y > 0) in {W}.
        assert!(truth.w_from_foot[0].translation.y > 0.05 && truth.w_from_foot[1].translation.y < -0.05);
        // Upright: gyro roll and pitch near zero.
        assert!(
            s.gyro_rpy_rad[0].abs() < 0.02 && s.gyro_rpy_rad[1].abs() < 0.02,
            "{engine:?}: {:?}",
            s.gyro_rpy_rad
        );
        assert!(j.q.iter().all(|v| v.is_finite()));
        assert!(p.fall().is_none(), "{engine:?}: {:?}", p.fall());
        // The true centre of pressure between the feet, under the centre of mass.
        assert!((truth.zmp_w_m - truth.com_w_m.xy()).norm() < 0.02, "{engine:?}: {truth:?}");
    }
}

/// The drives track a command with their lag and stop at their limits: the waist yaw asked
/// 0.1 rad away is not there after one period but is after half a second; asked past its
/// limit, it stays inside.
#[test]
fn each_engine_tracks_the_drives_with_their_lag_and_limits() {
    let model = loch_model::nominal().expect("model");
    let waist = 12;
    let upper = model.limits[waist].upper_rad;
    for engine in engines() {
        let mut p = plant(engine, &Floor::Flat, config_for(engine));
        hold(p.as_mut(), 0.2);
        let start = p.q()[waist];
        let mut q = *p.q();
        q[waist] = start + 0.1;
        p.step(&q, &STANDING, DT);
        p.sense(0.0, DT, &STANDING);
        let one = p.q()[waist] - start;
        assert!(one > 0.0 && one < 0.06, "{engine:?}: {one} rad after one period");
        for _ in 0..100 {
            p.step(&q, &STANDING, DT);
        }
        p.sense(0.0, DT, &STANDING);
        assert!((p.q()[waist] - q[waist]).abs() < 0.01, "{engine:?}: {} for {}", p.q()[waist], q[waist]);
        q[waist] = upper + 1.0;
        for _ in 0..200 {
            p.step(&q, &STANDING, DT);
        }
        p.sense(0.0, DT, &STANDING);
        assert!(p.q()[waist] <= upper + 0.01, "{engine:?}: {} past the limit {upper}", p.q()[waist]);
        assert!(p.fall().is_none(), "{engine:?}: {:?}", p.fall());
    }
}

/// Leaning far forward from the hips is a fall in each engine, judged by the engine (physics:
/// the trunk tilts; kinematic: the ZMP leaves the support polygon).
#[test]
fn each_engine_judges_a_fall() {
    for engine in engines() {
        let mut p = plant(engine, &Floor::Flat, config_for(engine));
        let mut q = *p.q();
        for hip_pitch in [2, 8] {
            q[hip_pitch] -= 0.9;
        }
        let mut t = 0.0;
        while t < 3.0 && p.fall().is_none() {
            p.sense(t, DT, &STANDING);
            p.step(&q, &STANDING, DT);
            t += DT;
        }
        assert!(p.fall().is_some(), "{engine:?}: no fall after {t} s");
    }
}
