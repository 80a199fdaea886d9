//! The settled contact model: the robot rests on the floor under its own weight, whatever the
//! controller thinks, so a command that would push a foot into the floor lifts the robot
//! instead, and the base is the foot that carries the weight.

use loch_control::zmp::measured_zmp;
use loch_gait::zmp::STANDARD_GRAVITY_M_S2;
use loch_gait::{PlannerConfig, WalkParams};
use loch_model::{JointVector, RobotModel, Side, leg_angles, set_leg_angles};
use loch_sim::{ContactModel, Floor, SimConfig, SimRobot};
use nalgebra::{Isometry3, Translation3};

const DT_S: f64 = 0.001;

struct Rig {
    model: RobotModel,
    robot: SimRobot,
    standing: JointVector,
    weight_n: f64,
    stiffness_n_per_m: f64,
}

fn rig(contact: ContactModel) -> Rig {
    rig_on(contact, Floor::Flat)
}

fn rig_on(contact: ContactModel, floor: Floor) -> Rig {
    let model = loch_model::nominal().expect("model");
    let params = WalkParams::default();
    let standing =
        loch_gait::evaluate::standing_posture(&model, PlannerConfig::default(), params).expect("standing");
    let config = SimConfig { contact, ..SimConfig::default() };
    let robot = SimRobot::new(model.clone(), floor, config, standing, params.step_width_m).expect("robot");
    Rig {
        weight_n: model.total_mass_kg * STANDARD_GRAVITY_M_S2,
        stiffness_n_per_m: config.floor_stiffness_n_per_m,
        model,
        robot,
        standing,
    }
}

impl Rig {
    /// The standing posture with one foot moved by `dz_m` up (negative: down) in the pelvis
    /// frame.
    fn with_foot_raised(&self, side: Side, dz_m: f64) -> JointVector {
        self.with_foot_moved(side, 0.0, dz_m)
    }

    /// The standing posture with one foot moved by `dx_m` forwards and `dz_m` up in the
    /// pelvis frame.
    fn with_foot_moved(&self, side: Side, dx_m: f64, dz_m: f64) -> JointVector {
        let pv_from_foot = self.model.leg_fk(side, &leg_angles(&self.standing, side));
        let moved =
            Isometry3::from_parts(Translation3::new(dx_m, 0.0, dz_m), Default::default()) * pv_from_foot;
        let leg = self.model.leg_ik(side, &moved).expect("reachable");
        let mut q = self.standing;
        set_leg_angles(&mut q, side, &leg);
        q
    }

    /// Moves the joints evenly from where they are to `q` over `steps` steps, then holds.
    fn go_to(&mut self, q: &JointVector, steps: u32) {
        let from = *self.robot.q();
        for k in 1..=steps + 50 {
            let a = f64::from(k.min(steps)) / f64::from(steps);
            self.robot.step(&(from + (q - from) * a), Side::Right, DT_S);
        }
    }

    /// Sensor forces (N) and the ZMP the sensors give against the true one (m).
    fn sensed(&mut self) -> ([f64; 2], f64, loch_sim::Truth) {
        let (s, _, truth) = self.robot.sense(1.0, DT_S, true, true);
        let ankle = self.model.sole(Side::Left).ankle_height_m();
        let z = measured_zmp(
            [&s.ft[0], &s.ft[1]],
            [&truth.w_from_foot[0], &truth.w_from_foot[1]],
            0.0,
            ankle,
            1.0,
        )
        .expect("loaded");
        ([s.ft[0][2], s.ft[1][2]], (z.zmp_m - truth.zmp_w_m).norm(), truth)
    }
}

#[test]
fn standing_the_feet_share_the_weight_and_the_sensors_give_the_true_zmp() {
    let mut r = rig(ContactModel::Settled);
    let standing = r.standing;
    r.go_to(&standing, 10);
    let (f, zmp_error_m, truth) = r.sensed();
    assert!((f[0] + f[1] - r.weight_n).abs() < 1e-6 * r.weight_n, "{f:?} against {} N", r.weight_n);
    assert!((f[0] - f[1]).abs() < 0.02 * r.weight_n, "{f:?}");
    assert!(zmp_error_m < 1e-9, "{zmp_error_m}");
    // Eight points share the weight.
    let static_m = r.weight_n / (8.0 * r.stiffness_n_per_m);
    for p in truth.penetration_m {
        assert!((p - static_m).abs() < 1e-4, "{p} against {static_m}");
    }
}

