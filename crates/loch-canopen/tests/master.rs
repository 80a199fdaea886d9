//! The master against 14 emulated CiA 402 drives over loopback buses.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)] // test helpers; index loops over joints read best

mod common;

use common::{Rig, mid_positions};
use loch_canopen::cia301::{
    COB_SDO_RX, Cob, NmtState, OdAddress, SDO_ABORT_NO_OBJECT, SDO_ABORT_TIMEOUT, SdoResponse,
    decode_sdo_request, encode_sdo_response,
};
use loch_canopen::cia402::{DriveState, MODE_CSP};
use loch_canopen::master::{CommandStatus, Master, NodePhase, QuickStopReason, SdoFailure};
use loch_canopen::{BusError, BusSplit, CanBus, CanConfig, Loopback, TargetError};
use loch_model::JOINT_COUNT;

#[test]
fn start_up_configures_enables_and_tracks() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    // Not enabled until asked: the drives are configured and started, no torque.
    let (_, r) =
        rig.run_until(rig.startup_budget(), None, |r| r.joints.iter().all(|j| j.drive_state.is_some()));
    for (j, js) in r.joints.iter().enumerate() {
        assert_eq!(js.phase, NodePhase::Operational, "joint {j}");
        assert_eq!(js.drive_state, Some(DriveState::SwitchOnDisabled), "joint {j}");
        assert!(!js.flags.needs_safe_stop(), "joint {j}: {:?}", js.flags);
        assert_eq!(rig.drive(j).mode(), MODE_CSP);
        assert_eq!(rig.drive(j).heartbeat_ms(), 100);
        assert_eq!(rig.drive(j).nmt(), NmtState::Operational);
        // The PDOs as configured, over the drives' factory mapping, and the cycle.
        let d = rig.drive(j);
        assert_ne!(loch_canopen::drive::FactoryPdo::default().tpdo1, rig.setup.pdo.tpdo1_mapping());
        assert_eq!(d.rpdo1_mapping(), rig.setup.pdo.rpdo1_mapping(), "joint {j}");
        assert_eq!(d.tpdo1_mapping(), rig.setup.pdo.tpdo1_mapping(), "joint {j}");
        assert_eq!(d.transmission_types(), (1, 1), "joint {j}: synchronous, every SYNC");
        assert_eq!(d.interpolation_period(), (5, -3), "joint {j}: 0x60C2, 5 ms");
        assert_eq!(d.cycle_period_us(), 5000, "joint {j}: 0x1006");
    }
    assert!(r.buses[0].sync_sent);

    let r = rig.enable_all();
    // Bumpless: the first target is where each drive stands.
    let start = mid_positions(&rig.limits);
    for j in 0..JOINT_COUNT {
        let p = r.joints[j].position_rad.unwrap();
        assert!((p - start[j]).abs() < 1e-4, "joint {j}: {p} vs {}", start[j]);
    }

    // Track a small offset on every joint through the drives' first-order lag.
    let targets = start.map(|q| q + 0.05);
    let mut last = r;
    for _ in 0..60 {
        last = rig.step(Some(&targets));
        assert_eq!(last.command, CommandStatus::Applied);
    }
    for j in 0..JOINT_COUNT {
        let p = last.joints[j].position_rad.unwrap();
        assert!((p - targets[j]).abs() < 1e-3, "joint {j}: {p} vs {}", targets[j]);
        assert_eq!(last.joints[j].target_rad.map(|t| (t - targets[j]).abs() < 1e-5), Some(true));
    }
    assert!(!last.safe_stop_required);
    assert!(last.all_enabled);
    // Per cycle: 14 RPDO1 + SYNC, and the master's heartbeat when it is due.
    assert!(matches!(last.buses[0].tx_frames, 15 | 16), "{}", last.buses[0].tx_frames);
}

