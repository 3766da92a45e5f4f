//! The bridge loop: one thread, woken by the send timer (absolute grid), a command notification or
//! a datagram, whichever comes first. Nothing in the loop allocates or blocks except `ppoll`.

use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::FileDescriptorBased;
use obqac_ipc::sd_notify::{SdNotify, WatchdogPacer};
use obqac_ipc::services::{ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    IpcConfig, IpcError, TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};
use tracing::{debug, info, warn};

use super::command::{CmdBuilder, Decision, ZeroReason, decide};
use super::config::BridgeConfig;
use super::measure::{MeasureReport, Recorder};
use super::state::{LinkStats, Rx, classify, robot_state};
use crate::codec::{HIGH_CMD_LEN, HighState};
use crate::rt::{PeriodicTimer, poll};

/// Immediate sends closer than this to the previous send wait for it, so a flood of command samples
/// cannot flood the robot (at most 10 kHz).
const MIN_SEND_GAP_NS: u64 = 100_000;
/// `RobotState` is published at least this often even without HighState, to report link loss.
const STATE_HEARTBEAT_NS: u64 = 20_000_000;
/// Watchdog transitions are logged at most once per this interval.
const TRANSITION_LOG_NS: u64 = 1_000_000_000;

/// Set-up failures of the bridge. Runtime problems are counted, never returned.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// `robot_addr` did not resolve to an address.
    #[error("cannot resolve bridge.robot_addr `{addr}`: {reason}")]
    Resolve {
        /// The configured address.
        addr: String,
        /// Resolver message.
        reason: String,
    },
    /// `bind_addr` could not be bound.
    #[error("cannot bind bridge.bind_addr `{addr}`: {source}")]
    Bind {
        /// The configured address.
        addr: String,
        /// OS error.
        source: io::Error,
    },
    /// The timer or socket set-up failed.
    #[error("{what}: {source}")]
    Os {
        /// What was being set up.
        what: &'static str,
        /// OS error.
        source: io::Error,
    },
    /// iceoryx2 node, service or port set-up failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// Options that are not configuration: the stop flag, measurement and the service manager.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Set by SIGTERM/SIGINT: the bridge sends zero velocity for `shutdown_zero_s`, then returns.
    pub stop: Arc<AtomicBool>,
    /// Run this long, recording send timing and command latency, then shut down as on a signal.
    pub measure_ns: Option<u64>,
    /// systemd notification (`READY=1` once bound, `WATCHDOG=1` from the loop, `STATUS=` on link
    /// changes, `STOPPING=1` on a stop request); [`SdNotify::disabled`] outside systemd.
    pub sd: Arc<SdNotify>,
}

/// What the bridge did, returned when it stops.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Final link counters.
    pub stats: LinkStats,
    /// Timing measurements (with `measure_ns`).
    pub measure: Option<MeasureReport>,
}

/// Resolves `host:port` to the first IPv4/IPv6 address.
pub fn resolve(addr: &str) -> Result<SocketAddr, RunError> {
    let err = |reason: String| RunError::Resolve { addr: addr.to_string(), reason };
    addr.to_socket_addrs().map_err(|e| err(e.to_string()))?.next().ok_or_else(|| err("no address".into()))
}

