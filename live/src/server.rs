//! The live view's loop: every `1 / live.rate_hz` it takes the newest samples of the stack without
//! blocking (iceoryx2 subscribers; publishers never wait for it) and logs the view's messages to
//! the Foxglove WebSocket server, which queues at most [`BACKLOG`] messages per client and drops
//! the oldest beyond that, so a slow or vanished client costs bounded memory and never stalls the
//! loop.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServerHandle};
use obqac_core::path::{Anchor, Reference};
use obqac_daemon::driver_watch::DriverWatch;
use obqac_daemon::view::{self, CycleView, Message};
use obqac_ipc::services::{CONTROLLER_STATUS, Svc};
use obqac_ipc::{ConfigFile, ControllerStatus, IpcConfig, TopicSubscriber, create_node, mono_ns};

use crate::config::LiveConfig;

/// Messages queued per client before the oldest are dropped (about 2.5 s of every channel at 20 Hz).
pub const BACKLOG: usize = 512;

/// How often the path is sent again, so a client that connects later sees it.
const PATH_EVERY: Duration = Duration::from_secs(1);

/// A problem starting the live view.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] obqac_ipc::ConfigError),
    /// iceoryx2 could not be opened.
    #[error(transparent)]
    Ipc(#[from] obqac_ipc::IpcError),
    /// The WebSocket server could not start (address in use, not local).
    #[error("cannot serve on live.bind_addr {addr}: {reason}")]
    Serve {
        /// The address.
        addr: SocketAddr,
        /// The SDK's message.
        reason: String,
    },
}

/// The stack's samples the view subscribes to.
struct Inputs {
    status: TopicSubscriber<ControllerStatus>,
    drivers: DriverWatch,
    _node: iceoryx2::node::Node<Svc>,
}

impl Inputs {
    fn open(ipc: &IpcConfig) -> Result<Self, obqac_ipc::IpcError> {
        let node = create_node(ipc, "obqac_live")?;
        Ok(Self {
            status: TopicSubscriber::new(&node, CONTROLLER_STATUS)?,
            drivers: DriverWatch::new(&node)?,
            _node: node,
        })
    }
}

/// The path as the configuration defines it, and how to anchor it.
struct PathSource {
    reference: Reference,
    anchored: bool,
    /// The site's datum, for the path in latitude/longitude.
    datum: obqac_core::geo::Datum,
}

/// The running live view.
pub struct Live {
    cfg: LiveConfig,
    inputs: Inputs,
    /// The SDK's context: the channels close when it is dropped.
    _context: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    server: WebSocketServerHandle,
    path: Option<PathSource>,
    /// The newest status (the path's anchor comes from it).
    status: Option<ControllerStatus>,
    last_cycle: Option<u64>,
    last_fix: Option<u64>,
    last_path: Option<(Instant, [u64; 4])>,
}

/// Monotonic nanoseconds of this machine as Unix nanoseconds (Foxglove's time base).
fn unix_ns(mono: u64) -> u64 {
    obqac_ipc::unix_ns_of_mono(mono)
}

impl Live {
    /// Reads `[ipc]`, `[live]` and the path from `file`, opens the subscribers and starts the
    /// server.
    pub fn start(file: &ConfigFile) -> Result<Self, LiveError> {
        let cfg = LiveConfig::from_file(file)?;
        let ipc: IpcConfig = file.section("ipc")?;
        let addr = cfg.socket_addr()?;
        let path = obqac_daemon::prepared::DaemonConfig::from_file(file).ok().and_then(|d| {
            let reference = d.setup.path.reference(d.controller().period_s, 1).ok()?;
            Some(PathSource { reference, anchored: d.setup.path.anchor == Anchor::StartPose, datum: d.datum })
        });
        let inputs = Inputs::open(&ipc)?;
        let context = Context::new();
        let channels = view::channels()
            .into_iter()
            .map(|spec| {
                context
                    .channel_builder(spec.topic)
                    .message_encoding(spec.encoding)
                    .schema(spec.schema)
                    .build_raw()
                    .expect("each topic is built once")
            })
            .collect();
        let server = context
            .websocket_server()
            .name("obqac-live")
            .bind(addr.ip().to_string(), addr.port())
            .message_backlog_size(BACKLOG)
            .start_blocking()
            .map_err(|e| LiveError::Serve { addr, reason: e.to_string() })?;
        Ok(Self {
            cfg,
            inputs,
            _context: context,
            channels,
            server,
            path,
            status: None,
            last_cycle: None,
            last_fix: None,
            last_path: None,
        })
    }

    /// The address the server listens on (the real port when `bind_addr` asked for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        let ip = self.cfg.socket_addr().map_or([127, 0, 0, 1].into(), |a| a.ip());
        SocketAddr::new(ip, self.server.port())
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.client_count()
    }

    fn log(&self, msg: &Message, stamp_ns: u64) {
        if let Some(ch) = self.channels.iter().find(|c| c.topic() == msg.topic) {
            ch.log_with_meta(&msg.data, PartialMetadata { log_time: Some(stamp_ns) });
        }
    }

    /// One tick: takes the newest samples and sends what is new.
    pub fn tick(&mut self) {
        if let Ok(Some(s)) = self.inputs.status.latest() {
            self.status = Some(s);
        }
        let mono = mono_ns();
        let fix = self.inputs.drivers.poll(mono);
        let now = unix_ns(mono);
        if let Some(s) = self.status
            && self.last_cycle != Some(s.cycle)
        {
            self.last_cycle = Some(s.cycle);
            let stamp = unix_ns(s.t_ns);
            for m in view::cycle_messages(&CycleView::from(&s), stamp) {
                self.log(&m, stamp);
            }
        }
        if let Some(f) = fix
            && self.last_fix != Some(f.seq)
        {
            self.last_fix = Some(f.seq);
            let stamp = unix_ns(f.t_rx_ns);
            if let Some(m) = view::fix_message(&f, stamp) {
                self.log(&m, stamp);
            }
        }
        let drivers = view::drivers_message(self.inputs.drivers.drivers(), mono);
        self.log(&drivers, now);
        self.send_path(now);
    }

    /// Sends the path every [`PATH_EVERY`] and at once when its anchor changed; a `start_pose`
    /// path only once the controller reports an anchored reference.
    fn send_path(&mut self, now: u64) {
        let Some(src) = &self.path else { return };
        let anchor = if src.anchored {
            match self.status {
                Some(s) if s.reference.iter().all(|x| x.is_finite()) => {
                    Some(view::anchor_from(&src.reference, s.ref_index, s.reference))
                }
                _ => return,
            }
        } else {
            None
        };
        // Anchors found from successive cycles differ by rounding only: compare them to 1 mm.
        let key = anchor.unwrap_or_default().map(|x| (x * 1000.0).round() as i64 as u64);
        let due = self.last_path.is_none_or(|(t, k)| t.elapsed() >= PATH_EVERY || k != key);
        if due {
            let points = view::path_points(&src.reference, anchor);
            self.log(&view::path_message(&points, now), now);
            if let Some(m) = view::route_message(&points, &src.datum) {
                self.log(&m, now);
            }
            self.last_path = Some((Instant::now(), key));
        }
    }

    /// Ticks at `live.rate_hz` until `stop` is set.
    pub fn run(&mut self, stop: &AtomicBool) {
        obqac_ipc::tick_at(self.cfg.rate_hz, stop, || self.tick());
    }

    /// Stops the server (closing every client).
    pub fn stop(self) {
        self.server.stop().wait_blocking();
    }
}