/// The master's heartbeat is consumed by every drive (0x1016:1, written and read back at
/// start-up with 0x6007 = 3), and its SYNC supervised where the drive does that (0x1006): a
/// master that stops (killed, hung) leaves no drive enabled; each quick-stops and holds its
/// position within the first of the two timeouts, then switches off. A new master enables
/// them again. Both ways: drives that supervise the SYNC (the emulated drives' default, 20
/// periods) notice it first; drives that do not, by the heartbeat.
#[test]
fn a_lost_master_quick_stops_every_drive_within_its_timeout() {
    let config = CanConfig::default();
    let heartbeat_s = f64::from(config.master_timeout_ms) / 1000.0;
    let sync_periods = loch_canopen::drive::DEFAULT_SYNC_LOSS_PERIODS;
    for supervises_sync in [true, false] {
        let params = loch_canopen::DriveParams {
            lag_tau_s: 0.01,
            sync_loss_periods: if supervises_sync { sync_periods } else { f64::INFINITY },
            ..loch_canopen::DriveParams::default()
        };
        let mut rig = Rig::with_drives(config.clone(), params);
        rig.enable_all();
        let timeout_s = if supervises_sync { sync_periods * rig.dt } else { heartbeat_s };
        let case = if supervises_sync { "SYNC supervised" } else { "heartbeat only" };
        for j in 0..JOINT_COUNT {
            let d = rig.drive(j);
            assert_eq!(
                d.consumed_heartbeat(),
                Some((config.master_node_id, config.master_timeout_ms)),
                "joint {j}"
            );
            assert_eq!(d.abort_option(), loch_canopen::cia402::ABORT_CONNECTION_QUICK_STOP, "joint {j}");
            assert_eq!(d.cycle_period_us(), 5000, "joint {j}: 0x1006");
            assert_eq!(d.state(), DriveState::OperationEnabled);
        }
        let targets = mid_positions(&rig.limits).map(|q| q + 0.02);
        for _ in 0..20 {
            rig.step(Some(&targets));
        }
        // The master stops; the drives run on.
        let held: Vec<i32> = (0..JOINT_COUNT).map(|j| rig.drive(j).position_counts()).collect();
        let mut stopped_after = None;
        for i in 0..200 {
            for (bank, end) in rig.banks.iter_mut().zip(rig.drive_ends.iter_mut()) {
                bank.step(rig.t, end);
            }
            rig.t += rig.dt;
            let enabled =
                (0..JOINT_COUNT).filter(|j| rig.drive(*j).state() == DriveState::OperationEnabled).count();
            if enabled == 0 {
                stopped_after = Some(f64::from(i + 1) * rig.dt);
                break;
            }
            assert!(
                enabled == JOINT_COUNT || f64::from(i) * rig.dt > timeout_s - 0.05,
                "{case}: {enabled} enabled after {} s",
                f64::from(i) * rig.dt
            );
        }
        let after = stopped_after.expect("every drive quick-stopped");
        assert!(
            after <= timeout_s + 0.05 + 2.0 * rig.dt,
            "{case}: quick-stopped {after} s after the master's last cycle"
        );
        for j in 0..JOINT_COUNT {
            let d = rig.drive(j);
            assert_eq!(d.state(), DriveState::QuickStopActive, "{case}: joint {j}");
            assert_eq!(
                (d.sync_lost(), d.master_lost()),
                (supervises_sync, !supervises_sync),
                "{case}: joint {j}"
            );
            // Holding where it stood (it had nearly reached the target).
            assert!((d.position_counts() - held[j]).abs() < 2000, "{case}: joint {j}");
        }
        // Stopped, each switches off: a master must enable it again from the start.
        for _ in 0..10 {
            for (bank, end) in rig.banks.iter_mut().zip(rig.drive_ends.iter_mut()) {
                bank.step(rig.t, end);
            }
            rig.t += rig.dt;
        }
        assert!((0..JOINT_COUNT).all(|j| rig.drive(j).state() == DriveState::SwitchOnDisabled));
        // A master that comes back (the daemon restarted) enables them again.
        let mut master = Master::new(rig.setup, rig.limits).unwrap();
        master.request_enable();
        std::mem::swap(&mut rig.master, &mut master);
        let hold = mid_positions(&rig.limits);
        let (n, r) = rig.run_until(rig.startup_budget() + 200, Some(&hold), |r| r.all_enabled);
        assert!(r.all_enabled, "{case}: {:?}", r.joints[0]);
        let lost: Vec<_> =
            (0..JOINT_COUNT).map(|j| (rig.drive(j).master_lost(), rig.drive(j).sync_lost())).collect();
        assert!(
            lost.iter().all(|&l| l == (false, false)),
            "{case}: after {n} cycles: {lost:?} {:?}",
            r.joints[0]
        );
    }
}

