//! What a daemon's thin `main` does first: its log output, its real-time set-up and its IPC
//! node.

use loch_msg::iceoryx2::prelude::LogLevel;
use loch_msg::{IpcConfig, IpcNode, IpcSetupError};

/// Sets up a LOCH process's log output: `tracing` events to stderr, filtered by `RUST_LOG`
/// (default `info`), and iceoryx2's own console logger at `IOX2_LOG_LEVEL` (default `warn`).
/// Call it first in `main`; a second call, or one after another subscriber was installed,
/// changes nothing.
pub fn init_logging() {
    loch_msg::iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Warn);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colours only on a terminal: a journal or a log file gets plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .try_init();
}

/// A daemon's start: the real-time set-up of `settings` first (before any thread starts, so
/// later threads inherit it), each item logged as applied or as a warning; then the IPC
/// configuration (the options, else `LOCH_IPC_PREFIX` / `LOCH_IPC_ROOT`, else the defaults),
/// the resources of dead nodes of a crashed predecessor removed (logged), and the node `name`.
///
/// # Errors
/// An IPC configuration or node that cannot be set up.
pub fn start_daemon(
    name: &str,
    settings: &crate::realtime::RealtimeSettings,
    ipc_prefix: Option<&str>,
    ipc_root: Option<&std::path::Path>,
) -> Result<(IpcConfig, IpcNode), IpcSetupError> {
    let rt = crate::realtime::apply(settings);
    rt.applied.iter().for_each(|a| tracing::info!("real-time: {a}"));
    rt.warnings.iter().for_each(|w| tracing::warn!("real-time: {w}"));
    let ipc = IpcConfig::resolve(ipc_prefix, ipc_root)?;
    let cleaned = loch_msg::cleanup_dead_nodes(&ipc)?;
    if cleaned.cleaned > 0 {
        tracing::warn!("removed the resources of {} dead node(s) of a crashed predecessor", cleaned.cleaned);
    }
    let node = loch_msg::open_node(&ipc, name)?;
    Ok((ipc, node))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_logging_twice_is_harmless() {
        init_logging();
        init_logging();
    }
}
