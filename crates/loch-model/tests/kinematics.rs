//! Leg kinematics: IK(FK(q)) == q, FK(IK(pose)) == pose, the error variants, the COM.

use loch_model::{
    IkError, JointVector, LEG_JOINTS, LegAngles, RobotModel, Rpy, Side, iso_from_xyz_rpy, leg_offset, nominal,
};
use nalgebra::{Isometry3, Vector3};
use proptest::prelude::*;

fn model() -> RobotModel {
    nominal().expect("the nominal URDF loads")
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    dt.max(dr)
}

/// Leg angles inside the limits (with a margin), away from the straight knee and with the
/// hip above the foot.
fn leg_angles(side: Side) -> impl Strategy<Value = LegAngles> {
    let m = model();
    let base = leg_offset(side);
    let ranges: Vec<(f64, f64)> = (0..LEG_JOINTS)
        .map(|k| {
            let l = m.limits[base + k];
            let lo = if k == 3 { 0.15 } else { l.lower_rad + 0.02 };
            (lo, l.upper_rad - 0.02)
        })
        .collect();
    ranges.into_iter().map(|(lo, hi)| lo..hi).collect::<Vec<_>>().prop_map(LegAngles::from_iterator)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn ik_inverts_fk(q in leg_angles(Side::Left), q_r in leg_angles(Side::Right)) {
        let m = model();
        for (side, q) in [(Side::Left, q), (Side::Right, q_r)] {
            // The hip must be above the foot's sole plane: skip folded-under poses.
            let pose = m.leg_fk(side, &q);
            let hip = m.leg(side).hip_pv_m;
            let r = pose.rotation.inverse() * (hip - pose.translation.vector);
            prop_assume!(r.z > 0.05);
            let back = m.leg_ik(side, &pose).map_err(|e| TestCaseError::fail(e.to_string()))?;
            let err = (back - q).abs().max();
            prop_assert!(err < 1e-9, "{side}: q {q:?} back {back:?} err {err}");
        }
    }

    #[test]
    fn fk_inverts_ik(
        x in -0.25..0.25f64, dy in -0.12..0.12f64, z in -0.86..-0.55f64,
        roll in -0.3..0.3f64, pitch in -0.5..0.5f64, yaw in -0.4..0.4f64,
    ) {
        let m = model();
        for side in Side::BOTH {
            let y = side.sign() * 0.09 + dy;
            let pose = iso_from_xyz_rpy(Vector3::new(x, y, z), Rpy::new(roll, pitch, yaw));
            match m.leg_ik(side, &pose) {
                Ok(q) => {
                    let back = m.leg_fk(side, &q);
                    let err = pose_error(&back, &pose);
                    prop_assert!(err < 1e-9, "{side}: err {err}");
                }
                // Poses outside the joint limits are allowed to fail, with the typed error.
                Err(IkError::JointLimit { .. } | IkError::OutOfReach { .. }) => {}
                Err(e) => prop_assert!(false, "unexpected {e}"),
            }
        }
    }

    #[test]
    fn ik_trig_and_com_from_trig_match(q_l in leg_angles(Side::Left), q_r in leg_angles(Side::Right)) {
        let m = model();
        let mut q = JointVector::zeros();
        let mut trig = [[(1.0, 0.0); LEG_JOINTS]; 2];
        for (side, legq) in [(Side::Left, q_l), (Side::Right, q_r)] {
            let pose = m.leg_fk(side, &legq);
            let hip = m.leg(side).hip_pv_m;
            prop_assume!((pose.rotation.inverse() * (hip - pose.translation.vector)).z > 0.05);
            let (back, t) = m.leg_ik_trig(side, &pose).map_err(|e| TestCaseError::fail(e.to_string()))?;
            for k in 0..LEG_JOINTS {
                prop_assert!((t[k].0 - back[k].cos()).abs() < 1e-12 && (t[k].1 - back[k].sin()).abs() < 1e-12, "joint {k}");
            }
            loch_model::set_leg_angles(&mut q, side, &back);
            trig[side.index()] = t;
        }
        let a = m.com_pv(&q);
        let b = m.com_pv_from_trig(&trig, [0.0, 0.0]);
        prop_assert!((a - b).norm() < 1e-12, "{a:?} vs {b:?}");
    }

    #[test]
    fn clamped_ik_never_nan(
        x in -2.0..2.0f64, y in -2.0..2.0f64, z in -2.0..2.0f64,
        roll in -3.0..3.0f64, pitch in -3.0..3.0f64, yaw in -3.0..3.0f64,
    ) {
        let m = model();
        let pose = iso_from_xyz_rpy(Vector3::new(x, y, z), Rpy::new(roll, pitch, yaw));
        for side in Side::BOTH {
            if let Ok(q) = m.leg_ik(side, &pose) {
                prop_assert!(q.iter().all(|v| v.is_finite()));
            }
            if let Ok((q, _)) = m.leg_ik_clamped(side, &pose) {
                prop_assert!(q.iter().all(|v| v.is_finite()));
                for k in 0..LEG_JOINTS {
                    prop_assert!(m.limits[leg_offset(side) + k].contains(q[k]));
                }
            }
        }
    }
}

