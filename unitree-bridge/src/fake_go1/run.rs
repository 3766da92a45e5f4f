//! The fake robot's server loop: physics on an absolute timer grid, commands drained each wake-up,
//! HighState replies to the connected client (with injected faults), GroundTruth every step.

use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::node::Node;
use obqac_ipc::services::{GROUND_TRUTH, REMOTE_INPUT, Svc};
use obqac_ipc::{
    GroundTruth, IpcConfig, IpcError, RemoteInput, RemoteInputMode, TopicPublisher, TopicSubscriber,
    create_node, mono_ns,
};
use rand::{Rng, SeedableRng};
use tracing::{info, warn};

use super::body::{Battery, Body, target_from_cmd};
use super::config::{CommandLoss, FakeGo1Config};
use crate::codec::high_state::field;
use crate::codec::remote::{Buttons, WirelessRemote};
use crate::codec::{Cartesian, HIGH_STATE_LEN, Header, HighCmd, HighState, MotorState, sdk_accepts};
use crate::rt::{PeriodicTimer, poll};

/// Like the SDK's server mode: a client that sends nothing valid for this long is dropped, and the
/// next datagram from anyone latches the new client.
const DISCONNECT_NS: u64 = 1_000_000_000;
/// Replies waiting for their delay; beyond this the oldest are dropped.
const MAX_QUEUED: usize = 4096;

/// Set-up failures of the fake robot.
#[derive(Debug, thiserror::Error)]
pub enum FakeError {
    /// The socket or timer could not be set up.
    #[error("{what}: {source}")]
    Os {
        /// What was being set up.
        what: String,
        /// OS error.
        source: io::Error,
    },
    /// iceoryx2 set-up failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// Counters of the fake robot, logged at exit.
#[derive(Debug, Clone, Copy, Default)]
pub struct FakeStats {
    /// HighCmd accepted.
    pub accepted: u64,
    /// HighCmd rejected by the SDK receive rule (levelFlag / CRC form).
    pub rule_rejected: u64,
    /// Datagrams that are not a HighCmd (length, head, CRC).
    pub malformed: u64,
    /// Datagrams from other hosts while a client is connected.
    pub ignored: u64,
    /// HighState sent.
    pub sent: u64,
    /// Datagrams dropped by the loss injection.
    pub lost: u64,
    /// HighState corrupted on purpose.
    pub corrupted: u64,
}

/// Runs until `stop` is set. `on_bound` gets the bound address once GroundTruth is being served.
pub fn run(
    cfg: &FakeGo1Config,
    ipc: &IpcConfig,
    stop: &Arc<AtomicBool>,
    on_bound: impl FnOnce(SocketAddr),
) -> Result<FakeStats, FakeError> {
    let mut fake = FakeGo1::new(cfg, ipc)?;
    log_running(cfg, fake.local);
    on_bound(fake.local);
    while !stop.load(Ordering::Relaxed) {
        fake.wake();
    }
    log_stopped(&fake.stats);
    Ok(fake.stats)
}

// The log lines, one function each: the loop and its steps only say when an event happened.

fn log_running(cfg: &FakeGo1Config, local: SocketAddr) {
    info!(%local, physics_hz = cfg.physics_rate_hz, on_command_loss = ?cfg.on_command_loss, "fake Go1 running");
}

fn log_stopped(stats: &FakeStats) {
    info!(?stats, "fake Go1 stopped");
}

fn log_client(from: SocketAddr) {
    info!(client = %from, "client connected");
}

fn log_battery_off() {
    warn!("client asked to switch the battery off (bms.off = 0xA5)");
}

fn log_remote(r: &RemoteInput) {
    info!(seq = r.seq, buttons = r.buttons, sticks = ?r.sticks, mode = r.mode, "remote input");
}

/// The connected client: like the SDK's server, the first sender is latched until it sends nothing
/// valid for [`DISCONNECT_NS`].
#[derive(Debug, Default)]
struct Client {
    addr: Option<SocketAddr>,
    valid_ns: u64,
}

impl Client {
    /// True when `from` is the client, latching it when none is connected (then logged).
    fn admit(&mut self, from: SocketAddr, now: u64) -> bool {
        let connected = self.addr.is_some_and(|_| now.saturating_sub(self.valid_ns) < DISCONNECT_NS);
        if !connected && self.addr != Some(from) {
            log_client(from);
            self.addr = Some(from);
            self.valid_ns = now;
        }
        self.addr == Some(from)
    }
}

/// A reply waiting for its delay: (due time, client, bytes).
type Queued = (u64, SocketAddr, [u8; HIGH_STATE_LEN]);

/// The fake robot between wake-ups.
struct FakeGo1<'a> {
    cfg: &'a FakeGo1Config,
    // Ports before the node: fields drop in declaration order.
    gt_pub: TopicPublisher<GroundTruth>,
    remote_sub: TopicSubscriber<RemoteInput>,
    _node: Node<Svc>,
    socket: UdpSocket,
    local: SocketAddr,
    timer: PeriodicTimer,
    period: u64,
    state_every: u64,
    rng: rand_chacha::ChaCha8Rng,
    body: Body,
    battery: Battery,
    stats: FakeStats,
    client: Client,
    last_cmd: Option<HighCmd>,
    last_cmd_ns: u64,
    tick: u64,
    gt_seq: u64,
    remote: RemoteInput,
    queue: VecDeque<Queued>,
    rx_buf: [u8; 2048],
    state: HighState,
}

