//! `configs/systemd/` passes `systemd-analyze verify`, with the binaries pointed at the ones
//! this build made (an installed system has them in /usr/local/bin).

use std::path::Path;
use std::process::Command;

#[test]
fn units_verify_clean() {
    let exe = std::env::current_exe().expect("test binary");
    let bin_dir = exe.parent().and_then(Path::parent).expect("target dir");
    let units = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/systemd");
    let out_dir = std::env::temp_dir().join(format!("loch-units-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir).expect("tmp");
    let mut files = Vec::new();
    for entry in std::fs::read_dir(&units).expect("configs/systemd") {
        let path = entry.expect("entry").path();
        let text = std::fs::read_to_string(&path).expect("unit");
        for name in ["loch-sensor", "loch-planner", "loch-can"] {
            if text.contains(&format!("/usr/local/bin/{name} ")) {
                assert!(
                    bin_dir.join(name).exists(),
                    "build the binaries first: cargo build --workspace --bins"
                );
            }
        }
        let dest = out_dir.join(path.file_name().expect("name"));
        std::fs::write(&dest, text.replace("/usr/local/bin/", &format!("{}/", bin_dir.display())))
            .expect("write");
        files.push(dest);
    }
    assert_eq!(files.len(), 4, "three services and the target");
    let out = match Command::new("systemd-analyze").arg("verify").args(&files).output() {
        Ok(out) => out,
        Err(e) => {
            assert!(std::env::var_os("LOCH_REQUIRE_TOOLS").is_none(), "systemd-analyze is required: {e}");
            eprintln!("skipped: systemd-analyze not installed ({e})");
            return;
        }
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.trim().is_empty(), "systemd-analyze verify: {err}");
    std::fs::remove_dir_all(&out_dir).ok();
}