fn straight_down(m: &RobotModel, side: Side, distance_m: f64) -> Isometry3<f64> {
    let hip = m.leg(side).hip_pv_m;
    Isometry3::translation(hip.x, hip.y, hip.z - distance_m)
}

#[test]
fn reach_boundary() {
    let m = model();
    let reach = m.leg(Side::Left).thigh_m + m.leg(Side::Left).shank_m;
    assert!((reach - 0.76).abs() < 1e-12);
    // Exactly stretched: a solution with the knee straight.
    let q = m.leg_ik(Side::Left, &straight_down(&m, Side::Left, reach)).expect("reachable at full stretch");
    assert!(q.abs().max() < 1e-7, "{q:?}");
    // Beyond: OutOfReach with the numbers.
    match m.leg_ik(Side::Left, &straight_down(&m, Side::Left, reach + 1e-6)) {
        Err(IkError::OutOfReach { side: Side::Left, distance_m, max_m }) => {
            assert!((distance_m - reach - 1e-6).abs() < 1e-12);
            assert!((max_m - reach).abs() < 1e-12);
        }
        other => panic!("expected OutOfReach, got {other:?}"),
    }
    // The clamped variant answers and says by how much.
    let (q, clamp) =
        m.leg_ik_clamped(Side::Left, &straight_down(&m, Side::Left, reach + 0.01)).expect("clamped");
    assert!(q.iter().all(|v| v.is_finite()));
    assert!((clamp.reach_clamped_m - 0.01).abs() < 1e-8, "{clamp:?}");
    assert!(!clamp.is_exact());
}

#[test]
fn too_close_and_inverted() {
    let m = model();
    // Thigh and shank are equal: the fully folded leg puts the ankle at the hip.
    match m.leg_ik(Side::Right, &straight_down(&m, Side::Right, 0.0)) {
        Err(IkError::FootInverted { .. } | IkError::TooClose { .. }) => {}
        other => panic!("expected a refusal, got {other:?}"),
    }
    // A foot above the hip.
    let hip = m.leg(Side::Right).hip_pv_m;
    let above = Isometry3::translation(hip.x, hip.y, hip.z + 0.3);
    assert_eq!(m.leg_ik(Side::Right, &above), Err(IkError::FootInverted { side: Side::Right }));
    // NaN anywhere.
    let nan = Isometry3::translation(f64::NAN, 0.0, -0.7);
    assert_eq!(m.leg_ik(Side::Right, &nan), Err(IkError::NonFinite { side: Side::Right }));
    assert_eq!(m.leg_ik_clamped(Side::Right, &nan), Err(IkError::NonFinite { side: Side::Right }));
}

