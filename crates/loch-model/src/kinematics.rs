//! Forward and inverse kinematics of the legs, and the whole-body centre of mass.
//!
//! The leg is hip yaw (z), hip roll (x), hip pitch (y), knee (y), ankle pitch (y), ankle roll
//! (x); the three hip axes meet at the hip centre and the two ankle axes at the ankle, so the
//! inverse kinematics is in closed form. With every joint at zero the leg hangs straight down
//! and the foot frame has the axes of {PV}. A positive knee angle bends the knee.

use crate::error::IkError;
use crate::frames::{rot_x, rot_y};
use crate::model::{BodyMass, RobotModel};
use crate::{JointVector, LEG_JOINTS, LegAngles, Side, WAIST_PITCH, WAIST_YAW, leg_offset};
use nalgebra::{Isometry3, Point3, Vector3};

/// The two ankle frames relative to the pelvis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeetPoses {
    /// {PV} <- {LF}.
    pub pv_from_lf: Isometry3<f64>,
    /// {PV} <- {RF}.
    pub pv_from_rf: Isometry3<f64>,
}

impl FeetPoses {
    /// {PV} <- the foot frame of `side`.
    #[must_use]
    pub fn pv_from_foot(&self, side: Side) -> &Isometry3<f64> {
        match side {
            Side::Left => &self.pv_from_lf,
            Side::Right => &self.pv_from_rf,
        }
    }
}

/// Forward kinematics of the whole robot relative to {PV}: both feet and the centre of mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// The ankle frames.
    pub feet: FeetPoses,
    /// The whole-body centre of mass in {PV} (m).
    pub com_pv_m: Vector3<f64>,
}

/// What [`RobotModel::leg_ik_clamped`] had to change to give a solution.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct IkClamp {
    /// How far the hip-ankle distance was moved into the reachable range (m); 0 if not.
    pub reach_clamped_m: f64,
    /// Bit `k` set: joint `k` of the leg (0 = hip yaw .. 5 = ankle roll) was held at a limit.
    pub joints_clamped: u8,
}

impl IkClamp {
    /// Whether nothing was clamped.
    #[must_use]
    pub fn is_exact(&self) -> bool {
        self.reach_clamped_m == 0.0 && self.joints_clamped == 0
    }
}

/// Margin kept from the fully stretched and fully folded leg by the clamped IK (m).
const REACH_MARGIN_M: f64 = 1e-9;

impl RobotModel {
    /// {PV} <- foot frame of `side` for the six leg angles.
    #[must_use]
    pub fn leg_fk(&self, side: Side, q: &LegAngles) -> Isometry3<f64> {
        let leg = self.leg(side);
        let mut iso = Isometry3::identity();
        for k in 0..LEG_JOINTS {
            iso *= leg.chain[k].transform(q[k]);
        }
        iso
    }

    /// Both ankle frames relative to {PV}.
    #[must_use]
    pub fn feet_fk(&self, q: &JointVector) -> FeetPoses {
        FeetPoses {
            pv_from_lf: self.leg_fk(Side::Left, &crate::leg_angles(q, Side::Left)),
            pv_from_rf: self.leg_fk(Side::Right, &crate::leg_angles(q, Side::Right)),
        }
    }

    /// Both feet and the whole-body centre of mass, relative to {PV}, in one pass.
    #[must_use]
    pub fn body_fk(&self, q: &JointVector) -> BodyState {
        let mut moment = weighted(&Isometry3::identity(), &self.pelvis);
        let mut feet = [Isometry3::identity(); 2];
        for side in Side::BOTH {
            let leg = self.leg(side);
            let base = leg_offset(side);
            let mut iso = Isometry3::identity();
            for k in 0..LEG_JOINTS {
                iso *= leg.chain[k].transform(q[base + k]);
                moment += weighted(&iso, &leg.bodies[k]);
            }
            feet[side.index()] = iso;
        }
        let yaw = self.waist[0].transform(q[WAIST_YAW]);
        moment += weighted(&yaw, &self.waist_bodies[0]);
        let trunk = yaw * self.waist[1].transform(q[WAIST_PITCH]);
        moment += weighted(&trunk, &self.waist_bodies[1]);
        BodyState {
            feet: FeetPoses { pv_from_lf: feet[0], pv_from_rf: feet[1] },
            com_pv_m: moment / self.total_mass_kg,
        }
    }

    /// The whole-body centre of mass in {PV} (m).
    #[must_use]
    pub fn com_pv(&self, q: &JointVector) -> Vector3<f64> {
        self.body_fk(q).com_pv_m
    }

    /// The pelvis in {W} when the `base` foot stands at `w_from_base` (the inverted arm: the
    /// foot on the floor is the base link of the chain).
    #[must_use]
    pub fn w_from_pv(&self, q: &JointVector, base: Side, w_from_base: &Isometry3<f64>) -> Isometry3<f64> {
        let pv_from_base = self.leg_fk(base, &crate::leg_angles(q, base));
        w_from_base * pv_from_base.inverse()
    }

