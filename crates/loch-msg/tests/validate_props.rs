//! `validate` never panics, whatever the bytes: every message is built from arbitrary field
//! values (any f64 bit pattern, NaN and infinities included; any byte), as a message read from
//! a hostile or broken process would be. And what it accepts is finite.

use loch_model::JOINT_COUNT;
use loch_msg::{CanFrameMsg, JointCommand, JointState, PlannerStatus, SensorFrame, WalkRequest};
use proptest::prelude::*;

/// Any f64 bit pattern, with extra weight on the special values.
fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        1 => any::<u64>().prop_map(f64::from_bits),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(-0.0),
        4 => -10.0f64..10.0,
    ]
}

fn f64s<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::collection::vec(any_f64(), N).prop_map(|v| {
        let mut a = [0.0; N];
        a.copy_from_slice(&v);
        a
    })
}

fn bytes<const N: usize>() -> impl Strategy<Value = [u8; N]> {
    proptest::collection::vec(any::<u8>(), N).prop_map(|v| {
        let mut a = [0u8; N];
        a.copy_from_slice(&v);
        a
    })
}

/// A small byte with extra weight on the valid codes (so that validation gets past the first
/// check now and then).
fn code() -> impl Strategy<Value = u8> {
    prop_oneof![3 => 0u8..12, 1 => any::<u8>()]
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn sensor_frame(
        seq in any::<u64>(), t_ns in any::<u64>(),
        ft_left in f64s::<6>(), ft_right in f64s::<6>(),
        sole_left in f64s::<4>(), sole_right in f64s::<4>(),
        gyro_rpy in f64s::<3>(), gyro_rate in f64s::<3>(),
        source in code(), reserved in bytes::<3>(), flags in any::<u32>(),
    ) {
        let m = SensorFrame {
            seq, t_ns, ft_left_lf: ft_left, ft_right_rf: ft_right, sole_left_n: sole_left, sole_right_n: sole_right, gyro_rpy_w_rad: gyro_rpy, gyro_rate_rad_s: gyro_rate, source, reserved, flags,
        };
        if m.validate().is_ok() {
            let all: Vec<f64> = [&ft_left[..], &ft_right, &sole_left, &sole_right, &gyro_rpy, &gyro_rate].concat();
            prop_assert!(all_finite(&all));
        }
    }

    #[test]
    fn joint_command(
        seq in any::<u64>(), t_ns in any::<u64>(), q in f64s::<JOINT_COUNT>(), sensor_seq in any::<u64>(),
        joint_seq in any::<u64>(), walks_served in any::<u64>(), walk_t_ns in any::<u64>(), core_t0_ns in any::<u64>(),
        flags in any::<u32>(), reserved in bytes::<4>(),
    ) {
        let m = JointCommand { seq, t_ns, q_rad: q, sensor_seq, joint_seq, walks_served, walk_t_ns, core_t0_ns, flags, reserved };
        if m.validate().is_ok() {
            prop_assert!(all_finite(&q));
        }
    }

    #[test]
    fn joint_state(
        seq in any::<u64>(), t_ns in any::<u64>(), q in f64s::<JOINT_COUNT>(), actuation_period_s in any_f64(),
        buffer_underruns in any::<u64>(), fault_code in proptest::collection::vec(any::<u16>(), JOINT_COUNT),
        state in proptest::collection::vec(code(), JOINT_COUNT), bus_flags in any::<u16>(), buffer_fill in any::<u32>(),
    ) {
        let mut m = JointState {
            seq, t_ns, q_rad: q, actuation_period_s, buffer_underruns, bus_flags, buffer_fill, ..JointState::default()
        };
        m.fault_code.copy_from_slice(&fault_code);
        m.state.copy_from_slice(&state);
        if m.validate().is_ok() {
            prop_assert!(all_finite(&q) && actuation_period_s.is_finite());
        }
    }

    #[test]
    fn walk_request(
        seq in any::<u64>(), t_ns in any::<u64>(), params in f64s::<8>(), steps in any::<u32>(),
        kind in code(), reserved in bytes::<3>(),
    ) {
        let m = WalkRequest { seq, t_ns, params, steps, kind, reserved };
        let _ = m.validate();
        for p in loch_msg::WalkParam::ALL {
            let _ = m.param(p);
        }
        let _ = m.kind();
        // What parses is what it carries: the request made again parses the same.
        if let Ok(r) = m.parse() {
            prop_assert_eq!(WalkRequest::from_request(seq, t_ns, &r).parse(), Ok(r));
        }
    }

    #[test]
    fn planner_status(
        seq in any::<u64>(), t_ns in any::<u64>(), zmp_ref in f64s::<2>(), zmp_meas in f64s::<2>(),
        com in f64s::<3>(), scalars in f64s::<3>(), counters in any::<(u64, u64, u32, u32)>(),
        state in code(), phase in code(), support in code(), known in any::<u8>(), reserved in bytes::<3>(),
        request in any::<(u64, u8)>(), feet in f64s::<15>(), controllers in f64s::<4>(),
        last_fault in prop_oneof![bytes::<{ loch_msg::FAULT_TEXT_LEN }>(), "[ -~é]{0,400}".prop_map(|s| {
            let mut m = PlannerStatus::default();
            m.set_last_fault(&s);
            m.last_fault
        })],
    ) {
        let m = PlannerStatus {
            seq, t_ns, zmp_ref_w_m: zmp_ref, zmp_meas_w_m: zmp_meas, com_w_m: com,
            zmp_margin_m: scalars[0], actuation_period_s: scalars[1], period_jitter_s: scalars[2],
            deadline_misses: counters.0, sensor_seq_used: counters.1, steps_done: counters.2,
            buffer_fill: counters.3, state, phase, base_foot: support, known, reserved, last_fault,
            request_t_ns: request.0, request_refused: request.1,
            base_foot_w_m: [feet[0], feet[1], feet[2]], base_foot_w_rpy_rad: [feet[3], feet[4], feet[5]],
            other_foot_w_m: [feet[6], feet[7], feet[8]], target_foot_w_m: [feet[9], feet[10], feet[11]],
            target_foot_w_rpy_rad: [feet[12], feet[13], feet[14]], balance_offset_m: [controllers[0], controllers[1]],
            landing_rad: [controllers[2], controllers[3]],
        };
        let _ = m.last_fault();
        if m.validate().is_ok() {
            let all: Vec<f64> = [&zmp_ref[..], &zmp_meas, &com, &scalars, &feet, &controllers].concat();
            prop_assert!(all_finite(&all));
            prop_assert!(loch_msg::text::read_text(&m.last_fault).is_ok());
            prop_assert_eq!(known & !loch_msg::status_known::KNOWN, 0);
        }
    }

    #[test]
    fn can_frame(
        seq in any::<u64>(), t_ns in any::<u64>(), id in prop_oneof![0u32..0x900, any::<u32>()],
        flags in any::<u8>(), len in prop_oneof![0u8..=64, any::<u8>()], reserved in bytes::<2>(),
        data in bytes::<64>(),
    ) {
        let m = CanFrameMsg { seq, t_ns, id, flags, len, reserved, data };
        if m.validate().is_ok() {
            prop_assert!(usize::from(m.len) <= loch_msg::CAN_MAX_DATA);
            prop_assert!(m.data().len() <= usize::from(m.len));
        }
        let _ = m.data();
    }

    #[test]
    fn can_frame_constructor(id in any::<u32>(), flags in any::<u8>(), data in proptest::collection::vec(any::<u8>(), 0..80)) {
        if let Ok(f) = CanFrameMsg::new(1, 2, id, flags, &data) {
            prop_assert_eq!(f.validate(), Ok(()));
            if flags & loch_msg::can_flags::RTR == 0 {
                prop_assert_eq!(f.data(), &data[..]);
            }
        }
    }
}
