//! [`IpcConfig`]: the one place that sets iceoryx2's isolation (prefix and root directory)
//! and guards the permissions of the files iceoryx2 makes.
//!
//! Where iceoryx2 0.10 puts its files (Linux, measured; `<root>` and `<prefix>` from here):
//!
//! | what | where | mode |
//! |---|---|---|
//! | static service configs | `<root>/services/<prefix><hash>.service` | 0400 |
//! | node details, monitor tokens, service and port tags | `<root>/nodes/…` | 0400 / 0600 |
//! | event sockets (unix datagram) | `<root>/<prefix><id>.event` | 0600 |
//! | sub-directories it creates | `<root>/services`, `<root>/nodes`, … | 0750 |
//! | payload data segments, dynamic service configs, connections, event management | `/dev/shm/<prefix><hash>_….{data,dynamic,connection,event_mgmt}` | 0600 |
//! | the global management segment (node counter) | `/dev/shm/<prefix><hash>_node.0_10_0.global_mgmt` | 0666, tightened here to 0600 |
//!
//! iceoryx2's POSIX shared-memory names depend on its prefix, not on its root: two iceoryx2
//! configs with the same prefix and different roots share `/dev/shm` names, and then open each
//! other's half-made services (measured with 0.10: the second one's `open_or_create` succeeds
//! and its subscribers never receive). So the prefix given to iceoryx2 is not the configured
//! prefix alone but [`IpcConfig::effective_prefix`]: the configured prefix, 8 hex digits of a
//! hash of the root, and `_`. Two configs that differ in the prefix or in the root never share
//! anything. In the table above `<prefix>` is this effective prefix.

use std::ffi::OsString;
use std::fs;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

use iceoryx2::config::Config;
use iceoryx2::prelude::{BackpressureStrategy, FileName, Path as IoxPath, SemanticString};

use crate::error::IpcSetupError;

/// Environment variable that overrides the prefix.
pub const PREFIX_ENV: &str = "LOCH_IPC_PREFIX";
/// Environment variable that overrides the root directory.
pub const ROOT_ENV: &str = "LOCH_IPC_ROOT";
/// The prefix when neither the environment nor the daemon config names one.
pub const DEFAULT_PREFIX: &str = "loch_";
/// The root when neither the environment nor the daemon config names one. For a deployment
/// use a directory only the daemons' user can reach, e.g. systemd's `RuntimeDirectory=loch`
/// (`/run/loch`) and `LOCH_IPC_ROOT=/run/loch/ipc`, as the shipped units do.
pub const DEFAULT_ROOT: &str = "/tmp/loch-iox2";
/// Longest accepted prefix.
pub const MAX_PREFIX_LEN: usize = 32;
/// Longest accepted root path in bytes (iceoryx2 paths, root plus file name, are limited to
/// 255 bytes).
pub const MAX_ROOT_LEN: usize = 96;
/// The mode of a root directory (and its missing parents) created here.
pub const ROOT_MODE: u32 = 0o700;
/// Where iceoryx2 puts its POSIX shared memory on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// Length of the hex hash iceoryx2 puts after the prefix in its file names.
const HASH_LEN: usize = 40;

/// The iceoryx2 isolation of one LOCH system: a file-name `prefix` and a `root` directory.
///
/// Processes see each other's services only with the same prefix and root. Every process of
/// one robot (the three daemons, loch-ctrl, loch-sim) uses the same; tests use
/// [`IpcConfig::isolated`] so that parallel tests and a running deployment never share a
/// service.
///
/// Precedence ([`IpcConfig::resolve`]): the environment (`LOCH_IPC_PREFIX`,
/// `LOCH_IPC_ROOT`) over the daemon config's values over the defaults ([`DEFAULT_PREFIX`],
/// [`DEFAULT_ROOT`]), each of the two values on its own. The environment wins so that a test
/// harness or the simulator can move a whole set of daemons aside without editing their
/// config; the systemd units set neither variable.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct IpcConfig {
    prefix: String,
    root: PathBuf,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self { prefix: DEFAULT_PREFIX.to_owned(), root: PathBuf::from(DEFAULT_ROOT) }
    }
}

/// What [`IpcConfig::secure_shm`] found or changed in `/dev/shm`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ShmReport {
    /// Segments of this prefix found.
    pub segments: usize,
    /// Segments whose group/other permission bits were removed (iceoryx2's global management
    /// segment is created 0666).
    pub tightened: Vec<PathBuf>,
}

