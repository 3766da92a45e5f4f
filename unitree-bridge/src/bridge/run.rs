//! The bridge's I/O shell: one thread, woken by the send timer (absolute grid), a command
//! notification or a datagram, whichever comes first. Each wake-up it reads the clock, takes the
//! newest command sample and every waiting datagram, lets the pure [`Schedule`] decide, and carries
//! the decision out: send the HighCmd, publish `RobotState`, update the shared [`Health`]. It logs
//! nothing and formats nothing while running: the [`monitor`] thread does, from
//! [`Health`]. Nothing in the loop allocates or blocks except `ppoll`.

use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::FileDescriptorBased;
use obqac_ipc::sd_notify::{SdNotify, WatchdogPacer};
use obqac_ipc::services::{ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    IpcConfig, IpcError, RobotState, TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};
use tracing::info;

use super::config::BridgeConfig;
use super::health::{Health, LoopFault};
use super::measure::{MeasureReport, Recorder};
use super::monitor::{self, Monitor};
use super::schedule::{Outgoing, Phase, Schedule, Tick};
use super::state::{LinkStats, Rx, classify, robot_state};
use crate::codec::{HIGH_CMD_LEN, HighState};
use crate::rt::{PeriodicTimer, poll};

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
    let start = mono_ns();
    let health = Arc::new(Health::default());
    // Spawned before this thread is served by the pool: the thread's own allocations (and every
    // log line it formats) go to the system allocator. Dropping it (also on an error below) lets
    // it say what is left and joins it.
    let monitor_thread = monitor::spawn(health.clone(), opts.sd.clone(), Monitor::new(cfg, start))
        .map_err(|source| RunError::Os { what: "monitor thread", source })?;
    // From here on iceoryx2's per-sample loan records come from the pre-faulted pool (when the
    // process installed `obqac_ipc::pool_alloc::PoolAllocator`).
    obqac_ipc::pool_alloc::serve_this_thread();

    let mut schedule = Schedule::new(cfg, start);
    let period = schedule.timing().period_ns;
    let timer = PeriodicTimer::new(schedule.next_slot_ns(), period)
        .map_err(|source| RunError::Os { what: "timerfd", source })?;
    // SAFETY: the listener outlives every use of its descriptor in this function.
    let listener_fd = unsafe { cmd_sub.listener().file_descriptor().native_handle() };
    let sd = &*opts.sd;
    let mut shell = Shell {
        cmd_sub: &cmd_sub,
        state_pub: &state_pub,
        listener_fd,
        link: Link { socket, robot, stats: LinkStats::default(), buf: [0u8; HIGH_CMD_LEN] },
        rx_buf: [0u8; 2048],
        last_state: None,
        timer,
        health: &health,
        sd,
        pacer: WatchdogPacer::new(sd),
        recorder: opts.measure_ns.map(|ns| Recorder::new(period, ns)),
    };

    info!(%robot, %local, rate_hz = cfg.rate_hz, level_flag = cfg.level_flag, encrypt_crc = cfg.encrypt_crc,
        "bridge running; zero velocity until the first command");
    on_bound(local);
    sd.ready("running; waiting for the robot");

    shell.run_until_stop(&mut schedule, &opts.stop, opts.measure_ns.map(|ns| start + ns));
    shell.shutdown(&mut schedule);
    let (stats, recorder) = (shell.link.stats, shell.recorder);
    drop(monitor_thread);
    info!(sent = stats.sent, received = stats.received, "bridge stopped");
    Ok(RunSummary { stats, measure: recorder.map(|r| r.report()) })
}

/// The loop's I/O: ports, socket, timer, and where it reports.
struct Shell<'a> {
    cmd_sub: &'a TopicSubscriber<VelocityCommand>,
    state_pub: &'a TopicPublisher<RobotState>,
    listener_fd: RawFd,
    link: Link,
    rx_buf: [u8; 2048],
    /// The newest valid HighState.
    last_state: Option<HighState>,
    timer: PeriodicTimer,
    health: &'a Health,
    sd: &'a SdNotify,
    pacer: WatchdogPacer,
    recorder: Option<Recorder>,
}

