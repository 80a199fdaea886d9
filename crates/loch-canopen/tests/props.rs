//! Property tests: no byte sequence panics a decoder; encoders and decoders round-trip.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use loch_canopen::bus::{CanFrame, CanId, fd_len_at_least};
use loch_canopen::candump::{CandumpLine, parse_line};
use loch_canopen::cia301::Cob;
use loch_canopen::cia301::{
    Emcy, NmtCommand, NmtState, NodeId, OdAddress, SdoData, SdoRequest, SdoResponse, decode_emcy,
    decode_heartbeat, decode_nmt, decode_sdo_request, decode_sdo_response, decode_sync, encode_emcy,
    encode_heartbeat, encode_nmt, encode_sdo_request, encode_sdo_response,
};
use loch_canopen::cia402::{
    Command, DriveState, PdoLayout, Rpdo1, RxObject, Tpdo1, TxObject, decode_rpdo1, decode_tpdo1,
    encode_rpdo1, encode_tpdo1,
};
use loch_canopen::transmission::{JointLimit, Transmission, check_target};
use proptest::prelude::*;
use std::time::Duration;

fn any_id() -> impl Strategy<Value = CanId> {
    prop_oneof![
        (0u16..=0x7FF).prop_map(|r| CanId::standard(r).unwrap()),
        (0u32..=0x1FFF_FFFF).prop_map(|r| CanId::extended(r).unwrap()),
    ]
}

/// Any frame a bus could deliver: classic or FD, any ID, any valid length, any bytes.
fn any_frame() -> impl Strategy<Value = CanFrame> {
    (any_id(), proptest::collection::vec(any::<u8>(), 0..=64), any::<bool>(), any::<bool>()).prop_map(
        |(id, mut data, fd, brs)| {
            if fd {
                let len = fd_len_at_least(data.len()).unwrap();
                data.resize(len, 0);
                CanFrame::new_fd(id, &data, brs).unwrap()
            } else {
                data.truncate(8);
                CanFrame::new(id, &data).unwrap()
            }
        },
    )
}

/// Frames whose ID is in the predefined connection set, so the decoders get past the ID check.
fn canopen_frame() -> impl Strategy<Value = CanFrame> {
    (0u16..=0x7FF, proptest::collection::vec(any::<u8>(), 0..=12), any::<bool>()).prop_map(
        |(raw, mut data, fd)| {
            let id = CanId::standard(raw).unwrap();
            if fd {
                let len = fd_len_at_least(data.len()).unwrap();
                data.resize(len, 0);
                CanFrame::new_fd(id, &data, true).unwrap()
            } else {
                data.truncate(8);
                CanFrame::new(id, &data).unwrap()
            }
        },
    )
}

fn layouts() -> impl Strategy<Value = PdoLayout> {
    (any::<bool>(), any::<bool>()).prop_map(|(r, t)| PdoLayout {
        rpdo1: if r {
            [RxObject::Controlword, RxObject::TargetPosition]
        } else {
            [RxObject::TargetPosition, RxObject::Controlword]
        },
        tpdo1: if t {
            [TxObject::Statusword, TxObject::PositionActual]
        } else {
            [TxObject::PositionActual, TxObject::Statusword]
        },
    })
}