/// The device type (0x1000, its CiA 402 profile) and, when configured, the identity (0x1018)
/// are read before anything is written: a drive of another vendor or product is refused with a
/// message naming the node, the object and both values; the matching ones run.
#[test]
fn a_drive_whose_identity_does_not_match_is_refused() {
    let (vendor, product) = loch_canopen::drive::EMULATED_IDENTITY;
    let config = CanConfig { vendor_id: Some(vendor), product_code: Some(product), ..CanConfig::default() };
    let mut rig = Rig::with_config(config.clone());
    let r = rig.enable_all();
    assert!(r.all_enabled, "the configured identity matches the emulated drives");
    let mut rig = Rig::with_config(CanConfig { product_code: Some(product + 1), ..config });
    let (_, r) =
        rig.run_until(rig.startup_budget(), None, |r| r.joints.iter().all(|j| j.phase == NodePhase::Failed));
    let expected = loch_canopen::master::Readback {
        addr: OdAddress::new(0x1018, 2),
        expected: product + 1,
        read: product,
    };
    for j in 0..JOINT_COUNT {
        assert_eq!(r.joints[j].phase, NodePhase::Failed, "joint {j}");
        assert_eq!(r.joints[j].flags.readback, Some(expected), "joint {j}");
        assert_eq!(rig.drive(j).nmt(), NmtState::PreOperational, "joint {j}: never started");
    }
    assert!(r.safe_stop_required);
    assert_eq!(r.joints[0].flags.describe(), "object 0x1018:2 reads 0x402, expected 0x403");
}

#[test]
fn silenced_drive_loses_its_heartbeat_and_the_bus_stays_alive() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let targets = mid_positions(&rig.limits);
    rig.drive_mut(4).set_silent(true);
    let mut lost_at = None;
    for i in 0..120 {
        let r = rig.step(Some(&targets));
        assert!(r.buses[0].sync_sent, "SYNC must go out every cycle");
        if r.joints[4].flags.heartbeat_lost && lost_at.is_none() {
            lost_at = Some(i);
            assert!(r.safe_stop_required);
            assert!(r.joints[4].flags.pdo_stale);
            for (j, js) in r.joints.iter().enumerate().filter(|(j, _)| *j != 4) {
                assert!(!js.flags.needs_safe_stop(), "joint {j}: {:?}", js.flags);
            }
        }
    }
    // Silent from a heartbeat just before: lost within 0.3 s + one producer period.
    let lost_at = lost_at.expect("heartbeat loss not detected");
    assert!(lost_at as f64 * rig.dt <= 0.3 + 0.1 + 2.0 * rig.dt, "detected after {lost_at} cycles");
    // Back on the bus: the flags clear.
    rig.drive_mut(4).set_silent(false);
    let (_, r) = rig
        .run_until(60, Some(&targets), |r| !r.joints[4].flags.heartbeat_lost && !r.joints[4].flags.pdo_stale);
    assert!(!r.safe_stop_required, "{:?}", r.joints[4].flags);
}

#[test]
fn drive_fault_is_flagged_and_cleared_by_fault_reset() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let targets = mid_positions(&rig.limits);
    rig.drive_mut(2).inject_fault(0x2310);
    let (_, r) = rig.run_until(10, Some(&targets), |r| r.joints[2].drive_state == Some(DriveState::Fault));
    let js = r.joints[2];
    assert!(js.flags.drive_fault);
    assert_eq!(js.flags.emcy.map(|e| e.code), Some(0x2310));
    assert!(r.safe_stop_required);
    assert!(!r.all_enabled);
    // The others keep going.
    assert_eq!(r.joints[3].drive_state, Some(DriveState::OperationEnabled));
    // Without a reset the fault stays.
    for _ in 0..10 {
        let r = rig.step(Some(&targets));
        assert_eq!(r.joints[2].drive_state, Some(DriveState::Fault));
    }
    rig.master.request_fault_reset();
    let (n, r) = rig.run_until(20, Some(&targets), |r| r.all_enabled);
    assert!(r.all_enabled, "not re-enabled after {n} cycles: {:?}", r.joints[2]);
    assert!(!r.joints[2].flags.drive_fault);
    assert_eq!(r.joints[2].flags.emcy, None);
    assert!(!r.safe_stop_required);
}

