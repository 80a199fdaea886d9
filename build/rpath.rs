//! Build script of the packages whose binaries link MuJoCo (the `mujoco` feature): they carry
//! the directory of libmujoco (`MUJOCO_DYNAMIC_LINK_DIR`, set in .cargo/config.toml to where
//! scripts/setup puts it) as their rpath, so they run without LD_LIBRARY_PATH.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_some()
        && let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR")
    {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.to_string_lossy());
    }
}