fn decode_everything(f: &CanFrame, layout: &PdoLayout) {
    let _ = Cob::of(f.id());
    let _ = decode_nmt(f);
    let _ = decode_sync(f);
    let _ = decode_heartbeat(f);
    let _ = decode_emcy(f);
    let _ = decode_sdo_request(f);
    let _ = decode_sdo_response(f);
    let _ = decode_rpdo1(f, layout);
    if let Ok((_, t)) = decode_tpdo1(f, layout) {
        let _ = DriveState::from_statusword(t.statusword);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn no_frame_panics_a_decoder(f in any_frame(), layout in layouts()) {
        decode_everything(&f, &layout);
    }

    #[test]
    fn no_canopen_frame_panics_a_decoder(f in canopen_frame(), layout in layouts()) {
        decode_everything(&f, &layout);
    }

    #[test]
    fn no_bytes_panic_frame_construction(id in any::<u32>(), data in proptest::collection::vec(any::<u8>(), 0..100), brs in any::<bool>()) {
        let id = CanId::extended(id).unwrap_or(CanId::standard_masked(id as u16));
        if let Ok(f) = CanFrame::new(id, &data) { decode_everything(&f, &PdoLayout::default()); }
        if let Ok(f) = CanFrame::new_fd(id, &data, brs) { decode_everything(&f, &PdoLayout::default()); }
    }

    #[test]
    fn no_text_panics_the_candump_parser(s in "\\PC{0,80}") {
        let _ = parse_line(&s);
    }

    #[test]
    fn no_candump_like_text_panics_the_parser(s in "\\([0-9]{1,12}\\.[0-9]{6}\\) [a-z0-9]{1,6} [0-9A-Fa-f]{0,9}#{1,2}[0-9A-FRa-f]{0,140}") {
        let _ = parse_line(&s);
    }

    #[test]
    fn any_statusword_and_controlword_is_total(w in any::<u16>()) {
        if let Ok(s) = DriveState::from_statusword(w) {
            prop_assert_eq!(DriveState::from_statusword(s.statusword_bits()), Ok(s));
            let _ = s.after(Command::from_controlword(w));
        }
    }

    #[test]
    fn candump_round_trip(f in any_frame(), secs in 0u64..4_000_000_000, micros in 0u32..1_000_000) {
        let ts = Duration::from_secs(secs) + Duration::from_micros(u64::from(micros));
        let line = CandumpLine { timestamp: ts, iface: "can0", frame: &f, dir: None }.to_string();
        let entry = parse_line(&line).map(|e| (e.timestamp, e.iface, e.frame, e.dir));
        prop_assert_eq!(entry, Ok((ts, "can0", f, None)));
    }

    #[test]
    fn pdo_round_trip(node in 1u8..=127, cw in any::<u16>(), pos in any::<i32>(), fd in any::<bool>(), layout in layouts()) {
        let n = NodeId::new(node).unwrap();
        let r = Rpdo1 { controlword: cw, target_position: pos };
        prop_assert_eq!(decode_rpdo1(&encode_rpdo1(n, &layout, &r, fd), &layout), Ok((n, r)));
        let t = Tpdo1 { statusword: cw, position_actual: pos };
        prop_assert_eq!(decode_tpdo1(&encode_tpdo1(n, &layout, &t, fd), &layout), Ok((n, t)));
    }

    #[test]
    fn cia301_round_trips(node in 1u8..=127, code in any::<u16>(), reg in any::<u8>(), m in any::<[u8; 5]>(),
                          index in any::<u16>(), sub in any::<u8>(), value in any::<[u8; 4]>(), len in 1u8..=4, abort in any::<u32>()) {
        let n = NodeId::new(node).unwrap();
        let e = Emcy { code, register: reg, manufacturer: m };
        prop_assert_eq!(decode_emcy(&encode_emcy(n, &e)), Ok((n, e)));
        for s in [NmtState::BootUp, NmtState::Stopped, NmtState::Operational, NmtState::PreOperational] {
            prop_assert_eq!(decode_heartbeat(&encode_heartbeat(n, s)), Ok((n, s)));
        }
        for c in [NmtCommand::Start, NmtCommand::Stop, NmtCommand::EnterPreOperational, NmtCommand::ResetNode, NmtCommand::ResetCommunication] {
            prop_assert_eq!(decode_nmt(&encode_nmt(c, Some(n))), Ok((c, Some(n))));
        }
        let addr = OdAddress::new(index, sub);
        let data = SdoData::new(value, len);
        for req in [SdoRequest::Download { addr, data }, SdoRequest::Upload { addr }, SdoRequest::Abort { addr, code: abort }] {
            prop_assert_eq!(decode_sdo_request(&encode_sdo_request(n, &req)), Ok((n, req)));
        }
        for resp in [SdoResponse::DownloadAck { addr }, SdoResponse::Upload { addr, data }, SdoResponse::Abort { addr, code: abort }] {
            prop_assert_eq!(decode_sdo_response(&encode_sdo_response(n, &resp)), Ok((n, resp)));
        }
    }

    #[test]
    fn transmission_round_trip(cpr in 1.0f64..1e6, sign in prop_oneof![Just(1i8), Just(-1i8)], offset in -1_000_000i32..1_000_000, q in -3.2f64..3.2) {
        let t = Transmission { counts_per_rad: cpr, sign, zero_offset_counts: offset };
        let c = t.to_counts(q).unwrap();
        // Within half a count.
        prop_assert!((t.to_rad(c) - q).abs() <= 0.5 / cpr + 1e-12);
        prop_assert_eq!(t.to_counts(t.to_rad(c)), Ok(c));
    }

    #[test]
    fn bus_edge_never_passes_bad_targets(q in any::<f64>(), lo in -4.0f64..0.0, hi in 0.0f64..4.0, cpr in 1.0f64..1e9) {
        let t = Transmission::new(cpr);
        let l = JointLimit::new(lo, hi);
        if let Ok(c) = check_target(q, &l, &t) {
            prop_assert!(q.is_finite() && q >= lo && q <= hi);
            prop_assert!((t.to_rad(c) - q).abs() <= 0.5 / cpr + 1e-9);
        }
    }
}