#[test]
fn stale_commands_hold_then_quick_stop_and_sync_never_stops() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let targets = mid_positions(&rig.limits).map(|q| q + 0.02);
    for _ in 0..40 {
        rig.step(Some(&targets));
    }
    let held = rig.drive(0).target_counts();
    // No fresh targets: hold for hold_timeout_s (0.1 s = 20 cycles), then quick stop.
    let mut quick_stop_at = None;
    for i in 0..60 {
        let r = rig.step(None);
        assert!(r.buses[0].sync_sent);
        assert!(matches!(r.command, CommandStatus::Held { .. }));
        if r.quick_stop.is_some() && quick_stop_at.is_none() {
            quick_stop_at = Some(i);
            assert_eq!(r.quick_stop, Some(QuickStopReason::CommandTimeout));
        }
        if quick_stop_at.is_none() {
            assert_eq!(rig.drive(0).target_counts(), held, "holds the last target");
        }
    }
    let at = quick_stop_at.expect("no quick stop");
    assert!((19..=22).contains(&at), "quick stop after {at} cycles");
    for j in 0..JOINT_COUNT {
        assert_eq!(rig.drive(j).state(), DriveState::QuickStopActive, "joint {j}");
    }
    // Fresh targets alone do not re-enable: the latch needs request_enable.
    let r = rig.step(Some(&targets));
    assert!(r.quick_stop.is_some());
    rig.master.request_enable();
    let (_, r) = rig.run_until(10, Some(&targets), |r| r.all_enabled);
    assert!(r.all_enabled);
    assert_eq!(r.quick_stop, None);
}

#[test]
fn nan_and_out_of_limit_targets_never_reach_the_bus() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let good = mid_positions(&rig.limits).map(|q| q + 0.01);
    for _ in 0..5 {
        rig.step(Some(&good));
    }
    let before: Vec<i32> = (0..JOINT_COUNT).map(|j| rig.drive(j).target_counts()).collect();

    let mut bad = good;
    bad[2] = f64::NAN;
    let r = rig.step(Some(&bad));
    assert!(matches!(r.command, CommandStatus::Rejected { joint: 2, error: TargetError::NotFinite(_) }));
    assert!(matches!(r.joints[2].flags.target_rejected, Some(TargetError::NotFinite(_))));
    assert!(r.joints[3].flags.target_rejected.is_none());

    let mut bad = good;
    bad[7] = rig.limits[7].upper_rad + 0.01;
    let r = rig.step(Some(&bad));
    assert!(matches!(r.command, CommandStatus::Rejected { joint: 7, error: TargetError::AboveUpper { .. } }));
    let mut bad = good;
    bad[3] = f64::NEG_INFINITY;
    bad[9] = rig.limits[9].lower_rad - 1.0;
    let r = rig.step(Some(&bad));
    assert!(matches!(r.command, CommandStatus::Rejected { joint: 3, .. }));
    assert!(matches!(r.joints[9].flags.target_rejected, Some(TargetError::BelowLower { .. })));
    rig.step(None);
    // Nothing moved: every drive still follows the last good vector.
    let after: Vec<i32> = (0..JOINT_COUNT).map(|j| rig.drive(j).target_counts()).collect();
    assert_eq!(before, after);
    let r = rig.step(Some(&good));
    assert_eq!(r.command, CommandStatus::Applied);
    assert!(r.joints.iter().all(|j| j.flags.target_rejected.is_none()));
}

#[test]
fn bus_off_is_flagged_and_clears_when_frames_flow_again() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let targets = mid_positions(&rig.limits);
    rig.master_ends[0].set_bus_off(true);
    let r = rig.step(Some(&targets));
    assert!(r.buses[0].bus_off);
    assert_eq!(r.buses[0].last_error, Some(BusError::BusOff));
    assert!(r.joints.iter().all(|j| j.flags.bus_off));
    assert!(r.safe_stop_required);
    rig.master_ends[0].set_bus_off(false);
    rig.step(Some(&targets));
    let r = rig.step(Some(&targets));
    assert!(!r.buses[0].bus_off, "{:?}", r.buses[0]);
    assert!(r.joints.iter().all(|j| !j.flags.bus_off));

    // A one-shot error-passive report is a warning, not a stop.
    rig.master_ends[0].inject_error(BusError::ErrorPassive);
    let r = rig.step(Some(&targets));
    assert!(r.buses[0].error_passive);
    assert!(r.joints[0].flags.bus_error_passive);
    assert!(!r.safe_stop_required);
}

