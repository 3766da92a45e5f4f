//! The fake robot's server loop: physics on an absolute timer grid, commands drained each wake-up,
//! HighState replies to the connected client (with injected faults), GroundTruth every step.

use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use obqac_ipc::services::{GROUND_TRUTH, REMOTE_INPUT};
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
    let os = |what: &str| {
        let what = what.to_string();
        move |source| FakeError::Os { what, source }
    };
    let node = create_node(ipc, "obqac_fake_go1")?;
    let gt_pub = TopicPublisher::new(&node, GROUND_TRUTH)?;
    let remote_sub = TopicSubscriber::new(&node, REMOTE_INPUT)?;
    let mut remote = RemoteInput::default();
    let socket = UdpSocket::bind(&cfg.bind_addr).map_err(os(&format!("bind {}", cfg.bind_addr)))?;
    socket.set_nonblocking(true).map_err(os("set_nonblocking"))?;
    let local = socket.local_addr().map_err(os("local_addr"))?;
    let period = (1e9 / cfg.physics_rate_hz).round() as u64;
    let state_every = (cfg.physics_rate_hz / cfg.state_rate_hz).round().max(1.0) as u64;
    let start = mono_ns();
    let timer = PeriodicTimer::new(start + period, period).map_err(os("timerfd"))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed as u64);
    let reply_crc = cfg.reply_crc.wire();
    let delay_ns = (cfg.reply_delay_s * 1e9) as u64;
    let loss_timeout_ns = (cfg.command_loss_timeout_s * 1e9) as u64;

    let mut body = Body::new(cfg.initial_pose, cfg.velocity_tau_s);
    let mut battery = Battery::new(cfg.initial_soc_pct);
    let mut stats = FakeStats::default();
    let mut peer: Option<SocketAddr> = None;
    let mut peer_valid_ns = 0u64;
    let mut last_cmd: Option<HighCmd> = None;
    let mut last_cmd_ns = 0u64;
    let mut tick = 0u64;
    let mut gt_seq = 0u64;
    let mut queue: VecDeque<(u64, SocketAddr, [u8; HIGH_STATE_LEN])> = VecDeque::with_capacity(256);
    let mut rx_buf = [0u8; 2048];
    let mut state = initial_state(cfg);

    info!(%local, physics_hz = cfg.physics_rate_hz, on_command_loss = ?cfg.on_command_loss, "fake Go1 running");
    on_bound(local);

    while !stop.load(Ordering::Relaxed) {
        let [timer_ready, _] = poll([timer.fd(), socket.as_raw_fd()], None);
        let now = mono_ns();
        loop {
            let (len, from) = match socket.recv_from(&mut rx_buf) {
                Ok(x) => x,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(_) => break,
            };
            let connected = peer.is_some_and(|_| now.saturating_sub(peer_valid_ns) < DISCONNECT_NS);
            if !connected && peer != Some(from) {
                info!(client = %from, "client connected");
                peer = Some(from);
                peer_valid_ns = now;
            }
            if peer != Some(from) {
                stats.ignored += 1;
                continue;
            }
            if cfg.loss_rate > 0.0 && rng.r#gen::<f64>() < cfg.loss_rate {
                stats.lost += 1;
                continue;
            }
            match HighCmd::decode(&rx_buf[..len.min(rx_buf.len())]) {
                Ok(d) if sdk_accepts(d.packet.header.level_flag, d.crc, cfg.developer) => {
                    if d.packet.bms.off == 0xA5 {
                        warn!("client asked to switch the battery off (bms.off = 0xA5)");
                    }
                    last_cmd = Some(d.packet);
                    last_cmd_ns = now;
                    peer_valid_ns = now;
                    stats.accepted += 1;
                }
                Ok(_) => stats.rule_rejected += 1,
                Err(_) => stats.malformed += 1,
            }
        }

        let steps = if timer_ready { timer.take_expirations() } else { 0 };
        if steps > 0 {
            let dt = (steps * period) as f64 * 1e-9;
            let lost = last_cmd.is_some() && now.saturating_sub(last_cmd_ns) > loss_timeout_ns;
            let effective = match (lost, cfg.on_command_loss) {
                (true, CommandLoss::Stop) => None,
                _ => last_cmd.as_ref(),
            };
            let (target, mode) = target_from_cmd(effective, cfg.default_body_height_m);
            body.step(&target, dt);
            battery.step(dt, body.u[1].hypot(body.u[2]), body.u[0]);
            gt_seq += 1;
            let gt = GroundTruth { t_ns: now, seq: gt_seq, q: body.q, u_true: body.u, mode, _pad: [0; 7] };
            let _ = gt_pub.publish(gt);

            let before = tick;
            tick += steps;
            if let Some(to) = peer.filter(|_| tick / state_every != before / state_every) {
                if let Ok(Some(r)) = remote_sub.latest() {
                    if r.seq != remote.seq {
                        info!(seq = r.seq, buttons = r.buttons, sticks = ?r.sticks, mode = r.mode, "remote input");
                    }
                    remote = r;
                }
                fill_state(&mut state, &body, &battery, mode, effective);
                state.wireless_remote = remote_block(&remote, &mut rng);
                let mut bytes = state.encode(reply_crc);
                if cfg.corrupt_crc_rate > 0.0 && rng.r#gen::<f64>() < cfg.corrupt_crc_rate {
                    // A value no real state has, written after the CRC: a receiver that skipped the
                    // check would publish a 99 m body height.
                    bytes[field::BODY_HEIGHT].copy_from_slice(&99.0f32.to_le_bytes());
                    stats.corrupted += 1;
                }
                if cfg.loss_rate > 0.0 && rng.r#gen::<f64>() < cfg.loss_rate {
                    stats.lost += 1;
                } else {
                    if queue.len() >= MAX_QUEUED {
                        queue.pop_front();
                    }
                    queue.push_back((now + delay_ns, to, bytes));
                }
            }
        }
        while queue.front().is_some_and(|(due, _, _)| *due <= now) {
            if let Some((_, to, bytes)) = queue.pop_front()
                && socket.send_to(&bytes, to).is_ok()
            {
                stats.sent += 1;
            }
        }
    }
    info!(?stats, "fake Go1 stopped");
    Ok(stats)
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