impl IpcConfig {
    /// A config with the given prefix and root.
    ///
    /// # Errors
    /// [`IpcSetupError::InvalidPrefix`] unless the prefix is 1..=32 ASCII letters, digits or `_`;
    /// [`IpcSetupError::InvalidRoot`] unless the root is an absolute UTF-8 path of at most 96
    /// bytes without `..`.
    pub fn new(prefix: impl Into<String>, root: impl Into<PathBuf>) -> Result<Self, IpcSetupError> {
        let prefix = prefix.into();
        let root: PathBuf = root.into();
        check_prefix(&prefix)?;
        check_root(&root)?;
        // One spelling per directory ("/run/loch/iox2/", "/run//loch/./iox2" -> "/run/loch/iox2"),
        // so the effective prefix is the same for every spelling.
        let root = root.components().collect();
        Ok(Self { prefix, root })
    }

    /// The config from the process environment over the daemon config's values over the
    /// defaults (see the type's docs).
    ///
    /// # Errors
    /// As [`new`](Self::new), and [`IpcSetupError::Env`] for a variable that is set but empty
    /// or not UTF-8.
    pub fn resolve(config_prefix: Option<&str>, config_root: Option<&Path>) -> Result<Self, IpcSetupError> {
        Self::resolve_with(|var| std::env::var_os(var), config_prefix, config_root)
    }

    /// [`resolve`](Self::resolve) with the environment given as a function (for tests, and for
    /// callers that have already read it).
    ///
    /// # Errors
    /// As [`resolve`](Self::resolve).
    pub fn resolve_with(
        env: impl Fn(&str) -> Option<OsString>,
        config_prefix: Option<&str>,
        config_root: Option<&Path>,
    ) -> Result<Self, IpcSetupError> {
        let env_prefix = match env(PREFIX_ENV) {
            Some(v) => Some(env_string(PREFIX_ENV, v)?),
            None => None,
        };
        let env_root = match env(ROOT_ENV) {
            Some(v) => Some(PathBuf::from(env_string(ROOT_ENV, v)?)),
            None => None,
        };
        let prefix =
            env_prefix.or_else(|| config_prefix.map(str::to_owned)).unwrap_or_else(|| DEFAULT_PREFIX.into());
        let root =
            env_root.or_else(|| config_root.map(Path::to_path_buf)).unwrap_or_else(|| DEFAULT_ROOT.into());
        Self::new(prefix, root)
    }

