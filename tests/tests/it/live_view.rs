//! `obqac-live` against the whole stack, with a real WebSocket client speaking the Foxglove protocol
//! (subprotocol `foxglove.sdk.v1`): it reads the advertised channels, subscribes, decodes the
//! messages and checks the pose against the controller's own status; and a slow and a vanished
//! client neither grow the live view's memory nor stall it for the other clients.

use crate::common;

use std::net::{Ipv4Addr, SocketAddr, TcpStream};
use std::os::fd::FromRawFd;
use std::time::{Duration, Instant};

use foxglove::Decode;
use foxglove::messages::PoseInFrame;
use obqac_core::sim::Scenario;
use obqac_daemon::view;
use serde_json::Value;

use crate::common::live_client::{Client, connect, free_tcp_port, handshake};

const LIVE: &str = "obqac-live";

/// The stack with `obqac-live` serving on a port of its own.
fn launch(name: &str) -> (common::Hil, u16) {
    let port = free_tcp_port();
    let live = format!("[live]\nbind_addr = \"127.0.0.1:{port}\"\nrate_hz = 20.0\n");
    let mut hil = common::launch(name, Scenario::FieldLemniscate, &[&live], 3);
    obqac::stack::test_binary(LIVE);
    hil.stack.start(LIVE).unwrap();
    (hil, port)
}

#[test]
fn a_foxglove_client_sees_the_pose_the_controller_reports() {
    let _one = common::shared();
    let (mut hil, port) = launch("live_pose");
    let mut client = connect(port, || hil.alive());
    // Every channel is advertised with the schema the view declares.
    for spec in view::channels() {
        let c = &client.channels[spec.topic];
        assert_eq!(c["encoding"], spec.encoding.as_str(), "{}", spec.topic);
        assert_eq!(c["schemaName"], spec.schema.name.as_str(), "{}", spec.topic);
    }
    assert_eq!(client.channels[view::POSE]["schemaName"], "foxglove.PoseInFrame");
    assert_eq!(client.channels[view::FIX]["schemaName"], "foxglove.LocationFix");
    hil.start_tracking();
    client.subscribe(&[
        view::POSE,
        view::CONTROLLER,
        view::PATH,
        view::FIX,
        view::DRIVERS,
        view::POWER,
        view::REMOTE,
    ]);
    let mut poses: Vec<PoseInFrame> = vec![];
    let mut states = vec![];
    let (mut path_points, mut fixes, mut drivers) = (0, 0, None);
    let mut power = vec![];
    let t0 = Instant::now();
    while poses.len() < 40 || path_points == 0 || fixes == 0 || drivers.is_none() || power.is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{} poses, {path_points} path points, {fixes} fixes, drivers {drivers:?}, power {power:?}",
            poses.len()
        );
        hil.alive();
        hil.obs.poll().unwrap();
        let Some((sub, _, data)) = client.next_data() else { continue };
        match sub {
            0 => poses.push(PoseInFrame::decode(data.as_slice()).unwrap()),
            1 => states.push(serde_json::from_slice::<Value>(&data).unwrap()["state"].clone()),
            2 => {
                let scene = foxglove::messages::SceneUpdate::decode(data.as_slice()).unwrap();
                path_points = scene.entities.iter().flat_map(|e| &e.lines).map(|l| l.points.len()).sum();
            }
            3 => fixes += 1,
            4 => drivers = Some(serde_json::from_slice::<Value>(&data).unwrap()),
            5 => {
                if let Some(w) = serde_json::from_slice::<Value>(&data).unwrap()["power_w"].as_f64() {
                    power.push(w);
                }
            }
            _ => {}
        }
    }
    hil.obs.poll().unwrap();
    // Each pose received is one the controller published (same position, same heading).
    let statuses = &hil.obs.statuses;
    let mut matched = 0;
    for p in &poses {
        assert_eq!(p.frame_id, "map");
        let pose = p.pose.unwrap();
        let (pos, q) = (pose.position.unwrap(), pose.orientation.unwrap());
        let yaw = 2.0 * q.z.atan2(q.w);
        let found = statuses.iter().any(|s| {
            s.pose[1] == pos.x
                && s.pose[2] == pos.y
                && s.pose[3] == pos.z
                && obqac_core::angle::wrap(s.pose[0] - yaw).abs() < 1e-9
        });
        matched += usize::from(found);
    }
    // The observer may have missed statuses while the stack started; the rest must all match.
    assert!(matched * 10 >= poses.len() * 9, "{matched} of {} poses match a status", poses.len());
    let first = poses[0].pose.unwrap().position.unwrap();
    let last = poses.last().unwrap().pose.unwrap().position.unwrap();
    assert!((last.x - first.x).hypot(last.y - first.y) > 0.05, "the robot moved: {first:?} -> {last:?}");
    assert!(states.iter().any(|s| s == "tracking"), "{states:?}");
    assert!(path_points > 100, "the lemniscate's line strip has {path_points} points");
    let d = drivers.as_ref().unwrap();
    assert_eq!(d["gnss"]["port_open"], 1, "{d}");
    assert_eq!(d["gnss"]["alive"], true, "{d}");
    assert_eq!(d["gnss"]["fix_quality"], 4, "the simulated receiver is in RTK fixed: {d}");
    assert!(d["gnss"]["frames_ok"].as_u64().unwrap() > 0, "{d}");
    assert_eq!(d["imu"]["alive"], true, "{d}");
    assert_eq!(d["robot"]["link_lost"], 0, "{d}");
    assert_eq!(d["robot"]["alive"], true, "{d}");
    assert!(d["robot"]["packets_received"].as_u64().unwrap() > 0, "{d}");
    // The fake Go1's battery model: about 37 W standing, more while walking (README).
    assert!(power.iter().all(|w| (20.0..200.0).contains(w)), "power {power:?}");
    remote_pause_arrives(&mut hil, &mut client);
    recording_has_the_live_channels(&mut hil);
}

