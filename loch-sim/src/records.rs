//! Messages as trace records and back: the one conversion that `loch-ctrl record`, the
//! lockstep run's recorder and the replay all use. A record keeps every field the planning
//! core reads, exactly, so the message read back from it gives the core the same input.

use loch_msg::{
    InvalidCode, JointCommand, JointState, PlannerStatus, SensorFrame, SensorSource, Side, SimState,
    WalkRequest,
};
use loch_trace::{
    CommandRecord, JointStateRecord, SensorRecord, SimStateRecord, StatusRecord, WalkParamsRecord, WalkRecord,
};

/// A sensor frame as its record.
///
/// # Errors
/// A `source` that is no [`SensorSource`] code (a frame that was not validated).
pub fn sensor(f: &SensorFrame) -> Result<SensorRecord, InvalidCode> {
    Ok(SensorRecord {
        seq: f.seq,
        t_ns: f.t_ns,
        source: SensorSource::try_from(f.source)?,
        ft_left_lf: f.ft_left_lf,
        ft_right_rf: f.ft_right_rf,
        sole_left_n: f.sole_left_n,
        sole_right_n: f.sole_right_n,
        gyro_rpy_w_rad: f.gyro_rpy_w_rad,
        gyro_rate_rad_s: f.gyro_rate_rad_s,
    })
}

/// The sensor frame of a record (what the planning core reads of it).
#[must_use]
pub fn sensor_frame(r: &SensorRecord) -> SensorFrame {
    SensorFrame {
        seq: r.seq,
        t_ns: r.t_ns,
        ft_left_lf: r.ft_left_lf,
        ft_right_rf: r.ft_right_rf,
        sole_left_n: r.sole_left_n,
        sole_right_n: r.sole_right_n,
        gyro_rpy_w_rad: r.gyro_rpy_w_rad,
        gyro_rate_rad_s: r.gyro_rate_rad_s,
        source: r.source.code(),
        ..SensorFrame::default()
    }
}

/// A joint command as its record, with everything its tick read.
#[must_use]
pub fn command(c: &JointCommand) -> CommandRecord {
    CommandRecord {
        seq: c.seq,
        t_ns: c.t_ns,
        sensor_seq: c.sensor_seq,
        joint_seq: Some(c.joint_seq),
        walks_served: Some(c.walks_served),
        walk_t_ns: Some(c.walk_t_ns),
        core_t0_ns: Some(c.core_t0_ns),
        flags: c.flags,
        q_rad: c.q_rad,
    }
}

/// A joint state as its record.
#[must_use]
pub fn joint_state(j: &JointState) -> JointStateRecord {
    JointStateRecord {
        seq: j.seq,
        t_ns: j.t_ns,
        q_rad: j.q_rad,
        fault_code: j.fault_code,
        buffer_fill: j.buffer_fill,
        period_ns: (j.actuation_period_s * 1e9).round() as u64,
        actuation_period_s: Some(j.actuation_period_s),
        drive_state: Some(j.state),
    }
}

/// The joint state of a record; None for a record of an older trace, which lacks the drive
/// states and the exact period the planning core reads.
#[must_use]
pub fn joint_state_message(r: &JointStateRecord) -> Option<JointState> {
    Some(JointState {
        seq: r.seq,
        t_ns: r.t_ns,
        q_rad: r.q_rad,
        actuation_period_s: r.actuation_period_s?,
        fault_code: r.fault_code,
        state: r.drive_state?,
        buffer_fill: r.buffer_fill,
        ..JointState::default()
    })
}

/// The planner's status as its record.
///
/// # Errors
/// A `state` or `base_foot` that is no code (a status that was not validated).
pub fn status(s: &PlannerStatus) -> Result<StatusRecord, InvalidCode> {
    Ok(StatusRecord {
        seq: s.seq,
        t_ns: s.t_ns,
        state: s.state()?,
        phase: s.phase,
        base_foot: Side::try_from(s.base_foot)?,
        // Unknown: NaN, `null` in the trace.
        zmp_ref_w_m: s.zmp_ref_w().unwrap_or([f64::NAN; 2]),
        zmp_meas_w_m: s.zmp_meas_w().unwrap_or([f64::NAN; 2]),
        com_w_m: s.com_w().unwrap_or([f64::NAN; 3]),
        zmp_margin_m: s.zmp_margin().unwrap_or(f64::NAN),
        steps_done: s.steps_done,
        last_fault: (!s.last_fault().is_empty()).then(|| s.last_fault().to_string()),
        base_foot_w_m: s.base_foot_w_m,
        base_foot_w_rpy_rad: s.base_foot_w_rpy_rad,
        other_foot_w_m: s.other_foot_w_m,
        target_foot_w_m: s.target_foot_w_m,
        target_foot_w_rpy_rad: s.target_foot_w_rpy_rad,
        balance_offset_m: s.balance_offset_m,
        landing_rad: s.landing_rad,
    })
}

