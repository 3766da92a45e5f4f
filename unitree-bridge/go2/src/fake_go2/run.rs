//! The fake Go2's loop: physics on an absolute timer grid; each step it serves the sport
//! requests that arrived, moves the body, publishes `GroundTruth`, and the state topics when
//! their rate falls due.

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::node::Node;
use obqac_ipc::config::in_windows;
use obqac_ipc::services::{GROUND_TRUTH, REMOTE_INPUT, Svc};
use obqac_ipc::{
    GroundTruth, IpcConfig, IpcError, RemoteInput, TopicPublisher, TopicSubscriber, create_node, mono_ns,
};
use obqac_unitree::fake_go1::{Battery, Body, Target};
use obqac_unitree::rt::{PeriodicTimer, poll};
use rustdds::no_key::{DataReaderCdr, DataWriterCdr};
use tracing::{info, warn};

use crate::config::{CommandLoss, FakeGo2Config, GO2_LIMITS, Go2Config};
use crate::dds::{DdsError, Endpoints, participant, take_all};
use crate::sport::{self, mode};
use crate::wire::*;

/// The code of a refused request: the API is not served here, or the robot is in no state to walk
/// (a value of Unitree's "not supported" range, not checked against a robot).
pub const CODE_REFUSED: i32 = 3203;

/// Set-up failures of the fake robot.
#[derive(Debug, thiserror::Error)]
pub enum FakeError {
    /// The DDS side.
    #[error(transparent)]
    Dds(#[from] DdsError),
    /// The timer.
    #[error("timerfd: {0}")]
    Timer(std::io::Error),
    /// iceoryx2 set-up failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// Counters of the fake robot, logged at exit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FakeStats {
    /// `Move` requests followed.
    pub moves: u64,
    /// `StopMove` and `BalanceStand` requests.
    pub stops: u64,
    /// Requests refused (another API, a posture change, `Move` in a fault window, bad JSON).
    pub refused: u64,
    /// Responses written.
    pub responses: u64,
    /// `SportModeState_` samples written.
    pub sport_states: u64,
    /// Request samples that could not be read.
    pub malformed: u64,
}

/// The robot's DDS side: the sport service and the state writers.
struct Service {
    requests: DataReaderCdr<Request>,
    responses: DataWriterCdr<Response>,
    sport: DataWriterCdr<SportModeState>,
    low: DataWriterCdr<LowState>,
    remote: DataWriterCdr<WirelessController>,
    _endpoints: Endpoints,
}

impl Service {
    fn new(go2: &Go2Config) -> Result<Self, DdsError> {
        let e = Endpoints::new(participant(go2.domain(), &go2.network_interface)?)?;
        Ok(Self {
            requests: e.reader(TOPIC_SPORT_REQUEST, TYPE_REQUEST, 64)?,
            responses: e.writer(TOPIC_SPORT_RESPONSE, TYPE_RESPONSE, 8)?,
            sport: e.writer(TOPIC_SPORT_MODE_STATE, TYPE_SPORT_MODE_STATE, 1)?,
            low: e.writer(TOPIC_LOW_STATE, TYPE_LOW_STATE, 1)?,
            remote: e.writer(TOPIC_WIRELESS_CONTROLLER, TYPE_WIRELESS_CONTROLLER, 1)?,
            _endpoints: e,
        })
    }
}

/// Runs until `stop` is set; `on_ready` is called once every port exists.
pub fn run(
    go2: &Go2Config,
    cfg: &FakeGo2Config,
    ipc: &IpcConfig,
    stop: &AtomicBool,
    on_ready: impl FnOnce(),
) -> Result<FakeStats, FakeError> {
    let mut fake = FakeGo2::new(go2, cfg, ipc)?;
    info!(domain = go2.domain_id, interface = %go2.network_interface, on_command_loss = ?cfg.on_command_loss,
        "fake Go2 running");
    on_ready();
    while !stop.load(Ordering::Relaxed) {
        fake.wake();
    }
    info!(stats = ?fake.stats, "fake Go2 stopped");
    Ok(fake.stats)
}

/// The fake robot between wake-ups.
struct FakeGo2<'a> {
    cfg: &'a FakeGo2Config,
    service: Service,
    // Ports before the node: fields drop in declaration order.
    gt_pub: TopicPublisher<GroundTruth>,
    remote_sub: TopicSubscriber<RemoteInput>,
    _node: Node<Svc>,
    timer: PeriodicTimer,
    period: u64,
    sport_every: u64,
    low_every: u64,
    body: Body,
    battery: Battery,
    /// The newest `Move` followed, `(x, y, z)`, and when it came.
    last_move: Option<([f64; 3], u64)>,
    tick: u64,
    stats: FakeStats,
    remote: WirelessController,
}

