//! The drivers under a (pretend) service manager: `NOTIFY_SOCKET` is a datagram socket bound in
//! the test's temp dir and `WATCHDOG_USEC` is 200 ms. Each driver must say `READY=1` once its
//! services are open even though the serial port does not exist yet, ping `WATCHDOG=1` at least
//! every half interval while it waits for the port, say `STATUS=port open` when the simulated
//! sensor's pseudo-terminal appears, and `STOPPING=1` on SIGTERM (then exit 0).

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use crate::common::Stack;

const FAKE: &str = env!("CARGO_BIN_EXE_obqac-fake-sensors");
const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");

/// The next message on the manager's socket and when it arrived.
fn recv(socket: &UnixDatagram, timeout: Duration) -> Option<(String, Instant)> {
    socket.set_read_timeout(Some(timeout)).unwrap();
    let mut buf = [0u8; 1024];
    let n = socket.recv(&mut buf).ok()?;
    Some((String::from_utf8_lossy(&buf[..n]).into_owned(), Instant::now()))
}

fn driver_speaks_sd_notify(name: &str, exe: &str) {
    let mut st = Stack::new(
        &format!("sdn_{name}"),
        "[gps]\ndevice = \"@DIR@/gps\"\ndatum_lat_deg = 47.3\ndatum_lon_deg = 8.5\nreopen_min_s = 0.05\n\
         reopen_max_s = 0.1\n[imu]\ndevice = \"@DIR@/imu\"\nreopen_min_s = 0.05\nreopen_max_s = 0.1\n\
         [fake_sensors]\ngps_link = \"@DIR@/gps\"\nimu_link = \"@DIR@/imu\"\n",
    );
    let path = st.path("notify.sock");
    let manager = UnixDatagram::bind(&path).unwrap();
    let sock = path.to_str().unwrap().to_string();
    st.spawn_env(name, exe, &[], &[("NOTIFY_SOCKET", &sock), ("WATCHDOG_USEC", "200000")]);

    let (first, _) = recv(&manager, Duration::from_secs(5)).unwrap_or_else(|| panic!("{}", st.logs()));
    assert!(first.starts_with("READY=1\n"), "first message: {first:?}");

    // No port yet: the driver keeps pinging.
    let mut pings = vec![];
    while pings.len() < 6 {
        let (m, t) = recv(&manager, Duration::from_secs(2)).expect("watchdog pings stopped");
        assert_ne!(m, "STATUS=port open", "there is no port yet");
        if m == "WATCHDOG=1" {
            pings.push(t);
        }
    }
    for w in pings.windows(2) {
        let gap = w[1] - w[0];
        assert!(gap <= Duration::from_millis(100), "WATCHDOG=1 gap {gap:?} > half of 200 ms");
    }

    st.spawn("fake", FAKE, &[]);
    let mut open = false;
    let mut pings_after = 0;
    let end = Instant::now() + Duration::from_secs(10);
    while !(open && pings_after >= 3) && Instant::now() < end {
        if let Some((m, _)) = recv(&manager, Duration::from_millis(200)) {
            open |= m == "STATUS=port open";
            pings_after += (open && m == "WATCHDOG=1") as u32;
        }
    }
    assert!(open && pings_after >= 3, "open={open} pings={pings_after}; logs:\n{}", st.logs());
    st.assert_alive();

    // SAFETY: signalling our own child by its pid.
    unsafe { libc::kill(st.pid(name) as i32, libc::SIGTERM) };
    let mut stopping = false;
    while let Some((m, _)) = recv(&manager, Duration::from_secs(1)) {
        if m == "STOPPING=1" {
            stopping = true;
            break;
        }
    }
    assert!(stopping, "no STOPPING=1 after SIGTERM");
    let status = st.wait_exit(name, Duration::from_secs(3)).expect("did not exit after SIGTERM");
    assert_eq!(status.code(), Some(0));
}

#[test]
fn gps_ready_watchdog_port_status_and_stopping() {
    driver_speaks_sd_notify("gps", GPS);
}

#[test]
fn imu_ready_watchdog_port_status_and_stopping() {
    driver_speaks_sd_notify("imu", IMU);
}
