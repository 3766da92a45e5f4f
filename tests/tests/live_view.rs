//! `obqac-live` against the whole stack, with a real WebSocket client speaking the Foxglove protocol
//! (subprotocol `foxglove.sdk.v1`): it reads the advertised channels, subscribes, decodes the
//! messages and checks the pose against the controller's own status; and a slow and a vanished
//! client neither grow the live view's memory nor stall it for the other clients.

mod common;

use std::collections::BTreeMap;
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::os::fd::FromRawFd;
use std::time::{Duration, Instant};

use foxglove::Decode;
use foxglove::messages::PoseInFrame;
use obqac_core::sim::Scenario;
use obqac_daemon::view;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

const LIVE: &str = "obqac-live";

fn free_tcp_port() -> u16 {
    TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap().local_addr().unwrap().port()
}

/// The stack with `obqac-live` serving on a port of its own.
fn launch(name: &str) -> (common::Hil, u16) {
    let port = free_tcp_port();
    let live = format!("[live]\nbind_addr = \"127.0.0.1:{port}\"\nrate_hz = 20.0\n");
    let mut hil = common::launch(name, Scenario::FieldLemniscate, &[&live], 3);
    obqac::stack::test_binary(LIVE);
    hil.stack.start(LIVE).unwrap();
    (hil, port)
}

/// A client of the live view: the WebSocket, the advertised channels by topic.
struct Client {
    ws: WebSocket<TcpStream>,
    channels: BTreeMap<String, Value>,
}

/// Connects over `stream` (already connected to the server) with the Foxglove subprotocol.
fn handshake(stream: TcpStream, port: u16) -> WebSocket<TcpStream> {
    let mut request = format!("ws://127.0.0.1:{port}").into_client_request().unwrap();
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (ws, response) = tungstenite::client::client(request, stream).unwrap();
    let protocol = response.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_string());
    assert_eq!(protocol.as_deref(), Some("foxglove.sdk.v1"), "the server must accept the subprotocol");
    ws
}

/// Connects (retrying while the server starts) and reads `serverInfo` and the advertisements until
/// every channel of the view is known.
fn connect(hil: &mut common::Hil, port: u16) -> Client {
    let t0 = Instant::now();
    let stream = loop {
        hil.alive();
        match TcpStream::connect((Ipv4Addr::LOCALHOST, port)) {
            Ok(s) => break s,
            Err(e) => assert!(t0.elapsed() < Duration::from_secs(30), "{LIVE} does not listen: {e}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    stream.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let mut client = Client { ws: handshake(stream, port), channels: BTreeMap::new() };
    let want = view::channels().len();
    let mut server_info = false;
    while client.channels.len() < want || !server_info {
        assert!(t0.elapsed() < Duration::from_secs(30), "advertised so far: {:?}", client.channels.keys());
        hil.alive();
        let Some(Message::Text(text)) = read(&mut client.ws) else { continue };
        let v: Value = serde_json::from_str(&text).unwrap();
        match v["op"].as_str() {
            Some("serverInfo") => server_info = true,
            Some("advertise") => {
                for c in v["channels"].as_array().unwrap() {
                    client.channels.insert(c["topic"].as_str().unwrap().to_string(), c.clone());
                }
            }
            _ => {}
        }
    }
    client
}

/// The next message, or None on a read timeout.
fn read(ws: &mut WebSocket<TcpStream>) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
        {
            None
        }
        Err(e) => panic!("reading from {LIVE}: {e}"),
    }
}

impl Client {
    /// Subscribes to `topics`; subscription ids are the topics' indices.
    fn subscribe(&mut self, topics: &[&str]) {
        let subs: Vec<Value> = topics
            .iter()
            .enumerate()
            .map(|(i, t)| serde_json::json!({"id": i, "channelId": self.channels[*t]["id"]}))
            .collect();
        let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
        self.ws.send(Message::text(msg.to_string())).unwrap();
    }

    /// The next data message: (subscription id, log time, payload).
    fn next_data(&mut self) -> Option<(u32, u64, Vec<u8>)> {
        match read(&mut self.ws)? {
            Message::Binary(b) if b.first() == Some(&1) && b.len() >= 13 => {
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                Some((sub, t, b[13..].to_vec()))
            }
            _ => None,
        }
    }
}

#[test]
fn a_foxglove_client_sees_the_pose_the_controller_reports() {
    let _one = common::exclusive();
    let (mut hil, port) = launch("live_pose");
    let mut client = connect(&mut hil, port);
    // Every channel is advertised with the schema the view declares.
    for spec in view::channels() {
        let c = &client.channels[spec.topic];
        assert_eq!(c["encoding"], spec.encoding.as_str(), "{}", spec.topic);
        assert_eq!(c["schemaName"], spec.schema.name.as_str(), "{}", spec.topic);
    }
    assert_eq!(client.channels[view::POSE]["schemaName"], "foxglove.PoseInFrame");
    assert_eq!(client.channels[view::FIX]["schemaName"], "foxglove.LocationFix");
    hil.start_tracking();
    client.subscribe(&[view::POSE, view::CONTROLLER, view::PATH, view::FIX, view::DRIVERS]);
    let mut poses: Vec<PoseInFrame> = vec![];
    let mut states = vec![];
    let (mut path_points, mut fixes, mut drivers) = (0, 0, None);
    let t0 = Instant::now();
    while poses.len() < 40 || path_points == 0 || fixes == 0 || drivers.is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{} poses, {path_points} path points, {fixes} fixes, drivers {drivers:?}",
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
    assert_eq!(drivers.as_ref().unwrap()["gnss"]["port_open"], 1, "{drivers:?}");
    assert_eq!(drivers.as_ref().unwrap()["robot"]["link_lost"], 0, "{drivers:?}");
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
    let _one = common::exclusive();
    let (mut hil, port) = launch("live_slow");
    let mut healthy = connect(&mut hil, port);
    let every: Vec<&str> = view::channels().iter().map(|c| c.topic).collect();
    // The slow client subscribes to everything and never reads again.
    let mut slow =
        Client { ws: handshake(tiny_buffer_stream(port), port), channels: healthy.channels.clone() };
    slow.subscribe(&every);
    // The vanished client subscribes and disappears without a close handshake.
    let mut gone = connect(&mut hil, port);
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