impl<'a> FakeGo1<'a> {
    /// Sets up iceoryx2, the socket and the timer; the first physics step is one period away.
    fn new(cfg: &'a FakeGo1Config, ipc: &IpcConfig) -> Result<Self, FakeError> {
        let os = |what: &str| {
            let what = what.to_string();
            move |source| FakeError::Os { what, source }
        };
        let node = create_node(ipc, "obqac_fake_go1")?;
        let gt_pub = TopicPublisher::new(&node, GROUND_TRUTH)?;
        let remote_sub = TopicSubscriber::new(&node, REMOTE_INPUT)?;
        let socket = UdpSocket::bind(&cfg.bind_addr).map_err(os(&format!("bind {}", cfg.bind_addr)))?;
        socket.set_nonblocking(true).map_err(os("set_nonblocking"))?;
        let local = socket.local_addr().map_err(os("local_addr"))?;
        let period = (1e9 / cfg.physics_rate_hz).round() as u64;
        let timer = PeriodicTimer::new(mono_ns() + period, period).map_err(os("timerfd"))?;
        Ok(Self {
            cfg,
            gt_pub,
            remote_sub,
            _node: node,
            socket,
            local,
            timer,
            period,
            state_every: (cfg.physics_rate_hz / cfg.state_rate_hz).round().max(1.0) as u64,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed as u64),
            body: Body::new(cfg.initial_pose, cfg.velocity_tau_s),
            battery: Battery::new(cfg.initial_soc_pct),
            stats: FakeStats::default(),
            client: Client::default(),
            last_cmd: None,
            last_cmd_ns: 0,
            tick: 0,
            gt_seq: 0,
            remote: RemoteInput::default(),
            queue: VecDeque::with_capacity(256),
            rx_buf: [0u8; 2048],
            state: initial_state(cfg),
        })
    }

    /// One wake-up: commands first, then the physics steps due, then the replies due.
    fn wake(&mut self) {
        let [timer_ready, _] = poll([self.timer.fd(), self.socket.as_raw_fd()], None);
        let now = mono_ns();
        self.drain_commands(now);
        let steps = if timer_ready { self.timer.take_expirations() } else { 0 };
        if steps > 0 {
            self.step(now, steps);
        }
        self.send_due(now);
    }

    /// Every datagram waiting on the socket.
    fn drain_commands(&mut self, now: u64) {
        while let Ok((len, from)) = self.socket.recv_from(&mut self.rx_buf) {
            self.on_datagram(now, from, len);
        }
    }

    /// One datagram: from the client, not lost, and a HighCmd the SDK accepts, it becomes the
    /// command.
    fn on_datagram(&mut self, now: u64, from: SocketAddr, len: usize) {
        if !self.client.admit(from, now) {
            self.stats.ignored += 1;
            return;
        }
        if self.lose() {
            self.stats.lost += 1;
            return;
        }
        match HighCmd::decode(&self.rx_buf[..len.min(self.rx_buf.len())]) {
            Ok(d) if sdk_accepts(d.packet.header.level_flag, d.crc, self.cfg.developer) => {
                if d.packet.bms.off == 0xA5 {
                    log_battery_off();
                }
                self.last_cmd = Some(d.packet);
                self.last_cmd_ns = now;
                self.client.valid_ns = now;
                self.stats.accepted += 1;
            }
            Ok(_) => self.stats.rule_rejected += 1,
            Err(_) => self.stats.malformed += 1,
        }
    }

    /// True when the loss injection drops this datagram.
    fn lose(&mut self) -> bool {
        self.cfg.loss_rate > 0.0 && self.rng.r#gen::<f64>() < self.cfg.loss_rate
    }

    /// The command the body follows: none once commands stopped and `on_command_loss = "stop"`.
    fn effective_command(&self, now: u64) -> Option<HighCmd> {
        let timeout_ns = (self.cfg.command_loss_timeout_s * 1e9) as u64;
        let lost = self.last_cmd.is_some() && now.saturating_sub(self.last_cmd_ns) > timeout_ns;
        match (lost, self.cfg.on_command_loss) {
            (true, CommandLoss::Stop) => None,
            _ => self.last_cmd,
        }
    }

    /// `steps` physics periods at once, GroundTruth, and a reply when one falls due.
    fn step(&mut self, now: u64, steps: u64) {
        let dt = (steps * self.period) as f64 * 1e-9;
        let effective = self.effective_command(now);
        let (target, mode) = target_from_cmd(effective.as_ref(), self.cfg.default_body_height_m);
        self.body.step(&target, dt);
        self.step_battery(dt);
        self.gt_seq += 1;
        let b = &self.body;
        let gt = GroundTruth { t_ns: now, seq: self.gt_seq, q: b.q, u_true: b.u, mode, _pad: [0; 7] };
        let _ = self.gt_pub.publish(gt);

        let before = self.tick;
        self.tick += steps;
        let every = self.state_every;
        if let Some(to) = self.client.addr.filter(|_| self.tick / every != before / every) {
            self.reply(now, to, mode, effective.as_ref());
        }
    }

    /// Drains the battery over the `dt` s that end at the next tick, and swaps it for a fresh
    /// one when `battery_swap_at_s` falls in that step.
    fn step_battery(&mut self, dt: f64) {
        let speed = self.body.u[1].hypot(self.body.u[2]);
        self.battery.step(dt, speed, self.body.u[0], self.cfg.battery_drain_pct_per_s);
        let t_s = self.tick as f64 * self.period as f64 * 1e-9;
        let swap = self.cfg.battery_swap_at_s;
        if swap > 0.0 && t_s < swap && t_s + dt >= swap {
            info!(soc_pct = self.cfg.initial_soc_pct, "battery swapped (battery_swap_at_s)");
            self.battery = Battery::new(self.cfg.initial_soc_pct);
        }
    }

    /// The scripted faults of `[fake_go1]` in force at this tick (time since start).
    fn scripted_faults(&mut self) {
        use super::config::in_windows;
        let t_s = self.tick as f64 * self.period as f64 * 1e-9;
        if in_windows(&self.cfg.battery_low_windows, t_s) {
            self.state.bms.soc = self.cfg.battery_low_soc;
        }
        if in_windows(&self.cfg.tilt_windows, t_s) {
            self.state.imu.rpy[1] = self.cfg.tilt_rad as f32;
        }
        if in_windows(&self.cfg.mode_windows, t_s) {
            self.state.mode = self.cfg.fault_mode;
        }
    }

    /// Queues a HighState for `to` (after the newest remote input), corrupted or lost on request.
    fn reply(&mut self, now: u64, to: SocketAddr, mode: u8, cmd: Option<&HighCmd>) {
        if let Ok(Some(r)) = self.remote_sub.latest() {
            if r.seq != self.remote.seq {
                log_remote(&r);
            }
            self.remote = r;
        }
        fill_state(&mut self.state, &self.body, &self.battery, mode, cmd);
        self.scripted_faults();
        self.state.wireless_remote = remote_block(&self.remote, &mut self.rng);
        let mut bytes = self.state.encode(self.cfg.reply_crc.wire());
        if self.cfg.corrupt_crc_rate > 0.0 && self.rng.r#gen::<f64>() < self.cfg.corrupt_crc_rate {
            // A value no real state has, written after the CRC: a receiver that skipped the
            // check would publish a 99 m body height.
            bytes[field::BODY_HEIGHT].copy_from_slice(&99.0f32.to_le_bytes());
            self.stats.corrupted += 1;
        }
        if self.lose() {
            self.stats.lost += 1;
            return;
        }
        if self.queue.len() >= MAX_QUEUED {
            self.queue.pop_front();
        }
        let delay_ns = (self.cfg.reply_delay_s * 1e9) as u64;
        self.queue.push_back((now + delay_ns, to, bytes));
    }

    /// Sends every queued reply whose delay has passed.
    fn send_due(&mut self, now: u64) {
        while self.queue.front().is_some_and(|(due, _, _)| *due <= now) {
            if let Some((_, to, bytes)) = self.queue.pop_front()
                && self.socket.send_to(&bytes, to).is_ok()
            {
                self.stats.sent += 1;
            }
        }
    }
}

