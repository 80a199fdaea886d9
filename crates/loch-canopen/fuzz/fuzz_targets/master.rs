//! The master fed arbitrary frames between cycles: must never panic and must send SYNC every
//! cycle.
//!
//! Input: a sequence of records: byte 0 the record's data length (low 4 bits, cut to 8) and
//! whether a cycle runs after it (bit 4) with targets (bit 5); bytes 1..3 the 11-bit ID;
//! then the data.

#![no_main]

use libfuzzer_sys::fuzz_target;
use loch_canopen::bus::{CanBus, CanFrame, CanId};
use loch_canopen::{CanConfig, JointLimit, Loopback, Master};
use loch_model::JOINT_COUNT;

fuzz_target!(|input: &[u8]| {
    let Ok(setup) = CanConfig::default().validate() else { return };
    let limits = [JointLimit::new(-1.0, 1.0); JOINT_COUNT];
    let Ok(mut master) = Master::new(setup, limits) else { return };
    master.request_enable();
    let (mut m, mut d) = Loopback::pair(4096);
    let mut t = 0.0;
    let mut rest = input;
    while let Some((&head, tail)) = rest.split_first() {
        if tail.len() < 2 {
            break;
        }
        let raw = u16::from_le_bytes([tail[0], tail[1]]) & 0x7FF;
        let len = usize::from(head & 0x0F).min(8).min(tail.len() - 2);
        let data = &tail[2..2 + len];
        rest = &tail[2 + len..];
        if let Some(id) = CanId::standard(raw)
            && let Ok(f) = CanFrame::new(id, data)
        {
            let _ = d.try_send(&f);
        }
        if head & 0x10 != 0 {
            let targets = [0.5; JOINT_COUNT];
            let r = master.cycle(t, (head & 0x20 != 0).then_some(&targets), std::slice::from_mut(&mut m));
            assert!(r.buses[0].sync_sent);
            t += 0.005;
            while let Ok(Some(_)) = d.try_recv() {}
        }
    }
});