/// The remote's pause (pressed on the fake Go1's simulated remote) shows on `/obqac/remote` as a
/// counted pause and the remote hold, and the controller channel names the hold cause.
fn remote_pause_arrives(hil: &mut common::Hil, client: &mut Client) {
    let mut remote =
        obqac::stack::FakeRemote::new(&obqac_ipc::IpcConfig { prefix: hil.stack.spec.prefix.clone() })
            .unwrap();
    remote.buttons(obqac_ipc::remote::Buttons::L1 | obqac_ipc::remote::Buttons::X).unwrap();
    let t0 = Instant::now();
    let (mut paused, mut cause_named) = (None, false);
    while paused.is_none() || !cause_named {
        assert!(t0.elapsed() < Duration::from_secs(10), "remote {paused:?}, cause named {cause_named}");
        hil.alive();
        let Some((sub, _, data)) = client.next_data() else { continue };
        if sub != 1 && sub != 6 {
            continue; // the poses, path and fix are protobuf; only the controller and the remote matter here
        }
        let v: Value = serde_json::from_slice(&data).unwrap();
        match sub {
            1 if v["hold_cause_names"].as_array().unwrap().iter().any(|n| n == "remote_pause") => {
                cause_named = true;
            }
            6 if v["pauses"] == 1 && v["hold"] == "remote_pause" => paused = Some(v),
            _ => {}
        }
    }
    let r = paused.unwrap();
    assert_eq!((&r["takeovers"], &r["last_takeover"]), (&Value::from(0), &Value::from("none")), "{r}");
    remote.buttons(0).unwrap();
}

