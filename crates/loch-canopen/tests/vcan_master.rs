//! The master and 14 emulated drives over a real SocketCAN interface (vcan in a VM):
//! `LOCH_VCAN_IFACE=vcan0 [LOCH_VCAN_FD=1]`. Skipped with a note when unset, failed when
//! `LOCH_REQUIRE_VCAN=1`.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)] // test helpers; index loops over joints read best

mod common;

use loch_canopen::cia402::DriveState;
use loch_canopen::{BusSplit, CanConfig, DriveBank, DriveParams, Master, SocketCanBus};
use loch_model::JOINT_COUNT;

#[test]
fn master_and_drives_over_socketcan() {
    let Ok(iface) = std::env::var("LOCH_VCAN_IFACE") else {
        assert!(
            std::env::var("LOCH_REQUIRE_VCAN").as_deref() != Ok("1"),
            "LOCH_REQUIRE_VCAN=1 but LOCH_VCAN_IFACE is not set"
        );
        eprintln!("note: LOCH_VCAN_IFACE not set: SocketCAN master test skipped (run it in a VM with vcan0)");
        return;
    };
    let fd = std::env::var("LOCH_VCAN_FD").as_deref() == Ok("1");
    let mut config = CanConfig::loch(BusSplit::OneBus, fd);
    config.buses[0].name = iface.clone();
    for j in &mut config.joints {
        j.bus = iface.clone();
    }
    let setup = config.validate().unwrap();
    let limits = common::urdf_limits();
    let start = common::mid_positions(&limits);
    let mut master = Master::new(setup, limits).unwrap();
    let mut m = [SocketCanBus::open(&iface, fd).unwrap()];
    let mut d = SocketCanBus::open(&iface, fd).unwrap();
    let mut bank = DriveBank::for_bus(&setup, 0, DriveParams::default(), |j| {
        setup.joints[j].transmission.to_counts(start[j]).unwrap()
    });
    master.request_enable();
    let targets = start.map(|q| q + 0.02);
    let mut t = 0.0;
    let mut enabled_at = None;
    let mut last = None;
    // Real time between steps so the kernel delivers the frames; no duration is asserted.
    for i in 0..400 {
        // Where they stand until enabled (no drive takes torque before targets come).
        let r = master.cycle(t, Some(if enabled_at.is_some() { &targets } else { &start }), &mut m);
        std::thread::sleep(std::time::Duration::from_millis(1));
        bank.step(t, &mut d);
        std::thread::sleep(std::time::Duration::from_millis(1));
        t += 0.005;
        if r.all_enabled && enabled_at.is_none() {
            enabled_at = Some(i);
        }
        if enabled_at.is_some_and(|e| i > e + 80) {
            last = Some(r);
            break;
        }
    }
    let r = last.unwrap_or_else(|| panic!("drives not enabled over {iface}"));
    for j in 0..JOINT_COUNT {
        assert_eq!(r.joints[j].drive_state, Some(DriveState::OperationEnabled), "joint {j}");
        assert!(
            (r.joints[j].position_rad.unwrap() - targets[j]).abs() < 1e-3,
            "joint {j}: {:?}",
            r.joints[j]
        );
        assert!(!r.joints[j].flags.needs_safe_stop(), "joint {j}: {:?}", r.joints[j].flags);
    }
    println!("master + 14 drives over {iface} (fd: {fd}): enabled after {:?} cycles, tracking", enabled_at);
}
