//! The `CanBus` conformance suite for the simulator's bus.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use loch_can::IpcCanBus;
use loch_canopen::conformance::{Options, assert_conforms};
use loch_msg::IsolatedIpc;

/// The simulator's bus over iceoryx2 shared memory (`loch/can/<bus>`), two nodes in one
/// process, each test pair on its own isolated prefix.
#[test]
fn iceoryx2_simulator_bus() {
    let mut keep = Vec::new();
    let mut n = 0;
    let make_pair = || {
        n += 1;
        let ipc = IsolatedIpc::new(&format!("canbus{n}"));
        let a_node = loch_msg::open_node(ipc.config(), "a").unwrap();
        let b_node = loch_msg::open_node(ipc.config(), "b").unwrap();
        let a = IpcCanBus::open(&a_node, "can0", true).unwrap();
        let b = IpcCanBus::open(&b_node, "can0", true).unwrap();
        a.update_connections().unwrap();
        b.update_connections().unwrap();
        keep.push((ipc, a_node, b_node));
        (a, b)
    };
    let options = Options { recv_timeout: std::time::Duration::from_secs(2), ..Options::socket() };
    assert_conforms("iceoryx2 simulator bus", make_pair, &options);
}