/// The `wirelessRemote` bytes of the simulated remote's newest input.
fn remote_block(r: &RemoteInput, rng: &mut impl Rng) -> [u8; 40] {
    match RemoteInputMode::from_u8(r.mode) {
        RemoteInputMode::Fields => {
            let [lx, rx, ry, ly] = r.sticks;
            WirelessRemote { buttons: Buttons(r.buttons), lx, rx, ry, ly, ..WirelessRemote::default() }
                .to_bytes()
        }
        RemoteInputMode::Raw => r.raw,
        RemoteInputMode::Random => {
            let mut b = [0u8; 40];
            rng.fill(&mut b[..]);
            b
        }
    }
}

/// The parts of HighState that never change: header, SN (Go1 EDU), motors in servo mode.
fn initial_state(cfg: &FakeGo1Config) -> HighState {
    let mut s = HighState {
        header: Header {
            level_flag: cfg.reply_level_flag.clamp(0, 255) as u8,
            sn: [0x0000_0304, 0], // byte 4 = 4 (Go1), byte 5 = 3 (EDU), community reading
            ..Header::default()
        },
        ..HighState::default()
    };
    let stand = [0.0f32, 0.67, -1.3];
    for (i, m) in s.motor_state.iter_mut().take(12).enumerate() {
        *m = MotorState {
            mode: 0x0A,
            q: stand[i % 3],
            q_raw: stand[i % 3],
            temperature: 35,
            ..MotorState::default()
        };
    }
    s.imu.temperature = 40;
    s.bms.version_h = 1;
    s.bms.version_l = 2;
    s.bms.bms_status = 1;
    s.bms.cycle = 12;
    s.bms.bq_ntc = [30, 30];
    s.bms.mcu_ntc = [35, 35];
    s
}