    /// Inverse kinematics of one leg: the six angles that put the foot frame at `pv_from_foot`.
    ///
    /// Closed form; never NaN. Errors when the target is out of reach, too close, has the hip
    /// below the foot's sole plane, or needs an angle outside a joint's limits.
    pub fn leg_ik(&self, side: Side, pv_from_foot: &Isometry3<f64>) -> Result<LegAngles, IkError> {
        let (q, clamp) = self.solve_leg(side, pv_from_foot, false)?;
        debug_assert!(clamp.is_exact());
        let base = leg_offset(side);
        for k in 0..LEG_JOINTS {
            let lim = &self.limits[base + k];
            if !lim.contains(q[k]) {
                return Err(IkError::JointLimit {
                    joint: base + k,
                    value_rad: q[k],
                    min_rad: lim.lower_rad,
                    max_rad: lim.upper_rad,
                });
            }
        }
        Ok(q)
    }

    /// Inverse kinematics that always answers for a finite target: the hip-ankle distance is
    /// brought into the reachable range and each angle into its limits, and the report says
    /// what was changed (then the foot is not exactly at the target).
    pub fn leg_ik_clamped(
        &self,
        side: Side,
        pv_from_foot: &Isometry3<f64>,
    ) -> Result<(LegAngles, IkClamp), IkError> {
        let (mut q, mut clamp) = self.solve_leg(side, pv_from_foot, true)?;
        let base = leg_offset(side);
        for k in 0..LEG_JOINTS {
            let lim = &self.limits[base + k];
            if !lim.contains(q[k]) {
                q[k] = lim.clamp(q[k]);
                clamp.joints_clamped |= 1 << k;
            }
        }
        Ok((q, clamp))
    }

    /// Both legs at once into a joint vector; the waist joints are left as they are in `q`.
    pub fn legs_ik(&self, feet: &FeetPoses, q: &mut JointVector) -> Result<(), IkError> {
        for side in Side::BOTH {
            let leg = self.leg_ik(side, feet.pv_from_foot(side))?;
            crate::set_leg_angles(q, side, &leg);
        }
        Ok(())
    }

    fn solve_leg(
        &self,
        side: Side,
        pv_from_foot: &Isometry3<f64>,
        clamp_reach: bool,
    ) -> Result<(LegAngles, IkClamp), IkError> {
        let t = pv_from_foot.translation.vector;
        let qr = pv_from_foot.rotation.coords;
        if !(t.iter().all(|v| v.is_finite()) && qr.iter().all(|v| v.is_finite())) {
            return Err(IkError::NonFinite { side });
        }
        let leg = self.leg(side);
        let (a, b) = (leg.thigh_m, leg.shank_m);
        let rot = pv_from_foot.rotation.to_rotation_matrix();
        // Ankle -> hip, in the foot frame.
        let mut r = rot.inverse() * (leg.hip_pv_m - t);
        if r.z <= 0.0 {
            return Err(IkError::FootInverted { side });
        }
        let mut clamp = IkClamp::default();
        let (min_m, max_m) = ((a - b).abs(), a + b);
        let mut c = r.norm();
        if c > max_m || c < min_m {
            if !clamp_reach {
                return Err(if c > max_m {
                    IkError::OutOfReach { side, distance_m: c, max_m }
                } else {
                    IkError::TooClose { side, distance_m: c, min_m }
                });
            }
            let target = c.clamp(min_m + REACH_MARGIN_M, max_m - REACH_MARGIN_M);
            clamp.reach_clamped_m = (target - c).abs();
            r *= target / c.max(f64::MIN_POSITIVE);
            c = target;
            if r.z <= 0.0 || r.z.is_nan() {
                return Err(IkError::FootInverted { side });
            }
        }
        let cos_knee = ((c * c - a * a - b * b) / (2.0 * a * b)).clamp(-1.0, 1.0);
        let knee = cos_knee.acos();
        let sin_knee = (1.0 - cos_knee * cos_knee).max(0.0).sqrt();
        let ankle_pitch = (-a * sin_knee).atan2(a * cos_knee + b) - r.x.atan2(r.y.hypot(r.z));
        let ankle_roll = r.y.atan2(r.z);
        // Rz(hip yaw) Rx(hip roll) Ry(hip pitch) = R_foot Rx(-ankle roll) Ry(-(knee + ankle pitch)).
        let hip = rot * rot_x(-ankle_roll) * rot_y(-(knee + ankle_pitch));
        let m = hip.matrix();
        let hip_yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
        let hip_roll = m[(2, 1)].atan2(m[(0, 1)].hypot(m[(1, 1)]));
        let hip_pitch = (-m[(2, 0)]).atan2(m[(2, 2)]);
        let q = LegAngles::from([hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]);
        if q.iter().all(|v| v.is_finite()) { Ok((q, clamp)) } else { Err(IkError::NonFinite { side }) }
    }
}

fn weighted(pv_from_body: &Isometry3<f64>, body: &BodyMass) -> Vector3<f64> {
    (pv_from_body * Point3::from(body.com_m)).coords * body.mass_kg
}
