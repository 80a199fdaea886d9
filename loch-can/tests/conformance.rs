//! The `CanBus` conformance suite for every backend of this crate.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use loch_can::conformance::{Options, run_all};
use loch_can::{CanBus, Loopback};

fn check<B: CanBus>(name: &str, make_pair: impl FnMut() -> (B, B), options: &Options) {
    match run_all(make_pair, options) {
        Ok(report) => {
            println!("{name}: passed {:?}, skipped {:?}", report.passed, report.skipped);
            assert!(report.passed.len() >= 4, "{name}: too few checks ran: {report:?}");
        }
        Err(failure) => panic!("{name}: {failure}"),
    }
}

#[test]
fn loopback_fd() {
    check("loopback FD", || Loopback::pair(64), &Options::in_process(64));
}

#[test]
fn loopback_classic_only() {
    check("loopback classic", || Loopback::pair_classic(16), &Options::in_process(16));
}

#[test]
fn loopback_tiny_queue() {
    check("loopback capacity 1", || Loopback::pair(1), &Options::in_process(1));
}

/// SocketCAN on a (v)can interface: `LOCH_VCAN_IFACE=vcan0 [LOCH_VCAN_FD=1]`. Skipped with a
/// note when unset (this machine's kernel has no CAN), failed when `LOCH_REQUIRE_VCAN=1`.
#[test]
fn socketcan() {
    let Ok(iface) = std::env::var("LOCH_VCAN_IFACE") else {
        assert!(
            std::env::var("LOCH_REQUIRE_VCAN").as_deref() != Ok("1"),
            "LOCH_REQUIRE_VCAN=1 but LOCH_VCAN_IFACE is not set"
        );
        eprintln!("note: LOCH_VCAN_IFACE not set: SocketCAN conformance skipped (run it in a VM with vcan0)");
        return;
    };
    let fd = std::env::var("LOCH_VCAN_FD").as_deref() == Ok("1");
    let open = || loch_can::SocketCanBus::open(&iface, fd).unwrap_or_else(|e| panic!("{e}"));
    check(&format!("SocketCAN {iface} (fd: {fd})"), || (open(), open()), &Options::socket());
}

/// The simulator's bus over iceoryx2 shared memory (`loch/can/<bus>`), two nodes in one
/// process, each test pair on its own isolated prefix.
#[test]
fn iceoryx2_simulator_bus() {
    use loch_can::IpcCanBus;
    use loch_msg::IsolatedIpc;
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
    check("iceoryx2 simulator bus", make_pair, &options);
}
