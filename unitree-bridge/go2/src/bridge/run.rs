//! The bridge's I/O shell: one loop, woken by a command notification, the next send or a short
//! poll period for the DDS readers (rustdds delivers to its own threads; the loop takes what
//! arrived). Each wake-up it drains the command and the state topics, lets the pure
//! [`Schedule`] decide, writes the sport requests, and publishes `RobotState`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::prelude::FileDescriptorBased;
use obqac_ipc::sd_notify::{SdNotify, WatchdogPacer};
use obqac_ipc::services::{ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{IpcConfig, IpcError, RobotState, TopicPublisher, TopicSubscriber, create_node, mono_ns};
use obqac_unitree::bridge::state::link_lost;
use obqac_unitree::rt::poll;
use rustdds::no_key::{DataReaderCdr, DataWriterCdr};
use rustdds::{DataWriterStatus, StatusEvented};
use tracing::{info, warn};

use super::schedule::{Phase, Schedule, Sends, SportCall};
use super::state::{LinkStats, Newest, robot_state};
use crate::config::Go2Config;
use crate::dds::{DdsError, Endpoints, participant, take_all};
use crate::sport::{RequestIds, move_request, stop_move_request};
use crate::wire::*;

/// The DDS readers are looked at at least this often, ns.
const DDS_POLL_NS: u64 = 2_000_000;
/// `RobotState` is published at least this often even without state, to report link loss, ns.
const STATE_HEARTBEAT_NS: u64 = 20_000_000;
/// A newly matched sport service gets a `StopMove` this long after the match (while zero), ns.
const GREET_DELAYS_NS: [u64; 2] = [100_000_000, 500_000_000];
/// Requests with a reply still awaited; older ones are forgotten.
const PENDING: usize = 8;

/// Set-up failures. Runtime problems are counted and logged, never returned.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The DDS participant, a topic, reader or writer.
    #[error(transparent)]
    Dds(#[from] DdsError),
    /// iceoryx2 node, service or port set-up failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// Options that are not configuration.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Set by SIGTERM/SIGINT: `StopMove`, zero for `shutdown_zero_s`, then return.
    pub stop: Arc<AtomicBool>,
    /// systemd notification (`READY=1` once the ports exist, `WATCHDOG=1` from the loop,
    /// `STOPPING=1` on a stop request); [`SdNotify::disabled`] outside systemd.
    pub sd: Arc<SdNotify>,
}

/// The robot's side: one writer and four readers.
struct Robot {
    requests: DataWriterCdr<Request>,
    responses: DataReaderCdr<Response>,
    sport: DataReaderCdr<SportModeState>,
    low: DataReaderCdr<LowState>,
    remote: DataReaderCdr<WirelessController>,
    // Last: the entities above drop before their participant.
    _endpoints: Endpoints,
}

impl Robot {
    fn new(cfg: &Go2Config) -> Result<Self, DdsError> {
        let e = Endpoints::new(participant(cfg.domain(), &cfg.network_interface)?)?;
        Ok(Self {
            requests: e.writer(TOPIC_SPORT_REQUEST, TYPE_REQUEST, 8)?,
            responses: e.reader(TOPIC_SPORT_RESPONSE, TYPE_RESPONSE, 16)?,
            sport: e.reader(TOPIC_SPORT_MODE_STATE, TYPE_SPORT_MODE_STATE, 1)?,
            low: e.reader(TOPIC_LOW_STATE, TYPE_LOW_STATE, 1)?,
            remote: e.reader(TOPIC_WIRELESS_CONTROLLER, TYPE_WIRELESS_CONTROLLER, 1)?,
            _endpoints: e,
        })
    }
}

/// Runs the bridge until `opts.stop` is set; `on_ready` is called once every port exists.
pub fn run(
    cfg: &Go2Config,
    ipc: &IpcConfig,
    opts: &RunOptions,
    on_ready: impl FnOnce(),
) -> Result<LinkStats, RunError> {
    let node = create_node(ipc, "obqac_go2_bridge")?;
    let cmd_sub = TopicSubscriber::new(&node, VELOCITY_COMMAND)?;
    let state_pub = TopicPublisher::new(&node, ROBOT_STATE)?;
    let robot = Robot::new(cfg)?;
    // SAFETY: the listener outlives every use of its descriptor in this function.
    let listener_fd = unsafe { cmd_sub.listener().file_descriptor().native_handle() };
    let mut shell = Shell {
        state_pub: &state_pub,
        robot,
        ids: RequestIds::default(),
        pending: [None; PENDING],
        newest: Newest::default(),
        stats: LinkStats::default(),
        link_timeout_ns: (cfg.link_loss_timeout_s * 1e9) as u64,
        link_lost: None,
        last_publish_ns: 0,
        seq: 0,
        next_service_check_ns: 0,
        greet_at_ns: [None; 2],
    };
    let mut schedule = Schedule::new(cfg);
    info!(domain = cfg.domain_id, interface = %cfg.network_interface, move_rate_hz = cfg.move_rate_hz,
        "Go2 bridge running; zero velocity until the first command");
    on_ready();
    let sd = &*opts.sd;
    sd.ready("running; zero velocity until the first command");
    let mut pacer = WatchdogPacer::new(sd);
    while !opts.stop.load(Ordering::Relaxed) {
        let now = mono_ns();
        pacer.tick(sd, now);
        let wake = schedule.wake_at_ns().unwrap_or(u64::MAX).min(now + DDS_POLL_NS);
        let [notified] = poll([listener_fd], Some(wake.saturating_sub(now).max(1)));
        if notified {
            cmd_sub.clear_notifications();
        }
        let mut sample = None;
        while let Ok(Some(c)) = cmd_sub.next() {
            sample = Some(c);
        }
        let new_state = shell.receive();
        let now = mono_ns();
        let sends = schedule.step(now, sample);
        shell.send(&sends, &schedule, now);
        shell.report(now, new_state);
        if shell.greet_services(now) {
            let sends = schedule.service_appeared(now);
            shell.send(&sends, &schedule, now);
        }
    }
    sd.stopping();
    shell.shutdown(&mut schedule);
    info!(stats = ?shell.stats, "Go2 bridge stopped");
    Ok(shell.stats)
}

/// The loop's ports and counters.
struct Shell<'a> {
    state_pub: &'a TopicPublisher<RobotState>,
    robot: Robot,
    ids: RequestIds,
    /// Requests awaiting a response: (id, api id).
    pending: [Option<(i64, i64)>; PENDING],
    newest: Newest,
    stats: LinkStats,
    link_timeout_ns: u64,
    link_lost: Option<bool>,
    last_publish_ns: u64,
    seq: u64,
    next_service_check_ns: u64,
    /// When a newly matched sport service gets its `StopMove`s.
    greet_at_ns: [Option<u64>; 2],
}

