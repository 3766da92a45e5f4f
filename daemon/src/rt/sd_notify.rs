//! The systemd notification protocol (`sd_notify(3)`): datagrams to `$NOTIFY_SOCKET`. The socket
//! is connected once at start-up so that sending from the loop is one `send` syscall, with no
//! allocation. Without `NOTIFY_SOCKET` every call is a no-op.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// A connection to the service manager, or nothing.
#[derive(Debug)]
pub struct SdNotify {
    socket: Option<UnixDatagram>,
    watchdog: Option<Duration>,
}

impl SdNotify {
    /// Connects to `$NOTIFY_SOCKET` (a path, or `@name` for the abstract namespace) and reads
    /// `$WATCHDOG_USEC` (honouring `$WATCHDOG_PID`).
    pub fn from_env() -> Self {
        let socket = std::env::var_os("NOTIFY_SOCKET").and_then(|path| {
            let sock = UnixDatagram::unbound().ok()?;
            let bytes = path.as_encoded_bytes();
            let connected = if let Some(name) = bytes.strip_prefix(b"@") {
                use std::os::linux::net::SocketAddrExt;
                let addr = std::os::unix::net::SocketAddr::from_abstract_name(name).ok()?;
                sock.connect_addr(&addr)
            } else {
                sock.connect(std::path::Path::new(&path))
            };
            connected.ok().map(|_| sock)
        });
        let pid_ok = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|p| p == std::process::id());
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|&us| us > 0 && pid_ok)
            .map(Duration::from_micros);
        Self { socket, watchdog }
    }

    /// A notifier that sends nothing.
    pub fn disabled() -> Self {
        Self { socket: None, watchdog: None }
    }

    /// True when connected to a service manager.
    pub fn enabled(&self) -> bool {
        self.socket.is_some()
    }

    /// The watchdog interval systemd asked for, if any.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends one notification (`KEY=VALUE` lines); errors are ignored (the manager may be gone).
    pub fn send(&self, state: &[u8]) {
        if let Some(s) = &self.socket {
            let _ = s.send(state);
        }
    }

    /// `READY=1` plus a status line.
    pub fn ready(&self, status: &str) {
        if self.enabled() {
            self.send(format!("READY=1\nSTATUS={status}").as_bytes());
        }
    }

    /// `RELOADING=1` with `MONOTONIC_USEC` (required by `Type=notify-reload`).
    pub fn reloading(&self) {
        if self.enabled() {
            let us = obqac_ipc::mono_ns() / 1000;
            self.send(format!("RELOADING=1\nMONOTONIC_USEC={us}").as_bytes());
        }
    }

    /// A `STATUS=` line.
    pub fn status(&self, status: &str) {
        if self.enabled() {
            self.send(format!("STATUS={status}").as_bytes());
        }
    }

    /// `WATCHDOG=1` (allocation-free; called from the loop).
    pub fn watchdog_ping(&self) {
        self.send(b"WATCHDOG=1");
    }

    /// `STOPPING=1`.
    pub fn stopping(&self) {
        self.send(b"STOPPING=1");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_reach_the_socket() {
        let dir = std::env::temp_dir().join(format!("obqac_sdn_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let listener = UnixDatagram::bind(&path).unwrap();
        let sock = UnixDatagram::unbound().unwrap();
        sock.connect(&path).unwrap();
        let n = SdNotify { socket: Some(sock), watchdog: None };
        n.ready("running");
        n.watchdog_ping();
        n.reloading();
        let mut buf = [0u8; 256];
        let k = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"READY=1\nSTATUS=running");
        let k = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"WATCHDOG=1");
        let k = listener.recv(&mut buf).unwrap();
        assert!(buf[..k].starts_with(b"RELOADING=1\nMONOTONIC_USEC="));
        std::fs::remove_dir_all(&dir).unwrap();
        SdNotify::disabled().watchdog_ping();
    }
}