/// A daemon's log line as its record (Foxglove's `foxglove.Log`).
///
/// # Errors
/// A daemon or level byte that is no code (a line that was not validated).
pub fn log(l: &loch_msg::LogLine) -> Result<loch_trace::LogRecord, InvalidCode> {
    let (daemon, level) = (l.daemon()?, l.level()?);
    Ok(loch_trace::LogRecord {
        seq: l.seq,
        timestamp: loch_trace::FoxgloveTime::from_ns(l.t_ns),
        level: level.code(),
        message: l.text().to_string(),
        name: daemon.name().to_string(),
        file: String::new(),
        line: 0,
    })
}

/// The simulator's ground truth as its record.
#[must_use]
pub fn sim_state(s: &SimState) -> SimStateRecord {
    SimStateRecord {
        seq: s.seq,
        t_ns: s.t_ns,
        zmp_w_m: s.zmp_w_m,
        com_w_m: s.com_w_m,
        pelvis_w_m: s.pelvis_w_m,
        zmp_margin_m: s.zmp_margin_m,
        penetration_m: s.penetration_m,
        max_penetration_m: s.max_penetration_m,
        // Validated at the boundary: 0 or 1.
        fallen: s.fallen != 0,
        fall: (!s.fall().is_empty()).then(|| s.fall().to_string()),
    }
}

/// A walk request as its record: a parameter the request leaves out is NaN.
///
/// # Errors
/// A `kind` that is no code (a request that was not validated).
pub fn walk(w: &WalkRequest) -> Result<WalkRecord, InvalidCode> {
    Ok(WalkRecord {
        seq: w.seq,
        t_ns: w.t_ns,
        action: w.kind()?,
        // NaN on the wire and in the record alike: not given.
        params: WalkParamsRecord(w.params),
        steps: w.steps,
    })
}

/// The walk request of a record: every parameter that is not NaN is given.
#[must_use]
pub fn walk_request(r: &WalkRecord) -> WalkRequest {
    let mut req = WalkRequest::new(r.seq, r.t_ns, r.action);
    req.steps = r.steps;
    req.params = r.params.0;
    req
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_msg::{WalkKind, WalkParam};

    #[test]
    fn every_request_kind_and_parameter_comes_back() {
        for &kind in WalkKind::ALL {
            for param in WalkParam::ALL {
                let (lo, hi) = param.wire_range();
                let mut req = WalkRequest::new(3, 99, kind).with_param(param, lo + 0.3 * (hi - lo));
                req.steps = 4;
                // NaN (not given) is not equal to itself: compare the text.
                assert_eq!(format!("{:?}", walk_request(&walk(&req).expect("valid"))), format!("{req:?}"));
            }
        }
        let none = WalkRequest::walk(1, 2, 0);
        assert_eq!(
            format!("{:?}", walk_request(&walk(&none).expect("valid"))),
            format!("{none:?}"),
            "none given"
        );
    }

    #[test]
    fn frames_and_joint_states_come_back_as_the_core_reads_them() {
        let mut f = SensorFrame { seq: 7, t_ns: 123, source: 3, ..SensorFrame::default() };
        f.ft_left_lf = [1.0, -0.0, 3.5, 1e-300, -2.0, 0.1];
        f.gyro_rate_rad_s = [0.1 + 0.2, -0.3, 0.0];
        assert_eq!(sensor_frame(&sensor(&f).expect("valid")), f);
        // A byte that is no code is refused, not recorded as some other value.
        let e = sensor(&SensorFrame { source: 9, ..f }).expect_err("source 9");
        assert_eq!((e.what, e.value), ("sensor source", 9));
        let e = walk(&WalkRequest { kind: 0, ..WalkRequest::walk(1, 2, 0) }).expect_err("kind 0");
        assert_eq!(e.value, 0);
        let e = status(&PlannerStatus::default()).expect_err("a status never filled in");
        assert_eq!(e.value, 0);
        let mut j = JointState {
            seq: 5,
            t_ns: 9,
            actuation_period_s: 0.005 + 1e-12,
            buffer_fill: 3,
            ..JointState::default()
        };
        j.q_rad[4] = 0.123_456_789_012_345_67;
        j.state = [6; 14];
        j.fault_code[2] = 0x8130;
        let back = joint_state_message(&joint_state(&j)).expect("all fields");
        assert_eq!(
            (back.q_rad, back.actuation_period_s, back.state, back.fault_code),
            (j.q_rad, j.actuation_period_s, j.state, j.fault_code)
        );
        let old = JointStateRecord { actuation_period_s: None, ..joint_state(&j) };
        assert!(joint_state_message(&old).is_none(), "an older record lacks what the core reads");
    }
}