impl<'a> FakeGo2<'a> {
    fn new(go2: &Go2Config, cfg: &'a FakeGo2Config, ipc: &IpcConfig) -> Result<Self, FakeError> {
        let node = create_node(ipc, "obqac_fake_go2")?;
        let gt_pub = TopicPublisher::new(&node, GROUND_TRUTH)?;
        let remote_sub = TopicSubscriber::new(&node, REMOTE_INPUT)?;
        let service = Service::new(go2)?;
        let period = (1e9 / cfg.physics_rate_hz).round() as u64;
        let every = |hz: f64| (cfg.physics_rate_hz / hz).round().max(1.0) as u64;
        Ok(Self {
            cfg,
            service,
            gt_pub,
            remote_sub,
            _node: node,
            timer: PeriodicTimer::new(mono_ns() + period, period).map_err(FakeError::Timer)?,
            period,
            sport_every: every(cfg.sport_state_rate_hz),
            low_every: every(cfg.low_state_rate_hz),
            body: Body::new(cfg.initial_pose, cfg.velocity_tau_s),
            battery: Battery::new(cfg.initial_soc_pct),
            last_move: None,
            tick: 0,
            stats: FakeStats::default(),
            remote: WirelessController::default(),
        })
    }

    /// One wake-up: the requests that arrived, then the physics steps due and what falls due with
    /// them. Wakes at least every 100 ms to see a stop request.
    fn wake(&mut self) {
        let [ready] = poll([self.timer.fd()], Some(100_000_000));
        let now = mono_ns();
        let mut requests = Vec::new();
        let t = take_all(&mut self.service.requests, |r| requests.push(r));
        self.stats.malformed += t.errors;
        for r in &requests {
            self.serve(r, now);
        }
        let steps = if ready { self.timer.take_expirations() } else { 0 };
        if steps > 0 {
            self.step(now, steps);
        }
    }

    /// Seconds since start, on the physics clock.
    fn t_s(&self) -> f64 {
        self.tick as f64 * self.period as f64 * 1e-9
    }

    /// One sport request: walk, stop, or refuse; answered unless `noreply`.
    fn serve(&mut self, r: &Request, now: u64) {
        let api = r.header.identity.api_id;
        let faulted = in_windows(&self.cfg.mode_windows, self.t_s());
        let code = match api {
            sport::API_MOVE => match sport::parse_move(&r.parameter) {
                Some(v) if !faulted => {
                    self.last_move = Some((v, now));
                    self.stats.moves += 1;
                    0
                }
                _ => CODE_REFUSED,
            },
            sport::API_STOP_MOVE | sport::API_BALANCE_STAND => {
                self.last_move = None;
                self.stats.stops += 1;
                0
            }
            _ => {
                warn!(api, "refused a sport request this fake does not serve (posture changes included)");
                CODE_REFUSED
            }
        };
        if code != 0 {
            self.stats.refused += 1;
        }
        if !r.header.policy.noreply {
            let header = ResponseHeader { identity: r.header.identity, status: ResponseStatus { code } };
            if self
                .service
                .responses
                .write(Response { header, data: String::new(), binary: Vec::new() }, None)
                .is_ok()
            {
                self.stats.responses += 1;
            }
        }
    }

