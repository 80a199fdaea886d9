//! Forward and inverse kinematics of the legs, and the whole-body centre of mass.
//!
//! The leg is hip yaw (z), hip roll (x), hip pitch (y), knee (y), ankle pitch (y), ankle roll
//! (x); the three hip axes meet at the hip centre and the two ankle axes at the ankle, so the
//! inverse kinematics is in closed form. With every joint at zero the leg hangs straight down
//! and the foot frame has the axes of {PV}. A positive knee angle bends the knee.

use crate::error::IkError;
use crate::model::{BodyMass, RobotModel};
use crate::{JointVector, LEG_JOINTS, LegAngles, Side, WAIST_PITCH, WAIST_YAW, leg_offset};
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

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

/// Cosine and sine of each of a leg's six joint angles, as the closed-form IK finds them: the
/// forward kinematics can use them without evaluating a trigonometric function.
pub type LegTrig = [(f64, f64); LEG_JOINTS];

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
        self.leg_ik_trig(side, pv_from_foot).map(|(q, _)| q)
    }

    /// [`Self::leg_ik`], with the cosine and sine of every angle for [`Self::com_pv_from_trig`].
    pub fn leg_ik_trig(
        &self,
        side: Side,
        pv_from_foot: &Isometry3<f64>,
    ) -> Result<(LegAngles, LegTrig), IkError> {
        let (q, clamp, trig) = self.solve_leg(side, pv_from_foot, false)?;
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
        Ok((q, trig))
    }

    /// Inverse kinematics that always answers for a finite target: the hip-ankle distance is
    /// brought into the reachable range and each angle into its limits, and the report says
    /// what was changed (then the foot is not exactly at the target).
    pub fn leg_ik_clamped(
        &self,
        side: Side,
        pv_from_foot: &Isometry3<f64>,
    ) -> Result<(LegAngles, IkClamp), IkError> {
        let (mut q, mut clamp, _) = self.solve_leg(side, pv_from_foot, true)?;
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
    ) -> Result<(LegAngles, IkClamp, LegTrig), IkError> {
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
        // ankle pitch = φ1 - φ2, with φ1 = atan2(-a sin(knee), a cos(knee) + b) and
        // φ2 = atan2(r_x, |r_yz|); their cosines and sines come from the same vectors.
        let (x1, y1) = (a * cos_knee + b, -a * sin_knee);
        let ryz = len2(r.y, r.z);
        let ankle_pitch = y1.atan2(x1) - r.x.atan2(ryz);
        let (c1, s1) = unit(x1, y1);
        let (c2, s2) = unit(ryz, r.x);
        let (ca, sa) = (c1 * c2 + s1 * s2, s1 * c2 - c1 * s2);
        let ankle_roll = r.y.atan2(r.z);
        let (cr, sr) = unit(r.z, r.y);
        // Rz(hip yaw) Rx(hip roll) Ry(hip pitch) = R_foot Rx(-ankle roll) Ry(-(knee + ankle pitch)).
        let (c34, s34) = (cos_knee * ca - sin_knee * sa, sin_knee * ca + cos_knee * sa);
        let hip = rot.matrix() * rot_x_cs(cr, -sr) * rot_y_cs(c34, -s34);
        let m = hip;
        let hip_yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
        let rho = len2(m[(0, 1)], m[(1, 1)]);
        let hip_roll = m[(2, 1)].atan2(rho);
        let hip_pitch = (-m[(2, 0)]).atan2(m[(2, 2)]);
        let trig = [
            unit_or(m[(1, 1)], -m[(0, 1)], hip_yaw),
            unit_or(rho, m[(2, 1)], hip_roll),
            unit_or(m[(2, 2)], -m[(2, 0)], hip_pitch),
            (cos_knee, sin_knee),
            (ca, sa),
            (cr, sr),
        ];
        let q = LegAngles::from([hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]);
        if q.iter().all(|v| v.is_finite()) { Ok((q, clamp, trig)) } else { Err(IkError::NonFinite { side }) }
    }

    /// The whole-body centre of mass in {PV} from the cosines and sines of the leg angles
    /// (as [`Self::leg_ik_trig`] gives them) and the two waist angles: the same as
    /// [`Self::com_pv`], without a trigonometric function for the legs.
    #[must_use]
    pub fn com_pv_from_trig(&self, legs: &[LegTrig; 2], waist_rad: [f64; 2]) -> Vector3<f64> {
        let mut moment = self.pelvis.com_m * self.pelvis.mass_kg;
        for side in Side::BOTH {
            let leg = self.leg(side);
            let mut r = Matrix3::identity();
            let mut p = Vector3::zeros();
            for ((joint, body), &(c, s)) in leg.chain.iter().zip(&leg.bodies).zip(&legs[side.index()]) {
                p += r * joint.parent_from_joint.translation.vector;
                r = turn(&r, joint.axis_index, c, s);
                moment += (p + r * body.com_m) * body.mass_kg;
            }
        }
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        for (k, q) in waist_rad.iter().enumerate() {
            let joint = &self.waist[k];
            p += r * joint.parent_from_joint.translation.vector;
            let (s, c) = q.sin_cos();
            r = turn(&r, joint.axis_index, c, s);
            let body = &self.waist_bodies[k];
            moment += (p + r * body.com_m) * body.mass_kg;
        }
        moment / self.total_mass_kg
    }
}

/// |(x, y)|. The values here are lengths of a metre or so and matrix entries, far from
/// overflow, so the plain formula serves (and is several times faster than `hypot`).
fn len2(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// (x, y) / |(x, y)|: the cosine and sine of atan2(y, x).
fn unit(x: f64, y: f64) -> (f64, f64) {
    let h = len2(x, y);
    if h > 0.0 { (x / h, y / h) } else { (1.0, 0.0) }
}

/// [`unit`], falling back on the angle itself when the vector vanishes.
fn unit_or(x: f64, y: f64, angle: f64) -> (f64, f64) {
    let h = len2(x, y);
    if h > 1e-12 {
        (x / h, y / h)
    } else {
        let (s, c) = angle.sin_cos();
        (c, s)
    }
}

fn rot_x_cs(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

fn rot_y_cs(c: f64, s: f64) -> Matrix3<f64> {
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// `r` times the rotation about axis `axis` (0 = x, 1 = y, 2 = z) with cosine `c`, sine `s`:
/// two columns of `r` turn into each other, the third stays.
#[inline]
fn turn(r: &Matrix3<f64>, axis: usize, c: f64, s: f64) -> Matrix3<f64> {
    #[inline(always)]
    fn mix<const I: usize, const J: usize>(r: &Matrix3<f64>, c: f64, s: f64) -> Matrix3<f64> {
        let mut out = *r;
        let (a, b) = (r.fixed_view::<3, 1>(0, I).into_owned(), r.fixed_view::<3, 1>(0, J).into_owned());
        out.fixed_view_mut::<3, 1>(0, I).copy_from(&(a * c + b * s));
        out.fixed_view_mut::<3, 1>(0, J).copy_from(&(b * c - a * s));
        out
    }
    match axis {
        0 => mix::<1, 2>(r, c, s),
        1 => mix::<2, 0>(r, c, s),
        _ => mix::<0, 1>(r, c, s),
    }
}

fn weighted(pv_from_body: &Isometry3<f64>, body: &BodyMass) -> Vector3<f64> {
    (pv_from_body * Point3::from(body.com_m)).coords * body.mass_kg
}
