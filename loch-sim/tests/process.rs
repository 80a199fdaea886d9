//! The simulated robot of `loch-sim run` in lockstep: its emulated drives answer a CiA 402
//! master over loopback buses, the robot follows the drives, faults on demand reach the
//! master as they would from real drives.

use loch_canopen::{CanConfig, JointLimit, Loopback, Master};
use loch_model::{JointVector, Side};
use loch_msg::{SimCommand, SimCommandKind};
use loch_sim::{Floor, SimConfig, SimCore};

const SIM_PERIOD_S: f64 = 0.001;

struct Rig {
    master: Master,
    master_bus: Vec<Loopback>,
    core: SimCore<Loopback>,
    t_s: f64,
    standing: JointVector,
}

impl Rig {
    fn new() -> Self {
        let loaded = loch_config::load(None).expect("the built-in config");
        let setup = CanConfig::default().validate().expect("the built-in CAN config");
        let limits = loaded.model.limits.map(JointLimit::from);
        let standing = loch_gait::evaluate::standing_posture(
            &loaded.model,
            loaded.config.planner,
            loaded.config.walk.params,
        )
        .expect("a standing posture");
        let (m, d) = Loopback::pair_classic(512);
        let robot = loch_sim::PlantSpec {
            urdf: &loaded.urdf,
            model: &loaded.model,
            floor: &Floor::Flat,
            config: SimConfig::default(),
            q: standing,
            step_width_m: loaded.config.walk.params.step_width_m,
        };
        let core = SimCore::new(loch_sim::Engine::Kinematic, &robot, setup, vec![d], SIM_PERIOD_S)
            .expect("the simulated robot");
        let mut master = Master::new(setup, limits).expect("the master");
        master.request_enable();
        Self { master, master_bus: vec![m], core, t_s: 0.0, standing }
    }

    /// One actuation period: the master's cycle, then the simulator at its own rate.
    fn period(&mut self, target: Option<&[f64; 14]>) -> loch_canopen::CycleReport {
        let report = self.master.cycle(self.t_s, target, &mut self.master_bus);
        for _ in 0..5 {
            self.t_s += SIM_PERIOD_S;
            self.core.poll(self.t_s);
            self.core.step(self.t_s, Side::Right, 0);
        }
        report
    }

    /// Until every drive is enabled, commanded where the robot stands (no drive takes torque
    /// before targets come).
    fn until_enabled(&mut self) {
        let standing: [f64; 14] = self.standing.into();
        for _ in 0..400 {
            if self.period(Some(&standing)).all_enabled {
                return;
            }
        }
        panic!("the drives never reached Operation enabled");
    }
}

#[test]
fn the_drives_enable_and_the_robot_follows_them() {
    let mut rig = Rig::new();
    rig.until_enabled();
    let mut target: [f64; 14] = rig.standing.into();
    target[12] += 0.05; // waist yaw
    for _ in 0..100 {
        rig.period(Some(&target));
    }
    let report = rig.period(Some(&target));
    let reported = report.joints[12].position_rad.expect("a position report");
    assert!((reported - target[12]).abs() < 1e-3, "reported {reported}, target {}", target[12]);
    assert!((rig.core.robot().q()[12] - target[12]).abs() < 1e-3, "the robot follows the drive");
    assert!((rig.core.drive_positions()[12] - target[12]).abs() < 1e-3);
    assert!(rig.core.robot().fall().is_none());
}

#[test]
fn sensors_stop_and_resume_on_demand() {
    let mut rig = Rig::new();
    rig.until_enabled();
    let out = rig.core.step(rig.t_s + SIM_PERIOD_S, Side::Right, 0).expect("a step");
    assert!(out.sensors.is_some());
    let weight: f64 = out.sensors.map(|f| f.ft_left_lf[2] + f.ft_right_rf[2]).unwrap_or_default();
    assert!((weight - 80.0 * 9.80665).abs() < 5.0, "the feet carry the robot: {weight} N");
    let done = rig.core.command(&SimCommand::new(1, 0, SimCommandKind::SensorsStop, 0, 0)).unwrap();
    assert!(done.contains("stopped"), "{done}");
    let out = rig.core.step(rig.t_s + 2.0 * SIM_PERIOD_S, Side::Right, 0).expect("a step");
    assert!(out.sensors.is_none(), "no frame while stopped");
    assert_eq!(out.state.fallen, 0);
    rig.core.command(&SimCommand::new(2, 0, SimCommandKind::SensorsResume, 0, 0)).unwrap();
    assert!(rig.core.step(rig.t_s + 3.0 * SIM_PERIOD_S, Side::Right, 0).expect("a step").sensors.is_some());
}

#[test]
fn a_silent_drive_and_a_faulted_drive_reach_the_master() {
    let mut rig = Rig::new();
    rig.until_enabled();
    let done = rig.core.command(&SimCommand::new(1, 0, SimCommandKind::DriveSilent, 3, 0)).unwrap();
    assert!(done.contains("l_knee") && done.contains("silent"), "{done}");
    let mut report = rig.period(None);
    for _ in 0..400 {
        if report.joints[3].flags.heartbeat_lost {
            break;
        }
        report = rig.period(None);
    }
    assert!(report.joints[3].flags.heartbeat_lost, "{:?}", report.joints[3].flags);
    assert!(report.joints[3].flags.describe().contains("heartbeat lost"));
    assert!(!report.joints[4].flags.needs_safe_stop(), "only the silent drive");
    assert!(report.safe_stop_required);

    rig.core.command(&SimCommand::new(2, 0, SimCommandKind::DriveFault, 5, 0x2310)).unwrap();
    let mut report = rig.period(None);
    for _ in 0..10 {
        if report.joints[5].flags.emcy.is_some() {
            break;
        }
        report = rig.period(None);
    }
    assert_eq!(report.joints[5].flags.emcy.map(|e| e.code), Some(0x2310));

    // A command that fails validation changes nothing.
    let bad = SimCommand { joint: 20, ..SimCommand::new(3, 0, SimCommandKind::DriveSilent, 0, 0) };
    assert!(rig.core.command(&bad).is_err());
}

#[test]
fn a_stall_is_caught_up_in_bounded_steps_without_a_force_spike() {
    let mut rig = Rig::new();
    rig.until_enabled();
    let mut target: [f64; 14] = rig.standing.into();
    target[13] += 0.02; // waist pitch
    rig.master.cycle(rig.t_s, Some(&target), &mut rig.master_bus);
    rig.t_s += 0.05;
    rig.core.poll(rig.t_s);
    // 50 missed steps at once: the joints move evenly, the sensors see a smooth motion.
    let out = rig.core.step(rig.t_s, Side::Right, 0).expect("a step");
    let f = out.sensors.expect("a frame");
    let weight = f.ft_left_lf[2] + f.ft_right_rf[2];
    assert!((weight - 80.0 * 9.80665).abs() < 50.0, "{weight} N");
    // A stall longer than the catch-up limit restarts the clock: the next step is one period.
    rig.t_s += 10.0;
    assert!(rig.core.step(rig.t_s, Side::Right, 0).is_some());
    assert!(rig.core.step(rig.t_s + 0.5 * SIM_PERIOD_S, Side::Right, 0).is_none(), "not due yet");
    assert!(rig.core.step(rig.t_s + SIM_PERIOD_S, Side::Right, 0).is_some());
}