/// Runs the bridge until `opts.stop` is set (or the measurement ends). `on_bound` is called once with
/// the bound local address, after the iceoryx2 ports exist, so a caller can print it.
pub fn run(
    cfg: &BridgeConfig,
    ipc: &IpcConfig,
    opts: &RunOptions,
    on_bound: impl FnOnce(SocketAddr),
) -> Result<RunSummary, RunError> {
    let robot = resolve(&cfg.robot_addr)?;
    let node = create_node(ipc, "obqac_bridge")?;
    let cmd_sub = TopicSubscriber::new(&node, VELOCITY_COMMAND)?;
    let state_pub = TopicPublisher::new(&node, ROBOT_STATE)?;
    let socket = UdpSocket::bind(&cfg.bind_addr)
        .map_err(|source| RunError::Bind { addr: cfg.bind_addr.clone(), source })?;
    socket.set_nonblocking(true).map_err(|source| RunError::Os { what: "set_nonblocking", source })?;
    let local = socket.local_addr().map_err(|source| RunError::Os { what: "local_addr", source })?;
    // From here on iceoryx2's per-sample loan records come from the pre-faulted pool (when the
    // process installed `obqac_ipc::pool_alloc::PoolAllocator`).
    obqac_ipc::pool_alloc::serve_this_thread();

    let period = cfg.period_ns();
    let timeout_ns = (cfg.command_timeout_s * 1e9) as u64;
    let link_timeout_ns = (cfg.link_loss_timeout_s * 1e9) as u64;
    let log_interval_ns = (cfg.log_interval_s * 1e9) as u64;
    let builder = CmdBuilder::new(cfg);
    let start = mono_ns();
    let timer = PeriodicTimer::new(start + period, period)
        .map_err(|source| RunError::Os { what: "timerfd", source })?;
    // SAFETY: the listener outlives every use of its descriptor in this function.
    let listener_fd = unsafe { cmd_sub.listener().file_descriptor().native_handle() };
    let fds = [timer.fd(), listener_fd, socket.as_raw_fd()];

    let mut link = Link { socket, robot, stats: LinkStats::default(), buf: [0u8; HIGH_CMD_LEN] };
    let mut rx_buf = [0u8; 2048];
    let mut newest: Option<VelocityCommand> = None;
    let mut last_state: Option<HighState> = None;
    let mut state_seq = 0u64;
    let mut last_send = 0u64;
    let mut pending = false;
    let mut walking = false;
    let mut sample_unsent = false;
    let mut last_publish = 0u64;
    let mut grid_next = start + period;
    let mut log = LogState::new(start);
    let mut recorder = opts.measure_ns.map(|ns| Recorder::new(period, ns));
    let measure_end = opts.measure_ns.map(|ns| start + ns);
    let sd = &*opts.sd;
    let mut pacer = WatchdogPacer::new(sd);

    info!(%robot, %local, rate_hz = cfg.rate_hz, level_flag = cfg.level_flag, encrypt_crc = cfg.encrypt_crc,
        "bridge running; zero velocity until the first command");
    on_bound(local);
    sd.ready("running; waiting for the robot");

    loop {
        // Wake for a deferred send, and exactly when the walking command goes stale or expires, so
        // the zero goes out then and not up to a period later.
        let wake_at = [
            pending.then_some(last_send + MIN_SEND_GAP_NS),
            newest
                .as_ref()
                .filter(|_| walking)
                .map(|c| c.t_computed_ns.saturating_add(timeout_ns).min(c.valid_until_ns).saturating_add(1)),
            pacer.next_due_ns(),
        ]
        .into_iter()
        .flatten()
        .min();
        let timeout = wake_at.map(|t| t.saturating_sub(mono_ns()).max(1));
        let [tick, notified, _readable] = poll(fds, timeout);
        if opts.stop.load(Ordering::Relaxed) || measure_end.is_some_and(|end| mono_ns() >= end) {
            break;
        }
        pacer.tick(sd, mono_ns());
        let mut deadline = None;
        if tick {
            let n = timer.take_expirations();
            if n > 0 {
                link.stats.overruns += n - 1;
                deadline = Some(grid_next + (n - 1) * period);
                grid_next += n * period;
            }
        }
        if notified {
            cmd_sub.clear_notifications();
        }
        // Always drain: cheap, and a missed notification must not leave a command unread.
        let mut fresh_cmd = None;
        while let Ok(Some(c)) = cmd_sub.next() {
            fresh_cmd = Some(c);
        }
        if let Some(c) = fresh_cmd {
            newest = Some(c);
            pending = true;
            sample_unsent = true;
        }
        // Receive every waiting datagram; keep the newest valid HighState.
        let mut got_state = false;
        loop {
            match link.socket.recv_from(&mut rx_buf) {
                Ok((len, from)) => {
                    let rx = classify(from, link.robot, &rx_buf[..len.min(rx_buf.len())]);
                    link.stats.count(&rx, mono_ns());
                    if let Rx::Valid(s, _) = rx {
                        last_state = Some(s);
                        got_state = true;
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(_) => {
                    link.stats.malformed += 1;
                    break;
                }
            }
        }

        let now = mono_ns();
        let d = decide(newest.as_ref(), now, timeout_ns);
        let is_walk = matches!(d, Decision::Walk { .. });
        if is_walk != walking {
            pending = true;
        }
        let immediate = pending && now >= last_send + MIN_SEND_GAP_NS;
        if deadline.is_some() || immediate {
            walking = is_walk;
            let t_sent = link.send(&builder, &d);
            last_send = t_sent;
            if let (Some(rec), Some(dl)) = (recorder.as_mut(), deadline) {
                rec.periodic_send(dl, t_sent);
            }
            // This datagram carries a command sample not sent before: its latency counts.
            if let (Some(rec), true, Some(c)) = (recorder.as_mut(), sample_unsent, newest.as_ref()) {
                rec.command_send(c.t_computed_ns, t_sent);
            }
            pending = false;
            sample_unsent = false;
            log.decision(&d, now);
        }

        let lost = link.stats.link_lost(now, link_timeout_ns);
        log.link(lost, now, &link.stats, sd);
        if got_state || now >= last_publish + STATE_HEARTBEAT_NS {
            state_seq += 1;
            let sample = robot_state(last_state.as_ref(), &link.stats, state_seq, now, lost);
            if let Err(e) = state_pub.publish(sample) {
                log.publish_error(&e, now);
            }
            last_publish = now;
        }
        if now >= log.next_summary {
            log.summary(&link.stats, now, log_interval_ns);
        }
    }

    // Shutdown: zero velocity on the send grid for at least shutdown_zero_s, then return.
    let stop_at = mono_ns();
    let end = stop_at + (cfg.shutdown_zero_s * 1e9) as u64;
    sd.stopping();
    sd.status("stopping: sending zero velocity");
    info!(seconds = cfg.shutdown_zero_s, "stopping: sending zero velocity");
    let zero = Decision::Zero(ZeroReason::Shutdown);
    link.send(&builder, &zero);
    loop {
        let [tick] = poll([timer.fd()], Some(period * 2));
        if tick {
            timer.take_expirations();
        }
        let t = link.send(&builder, &zero);
        pacer.tick(sd, t);
        if t >= end {
            break;
        }
    }
    info!(sent = link.stats.sent, received = link.stats.received, "bridge stopped");
    Ok(RunSummary { stats: link.stats, measure: recorder.map(|r| r.report()) })
}

/// The socket towards the robot, with its counters and a reusable send buffer.
struct Link {
    socket: UdpSocket,
    robot: SocketAddr,
    stats: LinkStats,
    buf: [u8; HIGH_CMD_LEN],
}

impl Link {
    /// Encodes and sends one HighCmd; returns the monotonic time right after `send_to`.
    fn send(&mut self, builder: &CmdBuilder, d: &Decision) -> u64 {
        builder.encode(d, &mut self.buf);
        match self.socket.send_to(&self.buf, self.robot) {
            Ok(_) => self.stats.sent += 1,
            Err(_) => self.stats.send_errors += 1,
        }
        mono_ns()
    }
}

/// Rate-limited logging state: problems are summarised per interval, never logged per packet.
struct LogState {
    next_summary: u64,
    last: LinkStats,
    decision: Option<Option<ZeroReason>>,
    next_transition_log: u64,
    suppressed_transitions: u64,
    lost: Option<bool>,
    next_publish_error_log: u64,
}

impl LogState {
    fn new(now: u64) -> Self {
        Self {
            next_summary: now + 1_000_000_000,
            last: LinkStats::default(),
            decision: None,
            next_transition_log: 0,
            suppressed_transitions: 0,
            lost: None,
            next_publish_error_log: 0,
        }
    }

    fn decision(&mut self, d: &Decision, now: u64) {
        let kind = match d {
            Decision::Walk { .. } => None,
            Decision::Zero(r) => Some(*r),
        };
        if self.decision == Some(kind) {
            return;
        }
        self.decision = Some(kind);
        if now < self.next_transition_log {
            self.suppressed_transitions += 1;
            return;
        }
        let suppressed = std::mem::take(&mut self.suppressed_transitions);
        match kind {
            None => info!(suppressed, "commands fresh: walking"),
            Some(r) => info!(reason = r.name(), suppressed, "zero velocity"),
        }
        self.next_transition_log = now + TRANSITION_LOG_NS;
    }

    fn link(&mut self, lost: bool, now: u64, s: &LinkStats, sd: &SdNotify) {
        if self.lost == Some(lost) {
            return;
        }
        match (self.lost, lost) {
            (None, true) => {}
            (_, false) => sd.status("robot link up"),
            (Some(_), true) => sd.status("robot link lost"),
        }
        // The first "lost" at start-up is expected until the robot answers; say it once at debug.
        match (self.lost, lost) {
            (None, true) => debug!("no HighState yet"),
            (_, false) => info!(received = s.received, "robot link up"),
            (Some(false), true) => warn!(age_ms = (now - s.last_rx_ns) / 1_000_000, "robot link lost"),
            (Some(true), true) => {}
        }
        self.lost = Some(lost);
    }

    fn publish_error(&mut self, e: &IpcError, now: u64) {
        if now >= self.next_publish_error_log {
            warn!(error = %e, "cannot publish RobotState");
            self.next_publish_error_log = now + TRANSITION_LOG_NS;
        }
    }

    fn summary(&mut self, s: &LinkStats, now: u64, interval: u64) {
        let l = &self.last;
        let (crc, mal, src, serr, over) = (
            s.crc_errors - l.crc_errors,
            s.malformed - l.malformed,
            s.wrong_source - l.wrong_source,
            s.send_errors - l.send_errors,
            s.overruns - l.overruns,
        );
        if crc + mal + src + serr + over > 0 {
            warn!(
                crc_errors = crc,
                malformed = mal,
                wrong_source = src,
                send_errors = serr,
                overruns = over,
                "link problems since the last summary (datagrams dropped)"
            );
        }
        debug!(sent = s.sent, received = s.received, "link counters");
        self.last = *s;
        self.next_summary = now + interval;
    }
}
