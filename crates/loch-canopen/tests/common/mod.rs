//! Shared rig: a master and emulated drives over loopback buses, stepped in lockstep.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions
#![allow(dead_code)]

use loch_canopen::cia301::NodeId;
use loch_canopen::drive::{DriveBank, DriveParams};
use loch_canopen::master::{CycleReport, Master};
use loch_canopen::{BusSplit, CanConfig, CanSetup, JointLimit, Loopback};
use loch_model::JOINT_COUNT;

/// The vcan interface of the SocketCAN tests and whether to open FD sockets
/// (`LOCH_VCAN_IFACE`, `LOCH_VCAN_FD=1`); `None` with a note naming `what` was skipped when
/// unset, a failure instead when `LOCH_REQUIRE_VCAN=1`.
pub fn vcan(what: &str) -> Option<(String, bool)> {
    let Ok(iface) = std::env::var("LOCH_VCAN_IFACE") else {
        assert!(
            std::env::var("LOCH_REQUIRE_VCAN").as_deref() != Ok("1"),
            "LOCH_REQUIRE_VCAN=1 but LOCH_VCAN_IFACE is not set"
        );
        eprintln!("note: LOCH_VCAN_IFACE not set: {what} skipped (run it in a VM with vcan0)");
        return None;
    };
    Some((iface, std::env::var("LOCH_VCAN_FD").as_deref() == Ok("1")))
}

/// The one-bus LOCH configuration on `iface`, the same in every process of a VM test, with the
/// master's timeouts widened for a software-emulated VM on a loaded host: the VM or a process
/// stalls now and then (up to ~0.2 s seen between two 5 ms cycles), which would trip the
/// 50 ms SDO and TPDO1 timeouts or the 0.1 s hold timer at random. The heartbeat producer
/// stays at 100 ms; its timeout is 0.5 s (0.3 s in the built-in configuration); the drives'
/// consumer time of the master's heartbeat is the built-in 250 ms.
pub fn vm_setup(iface: &str, fd: bool) -> CanSetup {
    let mut config = CanConfig::loch(BusSplit::OneBus, fd);
    config.heartbeat_timeout_s = 0.5;
    config.sdo_timeout_s = 0.2;
    config.pdo_timeout_s = 0.5;
    config.hold_timeout_s = 1.0;
    config.buses[0].name = iface.to_owned();
    for j in &mut config.joints {
        j.bus = iface.to_owned();
    }
    config.validate().unwrap()
}

/// The joint limits of the nominal LOCH URDF, as the daemon passes them.
pub fn urdf_limits() -> [JointLimit; JOINT_COUNT] {
    let model = loch_model::RobotModel::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").unwrap();
    model.limits.map(JointLimit::from)
}

/// Midpoint of each joint's range (rad): where the emulated drives start.
pub fn mid_positions(limits: &[JointLimit; JOINT_COUNT]) -> [f64; JOINT_COUNT] {
    limits.map(|l| 0.5 * (l.lower_rad + l.upper_rad))
}

pub struct Rig {
    pub master: Master,
    pub master_ends: Vec<Loopback>,
    pub drive_ends: Vec<Loopback>,
    pub banks: Vec<DriveBank>,
    pub setup: CanSetup,
    pub limits: [JointLimit; JOINT_COUNT],
    pub t: f64,
    pub dt: f64,
}

impl Rig {
    pub fn new(split: BusSplit, fd: bool) -> Self {
        Self::with_config(CanConfig::loch(split, fd))
    }

    pub fn with_config(config: CanConfig) -> Self {
        Self::with_drives(config, DriveParams { lag_tau_s: 0.01, ..DriveParams::default() })
    }

    /// The rig with drives of `params` (position, layout and FD flag from the config).
    pub fn with_drives(config: CanConfig, params: DriveParams) -> Self {
        let setup = config.validate().unwrap();
        let limits = urdf_limits();
        let start = mid_positions(&limits);
        let master = Master::new(setup, limits).unwrap();
        let mut master_ends = Vec::new();
        let mut drive_ends = Vec::new();
        let mut banks = Vec::new();
        for b in 0..setup.bus_count {
            let (m, d) = if setup.buses[b].fd { Loopback::pair(256) } else { Loopback::pair_classic(256) };
            master_ends.push(m);
            drive_ends.push(d);
            banks.push(DriveBank::for_bus(&setup, b, params, |j| {
                setup.joints[j].transmission.to_counts(start[j]).unwrap()
            }));
        }
        Self { master, master_ends, drive_ends, banks, setup, limits, t: 0.0, dt: 0.005 }
    }

    /// One control cycle: the master, then the drives (which answer its SYNC).
    pub fn step(&mut self, targets: Option<&[f64; JOINT_COUNT]>) -> CycleReport {
        let report = self.master.cycle(self.t, targets, &mut self.master_ends);
        for (bank, end) in self.banks.iter_mut().zip(self.drive_ends.iter_mut()) {
            bank.step(self.t, end);
        }
        self.t += self.dt;
        report
    }

    /// Steps until `done(report)` or `max` cycles; returns the last report.
    pub fn run_until(
        &mut self,
        max: usize,
        targets: Option<&[f64; JOINT_COUNT]>,
        mut done: impl FnMut(&CycleReport) -> bool,
    ) -> (usize, CycleReport) {
        let mut last = self.step(targets);
        for i in 1..=max {
            if done(&last) {
                return (i, last);
            }
            last = self.step(targets);
        }
        (max + 1, last)
    }

    /// Enables every drive, commanding each where it stands (no drive takes torque before
    /// targets come), and returns the first report with all of them enabled.
    pub fn enable_all(&mut self) -> CycleReport {
        self.master.request_enable();
        let hold = mid_positions(&self.limits);
        let (n, r) = self.run_until(self.startup_budget() + 50, Some(&hold), |r| r.all_enabled);
        assert!(r.all_enabled, "not all enabled after {n} cycles: {:#?}", r.joints.map(|j| j.drive_state));
        r
    }

    /// Cycles enough for every drive's start-up (its SDOs, answered a cycle later each, and a
    /// few for the boot-up and the NMT start).
    pub fn startup_budget(&self) -> usize {
        2 * self.master.startup_cycles() + 10
    }

    pub fn drive(&self, joint: usize) -> &loch_canopen::EmulatedDrive {
        let j = self.setup.joints[joint];
        self.banks[j.bus].drive(j.node).unwrap()
    }

    pub fn drive_mut(&mut self, joint: usize) -> &mut loch_canopen::EmulatedDrive {
        let j = self.setup.joints[joint];
        self.banks[j.bus].drive_mut(j.node).unwrap()
    }

    pub fn node(&self, joint: usize) -> NodeId {
        self.setup.joints[joint].node
    }

    /// Positions reported now (rad).
    pub fn positions(report: &CycleReport) -> [f64; JOINT_COUNT] {
        report.joints.map(|j| j.position_rad.unwrap())
    }
}