    /// A config that no other process and no other call of this function uses: the prefix
    /// holds the process id, a per-process counter and the clock's low bits; the root is a
    /// fresh directory under the system temporary directory. For tests and in-process runs.
    /// `tag` (sanitised) only makes the root's name readable.
    #[must_use]
    pub fn isolated(tag: &str) -> Self {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let clock = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos() & 0xff_ffff)
            .unwrap_or(0);
        let tag: String =
            tag.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-').take(24).collect();
        let prefix = format!("lt{pid:x}_{n:x}_{clock:x}_");
        let root = std::env::temp_dir().join(format!("loch-ipc-{}", euid())).join(format!("{pid}-{n}-{tag}"));
        Self { prefix, root }
    }

    /// The configured prefix (iceoryx2 gets [`effective_prefix`](Self::effective_prefix)).
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The prefix iceoryx2 uses for every file and segment: the configured prefix, 8 hex
    /// digits of the FNV-1a hash of the root path, and `_` (e.g. `loch_1f2e3d4c_`). The name
    /// to give iceoryx2's own tools.
    #[must_use]
    pub fn effective_prefix(&self) -> String {
        let mut hash: u32 = 0x811c_9dc5;
        for &b in self.root.as_os_str().as_encoded_bytes() {
            hash ^= u32::from(b);
            hash = hash.wrapping_mul(0x0100_0193);
        }
        format!("{}{hash:08x}_", self.prefix)
    }

    /// The directory that holds iceoryx2's file-based resources.
    #[must_use]
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The iceoryx2 config: defaults (no config file is read) with the
    /// [`effective_prefix`](Self::effective_prefix) and this root, and
    /// LOCH's delivery policy: safe overflow on (a full subscriber queue loses its oldest
    /// sample, the publisher never blocks) and `DiscardData` as the backpressure strategy for
    /// any service created without safe overflow.
    ///
    /// # Errors
    /// [`IpcSetupError::InvalidPrefix`] / [`IpcSetupError::InvalidRoot`] if iceoryx2 refuses them.
    pub fn iceoryx2_config(&self) -> Result<Config, IpcSetupError> {
        let mut config = Config::default();
        config.global.prefix =
            FileName::new(self.effective_prefix().as_bytes()).map_err(|_| IpcSetupError::InvalidPrefix {
                prefix: self.prefix.clone(),
                reason: "iceoryx2 refuses it as a file name",
            })?;
        let root = self
            .root
            .to_str()
            .ok_or_else(|| IpcSetupError::InvalidRoot { root: self.root.clone(), reason: "not UTF-8" })?;
        let root = IoxPath::new(root.as_bytes()).map_err(|_| IpcSetupError::InvalidRoot {
            root: self.root.clone(),
            reason: "iceoryx2 refuses it as a path",
        })?;
        config.global.set_root_path(&root);
        config.global.node.cleanup_dead_nodes_on_creation = true;
        config.global.service.cleanup_dead_nodes_on_open = true;
        let ps = &mut config.defaults.publish_subscribe;
        ps.enable_safe_overflow = true;
        ps.backpressure_strategy = BackpressureStrategy::DiscardData;
        Ok(config)
    }

    /// Makes sure the root directory exists, is ours and is closed to other users.
    ///
    /// Missing directories are created with mode 0700. An existing root must be a real
    /// directory (not a symlink) owned by this process's user; group or other permission bits
    /// other than group read/execute are removed. Its parent must not be writable by other
    /// users unless it is sticky (as `/tmp`), and must be ours or root's.
    ///
    /// # Errors
    /// [`IpcSetupError::Io`] if a directory cannot be created or inspected,
    /// [`IpcSetupError::Insecure`] if the root or its parent belongs to someone else or could
    /// be replaced by someone else.
    pub fn secure_root(&self) -> Result<(), IpcSetupError> {
        let root = &self.root;
        fs::DirBuilder::new().recursive(true).mode(ROOT_MODE).create(root).map_err(|source| {
            IpcSetupError::Io { action: "cannot create the IPC root", path: root.clone(), source }
        })?;
        let euid = euid();
        let meta = fs::symlink_metadata(root).map_err(|source| IpcSetupError::Io {
            action: "cannot inspect the IPC root",
            path: root.clone(),
            source,
        })?;
        let insecure = |reason, meta: &fs::Metadata, path: &Path| IpcSetupError::Insecure {
            path: path.to_path_buf(),
            reason,
            mode: meta.mode() & 0o7777,
            owner: meta.uid(),
            euid,
        };
        if !meta.is_dir() {
            return Err(insecure("not a directory (or a symlink)", &meta, root));
        }
        if meta.uid() != euid {
            return Err(insecure("owned by another user", &meta, root));
        }
        let mode = meta.mode() & 0o7777;
        if mode & 0o027 != 0 {
            fs::set_permissions(root, fs::Permissions::from_mode(mode & 0o750)).map_err(|source| {
                IpcSetupError::Io {
                    action: "cannot restrict the IPC root's permissions",
                    path: root.clone(),
                    source,
                }
            })?;
        }
        if let Some(parent) = root.parent() {
            let pmeta = fs::symlink_metadata(parent).map_err(|source| IpcSetupError::Io {
                action: "cannot inspect the IPC root's parent",
                path: parent.to_path_buf(),
                source,
            })?;
            let pmode = pmeta.mode() & 0o7777;
            if pmeta.uid() != euid && pmeta.uid() != 0 {
                return Err(insecure("the root's parent belongs to another user", &pmeta, parent));
            }
            if pmode & 0o022 != 0 && pmode & 0o1000 == 0 {
                return Err(insecure(
                    "the root's parent is writable by others and not sticky",
                    &pmeta,
                    parent,
                ));
            }
        }
        Ok(())
    }

    /// Checks the POSIX shared-memory segments of this config (its effective prefix) in
    /// `/dev/shm`: every one must
    /// belong to this process's user (someone else's would be a squatter that iceoryx2 would
    /// open); with `tighten`, group/other permission bits of fully created segments are
    /// removed (iceoryx2 leaves its global management segment 0666). Segments still being
    /// created (mode 0200, iceoryx2's "not initialised" marker) are left alone.
    ///
    /// # Errors
    /// [`IpcSetupError::Insecure`] for a segment of another user, [`IpcSetupError::Io`] if
    /// `/dev/shm` cannot be read or a mode cannot be changed.
    pub fn secure_shm(&self, tighten: bool) -> Result<ShmReport, IpcSetupError> {
        let mut report = ShmReport::default();
        let dir = Path::new(SHM_DIR);
        let entries = match fs::read_dir(dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(report),
            Err(source) => {
                return Err(IpcSetupError::Io { action: "cannot list", path: dir.to_path_buf(), source });
            }
        };
        let euid = euid();
        let prefix = self.effective_prefix();
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if !is_segment_of(name, &prefix) {
                continue;
            }
            let path = entry.path();
            let Ok(meta) = fs::symlink_metadata(&path) else { continue }; // removed meanwhile
            report.segments += 1;
            let mode = meta.mode() & 0o7777;
            if meta.uid() != euid {
                return Err(IpcSetupError::Insecure {
                    path,
                    reason: "a shared-memory segment of this prefix belongs to another user",
                    mode,
                    owner: meta.uid(),
                    euid,
                });
            }
            let initialised = mode & 0o400 != 0;
            if tighten && initialised && mode & 0o077 != 0 {
                match fs::set_permissions(&path, fs::Permissions::from_mode(mode & 0o700)) {
                    Ok(()) => report.tightened.push(path),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(source) => {
                        return Err(IpcSetupError::Io {
                            action: "cannot restrict the permissions of",
                            path,
                            source,
                        });
                    }
                }
            }
        }
        Ok(report)
    }
}