/// After a clean stop the controller's recording holds the same channels: the drivers (from the
/// drivers' own status), the power and the remote (from the cycle records).
fn recording_has_the_live_channels(hil: &mut common::Hil) {
    let status = hil.stack.terminate("obqac-controller", Duration::from_secs(5));
    assert!(status.is_some_and(|s| s.success()), "obqac-controller exit: {status:?}");
    let dir = hil.stack.spec.run_dir.join("recordings");
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap_or_else(|| panic!("no recording in {}", dir.display()));
    let json = |topic| -> Vec<Value> {
        obqac_daemon::recorder::read_channel(&file, topic)
            .unwrap()
            .iter()
            .map(|(_, d)| serde_json::from_slice(d).unwrap())
            .collect()
    };
    let drivers = json(view::DRIVERS);
    assert!(drivers.len() >= 3, "{} drivers messages in {}", drivers.len(), file.display());
    let last = drivers.last().unwrap();
    assert_eq!(last["gnss"]["port_open"], 1, "{last}");
    assert_eq!(last["gnss"]["fix_quality"], 4, "{last}");
    assert_eq!(last["imu"]["alive"], true, "{last}");
    assert_eq!(last["robot"]["alive"], true, "{last}");
    let remote = json(view::REMOTE);
    assert!(remote.iter().any(|r| r["pauses"] == 1 && r["hold"] == "remote_pause"), "the pause is recorded");
    assert!(json(view::POWER).iter().any(|p| p["power_w"].as_f64().is_some_and(|w| w > 20.0)));
}

/// A TCP connection to the server with a tiny receive buffer, so that a client that never reads
/// makes the server's queue fill at once (and the kernel's buffers do not hide it).
fn tiny_buffer_stream(port: u16) -> TcpStream {
    // SAFETY: plain socket calls on a descriptor this function owns until it hands it to TcpStream.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM, 0);
        assert!(fd >= 0);
        let size: libc::c_int = 4096;
        let len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
        assert_eq!(
            libc::setsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_RCVBUF,
                (&size as *const libc::c_int).cast(),
                len
            ),
            0
        );
        let stream = TcpStream::from_raw_fd(fd);
        let addr = socket2_addr(port);
        assert_eq!(
            libc::connect(
                fd,
                (&addr as *const libc::sockaddr_in).cast(),
                std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t
            ),
            0
        );
        stream
    }
}

fn socket2_addr(port: u16) -> libc::sockaddr_in {
    let SocketAddr::V4(v4) = SocketAddr::from((Ipv4Addr::LOCALHOST, port)) else { unreachable!() };
    libc::sockaddr_in {
        sin_family: libc::AF_INET as libc::sa_family_t,
        sin_port: v4.port().to_be(),
        sin_addr: libc::in_addr { s_addr: u32::from(*v4.ip()).to_be() },
        sin_zero: [0; 8],
    }
}

/// Resident set of process `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_slow_and_a_vanished_client_neither_grow_memory_nor_stall_the_view() {
    let _one = common::shared();
    let (mut hil, port) = launch("live_slow");
    let mut healthy = connect(port, || hil.alive());
    let every: Vec<&str> = view::channels().iter().map(|c| c.topic).collect();
    // The slow client subscribes to everything and never reads again.
    let mut slow =
        Client { ws: handshake(tiny_buffer_stream(port), port), channels: healthy.channels.clone() };
    slow.subscribe(&every);
    // The vanished client subscribes and disappears without a close handshake.
    let mut gone = connect(port, || hil.alive());
    gone.subscribe(&every);
    drop(gone);
    healthy.subscribe(&[view::CONTROLLER]);
    let pid = hil.stack.proc(LIVE).unwrap().pid();
    // Let the slow client's queue fill, then measure over a span ten times as long as it takes.
    let cycles_in = |client: &mut Client, hil: &mut common::Hil, d: Duration| {
        let t0 = Instant::now();
        let mut cycles = vec![];
        while t0.elapsed() < d {
            hil.alive();
            if let Some((0, _, data)) = client.next_data() {
                cycles.push(serde_json::from_slice::<Value>(&data).unwrap()["cycle"].as_u64().unwrap());
            }
        }
        cycles
    };
    let _ = cycles_in(&mut healthy, &mut hil, Duration::from_secs(4));
    let rss_before = rss_kib(pid);
    let span = Duration::from_secs(12);
    let cycles = cycles_in(&mut healthy, &mut hil, span);
    let rss_after = rss_kib(pid);
    // At 20 Hz for 12 s: about 240 statuses; a stalled view would send far fewer.
    assert!(cycles.len() >= 180, "the healthy client got {} controller messages in {span:?}", cycles.len());
    assert!(cycles.windows(2).all(|w| w[1] > w[0]), "cycles go forward");
    let grown = rss_after.saturating_sub(rss_before);
    assert!(grown < 8 * 1024, "{LIVE} grew {grown} KiB ({rss_before} -> {rss_after} KiB) with a slow client");
    assert!(hil.stack.proc(LIVE).unwrap().exited().is_none(), "{LIVE} is still running");
    drop(slow);
}