    /// The velocity the body follows: none once `Move`s stopped and `on_command_loss = "stop"`.
    fn target(&self, now: u64) -> Target {
        let timeout_ns = (self.cfg.command_loss_timeout_s * 1e9) as u64;
        let stand = Target { u: [0.0; 3], z: self.cfg.default_body_height_m };
        let Some(([x, y, z], at)) = self.last_move else { return stand };
        let lost = now.saturating_sub(at) > timeout_ns;
        if (lost && self.cfg.on_command_loss == CommandLoss::Stop)
            || in_windows(&self.cfg.mode_windows, self.t_s())
        {
            return stand;
        }
        let l = GO2_LIMITS;
        Target {
            u: [z.clamp(-l.yaw, l.yaw), x.clamp(-l.backward, l.forward), y.clamp(-l.lateral, l.lateral)],
            z: self.cfg.default_body_height_m,
        }
    }

    /// `steps` physics periods at once, `GroundTruth`, and the state topics that fall due.
    fn step(&mut self, now: u64, steps: u64) {
        let dt = (steps * self.period) as f64 * 1e-9;
        let target = self.target(now);
        self.body.step(&target, dt);
        self.battery.step(dt, self.body.u[1].hypot(self.body.u[2]), self.body.u[0], 0.0);
        let walking = target.u.iter().any(|v| *v != 0.0);
        let mode = if in_windows(&self.cfg.mode_windows, self.t_s()) {
            self.cfg.fault_mode
        } else if walking {
            mode::LOCOMOTION
        } else {
            mode::BALANCE_STAND
        };
        let before = self.tick;
        self.tick += steps;
        let b = &self.body;
        let gt = GroundTruth { t_ns: now, seq: self.tick, q: b.q, u_true: b.u, mode, _pad: [0; 7] };
        let _ = self.gt_pub.publish(gt);
        let due = |every: u64| self.tick / every != before / every;
        if due(self.sport_every) && self.service.sport.write(sport_state(b, mode, walking), None).is_ok() {
            self.stats.sport_states += 1;
        }
        if due(self.low_every) {
            if let Ok(Some(r)) = self.remote_sub.latest() {
                let [lx, rx, ry, ly] = r.sticks;
                self.remote = WirelessController { lx, ly, rx, ry, keys: r.buttons };
            }
            let soc =
                in_windows(&self.cfg.battery_low_windows, self.t_s()).then_some(self.cfg.battery_low_soc);
            let _ = self.service.low.write(low_state(&self.battery, soc), None);
            let _ = self.service.remote.write(self.remote, None);
        }
    }
}

/// The sport state of the body (odometry frame = world ENU).
fn sport_state(b: &Body, mode: u8, walking: bool) -> SportModeState {
    let f = |v: f64| v as f32;
    SportModeState {
        imu_state: ImuState {
            quaternion: b.quaternion().map(f),
            gyroscope: [0.0, 0.0, f(b.u[0])],
            accelerometer: b.accel.map(f),
            rpy: [0.0, 0.0, f(b.q[0])],
            temperature: 40,
        },
        mode,
        gait_type: walking as u8,
        foot_raise_height: 0.09,
        position: [f(b.q[1]), f(b.q[2]), 0.0],
        body_height: f(b.q[3]),
        velocity: [f(b.u[1]), f(b.u[2]), f(b.u[3])],
        yaw_speed: f(b.u[0]),
        foot_force: [120; 4],
        ..SportModeState::default()
    }
}

/// The battery as `LowState_` reports it (`soc` overrides the state of charge).
fn low_state(bat: &Battery, soc: Option<u8>) -> LowState {
    let mut cell_vol = [0u16; 15];
    cell_vol[..10].copy_from_slice(&bat.cell_mv());
    let volts: f32 = cell_vol.iter().map(|mv| f32::from(*mv) * 1e-3).sum();
    LowState {
        head: [0xFE, 0xEF],
        bms_state: BmsState {
            soc: soc.unwrap_or(bat.soc_pct.round().clamp(0.0, 100.0) as u8),
            current: bat.current_ma.round() as i32,
            cell_vol,
            ..BmsState::default()
        },
        power_v: volts,
        power_a: (-bat.current_ma * 1e-3) as f32,
        ..LowState::default()
    }
}