/// Whether `name` is an iceoryx2 segment of `prefix`: the prefix, 40 hex digits, `_`.
/// (So the segments of prefix `loch_` and of `loch_t1_` are told apart.)
fn is_segment_of(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else { return false };
    let bytes = rest.as_bytes();
    bytes.len() > HASH_LEN
        && bytes.iter().take(HASH_LEN).all(u8::is_ascii_hexdigit)
        && bytes.get(HASH_LEN) == Some(&b'_')
}

fn check_prefix(prefix: &str) -> Result<(), IpcSetupError> {
    let bad = |reason| IpcSetupError::InvalidPrefix { prefix: prefix.to_owned(), reason };
    if prefix.is_empty() {
        return Err(bad("empty"));
    }
    if prefix.len() > MAX_PREFIX_LEN {
        return Err(bad("longer than 32 bytes"));
    }
    if !prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
        return Err(bad("only ASCII letters, digits and _ are allowed"));
    }
    Ok(())
}

fn check_root(root: &Path) -> Result<(), IpcSetupError> {
    let bad = |reason| IpcSetupError::InvalidRoot { root: root.to_path_buf(), reason };
    let Some(text) = root.to_str() else { return Err(bad("not UTF-8")) };
    if !root.is_absolute() {
        return Err(bad("not an absolute path"));
    }
    if text.len() > MAX_ROOT_LEN {
        return Err(bad("longer than 96 bytes"));
    }
    if root.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
        return Err(bad("contains .."));
    }
    Ok(())
}

fn env_string(var: &'static str, value: OsString) -> Result<String, IpcSetupError> {
    let value = value.into_string().map_err(|_| IpcSetupError::Env { var, reason: "not UTF-8" })?;
    if value.is_empty() {
        return Err(IpcSetupError::Env { var, reason: "set but empty" });
    }
    Ok(value)
}

