//! The bridge under a (pretend) service manager: `NOTIFY_SOCKET` is a datagram socket bound in a
//! temp dir and `WATCHDOG_USEC` is 200 ms. The bridge must say `READY=1` once it is bound, ping
//! `WATCHDOG=1` at least every half interval, report the robot link in `STATUS=` and say
//! `STOPPING=1` on SIGTERM.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use crate::common::{FakeRobotSocket, Stack};
use obqac_unitree::codec::{Header, HighState};

/// The service manager's end of `NOTIFY_SOCKET`.
struct Manager {
    _dir: std::path::PathBuf,
    path: std::path::PathBuf,
    socket: UnixDatagram,
}

impl Manager {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("obqac_sdn_{name}_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let socket = UnixDatagram::bind(&path).unwrap();
        Self { _dir: dir, path, socket }
    }

    /// The next message and when it arrived.
    fn recv(&self, timeout: Duration) -> Option<(String, Instant)> {
        self.socket.set_read_timeout(Some(timeout)).unwrap();
        let mut buf = [0u8; 1024];
        let n = self.socket.recv(&mut buf).ok()?;
        Some((String::from_utf8_lossy(&buf[..n]).into_owned(), Instant::now()))
    }
}

impl Drop for Manager {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self._dir);
    }
}

#[test]
fn ready_then_watchdog_pings_link_status_and_stopping() {
    let manager = Manager::new("bridge");
    let stack = Stack::new("sd_notify", "");
    let robot = FakeRobotSocket::new();
    let addr = robot.addr.to_string();
    let sock = manager.path.to_str().unwrap();
    let bridge = stack.bridge_env(
        &["--robot", &addr, "--bind", "127.0.0.1:0"],
        &[("NOTIFY_SOCKET", sock), ("WATCHDOG_USEC", "200000")],
    );
    let (first, _) = manager.recv(Duration::from_secs(5)).expect("no notification");
    assert!(first.starts_with("READY=1\n"), "first message: {first:?}");

    let mut pings = vec![];
    while pings.len() < 6 {
        let (m, t) = manager.recv(Duration::from_secs(2)).expect("watchdog pings stopped");
        if m == "WATCHDOG=1" {
            pings.push(t);
        }
    }
    for w in pings.windows(2) {
        let gap = w[1] - w[0];
        assert!(gap <= Duration::from_millis(100), "WATCHDOG=1 gap {gap:?} > half of 200 ms");
    }

    // The robot answers: the link comes up.
    let state = HighState { header: Header::high_level(), mode: 2, ..HighState::default() };
    let mut up = false;
    let end = Instant::now() + Duration::from_secs(3);
    while !up && Instant::now() < end {
        robot.send_state(&state, bridge.addr);
        while let Some((m, _)) = manager.recv(Duration::from_millis(10)) {
            up |= m == "STATUS=robot link up";
        }
    }
    assert!(up, "no STATUS=robot link up; log:\n{}", bridge.log_text());

    bridge.sigterm();
    let mut stopping = false;
    while let Some((m, _)) = manager.recv(Duration::from_secs(1)) {
        if m == "STOPPING=1" {
            stopping = true;
            break;
        }
    }
    assert!(stopping, "no STOPPING=1 after SIGTERM");
}
