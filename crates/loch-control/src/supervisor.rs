//! The safety supervisor: validation of what comes in, limits on what goes out.

use crate::error::Fault;
use loch_model::{JOINT_COUNT, JointLimits, JointVector};
use nalgebra::Vector6;

/// Physical ranges of the sensor values: anything outside is a broken sensor or cable.
pub const MAX_FORCE_N: f64 = 5000.0;
/// Largest plausible torque at the ankle sensor (N m).
pub const MAX_TORQUE_NM: f64 = 500.0;
/// Largest plausible sole pressure reading (N).
pub const MAX_SOLE_N: f64 = 5000.0;
/// Largest plausible trunk rate (rad/s).
pub const MAX_RATE_RAD_S: f64 = 20.0;

/// One sensor sample as the controller takes it (the daemons map their messages onto it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSample {
    /// When it was taken (s, the controller's clock).
    pub t_s: f64,
    /// Wrench of the floor on each foot (left, right), foot frame at the sensor:
    /// f_x, f_y, f_z (N), τ_x, τ_y, τ_z (N m).
    pub ft: [Vector6<f64>; 2],
    /// Sole pressure sensors (left, right), front left, front right, rear left, rear right (N).
    pub sole_n: [[f64; 4]; 2],
    /// Trunk attitude from the gyro: roll, pitch, yaw of {PV} in {W} (rad).
    pub gyro_rpy_rad: [f64; 3],
    /// Trunk rates (rad/s).
    pub gyro_rate_rad_s: [f64; 3],
}

/// The drives' feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFeedback {
    /// When it was read (s).
    pub t_s: f64,
    /// Measured joint angles (rad).
    pub q: JointVector,
    /// Per joint: 0 = fine, else a fault code (heartbeat lost, EMCY, drive fault, bus-off).
    pub fault_code: [u16; JOINT_COUNT],
    /// How long a command waits between the controller and the drives (s): the actuation
    /// buffer's fill times its period. 0 where commands go straight to the drives.
    pub command_latency_s: f64,
}

/// `value <= limit`, false for NaN.
fn at_most(value: f64, limit: f64) -> bool {
    value <= limit
}

/// Checks a sensor sample: finite, in range, fresh.
pub fn check_sensor(s: &SensorSample, now_s: f64, max_age_s: f64) -> Result<(), Fault> {
    let age = now_s - s.t_s;
    if !at_most(age, max_age_s) {
        return Err(Fault::StaleSensor { age_s: age, limit_s: max_age_s });
    }
    const FT: [&str; 6] = ["ft.fx", "ft.fy", "ft.fz", "ft.tx", "ft.ty", "ft.tz"];
    for w in &s.ft {
        for (k, v) in w.iter().enumerate() {
            let max = if k < 3 { MAX_FORCE_N } else { MAX_TORQUE_NM };
            if !at_most(v.abs(), max) {
                return Err(Fault::InvalidSensor { field: FT[k], value: *v });
            }
        }
    }
    for foot in &s.sole_n {
        for v in foot {
            if !(-1.0..=MAX_SOLE_N).contains(v) {
                return Err(Fault::InvalidSensor { field: "sole", value: *v });
            }
        }
    }
    for v in &s.gyro_rpy_rad {
        if !at_most(v.abs(), std::f64::consts::PI + 1e-9) {
            return Err(Fault::InvalidSensor { field: "gyro_rpy", value: *v });
        }
    }
    for v in &s.gyro_rate_rad_s {
        if !at_most(v.abs(), MAX_RATE_RAD_S) {
            return Err(Fault::InvalidSensor { field: "gyro_rate", value: *v });
        }
    }
    Ok(())
}

/// Checks the joint feedback: finite, fresh, no drive fault.
pub fn check_joints(j: &JointFeedback, now_s: f64, max_age_s: f64) -> Result<(), Fault> {
    let age = now_s - j.t_s;
    if !at_most(age, max_age_s) {
        return Err(Fault::InvalidJointState { field: "age_s", value: age });
    }
    if let Some(v) = j.q.iter().find(|v| !v.is_finite()) {
        return Err(Fault::InvalidJointState { field: "q", value: *v });
    }
    if let Some((joint, code)) = j.fault_code.iter().enumerate().find(|(_, c)| **c != 0) {
        return Err(Fault::DriveFault { joint, code: *code });
    }
    Ok(())
}

/// The last step before a command leaves: every joint inside its position limits and no
/// joint faster than its velocity limit over one period. Returns the joints it clamped as
/// a bit mask. A non-finite command value keeps the previous command for that joint.
pub fn limit_command(
    q: &mut JointVector,
    previous: &JointVector,
    limits: &[JointLimits; JOINT_COUNT],
    period_s: f64,
) -> u16 {
    let mut clamped = 0u16;
    for k in 0..JOINT_COUNT {
        let lim = &limits[k];
        let mut v = if q[k].is_finite() { q[k] } else { previous[k] };
        let step = lim.velocity_rad_s * period_s;
        let lo = (previous[k] - step).max(lim.lower_rad);
        let hi = (previous[k] + step).min(lim.upper_rad);
        // A previous command outside the limits (it cannot be, but) still moves inwards.
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (lim.lower_rad, lim.upper_rad) };
        if v < lo || v > hi || !q[k].is_finite() {
            v = v.clamp(lo, hi);
            clamped |= 1 << k;
        }
        q[k] = v;
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_position_velocity_and_nan() {
        let model = loch_model::nominal().expect("model");
        let prev = JointVector::zeros();
        let mut q = JointVector::zeros();
        q[3] = 1.0; // knee: 8 rad/s * 0.005 s = 0.04 rad at most
        q[0] = -5.0; // hip yaw: far beyond its limits
        q[5] = f64::NAN;
        let mask = limit_command(&mut q, &prev, &model.limits, 0.005);
        assert!((q[3] - 0.04).abs() < 1e-12);
        assert!((q[0] + 0.03).abs() < 1e-12, "{}", q[0]);
        assert_eq!(q[5], 0.0);
        assert_eq!(mask, (1 << 0) | (1 << 3) | (1 << 5));
        assert!(q.iter().all(|v| v.is_finite()));
    }
}
