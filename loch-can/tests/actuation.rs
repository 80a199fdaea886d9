//! The actuation core: commands through the adaptive buffer to the emulated drives, and the
//! commands too old to send.

use loch_buffer::AdaptiveConfig;
use loch_can::daemon::ActuationCore;
use loch_canopen::{BusSplit, CanConfig, JointLimit, Loopback};
use loch_model::JOINT_COUNT;
use loch_msg::JointCommand;

/// The core on loopback drives with a small band (target 2.5 commands), and the targets it
/// accepts: the middle of each joint's range.
fn core(max_age_s: Option<f64>) -> (ActuationCore<Loopback>, [f64; JOINT_COUNT]) {
    let setup = CanConfig::loch(BusSplit::OneBus, false).validate().expect("config");
    let model = loch_model::RobotModel::from_urdf_str(loch_model::NOMINAL_URDF, "loch.urdf").expect("urdf");
    let limits = model.limits.map(JointLimit::from);
    // Midway in each joint's range.
    let q = limits.map(|l| 0.5 * (l.lower_rad + l.upper_rad));
    let buffer = AdaptiveConfig { low_fill: 1, high_fill: 4, ..AdaptiveConfig::default() };
    let mut core = ActuationCore::loopback(setup, limits, q, 0.0, buffer, |_, end| end).expect("core");
    core.set_max_command_age_s(max_age_s);
    (core, q)
}

fn command(seq: u64, t_s: f64, q: [f64; JOINT_COUNT]) -> JointCommand {
    JointCommand { seq, t_ns: loch_msg::nanos(t_s), q_rad: q, ..JointCommand::default() }
}

/// Fill and dropped commands after a stall of the actuation loop: three commands, one cycle
/// at 10 ms, ten more commands (15..60 ms) while the loop sleeps, the next cycle at 100 ms.
fn after_a_stall(max_age_s: Option<f64>) -> (u32, u64) {
    let (mut core, q) = core(max_age_s);
    for k in 0..3 {
        core.push(&command(k, 0.005 * k as f64, q)).expect("valid");
    }
    core.cycle(0.010);
    for k in 3..13 {
        core.push(&command(k, 0.005 * k as f64, q)).expect("valid");
    }
    let (js, _) = core.cycle(0.100);
    (js.buffer_fill, core.discarded())
}

#[test]
fn commands_older_than_the_limit_are_dropped_not_sent() {
    // 50 ms: at 100 ms the commands of 5..45 ms are past it (9 of the 12 waiting); the three of
    // 50, 55 and 60 ms are left and the cycle sends the first of them.
    assert_eq!(after_a_stall(Some(0.05)), (3, 9));
    // Without the limit every command waits its turn: 12 in the buffer, 60 ms behind.
    assert_eq!(after_a_stall(None), (12, 0));
}

#[test]
fn a_nonsensical_limit_sends_everything() {
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(after_a_stall(Some(bad)), (12, 0), "{bad}");
    }
}
