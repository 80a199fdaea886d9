//! `scripts/install` staged into a temporary root (`--destdir`) with stub binaries
//! (`--bin-dir`): the files land where the systemd units expect them, a second run changes
//! nothing, a configuration changed on the robot is kept, and a missing binary is refused.
//! Nothing is built and nothing outside the temporary directories is touched (`--no-user`).

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

const BINARIES: [&str; 5] = ["loch-sensor", "loch-planner", "loch-can", "loch-ctrl", "loch-sim"];
const UNITS: [&str; 4] = ["loch-sensor.service", "loch-planner.service", "loch-can.service", "loch.target"];

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh directory of this test's own.
fn fresh_dir(test: &str) -> PathBuf {
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("loch-install-{}-{test}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("tmp dir");
    dir
}

/// A directory of stub executables named like the binaries, each printing its name.
fn stubs(dir: &Path, names: &[&str]) -> PathBuf {
    let bin = dir.join("stub-bin");
    std::fs::create_dir_all(&bin).expect("stub dir");
    for name in names {
        let path = bin.join(name);
        std::fs::write(&path, format!("#!/bin/sh\necho {name}\n")).expect("stub");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    }
    bin
}

/// `scripts/install ARGS`: exit code, stdout, stderr.
fn install(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(repo().join("scripts/install")).args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Every file under `dir`, relative, sorted.
fn tree(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let path = entry.path();
            out.push(path.strip_prefix(root).expect("under root").to_path_buf());
            if path.is_dir() {
                walk(root, &path, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// The absolute paths each installed unit's ExecStart names.
fn exec_paths(unit: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(unit).expect("unit");
    text.lines()
        .filter_map(|l| l.strip_prefix("ExecStart="))
        .flat_map(|l| l.split_whitespace().filter(|w| w.starts_with('/')).map(str::to_string))
        .collect()
}

/// Checks a staged install under `root` with `prefix` and `etc`.
fn assert_installed(root: &Path, prefix: &str, etc: &str, unit_dir: &str) {
    for b in BINARIES {
        let path = root.join(format!("{prefix}/bin/{b}").trim_start_matches('/'));
        let mode = std::fs::metadata(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).mode();
        assert_eq!(mode & 0o777, 0o755, "{}", path.display());
    }
    for c in
        ["loch.toml", "sim.toml", "loch.urdf", "gait_sets.toml", "can/one-bus.toml", "can/two-buses-fd.toml"]
    {
        let installed = root.join(format!("{etc}/{c}").trim_start_matches('/'));
        let shipped = std::fs::read(repo().join("configs").join(c)).expect("shipped");
        assert_eq!(std::fs::read(&installed).ok(), Some(shipped), "{}", installed.display());
    }
    let doc = root.join(format!("{prefix}/share/doc/loch/operating.md").trim_start_matches('/'));
    assert!(doc.is_file(), "{}", doc.display());
    assert!(root.join("var/lib/loch").is_dir(), "the units' ReadWritePaths include /var/lib/loch");
    let mut execs = 0;
    for u in UNITS {
        let unit = root.join(format!("{unit_dir}/{u}").trim_start_matches('/'));
        let text = std::fs::read_to_string(&unit).unwrap_or_else(|e| panic!("{}: {e}", unit.display()));
        for path in exec_paths(&unit) {
            execs += 1;
            let staged = root.join(path.trim_start_matches('/'));
            assert!(staged.exists(), "{u}: ExecStart names {path}, not installed under {}", root.display());
            assert!(
                path.starts_with(&format!("{prefix}/bin/")) || path.starts_with(&format!("{etc}/")),
                "{u}: {path}"
            );
        }
        if u == "loch.target" {
            assert!(text.contains(&format!("file://{prefix}/share/doc/loch/operating.md")), "{text}");
        }
    }
    // loch-sensor, loch-planner: binary and config; loch-can: binary, config and CAN config.
    assert_eq!(execs, 7, "the ExecStart paths of the three services");
}

#[test]
fn stages_where_the_units_expect_and_runs_again() {
    let dir = fresh_dir("stage");
    let bin = stubs(&dir, &BINARIES);
    let root = dir.join("root");
    let args = ["--no-build", "--no-user", "--bin-dir", s(&bin), "--destdir", s(&root)];
    let (code, out, err) = install(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    assert_installed(&root, "/usr/local", "/etc/loch", "/etc/systemd/system");
    // The shipped units are installed as they are at the default paths.
    for u in UNITS {
        let installed = std::fs::read(root.join("etc/systemd/system").join(u)).expect("unit");
        assert_eq!(installed, std::fs::read(repo().join("configs/systemd").join(u)).expect("shipped"), "{u}");
    }
    let before = tree(&root);

    // Again: nothing to do, nothing changed.
    let (code, out, err) = install(&args);
    assert_eq!(code, 0, "second run: {out}\n{err}");
    assert!(!out.contains("+ install -D"), "second run copied files again: {out}");
    assert!(out.contains("(unchanged)"), "{out}");
    assert_eq!(tree(&root), before);

    // A configuration changed on the robot is kept; the shipped one goes beside it.
    let toml = root.join("etc/loch/loch.toml");
    let tuned =
        std::fs::read_to_string(&toml).expect("toml").replace("stale_periods = 5", "stale_periods = 8");
    std::fs::write(&toml, &tuned).expect("edit");
    let (code, out, err) = install(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    assert_eq!(std::fs::read_to_string(&toml).expect("toml"), tuned, "the robot's config is kept");
    let dist = std::fs::read(root.join("etc/loch/loch.toml.dist")).expect("loch.toml.dist");
    assert_eq!(dist, std::fs::read(repo().join("configs/loch.toml")).expect("shipped"));
    assert!(out.contains("loch.toml differs from the shipped"), "{out}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn other_prefix_and_etc_rewrite_the_units() {
    let dir = fresh_dir("prefix");
    let bin = stubs(&dir, &BINARIES);
    let root = dir.join("root");
    let (code, out, err) = install(&[
        "--no-user",
        "--bin-dir",
        s(&bin),
        "--destdir",
        s(&root),
        "--prefix",
        "/opt/loch",
        "--etc",
        "/opt/loch/etc",
        "--unit-dir",
        "/usr/lib/systemd/system",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert_installed(&root, "/opt/loch", "/opt/loch/etc", "/usr/lib/systemd/system");
    let unit = std::fs::read_to_string(root.join("usr/lib/systemd/system/loch-can.service")).expect("unit");
    let words = unit.split(|c: char| c.is_whitespace() || c == '=');
    let shipped: Vec<&str> =
        words.filter(|w| w.starts_with("/usr/local/") || w.starts_with("/etc/loch/")).collect();
    assert!(shipped.is_empty(), "{shipped:?} left in {unit}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn missing_binary_is_refused_before_anything_is_installed() {
    let dir = fresh_dir("missing");
    let bin = stubs(&dir, &["loch-sensor", "loch-planner", "loch-can", "loch-ctrl"]);
    let root = dir.join("root");
    let (code, out, err) = install(&["--no-build", "--no-user", "--bin-dir", s(&bin), "--destdir", s(&root)]);
    assert_ne!(code, 0, "{out}\n{err}");
    assert!(err.contains("missing binary: loch-sim") && err.contains(s(&bin)), "{err}");
    assert!(!root.exists(), "nothing installed: {:?}", tree(&root));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn dry_run_changes_nothing() {
    let dir = fresh_dir("dry");
    let bin = stubs(&dir, &BINARIES);
    let root = dir.join("root");
    let (code, out, err) = install(&["--dry-run", "--no-user", "--bin-dir", s(&bin), "--destdir", s(&root)]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(!root.exists(), "a dry run created {:?}", tree(&root));
    assert!(
        out.contains(&format!(
            "+ install -D -m 0755 {}/loch-can {}/usr/local/bin/loch-can",
            s(&bin),
            s(&root)
        )),
        "{out}"
    );
    assert!(out.contains("dry run: nothing changed"), "{out}");
    let (code, _, err) = install(&["--bogus"]);
    assert_ne!(code, 0);
    assert!(err.contains("unknown option --bogus"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