/// Writes the body's pose (odometry frame = world ENU) and the battery into the state.
fn fill_state(s: &mut HighState, b: &Body, bat: &Battery, mode: u8, cmd: Option<&HighCmd>) {
    let f = |v: f64| v as f32;
    s.imu.quaternion = b.quaternion().map(f);
    s.imu.gyroscope = [0.0, 0.0, f(b.u[0])];
    s.imu.accelerometer = b.accel.map(f);
    s.imu.rpy = [0.0, 0.0, f(b.q[0])];
    s.mode = mode;
    s.gait_type = cmd.map_or(0, |c| c.gait_type);
    s.foot_raise_height =
        0.08 + cmd.map_or(0.0, |c| if c.foot_raise_height.is_finite() { c.foot_raise_height } else { 0.0 });
    s.position = [f(b.q[1]), f(b.q[2]), 0.0];
    s.body_height = f(b.q[3]);
    s.velocity = [f(b.u[1]), f(b.u[2]), f(b.u[3])];
    s.yaw_speed = f(b.u[0]);
    let load = if b.q[3] > 0.1 { 120 } else { 20 };
    s.foot_force = [load; 4];
    let (hx, hy) = (0.1881f32, 0.04675f32 + 0.08);
    let z = -f(b.q[3]);
    s.foot_position_2_body = [
        Cartesian { x: hx, y: -hy, z },
        Cartesian { x: hx, y: hy, z },
        Cartesian { x: -hx, y: -hy, z },
        Cartesian { x: -hx, y: hy, z },
    ];
    s.bms.soc = bat.soc_pct.round().clamp(0.0, 100.0) as u8;
    s.bms.current = bat.current_ma.round() as i32;
    s.bms.cell_vol = bat.cell_mv();
}
