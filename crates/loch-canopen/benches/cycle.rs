//! One 14-joint CAN cycle: encoding (bus-edge check, counts, 14 RPDO1 + SYNC), decoding
//! (14 TPDO1 -> state and radians), and the whole master cycle over a loopback bus.
//!
//! `cargo bench -p loch-canopen --bench cycle`

#![allow(missing_docs, clippy::unwrap_used)]

use divan::{Bencher, black_box};
use loch_canopen::cia301::encode_sync;
use loch_canopen::cia402::{Command, DriveState, Rpdo1, Tpdo1, decode_tpdo1, encode_rpdo1, encode_tpdo1};
use loch_canopen::transmission::check_target;
use loch_canopen::{
    CanBus, CanConfig, CanFrame, CanSetup, DriveBank, DriveParams, JointLimit, Loopback, Master,
};
use loch_model::JOINT_COUNT;

fn main() {
    divan::main();
}

fn setup() -> (CanSetup, [JointLimit; JOINT_COUNT]) {
    (CanConfig::default().validate().unwrap(), [JointLimit::new(-2.0, 2.0); JOINT_COUNT])
}

/// Targets (rad) -> checked counts -> 14 RPDO1 frames + SYNC.
#[divan::bench]
fn encode_cycle(bencher: Bencher) {
    let (setup, limits) = setup();
    let targets: [f64; JOINT_COUNT] = std::array::from_fn(|j| 0.01 * j as f64 - 0.05);
    let cw = Command::EnableOperation.controlword();
    bencher.bench_local(|| {
        let mut frames = [CanFrame::empty(loch_canopen::CanId::standard_masked(0)); JOINT_COUNT + 1];
        let targets = black_box(&targets);
        for (j, f) in frames.iter_mut().take(JOINT_COUNT).enumerate() {
            let joint = &setup.joints[j];
            let counts = check_target(targets[j], &limits[j], &joint.transmission).unwrap();
            *f = encode_rpdo1(
                joint.node,
                &setup.pdo,
                &Rpdo1 { controlword: cw, target_position: counts },
                false,
            );
        }
        frames[JOINT_COUNT] = encode_sync(None, false);
        frames
    });
}

/// 14 TPDO1 frames -> statusword state and position in radians.
#[divan::bench]
fn decode_cycle(bencher: Bencher) {
    let (setup, _) = setup();
    let frames: [CanFrame; JOINT_COUNT] = std::array::from_fn(|j| {
        let t = Tpdo1 { statusword: 0x1237, position_actual: 1000 * j as i32 - 7000 };
        encode_tpdo1(setup.joints[j].node, &setup.pdo, &t, false)
    });
    bencher.bench_local(|| {
        let mut out = [(DriveState::NotReadyToSwitchOn, 0.0f64); JOINT_COUNT];
        for (j, f) in black_box(&frames).iter().enumerate() {
            let (_, t) = decode_tpdo1(f, &setup.pdo).unwrap();
            let state = DriveState::from_statusword(t.statusword).unwrap();
            out[j] = (state, setup.joints[j].transmission.to_rad(t.position_actual));
        }
        out
    });
}

/// `Master::cycle` for 14 enabled drives: read 14 TPDO1, check and send 14 RPDO1 + SYNC.
/// Each iteration also queues the drives' 14 TPDO1 and drains the master's 15 frames on the
/// other end (plain copies).
#[divan::bench]
fn master_cycle(bencher: Bencher) {
    let (setup, limits) = setup();
    let mut master = Master::new(setup, limits).unwrap();
    let (mut m, mut d) = Loopback::pair(256);
    let mut bank = DriveBank::for_bus(&setup, 0, DriveParams::default(), |_| 0);
    master.request_enable();
    let mut t = 0.0;
    let targets = [0.0; JOINT_COUNT];
    for _ in 0..(2 * master.startup_cycles() + 50) {
        master.cycle(t, Some(&targets), std::slice::from_mut(&mut m));
        bank.step(t, &mut d);
        t += 0.005;
    }
    let r = master.cycle(t, Some(&targets), std::slice::from_mut(&mut m));
    assert!(r.all_enabled);
    while let Ok(Some(_)) = d.try_recv() {}
    let tpdos: [CanFrame; JOINT_COUNT] = std::array::from_fn(|j| {
        let t = Tpdo1 { statusword: 0x1237, position_actual: 0 };
        encode_tpdo1(setup.joints[j].node, &setup.pdo, &t, false)
    });
    bencher.bench_local(|| {
        for f in &tpdos {
            let _ = d.try_send(f);
        }
        t += 0.005;
        let r = master.cycle(t, Some(black_box(&targets)), std::slice::from_mut(&mut m));
        while let Ok(Some(_)) = d.try_recv() {}
        r.all_enabled
    });
}

/// Master and 14 emulated drives stepped in lockstep (the simulator's cost per cycle).
#[divan::bench]
fn master_and_emulated_drives(bencher: Bencher) {
    let (setup, limits) = setup();
    let mut master = Master::new(setup, limits).unwrap();
    let (mut m, mut d) = Loopback::pair(256);
    let mut bank = DriveBank::for_bus(&setup, 0, DriveParams::default(), |_| 0);
    master.request_enable();
    let mut t = 0.0;
    let targets = [0.01; JOINT_COUNT];
    bencher.bench_local(|| {
        let r = master.cycle(t, Some(black_box(&targets)), std::slice::from_mut(&mut m));
        bank.step(t, &mut d);
        t += 0.005;
        r.all_enabled
    });
}
