//! Every decoder of loch-canopen on arbitrary bytes: must never panic.
//!
//! Input: byte 0 flags (bit 0 extended ID, bit 1 FD, bit 2 BRS, bit 3 swapped PDO layout),
//! bytes 1..5 the ID (little-endian, masked), the rest the data (cut to a valid length).
//! The whole input is also fed to the candump line parser as text.

#![no_main]

use libfuzzer_sys::fuzz_target;
use loch_canopen::bus::{CanFrame, CanId, fd_len_at_least};
use loch_canopen::candump::parse_line;
use loch_canopen::cia301::{
    Cob, decode_emcy, decode_heartbeat, decode_nmt, decode_sdo_request, decode_sdo_response, decode_sync,
};
use loch_canopen::cia402::{
    Command, DriveState, PdoLayout, RxObject, TxObject, decode_rpdo1, decode_tpdo1,
};

fuzz_target!(|input: &[u8]| {
    if let Ok(text) = std::str::from_utf8(input) {
        let _ = parse_line(text);
    }
    let Some((&flags, rest)) = input.split_first() else { return };
    let (id_bytes, data) = rest.split_at(rest.len().min(4));
    let mut raw = [0u8; 4];
    raw[..id_bytes.len()].copy_from_slice(id_bytes);
    let raw = u32::from_le_bytes(raw);
    let id = if flags & 1 != 0 {
        CanId::extended(raw & 0x1FFF_FFFF)
    } else {
        CanId::standard((raw & 0x7FF) as u16)
    };
    let Some(id) = id else { return };
    let frame = if flags & 2 != 0 {
        let len = fd_len_at_least(data.len().min(64)).unwrap_or(64);
        let mut buf = [0u8; 64];
        let n = data.len().min(len);
        buf[..n].copy_from_slice(&data[..n]);
        CanFrame::new_fd(id, &buf[..len], flags & 4 != 0)
    } else {
        CanFrame::new(id, &data[..data.len().min(8)])
    };
    let Ok(frame) = frame else { return };
    let layout = if flags & 8 != 0 {
        PdoLayout { rpdo1: [RxObject::TargetPosition, RxObject::Controlword], tpdo1: [TxObject::PositionActual, TxObject::Statusword] }
    } else {
        PdoLayout::default()
    };
    let _ = Cob::of(frame.id());
    let _ = decode_nmt(&frame);
    let _ = decode_sync(&frame);
    let _ = decode_heartbeat(&frame);
    let _ = decode_emcy(&frame);
    let _ = decode_sdo_request(&frame);
    let _ = decode_sdo_response(&frame);
    if let Ok((_, r)) = decode_rpdo1(&frame, &layout) {
        let _ = Command::from_controlword(r.controlword);
    }
    if let Ok((_, t)) = decode_tpdo1(&frame, &layout)
        && let Ok(s) = DriveState::from_statusword(t.statusword)
    {
        let _ = s.after(Command::from_controlword(t.statusword));
    }
});
