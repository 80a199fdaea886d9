//! The shipped URDF loads in other URDF tools unchanged (urdfdom's `check_urdf`).

use std::process::Command;

#[test]
fn check_urdf_accepts_the_model() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/loch.urdf");
    let out = match Command::new("check_urdf").arg(path).output() {
        Ok(out) => out,
        Err(e) => {
            assert!(
                std::env::var_os("LOCH_REQUIRE_TOOLS").is_none(),
                "check_urdf is required but not runnable: {e}"
            );
            eprintln!("skipped: check_urdf not installed ({e}); scripts/setup installs it");
            return;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "check_urdf failed: {text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("root Link: pelvis"), "{text}");
    for link in ["l_foot", "r_foot", "l_sole", "r_fsr_rr", "trunk"] {
        assert!(text.contains(link), "{link} missing from the tree: {text}");
    }
}