/// `obqac demo --live`: the demo starts `obqac-live` beside its stack and prints the URL; a real
/// client connects to that URL and is advertised every channel of the view, and receives the
/// controller's state. The demo then ends on its own (`--duration`) and cleans up its prefix.
/// It runs the RL agent (`--controller rl`), so the demo's controller choice reaches the daemon.
#[test]
fn demo_live_starts_the_live_view_and_prints_its_url() {
    let _one = common::shared();
    common::ensure_binaries();
    obqac::stack::test_binary(LIVE);
    let port = free_tcp_port();
    let out = std::env::temp_dir().join(format!("obqac-demo-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let config = out.join("live.toml");
    std::fs::write(&config, format!("[live]\nbind_addr = \"127.0.0.1:{port}\"\nrate_hz = 10.0\n")).unwrap();
    let mut demo = std::process::Command::new(obqac::stack::test_binary("obqac"))
        .args(["demo", "--live", "--no-build", "--controller", "rl", "--duration", "6", "--out"])
        .arg(out.join("run"))
        .arg("--config")
        .arg(&config)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The demo's prefix is its pid's: checked clean once it has exited.
    let guard = obqac_ipc::cleanup::PrefixGuard::new(format!("obqac_demo_{}", demo.id()));
    let (tx, rx) = std::sync::mpsc::channel();
    let stderr = demo.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut lines = vec![];
    let t0 = Instant::now();
    let url = loop {
        assert!(t0.elapsed() < Duration::from_secs(60), "no URL printed:\n{}", lines.join("\n"));
        if let Ok(Some(status)) = demo.try_wait() {
            panic!("obqac demo ended ({status}) before printing the URL:\n{}", lines.join("\n"));
        }
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(100)) {
            let found = line
                .split_once("live view at ")
                .map(|(_, rest)| rest.split_whitespace().next().unwrap().to_string());
            lines.push(line);
            if let Some(url) = found {
                break url;
            }
        }
    };
    assert_eq!(url, format!("ws://127.0.0.1:{port}"), "the URL of [live] bind_addr");
    let mut alive = || {
        if let Ok(Some(status)) = demo.try_wait() {
            panic!("obqac demo ended ({status}) while the client connected");
        }
    };
    let mut client = connect(port, &mut alive);
    let advertised: Vec<&String> = client.channels.keys().collect();
    let mut want: Vec<String> = view::channels().iter().map(|c| c.topic.to_string()).collect();
    want.sort();
    assert_eq!(advertised, want.iter().collect::<Vec<_>>());
    client.subscribe(&[view::CONTROLLER]);
    let t1 = Instant::now();
    let state = loop {
        assert!(t1.elapsed() < Duration::from_secs(20), "no controller message from the demo's live view");
        alive();
        if let Some((0, _, data)) = client.next_data() {
            break serde_json::from_slice::<Value>(&data).unwrap()["state"].as_str().unwrap().to_string();
        }
    };
    assert!(["idle", "tracking", "hold", "finished"].contains(&state.as_str()), "state {state}");
    drop(client);
    let t2 = Instant::now();
    let status = loop {
        if let Some(s) = demo.try_wait().unwrap() {
            break s;
        }
        if t2.elapsed() > Duration::from_secs(120) {
            let _ = demo.kill();
            panic!("obqac demo did not end within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    reader.join().unwrap();
    lines.extend(rx.try_iter());
    assert!(status.success(), "obqac demo: {status}\n{}", lines.join("\n"));
    let metrics: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run").join("metrics.json")).unwrap())
            .unwrap();
    assert_eq!(metrics["controller"], "rl", "{metrics}");
    let daemon_log =
        std::fs::read_to_string(out.join("run").join("obqac-controller.log")).unwrap_or_default();
    assert!(
        daemon_log.contains("obqac-controller ready: rl at"),
        "the daemon runs another controller:\n{daemon_log}"
    );
    drop(guard);
    let _ = std::fs::remove_dir_all(&out);
}
