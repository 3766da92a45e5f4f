//! A client of the live view speaking the Foxglove WebSocket protocol (subprotocol
//! `foxglove.sdk.v1`) over a real TCP connection: the handshake, the advertised channels,
//! subscriptions and the binary message frames. Shared by the live view's and the demo's tests.

use std::collections::BTreeMap;
use std::net::{Ipv4Addr, TcpListener, TcpStream};
use std::time::{Duration, Instant};

use obqac_daemon::view;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// A TCP port free at the time of asking (for `[live] bind_addr`).
pub fn free_tcp_port() -> u16 {
    TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap().local_addr().unwrap().port()
}

/// A client of the live view: the WebSocket, the advertised channels by topic.
pub struct Client {
    pub ws: WebSocket<TcpStream>,
    pub channels: BTreeMap<String, Value>,
}

/// Connects over `stream` (already connected to the server) with the Foxglove subprotocol.
pub fn handshake(stream: TcpStream, port: u16) -> WebSocket<TcpStream> {
    let mut request = format!("ws://127.0.0.1:{port}").into_client_request().unwrap();
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (ws, response) = tungstenite::client::client(request, stream).unwrap();
    let protocol = response.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_string());
    assert_eq!(protocol.as_deref(), Some("foxglove.sdk.v1"), "the server must accept the subprotocol");
    ws
}

/// Connects to the live view on `port` (retrying while the server starts, calling `alive` to
/// fail early when a process of the stack died) and reads `serverInfo` and the advertisements
/// until every channel of the view is known, within 30 s.
pub fn connect(port: u16, mut alive: impl FnMut()) -> Client {
    let t0 = Instant::now();
    let stream = loop {
        alive();
        match TcpStream::connect((Ipv4Addr::LOCALHOST, port)) {
            Ok(s) => break s,
            Err(e) => assert!(t0.elapsed() < Duration::from_secs(30), "the live view does not listen: {e}"),
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    stream.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let mut client = Client { ws: handshake(stream, port), channels: BTreeMap::new() };
    let want = view::channels().len();
    let mut server_info = false;
    while client.channels.len() < want || !server_info {
        assert!(t0.elapsed() < Duration::from_secs(30), "advertised so far: {:?}", client.channels.keys());
        alive();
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
pub fn read(ws: &mut WebSocket<TcpStream>) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
        {
            None
        }
        Err(e) => panic!("reading from the live view: {e}"),
    }
}

impl Client {
    /// Subscribes to `topics`; subscription ids are the topics' indices.
    pub fn subscribe(&mut self, topics: &[&str]) {
        let subs: Vec<Value> = topics
            .iter()
            .enumerate()
            .map(|(i, t)| serde_json::json!({"id": i, "channelId": self.channels[*t]["id"]}))
            .collect();
        let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
        self.ws.send(Message::text(msg.to_string())).unwrap();
    }

    /// The next data message: (subscription id, log time, payload).
    pub fn next_data(&mut self) -> Option<(u32, u64, Vec<u8>)> {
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
