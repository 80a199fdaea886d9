//! The `loch-can` binary: `check` exit codes and output, `table`.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::process::Command;

fn loch_can(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_loch-can")).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn check_refuses_14_joints_at_1khz_on_one_classic_bus() {
    let (code, stdout, stderr) = loch_can(&["check", "--rate-hz", "1000"]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(stdout.contains("can0: classic CAN, 1000000 bit/s, 14 nodes"), "{stdout}");
    assert!(stdout.contains("frames per cycle: 29.140"), "{stdout}");
    assert!(stdout.contains("worst-case stuff bits"), "{stdout}");
    assert!(stdout.contains("328.4 %"), "{stdout}");
    assert!(stderr.contains("refused") && stderr.contains("limit 80.0 %"), "{stderr}");
}

#[test]
fn check_accepts_the_default_rate_and_fd_two_buses_at_1khz() {
    let (code, stdout, _) = loch_can(&["check"]);
    assert_eq!(code, 0, "{stdout}");
    assert!(stdout.contains("bus load at 200 Hz"), "{stdout}");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/can/two-buses-fd.toml");
    let (code, stdout, stderr) = loch_can(&["check", "--config", file, "--rate-hz", "1000"]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("5000000 bit/s data"), "{stdout}");
    assert!(stdout.contains("can1"), "{stdout}");
}

#[test]
fn check_names_a_bad_config_and_rate() {
    let dir = std::env::temp_dir().join(format!("loch-can-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "max_load = 0.8\nbogus = 1\n[[bus]]\nname = \"can0\"\nbitrate_bps = 1000000\n")
        .unwrap();
    let (code, _, stderr) = loch_can(&["check", "--config", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(stderr.contains("bogus") && stderr.contains("bad.toml"), "{stderr}");
    let (code, _, stderr) = loch_can(&["check", "--rate-hz=-5"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("-5"), "{stderr}");
    // A usage error is not the "refused" code 2.
    let (code, _, _) = loch_can(&["check", "--rate-hz", "fast"]);
    assert_eq!(code, 64);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn table_prints_the_readme_table() {
    let (code, stdout, _) = loch_can(&["table"]);
    assert_eq!(code, 0);
    assert_eq!(stdout, loch_canopen::busload::readme_table());
}

#[test]
fn run_refuses_a_bus_the_control_rate_would_overload() {
    let dir = std::env::temp_dir().join(format!("loch-can-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("loch.toml");
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/loch.urdf");
    std::fs::write(
        &config,
        format!("[robot]\nurdf = \"{urdf}\"\n[timing]\ncontrol_rate_hz = 1000.0\nsensor_rate_hz = 1000.0\n"),
    )
    .unwrap();
    let (code, stdout, stderr) = loch_can(&["run", "--config", config.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(stderr.contains("bus load") && stderr.contains("328.4 %"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}