impl Shell<'_> {
    /// Runs the schedule until a stop request (or the end of the measurement).
    fn run_until_stop(&mut self, s: &mut Schedule, stop: &AtomicBool, measure_end: Option<u64>) {
        let fds = [self.timer.fd(), self.listener_fd, self.link.socket.as_raw_fd()];
        loop {
            let wake_at = s.wake_at_ns().into_iter().chain(self.pacer.next_due_ns()).min();
            let timeout = wake_at.map(|t| t.saturating_sub(mono_ns()).max(1));
            let [tick, notified, _readable] = poll(fds, timeout);
            if stop.load(Ordering::Relaxed) || measure_end.is_some_and(|end| mono_ns() >= end) {
                return;
            }
            self.pacer.tick(self.sd, mono_ns());
            let expirations = if tick { self.timer.take_expirations() } else { 0 };
            if notified {
                self.cmd_sub.clear_notifications();
            }
            // Always drain: cheap, and a missed notification must not leave a command unread.
            let mut sample = None;
            while let Ok(Some(c)) = self.cmd_sub.next() {
                sample = Some(c);
            }
            let new_state = self.receive();

            let now = mono_ns();
            let last_rx_ns = self.link.stats.last_rx_ns;
            let plan = s.step(&Tick { now_ns: now, expirations, sample, last_rx_ns, new_state });
            self.link.stats.overruns += plan.skipped_slots;
            if let Some(out) = plan.send {
                let t_sent = self.send(s, &out);
                if let Some(rec) = self.recorder.as_mut() {
                    if let Some(deadline) = out.slot_ns {
                        rec.periodic_send(deadline, t_sent);
                    }
                    // This datagram carries a command sample not sent before: its latency counts.
                    if let Some(t_computed) = out.first_of_sample_ns {
                        rec.command_send(t_computed, t_sent);
                    }
                }
                if out.verdict_changed {
                    self.health.verdict_changed(out.zero_reason());
                }
            }
            if plan.link_changed {
                self.health.link_changed(plan.link_lost, now, &self.link.stats);
            }
            if let Some(seq) = plan.publish_seq {
                let sample =
                    robot_state(self.last_state.as_ref(), &self.link.stats, seq, now, plan.link_lost);
                if let Err(e) = self.state_pub.publish(sample) {
                    self.health.publish_failed(LoopFault::publish(&e));
                }
            }
            self.health.mirror(&self.link.stats);
        }
    }

    /// Zero velocity at once, then on the send grid until the schedule says the shutdown is over.
    fn shutdown(&mut self, s: &mut Schedule) {
        let first = s.stop(mono_ns());
        self.health.stopping();
        self.send(s, &first);
        while s.phase() != Phase::Stopped {
            let timeout = s.wake_at_ns().map(|t| t.saturating_sub(mono_ns()).max(1));
            let [tick] = poll([self.timer.fd()], timeout);
            if tick {
                self.timer.take_expirations();
            }
            let plan = s.step(&Tick { now_ns: mono_ns(), ..Tick::default() });
            if let Some(out) = plan.send {
                let t = self.send(s, &out);
                self.pacer.tick(self.sd, t);
            }
        }
        self.health.mirror(&self.link.stats);
    }

    /// Sends one datagram and tells the schedule when it left; returns that time.
    fn send(&mut self, s: &mut Schedule, out: &Outgoing) -> u64 {
        // A failure is counted in the link stats (`send_errors`); its value is not needed further.
        let _ = self.link.send(out);
        let t_sent = mono_ns();
        s.sent(t_sent);
        t_sent
    }

    /// Receives every waiting datagram, keeps the newest valid HighState; true when one came.
    fn receive(&mut self) -> bool {
        let mut got_state = false;
        loop {
            match self.link.recv(&mut self.rx_buf) {
                Ok(Some(rx)) => {
                    if let Rx::Valid(s, _) = rx {
                        self.last_state = Some(s);
                        got_state = true;
                    }
                }
                Ok(None) | Err(_) => return got_state,
            }
        }
    }
}

/// The socket towards the robot, with its counters and a reusable send buffer.
struct Link {
    socket: UdpSocket,
    robot: SocketAddr,
    stats: LinkStats,
    buf: [u8; HIGH_CMD_LEN],
}

impl Link {
    /// Encodes and sends one HighCmd, counting it as sent or as a send error.
    fn send(&mut self, out: &Outgoing) -> Result<(), LoopFault> {
        out.encode(&mut self.buf);
        match self.socket.send_to(&self.buf, self.robot) {
            Ok(_) => {
                self.stats.sent += 1;
                Ok(())
            }
            Err(e) => {
                self.stats.send_errors += 1;
                Err(LoopFault::send(&e))
            }
        }
    }

    /// Receives and classifies one waiting datagram, counting it (a receive failure counts as
    /// malformed); `None` when nothing is waiting.
    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<Rx>, LoopFault> {
        match self.socket.recv_from(buf) {
            Ok((len, from)) => {
                let rx = classify(from, self.robot, &buf[..len.min(buf.len())]);
                self.stats.count(&rx, mono_ns());
                Ok(Some(rx))
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => {
                self.stats.malformed += 1;
                Err(LoopFault::receive(&e))
            }
        }
    }
}