#[test]
fn two_buses_one_per_leg() {
    let mut rig = Rig::new(BusSplit::TwoBuses, false);
    let r = rig.enable_all();
    assert_eq!(r.bus_count, 2);
    assert_eq!(rig.banks[0].drives().len(), 7);
    assert_eq!(rig.banks[1].drives().len(), 7);
    let targets = mid_positions(&rig.limits).map(|q| q - 0.03);
    let mut r = r;
    for _ in 0..60 {
        r = rig.step(Some(&targets));
    }
    for j in 0..JOINT_COUNT {
        assert!((r.joints[j].position_rad.unwrap() - targets[j]).abs() < 1e-3, "joint {j}");
    }
    // 7 RPDO1 + SYNC per bus, and the master's heartbeat on both when it is due.
    let frames = (r.buses[0].tx_frames, r.buses[1].tx_frames);
    assert!(frames == (8, 8) || frames == (9, 9), "{frames:?}");
    // Bus-off on can1 flags the right leg and waist pitch only.
    rig.master_ends[1].set_bus_off(true);
    let r = rig.step(Some(&targets));
    for (j, js) in r.joints.iter().enumerate() {
        assert_eq!(js.flags.bus_off, rig.setup.joints[j].bus == 1, "joint {j}");
    }
    assert!(r.buses[0].sync_sent);
}

#[test]
fn can_fd_buses_work_end_to_end() {
    let mut rig = Rig::new(BusSplit::TwoBuses, true);
    rig.enable_all();
    let targets = mid_positions(&rig.limits).map(|q| q + 0.01);
    let mut r = rig.step(Some(&targets));
    for _ in 0..60 {
        r = rig.step(Some(&targets));
    }
    assert!((r.joints[13].position_rad.unwrap() - targets[13]).abs() < 1e-3);
}

#[test]
fn rebooted_drive_is_flagged_and_set_up_again() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.enable_all();
    let targets = mid_positions(&rig.limits);
    rig.drive_mut(0).power_cycle();
    let (_, r) = rig.run_until(5, Some(&targets), |r| r.joints[0].flags.rebooted);
    assert!(r.joints[0].flags.rebooted);
    assert!(r.safe_stop_required);
    // Configured again (mode, heartbeat) and re-enabled.
    let (_, r) = rig.run_until(rig.startup_budget() + 30, Some(&targets), |r| r.all_enabled);
    assert!(r.all_enabled);
    assert_eq!(rig.drive(0).mode(), MODE_CSP);
    assert_eq!(rig.drive(0).heartbeat_ms(), 100);
    // The flag stays until acknowledged by a fault reset.
    assert!(r.joints[0].flags.rebooted);
    rig.master.request_fault_reset();
    let r = rig.step(Some(&targets));
    assert!(!r.safe_stop_required, "{:?}", r.joints[0].flags);
}