#[test]
fn lifting_the_base_foot_moves_the_base_and_the_other_foot_does_not_slip() {
    let mut r = rig(ContactModel::Settled);
    assert_eq!(r.robot.base(), Side::Right);
    let left_before = r.robot.w_from_foot(Side::Left);
    let lifted = r.with_foot_raised(Side::Right, 0.02);
    r.go_to(&lifted, 200);
    assert_eq!(r.robot.base(), Side::Left);
    let left_after = r.robot.w_from_foot(Side::Left);
    let slip_m = (left_after.translation.vector.xy() - left_before.translation.vector.xy()).norm();
    assert!(slip_m < 1e-9, "the standing foot slipped {slip_m} m");
    let (f, zmp_error_m, truth) = r.sensed();
    assert!(f[1].abs() < 1e-9, "the lifted foot carries {} N", f[1]);
    assert!((f[0] - r.weight_n).abs() < 1e-6 * r.weight_n, "{f:?}");
    assert!(zmp_error_m < 1e-9, "{zmp_error_m}");
    let clearance = r.robot.clearance_m();
    assert!((clearance[1] - 0.02).abs() < 0.003, "the lifted foot is {} m above the floor", clearance[1]);
    // Four points carry the weight now.
    let static_m = r.weight_n / (4.0 * r.stiffness_n_per_m);
    assert!((truth.penetration_m[0] - static_m).abs() < 1e-4, "{:?}", truth.penetration_m);
    assert!(r.robot.fall().is_none());
}

#[test]
fn a_leg_pushed_into_the_floor_lifts_the_robot_instead() {
    // Planned: the base foot stays where it is, so a longer left leg goes into the floor.
    let mut planned = rig(ContactModel::Planned);
    let longer = planned.with_foot_raised(Side::Left, -0.006);
    planned.go_to(&longer, 100);
    let _ = planned.sensed();
    assert!(planned.robot.max_penetration_m() > 0.005, "{}", planned.robot.max_penetration_m());
    assert!(planned.robot.fall().is_some());

    // Settled: the robot stands on the longer leg; no point goes deeper than the weight on
    // four points presses it.
    let mut settled = rig(ContactModel::Settled);
    settled.go_to(&longer, 100);
    let (f, _, truth) = settled.sensed();
    assert_eq!(settled.robot.base(), Side::Left);
    assert!(f[0] > 0.95 * settled.weight_n, "{f:?}");
    let static_m = settled.weight_n / (4.0 * settled.stiffness_n_per_m);
    assert!(truth.penetration_m[0] < static_m + 1e-4, "{:?}", truth.penetration_m);
    assert!(settled.robot.max_penetration_m() < static_m + 1e-4);
    assert!(settled.robot.fall().is_none(), "{:?}", settled.robot.fall());
}

#[test]
fn a_foot_just_above_the_floor_is_support_and_one_clearly_above_is_not() {
    // Standing, the ZMP lies between the feet: inside the support polygon only while both
    // feet are part of it.
    let mut r = rig(ContactModel::Settled);
    let near = r.with_foot_raised(Side::Left, 0.0025);
    r.go_to(&near, 100);
    let clearance = r.robot.clearance_m();
    assert!(clearance[0] > 0.0 && clearance[0] < 0.001, "{clearance:?}");
    let (f, _, truth) = r.sensed();
    assert!(f[0].abs() < 1e-9, "a foot above the floor carries {} N", f[0]);
    assert!(truth.zmp_margin_m > 0.0, "{}", truth.zmp_margin_m);

    let far = r.with_foot_raised(Side::Left, 0.004);
    r.go_to(&far, 100);
    let clearance = r.robot.clearance_m();
    assert!(clearance[0] > 0.001, "{clearance:?}");
    let (_, _, truth) = r.sensed();
    assert!(truth.zmp_margin_m < 0.0, "{}", truth.zmp_margin_m);
}