/// This process's effective user id.
#[allow(unsafe_code)]
pub(crate) fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail (POSIX).
    unsafe { libc::geteuid() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<OsString> + 'a {
        move |k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| OsString::from(*v))
    }

    #[test]
    fn precedence_env_over_config_over_default() {
        let c = IpcConfig::resolve_with(env(&[]), None, None).unwrap();
        assert_eq!(c, IpcConfig::default());
        let c = IpcConfig::resolve_with(env(&[]), Some("robot_"), Some(Path::new("/run/loch/iox2"))).unwrap();
        assert_eq!((c.prefix(), c.root()), ("robot_", Path::new("/run/loch/iox2")));
        let c =
            IpcConfig::resolve_with(env(&[(PREFIX_ENV, "test_")]), Some("robot_"), Some(Path::new("/run/x")))
                .unwrap();
        assert_eq!((c.prefix(), c.root()), ("test_", Path::new("/run/x")));
        let c =
            IpcConfig::resolve_with(env(&[(ROOT_ENV, "/tmp/y")]), None, Some(Path::new("/run/x"))).unwrap();
        assert_eq!((c.prefix(), c.root()), (DEFAULT_PREFIX, Path::new("/tmp/y")));
        let e = IpcConfig::resolve_with(env(&[(ROOT_ENV, "")]), None, None).unwrap_err();
        assert!(matches!(e, IpcSetupError::Env { var: ROOT_ENV, .. }), "{e}");
    }

    #[test]
    fn bad_prefixes_and_roots_are_refused() {
        for p in ["", "a/b", "a-b", "a b", &"x".repeat(33), "é"] {
            assert!(matches!(IpcConfig::new(p, "/tmp/x"), Err(IpcSetupError::InvalidPrefix { .. })), "{p:?}");
        }
        let long = format!("/tmp/{}", "x".repeat(100));
        for r in ["relative/dir", "/tmp/../etc", long.as_str()] {
            assert!(matches!(IpcConfig::new("p_", r), Err(IpcSetupError::InvalidRoot { .. })), "{r:?}");
        }
        assert!(IpcConfig::new("loch_robot1_", "/run/loch/iox2").is_ok());
    }

    #[test]
    fn isolated_configs_differ_and_are_valid() {
        let a = IpcConfig::isolated("a b/c");
        let b = IpcConfig::isolated("a b/c");
        assert_ne!(a.prefix(), b.prefix());
        assert_ne!(a.root(), b.root());
        assert!(IpcConfig::new(a.prefix(), a.root()).is_ok(), "{a:?}");
        assert!(a.iceoryx2_config().is_ok());
    }

    #[test]
    fn effective_prefix_depends_on_root() {
        let a = IpcConfig::new("loch_", "/run/loch/iox2").unwrap();
        let b = IpcConfig::new("loch_", "/tmp/loch-iox2").unwrap();
        assert_ne!(a.effective_prefix(), b.effective_prefix());
        assert!(a.effective_prefix().starts_with("loch_"));
        assert_eq!(a.effective_prefix().len(), "loch_".len() + 9);
        let same = IpcConfig::new("loch_", "/run//loch/./iox2/").unwrap();
        assert_eq!(same.root(), Path::new("/run/loch/iox2"));
        assert_eq!(a.effective_prefix(), same.effective_prefix());
    }

    #[test]
    fn segment_names() {
        let hash = "0354a209029e7d094a819e2d4030ea331e6caaf0";
        assert!(is_segment_of(&format!("loch_{hash}_1234.data"), "loch_"));
        assert!(!is_segment_of(&format!("loch_t1_{hash}_1234.data"), "loch_"));
        assert!(is_segment_of(&format!("loch_t1_{hash}_1234.data"), "loch_t1_"));
        assert!(!is_segment_of("loch_short_x", "loch_"));
    }

    #[test]
    fn secure_root_creates_0700_and_tightens() {
        let c = IpcConfig::isolated("secure_root");
        c.secure_root().unwrap();
        let mode = fs::metadata(c.root()).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o700);
        fs::set_permissions(c.root(), fs::Permissions::from_mode(0o777)).unwrap();
        c.secure_root().unwrap();
        let mode = fs::metadata(c.root()).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o750);
        fs::remove_dir(c.root()).unwrap();
    }

    #[test]
    fn secure_root_refuses_a_world_writable_parent() {
        let base = IpcConfig::isolated("parent");
        fs::create_dir_all(base.root()).unwrap();
        fs::set_permissions(base.root(), fs::Permissions::from_mode(0o777)).unwrap();
        let c = IpcConfig::new(base.prefix(), base.root().join("iox2")).unwrap();
        let e = c.secure_root().unwrap_err();
        assert!(matches!(e, IpcSetupError::Insecure { .. }), "{e}");
        fs::remove_dir(c.root()).unwrap();
        fs::remove_dir(base.root()).unwrap();
    }

    #[test]
    fn secure_root_refuses_a_symlink() {
        let base = IpcConfig::isolated("symlink");
        base.secure_root().unwrap();
        let link = base.root().join("link");
        std::os::unix::fs::symlink(base.root(), &link).unwrap();
        let c = IpcConfig::new(base.prefix(), &link).unwrap();
        let e = c.secure_root().unwrap_err();
        assert!(matches!(e, IpcSetupError::Insecure { .. }), "{e}");
        fs::remove_file(&link).unwrap();
        fs::remove_dir(base.root()).unwrap();
    }
}