#[test]
fn sdo_abort_and_timeout_fail_the_start_up() {
    let setup = CanConfig::default().validate().unwrap();
    let mut master = Master::new(setup, common::urdf_limits()).unwrap();
    let (mut m, mut d) = Loopback::pair(256);
    let mut t = 0.0;
    // Every node boots; answer node 1's first SDO with an abort; never answer the others.
    for node in 1..=14 {
        let node = loch_canopen::cia301::NodeId::new(node).unwrap();
        assert_eq!(
            d.try_send(&loch_canopen::cia301::encode_heartbeat(node, NmtState::BootUp)),
            Ok(loch_canopen::SendStatus::Sent)
        );
    }
    let mut answered = false;
    let mut last = None;
    for _ in 0..100 {
        last = Some(master.cycle(t, None, std::slice::from_mut(&mut m)));
        while let Ok(Some(f)) = d.try_recv() {
            if let Cob::SdoRx(node) = Cob::of(f.id())
                && node.get() == 1
                && !answered
            {
                let (_, req) = decode_sdo_request(&f).unwrap();
                // The first: reading the device type.
                let loch_canopen::cia301::SdoRequest::Upload { addr } = req else {
                    panic!("the first start-up SDO reads 0x1000, not {req:?}")
                };
                assert_eq!(f.id().raw(), u32::from(COB_SDO_RX) + 1);
                let abort = SdoResponse::Abort { addr, code: SDO_ABORT_NO_OBJECT };
                assert_eq!(
                    d.try_send(&encode_sdo_response(node, &abort)),
                    Ok(loch_canopen::SendStatus::Sent)
                );
                answered = true;
            }
        }
        t += 0.005;
    }
    let r = last.unwrap();
    assert_eq!(r.joints[0].phase, NodePhase::Failed);
    assert_eq!(
        r.joints[0].flags.sdo_failed,
        Some(SdoFailure { addr: OdAddress::new(0x1000, 0), abort_code: SDO_ABORT_NO_OBJECT })
    );
    // 1 try + 3 retries of 50 ms each, then failed with the timeout code.
    assert_eq!(r.joints[5].phase, NodePhase::Failed);
    assert_eq!(r.joints[5].flags.sdo_failed.map(|f| f.abort_code), Some(SDO_ABORT_TIMEOUT));
    assert!(r.safe_stop_required);
    // SYNC kept going all along.
    assert!(r.buses[0].sync_sent);
}

#[test]
fn candump_log_of_the_traffic() {
    use loch_canopen::candump::{LoggingBus, parse_line};
    let setup = CanConfig::default().validate().unwrap();
    let mut master = Master::new(setup, common::urdf_limits()).unwrap();
    let (m, mut d) = Loopback::pair(256);
    let mut buses = [LoggingBus::new(m, "can0", Vec::new())];
    let mut bank = loch_canopen::DriveBank::for_bus(&setup, 0, loch_canopen::DriveParams::default(), |_| 0);
    for i in 0..(2 * master.startup_cycles() as u64) {
        buses[0].set_time(std::time::Duration::from_millis(5 * i));
        master.cycle(0.005 * i as f64, None, &mut buses);
        bank.step(0.005 * i as f64, &mut d);
    }
    let [logged] = buses;
    let (_, out) = logged.into_parts();
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<_> = text.lines().collect();
    assert!(lines.iter().any(|l| l.ends_with(" can0 080# T")), "SYNC missing:\n{text}");
    assert!(
        lines.iter().any(|l| l.ends_with(" can0 601#2F60600008000000 T")),
        "SDO 0x6060 = 8 missing:\n{text}"
    );
    assert!(
        lines.iter().any(|l| l.ends_with(" can0 601#23001A0110004160 T")),
        "SDO 0x1A00:1 = 0x60410010 missing:\n{text}"
    );
    assert!(lines.iter().any(|l| l.ends_with(" can0 701#00 R")), "boot-up missing:\n{text}");
    // The first SDO to node 1 comes after its boot-up.
    let boot = lines.iter().position(|l| l.contains(" can0 701#00")).unwrap();
    let first_sdo = lines.iter().position(|l| l.contains(" can0 601#")).unwrap();
    assert!(boot < first_sdo, "{text}");
    for l in &lines {
        parse_line(l).unwrap();
    }
}

