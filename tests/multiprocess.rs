//! The three daemons as separate processes over iceoryx2 shared memory, driven by `loch-ctrl`:
//! a two-step walk back to standing, and the planner killed mid-walk. Every test has its own
//! iceoryx2 prefix and root, so tests running side by side never share services. Every wait
//! is bounded; nothing here asserts a duration.
//!
//! The binaries must be built first (`scripts/test` does: `cargo build --workspace --bins`).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let path = dir.join(name);
    assert!(path.exists(), "{} is not built: run `cargo build --workspace --bins` first", path.display());
    path
}

struct Setup {
    prefix: String,
    dir: PathBuf,
    children: Vec<(String, Child)>,
}

impl Setup {
    fn new(tag: &str) -> Self {
        let prefix = format!("loch_test_{tag}_{}_", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(dir.join("ipc")).expect("tmp dir");
        Self { prefix, dir, children: Vec::new() }
    }

    fn command(&self, name: &str) -> Command {
        let mut c = Command::new(bin(name));
        c.env("LOCH_IPC_PREFIX", &self.prefix)
            .env("LOCH_IPC_ROOT", self.dir.join("ipc"))
            .env("RUST_LOG", "info");
        c
    }

    fn spawn(&mut self, name: &str, args: &[&str]) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.log"))).expect("log file");
        let child = self
            .command(name)
            .args(args)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
        self.children.push((name.to_string(), child));
    }

    fn ctrl(&self, args: &[&str]) -> Output {
        self.command("loch-ctrl").args(args).output().expect("loch-ctrl runs")
    }

    fn status(&self) -> Option<serde_json::Value> {
        let out = self.ctrl(&["status", "--json"]);
        if !out.status.success() {
            return None;
        }
        serde_json::from_slice(&out.stdout).ok()
    }

    /// Polls the status until `done` holds, at most `limit`.
    fn wait_for(
        &self,
        limit: Duration,
        what: &str,
        done: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let start = Instant::now();
        let mut last = None;
        while start.elapsed() < limit {
            if let Some(s) = self.status() {
                if done(&s) {
                    return s;
                }
                last = Some(s);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("{what}: not reached; last status {last:?}\n{}", self.logs());
    }

    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(format!("{name}.log"))).unwrap_or_default()
    }

    fn logs(&self) -> String {
        self.children.iter().map(|(n, _)| format!("--- {n}\n{}", self.log(n))).collect()
    }

    fn kill9(&mut self, name: &str) {
        let (_, child) = self.children.iter_mut().find(|(n, _)| n == name).expect("running");
        child.kill().expect("SIGKILL");
        child.wait().expect("reaped");
    }

    fn alive(&mut self, name: &str) -> bool {
        let (_, child) = self.children.iter_mut().find(|(n, _)| n == name).expect("started");
        matches!(child.try_wait(), Ok(None))
    }

    fn start_all(&mut self) {
        let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/sim.toml");
        self.spawn("loch-can", &["run", "--config", config]);
        self.spawn("loch-sensor", &["--source", "sim", "--config", config]);
        self.spawn("loch-planner", &["--config", config]);
        self.wait_for(Duration::from_secs(30), "the planner standing", |s| s["state"] == "standing");
    }
}

impl Drop for Setup {
    fn drop(&mut self) {
        for (_, c) in &mut self.children {
            // SIGTERM first: the daemons stop cleanly; then make sure.
            let _ = Command::new("kill").arg("-TERM").arg(c.id().to_string()).status();
        }
        let start = Instant::now();
        for (_, c) in &mut self.children {
            while start.elapsed() < Duration::from_secs(5) && matches!(c.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[test]
fn walk_two_steps_and_stand_again() {
    let mut s = Setup::new("walk");
    s.start_all();
    let out = s.ctrl(&["walk", "--steps", "2"]);
    assert!(out.status.success(), "walk: {}\n{}", String::from_utf8_lossy(&out.stderr), s.logs());
    s.wait_for(Duration::from_secs(60), "two steps and standing", |st| {
        st["state"] == "standing" && st["steps_done"] == 2
    });
    for key in ["phase", "zmp_margin_m", "buffer_fill", "actuation_period_s", "last_fault"] {
        assert!(s.status().expect("status").get(key).is_some(), "status has {key}");
    }
    // A walk out of range is refused with the reason and exit code 2.
    let out = s.ctrl(&["walk", "--steps", "2", "--step-length", "0.9"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("step_length_m = 0.9"));
    for (name, _) in &s.children {
        assert!(!s.log(name).contains("panicked"), "{name} panicked:\n{}", s.log(name));
    }
}

#[test]
fn no_planner_running_is_refused() {
    let s = Setup::new("none");
    let out = s.ctrl(&["walk", "--steps", "2"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no planner running"));
}

#[test]
fn planner_killed_mid_walk_actuation_holds() {
    let mut s = Setup::new("kill");
    s.start_all();
    let out = s.ctrl(&["walk", "--steps", "6"]);
    assert!(out.status.success(), "walk: {}", String::from_utf8_lossy(&out.stderr));
    s.wait_for(Duration::from_secs(30), "single support", |st| st["phase"] == 2);
    s.kill9("loch-planner");
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) && !s.log("loch-can").contains("holding position") {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(s.log("loch-can").contains("holding position"), "{}", s.log("loch-can"));
    assert!(s.alive("loch-can") && s.alive("loch-sensor"), "{}", s.logs());
    for name in ["loch-can", "loch-sensor"] {
        assert!(!s.log(name).contains("panicked"), "{name}:\n{}", s.log(name));
    }
    // A new planner cleans up after the dead one and takes over.
    s.spawn("loch-planner", &["--config", concat!(env!("CARGO_MANIFEST_DIR"), "/configs/sim.toml")]);
    s.wait_for(Duration::from_secs(30), "a new planner", |st| st["state"].is_string());
}
