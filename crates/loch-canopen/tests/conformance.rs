//! The `CanBus` conformance suite for the in-process and SocketCAN backends.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use loch_canopen::Loopback;
use loch_canopen::conformance::{Options, assert_conforms as check};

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
    let open = || loch_canopen::SocketCanBus::open(&iface, fd).unwrap_or_else(|e| panic!("{e}"));
    check(&format!("SocketCAN {iface} (fd: {fd})"), || (open(), open()), &Options::socket());
}