/// The master writes the configured PDO layout over whatever the drive's factory mapping is
/// (here another object order than the built-in configuration's, over the drives' own
/// factory mapping), and the drives run on it; a drive whose mapping cannot be written (a
/// fixed mapping) is refused with a message naming the object and the abort code, the
/// others run.
#[test]
fn a_drive_is_remapped_from_its_factory_mapping_and_one_that_cannot_be_is_refused() {
    use loch_canopen::cia402::{PdoLayout, RxObject, TxObject};
    let layout = PdoLayout {
        rpdo1: [RxObject::TargetPosition, RxObject::Controlword],
        tpdo1: [TxObject::PositionActual, TxObject::Statusword],
    };
    let config = CanConfig { pdo: layout, ..CanConfig::default() };
    let mut rig = Rig::with_config(config.clone());
    rig.enable_all();
    let targets = mid_positions(&rig.limits).map(|q| q + 0.03);
    let mut r = rig.step(Some(&targets));
    for _ in 0..60 {
        r = rig.step(Some(&targets));
    }
    for j in 0..JOINT_COUNT {
        assert_eq!(rig.drive(j).tpdo1_mapping(), layout.tpdo1_mapping(), "joint {j}");
        assert!(
            (r.joints[j].position_rad.unwrap() - targets[j]).abs() < 1e-3,
            "joint {j}: {:?}",
            r.joints[j]
        );
    }
    assert!(!r.safe_stop_required);

    let mut rig = Rig::with_config(config);
    rig.drive_mut(3).set_fixed_mapping(true);
    let (_, r) = rig.run_until(rig.startup_budget(), None, |r| r.joints[3].phase == NodePhase::Failed);
    let failure = r.joints[3].flags.sdo_failed.expect("refused");
    assert_eq!(failure.addr, OdAddress::new(0x1600, 0));
    assert_eq!(failure.abort_code, 0x0601_0002);
    assert_eq!(r.joints[3].flags.describe(), "start-up SDO to 0x1600:0 aborted with 0x06010002");
    assert_eq!(rig.drive(3).nmt(), NmtState::PreOperational, "never started");
    let (_, r) = rig.run_until(rig.startup_budget(), None, |r| {
        r.joints.iter().filter(|j| j.phase == NodePhase::Operational).count() == 13
    });
    assert!(r.safe_stop_required);
}

/// No SDO goes to a node before its boot-up message (or, for a node already up, a heartbeat);
/// a node that says nothing for `boot_timeout_s` is asked with an NMT reset communication (its
/// boot-up may have gone out before the master listened), once per timeout, and flagged from
/// the second; its boot-up then starts its set-up.
#[test]
fn no_sdo_before_the_boot_up_and_a_mute_node_is_asked_again() {
    use loch_canopen::cia301::{NmtCommand, decode_nmt, encode_heartbeat};
    let setup = CanConfig::default().validate().unwrap();
    let mut master = Master::new(setup, common::urdf_limits()).unwrap();
    let (mut m, mut d) = Loopback::pair(256);
    let dt = 0.005;
    let boot = setup.boot_timeout_s;
    let mut resets = [0u32; 15];
    let mut sdo_before_boot = 0;
    let mut t = 0.0;
    let mut last = None;
    // Nodes 2..=14 are mute; node 1 boots at 1.5 timeouts.
    let mut node1_booted = false;
    let mut node1_first_sdo = None;
    while t < 2.2 * boot {
        if !node1_booted && t >= 1.5 * boot {
            let node = loch_canopen::cia301::NodeId::new(1).unwrap();
            assert_eq!(
                d.try_send(&encode_heartbeat(node, NmtState::BootUp)),
                Ok(loch_canopen::SendStatus::Sent)
            );
            node1_booted = true;
        }
        let r = master.cycle(t, None, std::slice::from_mut(&mut m));
        if (1.1 * boot..1.2 * boot).contains(&t) {
            assert!(!r.joints[1].flags.no_boot_up && !r.safe_stop_required, "asked once: not flagged yet");
        }
        last = Some(r);
        while let Ok(Some(f)) = d.try_recv() {
            match Cob::of(f.id()) {
                Cob::SdoRx(node) if node.get() == 1 && node1_booted => {
                    node1_first_sdo.get_or_insert(t);
                }
                Cob::SdoRx(_) => sdo_before_boot += 1,
                Cob::Nmt => {
                    if let Ok((NmtCommand::ResetCommunication, Some(node))) = decode_nmt(&f) {
                        resets[usize::from(node.get())] += 1;
                    }
                }
                _ => {}
            }
        }
        t += dt;
    }
    assert_eq!(sdo_before_boot, 0);
    // Asked at 1 and 2 timeouts (node 1 once: it booted in between).
    assert_eq!(resets[1], 1);
    assert!(resets[2..].iter().all(|&n| n == 2), "{resets:?}");
    let r = last.unwrap();
    assert!(!r.joints[0].flags.no_boot_up, "heard from");
    assert_ne!(r.joints[0].phase, NodePhase::Booting, "set up (its SDOs go unanswered here)");
    assert!(node1_first_sdo.is_some_and(|s| s <= 1.5 * boot + 2.0 * dt), "{node1_first_sdo:?}");
    assert!(r.joints[1].flags.no_boot_up && r.safe_stop_required);
    assert_eq!(r.joints[1].phase, NodePhase::Booting);
    assert_eq!(r.joints[1].flags.describe(), "no boot-up or heartbeat");
}