impl Shell<'_> {
    /// Takes every waiting state sample and response; true when a sport state came.
    fn receive(&mut self) -> bool {
        let n = &mut self.newest;
        let sport = take_all(&mut self.robot.sport, |s| n.sport = Some(s));
        let low = take_all(&mut self.robot.low, |s| n.low = Some(s));
        let remote = take_all(&mut self.robot.remote, |s| n.remote = Some(s));
        self.stats.malformed += sport.errors + low.errors + remote.errors;
        self.stats.received += sport.samples;
        if sport.samples > 0 {
            self.stats.last_rx_ns = mono_ns();
        }
        let mut responses = Vec::new();
        let r = take_all(&mut self.robot.responses, |r| responses.push(r));
        self.stats.malformed += r.errors;
        for resp in responses {
            self.on_response(&resp);
        }
        sport.samples > 0
    }

    /// Matches a response to a request of ours by id; logs and counts its error code.
    fn on_response(&mut self, r: &Response) {
        let id = r.header.identity.id;
        let Some(slot) = self.pending.iter_mut().find(|p| p.is_some_and(|(i, _)| i == id)) else {
            self.stats.responses_other += 1;
            return;
        };
        let (_, api) = slot.take().unwrap_or_default();
        match r.header.status.code {
            0 => self.stats.responses_ok += 1,
            code => {
                self.stats.responses_failed += 1;
                warn!(
                    api,
                    code,
                    id,
                    failed = self.stats.responses_failed,
                    "the sport service refused a request"
                );
            }
        }
    }

    /// Writes the calls of `sends`, logging a verdict change.
    fn send(&mut self, sends: &Sends, s: &Schedule, now: u64) {
        if sends.verdict_changed {
            match s.verdict() {
                None => info!("walking"),
                Some(r) => info!(reason = r.name(), "zero velocity"),
            }
        }
        for call in sends.calls() {
            let id = self.ids.next(now);
            let req = match call {
                SportCall::Move([x, y, z]) => move_request(id, x, y, z),
                SportCall::StopMove => {
                    if let Some(slot) = self.pending.iter_mut().min_by_key(|p| p.map_or(i64::MIN, |(i, _)| i))
                    {
                        *slot = Some((id, crate::sport::API_STOP_MOVE));
                    }
                    stop_move_request(id)
                }
            };
            match self.robot.requests.write(req, None) {
                Ok(()) => self.stats.sent += 1,
                Err(_) => self.stats.send_errors += 1,
            }
        }
    }

    /// True when a sport service that matched our requests is due its own `StopMove`: the
    /// writer sees the match (its status events, looked at every [`STATE_HEARTBEAT_NS`]) before
    /// the reader accepts our samples, so it gets one [`GREET_DELAYS_NS`] after the match.
    fn greet_services(&mut self, now: u64) -> bool {
        if now >= self.next_service_check_ns {
            self.next_service_check_ns = now + STATE_HEARTBEAT_NS;
            while let Some(status) = self.robot.requests.try_recv_status() {
                if let DataWriterStatus::PublicationMatched { current, .. } = status {
                    info!(sport_services = current.count(), "sport request readers matched");
                    if current.count_change() > 0 {
                        self.greet_at_ns = GREET_DELAYS_NS.map(|d| Some(now + d));
                    }
                }
            }
        }
        match self.greet_at_ns.iter_mut().find(|t| t.is_some_and(|t| t <= now)) {
            Some(due) => {
                *due = None;
                true
            }
            None => false,
        }
    }

    /// Publishes `RobotState` on a new sport state or the heartbeat; logs link changes.
    fn report(&mut self, now: u64, new_state: bool) {
        let lost = link_lost(self.stats.last_rx_ns, now, self.link_timeout_ns);
        if self.link_lost != Some(lost) {
            match lost {
                true => warn!(received = self.stats.received, "robot link lost: no rt/sportmodestate"),
                false => info!("robot link up"),
            }
            self.link_lost = Some(lost);
        }
        if new_state || now.saturating_sub(self.last_publish_ns) >= STATE_HEARTBEAT_NS {
            self.seq += 1;
            self.last_publish_ns = now;
            let sample = robot_state(&self.newest, &self.stats, self.seq, now, lost);
            if let Err(e) = self.state_pub.publish(sample) {
                warn!("cannot publish RobotState: {e}");
            }
        }
    }

    /// `StopMove` and zero at once, then zero at the rate until the schedule says it is over.
    fn shutdown(&mut self, s: &mut Schedule) {
        let now = mono_ns();
        let first = s.stop(now);
        self.send(&first, s, now);
        while s.phase() != Phase::Stopped {
            let now = mono_ns();
            let wake = s.wake_at_ns().unwrap_or(now);
            poll::<0>([], Some(wake.saturating_sub(now).max(1)));
            let now = mono_ns();
            let sends = s.step(now, None);
            self.send(&sends, s, now);
        }
    }
}
