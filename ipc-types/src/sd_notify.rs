//! The systemd notification protocol (`sd_notify(3)`): datagrams to `$NOTIFY_SOCKET`, shared by
//! every process of the stack. The socket is connected once at start-up so that sending from a
//! loop is one `send` syscall; messages are assembled in a stack buffer, never allocated. Without
//! `NOTIFY_SOCKET` every call is a no-op that costs one branch.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// Longest message sent; longer status texts are truncated.
pub const MAX_MESSAGE: usize = 512;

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

    /// Sends `prefix` followed by `text` (truncated to fit [`MAX_MESSAGE`] bytes), assembled on the
    /// stack.
    fn send_joined(&self, prefix: &[u8], text: &[u8]) {
        if self.enabled() {
            let mut buf = [0u8; MAX_MESSAGE];
            let n = prefix.len().min(MAX_MESSAGE);
            buf[..n].copy_from_slice(&prefix[..n]);
            let m = text.len().min(MAX_MESSAGE - n);
            buf[n..n + m].copy_from_slice(&text[..m]);
            self.send(&buf[..n + m]);
        }
    }

    /// `READY=1` plus a status line.
    pub fn ready(&self, status: &str) {
        self.send_joined(b"READY=1\nSTATUS=", status.as_bytes());
    }

    /// `RELOADING=1` with `MONOTONIC_USEC` (required by `Type=notify-reload`).
    pub fn reloading(&self) {
        if self.enabled() {
            let mut digits = [0u8; 20];
            let mut us = crate::mono_ns() / 1000;
            let mut i = digits.len();
            loop {
                i -= 1;
                digits[i] = b'0' + (us % 10) as u8;
                us /= 10;
                if us == 0 {
                    break;
                }
            }
            self.send_joined(b"RELOADING=1\nMONOTONIC_USEC=", &digits[i..]);
        }
    }

    /// A `STATUS=` line.
    pub fn status(&self, status: &str) {
        self.send_joined(b"STATUS=", status.as_bytes());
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

/// Paces `WATCHDOG=1` from a loop that wakes often: one ping per quarter of the watchdog interval
/// (so the spacing stays under half the interval even when the loop wakes late), nothing at all
/// without a watchdog. [`WatchdogPacer::tick`] is a compare and, when due, one `send`.
#[derive(Debug, Clone, Copy)]
pub struct WatchdogPacer {
    every_ns: u64,
    next_ns: u64,
}

impl WatchdogPacer {
    /// A pacer for `sd`'s watchdog (disabled without a socket or a watchdog interval).
    pub fn new(sd: &SdNotify) -> Self {
        let every_ns = match (sd.enabled(), sd.watchdog()) {
            (true, Some(w)) => (w.as_nanos() as u64 / 4).max(1),
            _ => 0,
        };
        Self { every_ns, next_ns: 0 }
    }

    /// True when pings will be sent.
    pub fn active(&self) -> bool {
        self.every_ns != 0
    }

    /// The spacing of pings, if any: a loop must wake at least this often.
    pub fn every_ns(&self) -> Option<u64> {
        self.active().then_some(self.every_ns)
    }

    /// When the next ping is due (monotonic ns), for a loop that bounds its wait by it.
    pub fn next_due_ns(&self) -> Option<u64> {
        self.active().then_some(self.next_ns)
    }

    /// Sends `WATCHDOG=1` when one is due at `now_ns` (monotonic).
    #[inline]
    pub fn tick(&mut self, sd: &SdNotify, now_ns: u64) {
        if self.every_ns != 0 && now_ns >= self.next_ns {
            sd.watchdog_ping();
            self.next_ns = now_ns + self.every_ns;
        }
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
        let n = SdNotify { socket: Some(sock), watchdog: Some(std::time::Duration::from_millis(400)) };
        n.ready("running");
        n.watchdog_ping();
        n.reloading();
        n.status(&"x".repeat(2 * MAX_MESSAGE));
        let mut pacer = WatchdogPacer::new(&n);
        assert_eq!(pacer.every_ns(), Some(100_000_000));
        pacer.tick(&n, 1_000_000_000);
        pacer.tick(&n, 1_050_000_000); // not due yet
        pacer.tick(&n, 1_100_000_000);
        let mut buf = [0u8; 2048];
        let k = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"READY=1\nSTATUS=running");
        let k = listener.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"WATCHDOG=1");
        let k = listener.recv(&mut buf).unwrap();
        let msg = std::str::from_utf8(&buf[..k]).unwrap();
        let us: u64 = msg.strip_prefix("RELOADING=1\nMONOTONIC_USEC=").unwrap().parse().unwrap();
        assert!(us > 0 && us <= crate::mono_ns() / 1000);
        let k = listener.recv(&mut buf).unwrap();
        assert_eq!(k, MAX_MESSAGE);
        assert!(buf[..k].starts_with(b"STATUS=xxx"));
        for _ in 0..2 {
            let k = listener.recv(&mut buf).unwrap();
            assert_eq!(&buf[..k], b"WATCHDOG=1");
        }
        listener.set_nonblocking(true).unwrap();
        assert!(listener.recv(&mut buf).is_err(), "exactly two paced pings");
        assert!(!WatchdogPacer::new(&SdNotify::disabled()).active());
        std::fs::remove_dir_all(&dir).unwrap();
        SdNotify::disabled().watchdog_ping();
    }
}
