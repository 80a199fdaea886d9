//! What a daemon tells its service manager: systemd's notification protocol (`READY=1` once
//! initialised, `WATCHDOG=1` from the loop, `STOPPING=1`), over the datagram socket named in
//! `NOTIFY_SOCKET`. Without that variable (not under systemd, or `Type=simple`) every call is a
//! no-op. The watchdog interval comes from `WATCHDOG_USEC`; [`Notifier::watchdog`] sends at
//! most one keep-alive per half interval, so it can be called every tick.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

/// A handle on the service manager's notification socket.
#[derive(Debug)]
pub struct Notifier {
    socket: Option<(UnixDatagram, std::os::unix::net::SocketAddr)>,
    watchdog_every: Option<Duration>,
    last_watchdog: Option<Instant>,
}

impl Notifier {
    /// From the environment (`NOTIFY_SOCKET`, `WATCHDOG_USEC`).
    #[must_use]
    pub fn from_env() -> Self {
        let socket = std::env::var_os("NOTIFY_SOCKET").and_then(|path| {
            let path = path.to_string_lossy().into_owned();
            let addr = if let Some(name) = path.strip_prefix('@') {
                use std::os::linux::net::SocketAddrExt;
                std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).ok()?
            } else {
                std::os::unix::net::SocketAddr::from_pathname(&path).ok()?
            };
            Some((UnixDatagram::unbound().ok()?, addr))
        });
        let watchdog_every = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|us| *us > 0)
            .map(|us| Duration::from_micros(us / 2));
        Self { socket, watchdog_every, last_watchdog: None }
    }

    /// Whether a service manager listens.
    #[must_use]
    pub fn active(&self) -> bool {
        self.socket.is_some()
    }

    fn send(&self, text: &str) {
        if let Some((socket, addr)) = &self.socket {
            // A lost notification is the service manager's to notice (watchdog), not ours.
            let _ = socket.send_to_addr(text.as_bytes(), addr);
        }
    }

    /// The daemon is initialised.
    pub fn ready(&self) {
        self.send("READY=1");
    }

    /// The daemon is stopping.
    pub fn stopping(&self) {
        self.send("STOPPING=1");
    }

    /// A status line for `systemctl status`.
    pub fn status(&self, text: &str) {
        self.send(&format!("STATUS={text}"));
    }

    /// Keeps the watchdog fed: call from every loop iteration.
    pub fn watchdog(&mut self) {
        let Some(every) = self.watchdog_every else { return };
        let now = Instant::now();
        if self.last_watchdog.is_none_or(|t| now - t >= every) {
            self.send("WATCHDOG=1");
            self.last_watchdog = Some(now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notifications_reach_the_socket() {
        let dir = std::env::temp_dir().join(format!("loch-notify-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("notify.sock");
        let server = UnixDatagram::bind(&path).expect("bind");
        server.set_read_timeout(Some(Duration::from_secs(5))).expect("timeout");
        let socket = (
            UnixDatagram::unbound().expect("socket"),
            std::os::unix::net::SocketAddr::from_pathname(&path).expect("addr"),
        );
        let mut n = Notifier {
            socket: Some(socket),
            watchdog_every: Some(Duration::from_secs(3600)),
            last_watchdog: None,
        };
        assert!(n.active());
        n.ready();
        n.watchdog();
        n.watchdog(); // within the interval: not sent again
        n.stopping();
        let mut buf = [0u8; 64];
        let mut got = Vec::new();
        for _ in 0..3 {
            let len = server.recv(&mut buf).expect("a notification");
            got.push(String::from_utf8_lossy(&buf[..len]).into_owned());
        }
        assert_eq!(got, ["READY=1", "WATCHDOG=1", "STOPPING=1"]);
        std::fs::remove_dir_all(&dir).ok();
        // Without a service manager every call is a no-op.
        let quiet = Notifier { socket: None, watchdog_every: None, last_watchdog: None };
        quiet.ready();
        assert!(!quiet.active());
    }
}