#[test]
fn joint_limit_boundary() {
    let m = model();
    let knee = 3; // index within the leg
    let lim = m.limits[knee];
    let mut q = LegAngles::zeros();
    q[2] = -0.6;
    q[3] = lim.upper_rad; // exactly at the limit: accepted
    q[4] = -0.3;
    let pose = m.leg_fk(Side::Left, &q);
    let back = m.leg_ik(Side::Left, &pose).expect("at the limit is inside");
    assert!((back[3] - lim.upper_rad).abs() < 1e-9);
    // Hip yaw beyond its upper limit.
    let yaw_lim = m.limits[0];
    let mut q = LegAngles::zeros();
    q[0] = yaw_lim.upper_rad + 0.05;
    q[3] = 0.5;
    q[2] = -0.25;
    q[4] = -0.25;
    let pose = m.leg_fk(Side::Left, &q);
    match m.leg_ik(Side::Left, &pose) {
        Err(IkError::JointLimit { joint: 0, value_rad, min_rad, max_rad }) => {
            assert!((value_rad - q[0]).abs() < 1e-9);
            assert_eq!((min_rad, max_rad), (yaw_lim.lower_rad, yaw_lim.upper_rad));
        }
        other => panic!("expected JointLimit on hip yaw, got {other:?}"),
    }
    let (clamped, report) = m.leg_ik_clamped(Side::Left, &pose).expect("clamped");
    assert_eq!(clamped[0], yaw_lim.upper_rad);
    assert_eq!(report.joints_clamped, 1);
    let msg = m.leg_ik(Side::Left, &pose).unwrap_err().to_string();
    assert!(msg.contains("l_hip_yaw"), "{msg}");
}

#[test]
fn com_by_hand() {
    let m = model();
    assert!((m.total_mass_kg - 80.0).abs() < 1e-9);
    // All joints at zero, the sums worked out by hand from configs/loch.urdf:
    // legs: 1.0*-0.08 + 1.5*-0.08 + 6*-0.25 + 3.5*-0.63 + 0.5*-0.84 + 1.5*-0.91 = -5.69 each;
    // waist yaw link 2 * 0.10, trunk 40 * 0.40; feet x: 2 * 1.5 * 0.02.
    let com = m.com_pv(&JointVector::zeros());
    assert!((com.z - (16.2 - 11.38) / 80.0).abs() < 1e-12, "{com:?}");
    assert!((com.x - 0.06 / 80.0).abs() < 1e-12, "{com:?}");
    assert!(com.y.abs() < 1e-12, "{com:?}");
    // Trunk pitched forward by 90 degrees: its COM moves to (0.30, 0, 0.10).
    let mut q = JointVector::zeros();
    q[loch_model::WAIST_PITCH] = std::f64::consts::FRAC_PI_2;
    let com = m.com_pv(&q);
    assert!((com.x - (40.0 * 0.30 + 0.06) / 80.0).abs() < 1e-12, "{com:?}");
    assert!((com.z - (0.2 + 4.0 - 11.38) / 80.0).abs() < 1e-12, "{com:?}");
}

#[test]
fn world_pose_from_base_foot() {
    let m = model();
    let mut q = JointVector::zeros();
    for side in Side::BOTH {
        let o = leg_offset(side);
        q[o + 2] = -0.4;
        q[o + 3] = 0.8;
        q[o + 4] = -0.4;
    }
    let body = m.body_fk(&q);
    let ankle = m.sole(Side::Right).ankle_height_m();
    let w_from_rf = Isometry3::translation(0.0, -0.09, ankle);
    let w_from_pv = m.w_from_pv(&q, Side::Right, &w_from_rf);
    // The feet are level and the pelvis is above them.
    let w_from_lf = w_from_pv * body.feet.pv_from_lf;
    assert!((w_from_lf.translation.z - ankle).abs() < 1e-12);
    assert!((w_from_lf.translation.y - 0.09).abs() < 1e-12);
    let height = w_from_pv.translation.z;
    let expected = ankle + 0.08 + 2.0 * 0.38 * 0.4f64.cos();
    assert!((height - expected).abs() < 1e-12, "{height} vs {expected}");
    // feet_fk agrees with body_fk.
    assert_eq!(m.feet_fk(&q), body.feet);
}