#[test]
fn a_foot_on_its_edge_pivots_there_and_its_sensor_reads_its_springs() {
    // The left foot lifted and rolled in the air, then lowered: only one edge touches, and it
    // carries most of the weight.
    let mut r = rig(ContactModel::Settled);
    let pv_from_foot = r.model.leg_fk(Side::Left, &leg_angles(&r.standing, Side::Left));
    let posed = |dz_m: f64| {
        let tilted = Isometry3::translation(0.0, 0.0, dz_m)
            * pv_from_foot
            * Isometry3::rotation(nalgebra::Vector3::new(0.05, 0.0, 0.0));
        let leg = r.model.leg_ik(Side::Left, &tilted).expect("reachable");
        let mut q = r.standing;
        set_leg_angles(&mut q, Side::Left, &leg);
        q
    };
    let (in_the_air, on_the_edge) = (posed(0.01), posed(0.0015));
    r.go_to(&in_the_air, 100);
    assert_eq!(r.robot.base(), Side::Right);
    r.go_to(&on_the_edge, 100);
    let (s, _, truth) = r.robot.sense(1.0, DT_S, true, true);
    let touching = s.sole_n[0].iter().filter(|f| **f > 0.0).count();
    assert_eq!(touching, 2, "{:?}", s.sole_n[0]);
    assert!(s.ft[0][2] > 0.6 * r.weight_n, "the edge carries {} N", s.ft[0][2]);
    // Not the base: held there, it would turn the robot about the edge as the ankle turned.
    assert_eq!(r.robot.base(), Side::Right);
    // Its sensor reads the springs under its points, nothing else.
    let w_from_foot = truth.w_from_foot[0];
    let mut torque = nalgebra::Vector3::zeros();
    for p in r.model.sole(Side::Left).sensors_in_foot_m {
        let depth_m = -(w_from_foot * nalgebra::Point3::from(p)).z;
        if depth_m > 0.0 {
            let f = w_from_foot.rotation.inverse()
                * nalgebra::Vector3::new(0.0, 0.0, r.stiffness_n_per_m * depth_m);
            torque += p.cross(&f);
        }
    }
    let sensed = nalgebra::Vector3::new(s.ft[0][3], s.ft[0][4], s.ft[0][5]);
    assert!((sensed - torque).norm() < 1e-9, "sensed {sensed:?}, springs {torque:?}");
    // The standing foot's sensor carries the rest of the moment: it reads more than its
    // springs' torque.
    let right = truth.w_from_foot[1];
    let mut springs_right = nalgebra::Vector3::zeros();
    for p in r.model.sole(Side::Right).sensors_in_foot_m {
        let depth_m = -(right * nalgebra::Point3::from(p)).z;
        if depth_m > 0.0 {
            springs_right += p.cross(
                &(right.rotation.inverse() * nalgebra::Vector3::new(0.0, 0.0, r.stiffness_n_per_m * depth_m)),
            );
        }
    }
    let sensed_right = nalgebra::Vector3::new(s.ft[1][3], s.ft[1][4], s.ft[1][5]);
    assert!((sensed_right - springs_right).norm() > 1.0, "{sensed_right:?} against {springs_right:?}");
}

/// A 1 cm block with a flat top just ahead of the left foot's toe, as wide as the foot's path.
fn block_ahead_of_the_left_toe(r: &Rig) -> Floor {
    let sole = r.model.sole(Side::Left);
    let toe_x = sole.sensors_in_foot_m.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
    let left = r.robot.w_from_foot(Side::Left);
    Floor::Hump {
        x0_m: left.translation.x + toe_x + 0.01,
        x1_m: left.translation.x + toe_x + 0.3,
        y0_m: left.translation.y - 0.1,
        y1_m: left.translation.y + 0.1,
        height_m: 0.01,
        roll_slope: 0.0,
        pitch_slope: 0.0,
    }
}

#[test]
fn a_swing_foot_kicking_the_face_of_an_obstacle_is_a_fall() {
    let flat = rig(ContactModel::Settled);
    let floor = block_ahead_of_the_left_toe(&flat);
    // Lifted 5 mm and moved 4 cm forward: the toe runs into the block's 1 cm face.
    let mut r = rig_on(ContactModel::Settled, floor.clone());
    let up = r.with_foot_raised(Side::Left, 0.005);
    r.go_to(&up, 100);
    assert!(r.robot.fall().is_none(), "{:?}", r.robot.fall());
    let into = r.with_foot_moved(Side::Left, 0.04, 0.005);
    r.go_to(&into, 200);
    match r.robot.fall() {
        Some(loch_sim::Fall::SwingCollision { foot: "left", depth_m }) => {
            assert!(depth_m > loch_sim::FACE_HIT_DEPTH_M, "{depth_m}");
        }
        other => panic!("no swing collision: {other:?}"),
    }

    // Lifted 2 cm, over the face, and set down on the block's top: a landing, no collision.
    let mut r = rig_on(ContactModel::Settled, floor);
    let up = r.with_foot_raised(Side::Left, 0.02);
    r.go_to(&up, 100);
    let over = r.with_foot_moved(Side::Left, 0.04, 0.02);
    r.go_to(&over, 200);
    let on_top = r.with_foot_moved(Side::Left, 0.04, 0.0095);
    r.go_to(&on_top, 200);
    let (f, _, _) = r.sensed();
    assert!(f[0] > 0.1 * r.weight_n, "the foot on the block carries {} N", f[0]);
    assert!(r.robot.fall().is_none(), "{:?}", r.robot.fall());
}

#[test]
fn lifting_a_foot_off_a_flat_floor_and_setting_it_down_is_no_collision() {
    let mut r = rig(ContactModel::Settled);
    for (dx_m, dz_m) in [(0.0, 0.03), (0.1, 0.03), (0.1, -0.001), (0.1, 0.02), (0.0, 0.0)] {
        let q = r.with_foot_moved(Side::Left, dx_m, dz_m);
        r.go_to(&q, 200);
        assert!(r.robot.fall().is_none(), "at ({dx_m}, {dz_m}): {:?}", r.robot.fall());
    }
}