/// No drive takes torque before something commands it: asked to enable, the drives go as far
/// as Switched on and wait there however long, with no command timeout (the hold timer runs
/// only while a drive is enabled); the first targets enable them, where they stand; targets
/// that stop then hold, and quick-stop after `hold_timeout_s`.
#[test]
fn no_drive_is_enabled_before_targets_come_and_a_long_start_up_is_no_timeout() {
    let mut rig = Rig::new(BusSplit::OneBus, false);
    rig.master.request_enable();
    let hold_s = rig.setup.hold_timeout_s;
    let wait = rig.startup_budget() + (10.0 * hold_s / rig.dt) as usize;
    let mut r = rig.step(None);
    for _ in 0..wait {
        r = rig.step(None);
        assert!(
            (0..JOINT_COUNT).all(|j| rig.drive(j).state() != DriveState::OperationEnabled),
            "{:?}",
            r.joints[0]
        );
    }
    assert!(r.joints.iter().all(|j| j.drive_state == Some(DriveState::SwitchedOn)), "{:?}", r.joints[0]);
    assert_eq!(r.quick_stop, None, "waiting for targets is no command timeout");
    let start = mid_positions(&rig.limits);
    let (_, r) = rig.run_until(20, Some(&start), |r| r.all_enabled);
    assert!(r.all_enabled && r.quick_stop.is_none());
    for j in 0..JOINT_COUNT {
        assert!((r.joints[j].position_rad.unwrap() - start[j]).abs() < 1e-4, "joint {j}: bumpless");
    }
    let (n, r) = rig.run_until(100, None, |r| r.quick_stop.is_some());
    assert_eq!(r.quick_stop, Some(QuickStopReason::CommandTimeout));
    assert!((n as f64 * rig.dt - hold_s).abs() <= 2.0 * rig.dt, "after {n} cycles");
}

/// A drive found operational or stopped when the master starts (it restarted under running
/// drives) is sent to pre-operational before any SDO (none are answered in Stopped, and many
/// drives take their mapping only in pre-operational); its pre-operational heartbeat starts its
/// set-up.
#[test]
fn a_drive_found_running_or_stopped_goes_to_pre_operational_first() {
    use loch_canopen::cia301::{NmtCommand, NodeId, decode_nmt, encode_heartbeat};
    for found in [NmtState::Stopped, NmtState::Operational] {
        let setup = CanConfig::default().validate().unwrap();
        let mut master = Master::new(setup, common::urdf_limits()).unwrap();
        let (mut m, mut d) = Loopback::pair(256);
        let node = NodeId::new(1).unwrap();
        let mut t = 0.0;
        let heard = |d: &mut Loopback| {
            let mut out = (0, 0);
            while let Ok(Some(f)) = d.try_recv() {
                match Cob::of(f.id()) {
                    Cob::SdoRx(n) if n == node => out.0 += 1,
                    Cob::Nmt if decode_nmt(&f) == Ok((NmtCommand::EnterPreOperational, Some(node))) => {
                        out.1 += 1
                    }
                    _ => {}
                }
            }
            out
        };
        assert_eq!(d.try_send(&encode_heartbeat(node, found)), Ok(loch_canopen::SendStatus::Sent));
        for _ in 0..5 {
            master.cycle(t, None, std::slice::from_mut(&mut m));
            t += 0.005;
        }
        assert_eq!(heard(&mut d), (0, 1), "{found:?}: to pre-operational, no SDO");
        assert_eq!(
            d.try_send(&encode_heartbeat(node, NmtState::PreOperational)),
            Ok(loch_canopen::SendStatus::Sent)
        );
        master.cycle(t, None, std::slice::from_mut(&mut m));
        let r = master.cycle(t + 0.005, None, std::slice::from_mut(&mut m));
        assert_eq!(heard(&mut d).0, 1, "{found:?}: its set-up starts");
        assert_eq!(r.joints[0].phase, NodePhase::Configuring);
        assert!(!r.joints[0].flags.rebooted);
    }
}
