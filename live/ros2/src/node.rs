//! The ROS 2 face's process: every `1 / ros2.rate_hz` it takes the newest samples of the stack
//! without blocking (iceoryx2 subscribers; publishers never wait for it) and publishes what is new
//! on DDS. Every writer keeps only its last few samples (KEEP_LAST), so a slow or absent
//! subscriber costs bounded memory and never blocks the loop.

use std::net::IpAddr;
use std::path::{Path as FsPath, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use obqac_core::path::{Anchor, Reference};
use obqac_daemon::view;
use obqac_ipc::services::{CONTROLLER_STATUS, GNSS_FIX, ROBOT_STATE, Svc};
use obqac_ipc::{
    ConfigFile, ControllerStatus, CtlClient, CtlCommand, CtlOutcome, CtlReply, GnssFix, IpcConfig,
    RobotState, TopicSubscriber, Validate, create_node, unix_ns_of_mono,
};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Server,
    ServiceMapping, ServiceTypeName, Subscription,
};
use serde::Serialize;
use serde::de::DeserializeOwned;
use tracing::{info, warn};

use crate::config::Ros2Config;
use crate::convert;
use crate::msgs::{
    DiagnosticArray, NavSatFix, Odometry, Path, PoseStamped, RosString, RosType, TfMessage, TriggerRequest,
    TriggerResponse, TwistStamped,
};
use crate::route::{self, RouteError};

/// How often the diagnostics are sent (the `/diagnostics` convention: 1 Hz).
const DIAGNOSTICS_EVERY: Duration = Duration::from_secs(1);
/// How often the controller is asked for its configuration generation (a reload republishes the path).
const GENERATION_EVERY: Duration = Duration::from_secs(1);
/// How long an operator command waits for the controller's reply.
const CTL_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a route's reload may take before the route is given up and the file restored.
const RELOAD_TIMEOUT: Duration = Duration::from_secs(5);

/// A problem starting the face.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] obqac_ipc::ConfigError),
    /// iceoryx2 could not be opened.
    #[error(transparent)]
    Ipc(#[from] obqac_ipc::IpcError),
    /// The controller's request-response service could not be opened.
    #[error(transparent)]
    Ctl(#[from] obqac_ipc::CtlError),
    /// `ros2.network_interface` names no interface with an IPv4 address.
    #[error("ros2.network_interface = {0:?}: no such interface with an IPv4 address on this machine")]
    Interface(String),
    /// DDS could not start (ports in use, no network).
    #[error("cannot start DDS on domain {domain}: {reason}")]
    Dds {
        /// The domain id.
        domain: i64,
        /// rustdds's or ros2-client's message.
        reason: String,
    },
}

/// Sensor data: best effort, the newest few (REP-2003's sensor-data profile).
fn sensor_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Reliable, volatile, the last `depth` (tf, diagnostics, commands).
fn reliable_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// The path: reliable and transient-local, so a subscriber that starts later (RViz) gets it.
fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// The stack's samples the face subscribes to, and the operator channel.
struct Inputs {
    status: TopicSubscriber<ControllerStatus>,
    fix: TopicSubscriber<GnssFix>,
    robot: TopicSubscriber<RobotState>,
    ctl: CtlClient,
    _node: iceoryx2::node::Node<Svc>,
}

impl Inputs {
    fn open(ipc: &IpcConfig) -> Result<Self, Ros2Error> {
        let node = create_node(ipc, &format!("obqac_ros2_{}", std::process::id()))?;
        Ok(Self {
            status: TopicSubscriber::new(&node, CONTROLLER_STATUS)?,
            fix: TopicSubscriber::new(&node, GNSS_FIX)?,
            robot: TopicSubscriber::new(&node, ROBOT_STATE)?,
            ctl: CtlClient::new(&node, ipc)?,
            _node: node,
        })
    }
}

/// The DDS writers, one per topic.
struct Outputs {
    odom: Publisher<Odometry>,
    fix: Publisher<NavSatFix>,
    path: Publisher<Path>,
    reference: Publisher<PoseStamped>,
    cmd_vel: Publisher<TwistStamped>,
    tf: Publisher<TfMessage>,
    diagnostics: Publisher<DiagnosticArray>,
}

fn publisher<T: Serialize + RosType>(
    node: &mut Node,
    ns: &str,
    topic: &str,
    qos: QosProfile,
) -> Result<Publisher<T>, String> {
    let name = Name::new(ns, topic).map_err(|e| format!("topic {ns}/{topic}: {e:?}"))?;
    let t = node
        .create_topic(&name, MessageTypeName::new(T::PACKAGE, T::NAME), &qos)
        .map_err(|e| format!("topic {ns}/{topic}: {e:?}"))?;
    node.create_publisher(&t, Some(qos)).map_err(|e| format!("publisher {ns}/{topic}: {e:?}"))
}

impl Outputs {
    fn create(node: &mut Node, ns: &str) -> Result<Self, String> {
        Ok(Self {
            odom: publisher(node, ns, "odom", sensor_qos())?,
            fix: publisher(node, ns, "fix", sensor_qos())?,
            path: publisher(node, ns, "path", latched_qos())?,
            reference: publisher(node, ns, "reference", sensor_qos())?,
            cmd_vel: publisher(node, ns, "cmd_vel", reliable_qos(10))?,
            tf: publisher(node, "/", "tf", reliable_qos(100))?,
            diagnostics: publisher(node, ns, "diagnostics", reliable_qos(10))?,
        })
    }
}

fn subscription<T: DeserializeOwned + RosType + 'static>(
    node: &mut Node,
    ns: &str,
    topic: &str,
    qos: QosProfile,
) -> Result<Subscription<T>, String> {
    let name = Name::new(ns, topic).map_err(|e| format!("topic {ns}/{topic}: {e:?}"))?;
    let t = node
        .create_topic(&name, MessageTypeName::new(T::PACKAGE, T::NAME), &qos)
        .map_err(|e| format!("topic {ns}/{topic}: {e:?}"))?;
    node.create_subscription(&t, Some(qos)).map_err(|e| format!("subscription {ns}/{topic}: {e:?}"))
}

/// A route's reload sent to the controller, waiting for its outcome.
struct PendingReload {
    sent: CtlReply,
    since: Instant,
    points: usize,
    /// What the route file held before (put back if the controller refuses).
    before: Option<Vec<u8>>,
}

/// The route input of `ros2.accept_routes`: `<ns>/route` in, `<ns>/route_status` out.
struct RouteInput {
    routes: Subscription<Path>,
    status: Publisher<RosString>,
    route_file: PathBuf,
    pending: Option<PendingReload>,
}

impl RouteInput {
    fn create(node: &mut Node, ns: &str, route_file: &str) -> Result<Self, String> {
        Ok(Self {
            routes: subscription(node, ns, "route", reliable_qos(1))?,
            status: publisher(node, ns, "route_status", latched_qos())?,
            route_file: PathBuf::from(route_file),
            pending: None,
        })
    }

    fn report(&self, text: String) {
        if text.starts_with("accepted") {
            info!("route from ROS 2 {text}");
        } else {
            warn!("route from ROS 2 {text}");
        }
        let _ = self.status.publish(RosString { data: text });
    }

    /// Puts the route file back as it was before a refused reload.
    fn restore(&self, before: Option<&[u8]>) {
        let restored = match before {
            Some(b) => route::restore(&self.route_file, b),
            None => std::fs::remove_file(&self.route_file)
                .map_err(|e| RouteError::Io { path: self.route_file.clone(), reason: e.to_string() }),
        };
        if let Err(e) = restored {
            warn!("cannot restore the route file: {e}");
        }
    }
}

/// The operator services of `ros2.accept_commands`.
struct Services {
    servers: Vec<(CtlCommand, Server<TriggerRequest, TriggerResponse>)>,
}

impl Services {
    fn create(node: &mut Node, ns: &str) -> Result<Self, String> {
        let qos = reliable_qos(10);
        let ty = ServiceTypeName::new("std_srvs", "Trigger");
        let mut servers = Vec::new();
        for (name, command) in
            [("start", CtlCommand::Start), ("stop", CtlCommand::Stop), ("resume", CtlCommand::Resume)]
        {
            let n = Name::new(ns, name).map_err(|e| format!("service {ns}/{name}: {e:?}"))?;
            let server = node
                .create_server(ServiceMapping::Enhanced, &n, &ty, qos.clone(), qos.clone())
                .map_err(|e| format!("service {ns}/{name}: {e:?}"))?;
            servers.push((command, server));
        }
        Ok(Self { servers })
    }
}

/// The route as the configuration defines it, and how to anchor it.
struct PathSource {
    reference: Reference,
    anchored: bool,
}

impl PathSource {
    fn read(config_path: &FsPath) -> Option<Self> {
        let file = ConfigFile::load(config_path).ok()?;
        let d = obqac_daemon::prepared::DaemonConfig::from_file(&file).ok()?;
        let reference = d.setup.path.reference(d.controller().period_s, 1).ok()?;
        Some(Self { reference, anchored: d.setup.path.anchor == Anchor::StartPose })
    }
}

/// The running face.
pub struct Face {
    cfg: Ros2Config,
    config_path: PathBuf,
    inputs: Inputs,
    out: Outputs,
    services: Option<Services>,
    routes: Option<RouteInput>,
    /// Dropped last: the DDS participant of every writer.
    _node: Node,
    path: Option<PathSource>,
    status: Option<ControllerStatus>,
    robot: Option<RobotState>,
    fix: Option<GnssFix>,
    last_cycle: Option<u64>,
    last_fix: Option<u64>,
    last_diagnostics: Option<Instant>,
    /// The anchor key of the path last sent (`None`: not sent yet).
    sent_path: Option<[i64; 4]>,
    generation: Option<(Instant, u64)>,
}

impl Face {
    /// Reads `[ipc]`, `[ros2]` and the path from the file at `config_path`, opens the subscribers
    /// and starts the DDS participant.
    pub fn start(config_path: &FsPath) -> Result<Self, Ros2Error> {
        let file = ConfigFile::load(config_path)?;
        let cfg = Ros2Config::from_file(&file)?;
        cfg.validate()?;
        let ipc: IpcConfig = file.section("ipc")?;
        let inputs = Inputs::open(&ipc)?;
        let dds = |reason: String| Ros2Error::Dds { domain: cfg.domain_id, reason };
        let mut builder = DomainParticipantBuilder::new(cfg.domain_id as u16);
        if !cfg.network_interface.is_empty() {
            let addrs: Vec<IpAddr> = obqac_ipc::dds_domain::interface_ipv4(&cfg.network_interface)
                .unwrap_or_default()
                .into_iter()
                .map(IpAddr::V4)
                .collect();
            if addrs.is_empty() {
                return Err(Ros2Error::Interface(cfg.network_interface.clone()));
            }
            builder = builder.with_only_networks(addrs);
        }
        let participant = builder.build().map_err(|e| dds(format!("{e:?}")))?;
        let context = Context::from_domain_participant(participant).map_err(|e| dds(format!("{e:?}")))?;
        let node_name = NodeName::new(&cfg.namespace, "obqac_ros2").map_err(|e| dds(format!("{e:?}")))?;
        let mut node = context.new_node(node_name, NodeOptions::new()).map_err(|e| dds(format!("{e:?}")))?;
        let out = Outputs::create(&mut node, &cfg.namespace).map_err(dds)?;
        let services = if cfg.accept_commands {
            Some(Services::create(&mut node, &cfg.namespace).map_err(dds)?)
        } else {
            None
        };
        let routes = if cfg.accept_routes {
            Some(RouteInput::create(&mut node, &cfg.namespace, &cfg.route_file).map_err(dds)?)
        } else {
            None
        };
        let path = PathSource::read(config_path);
        if path.is_none() {
            warn!("no path from the configuration: {}/path is not published", cfg.namespace);
        }
        info!(
            domain = cfg.domain_id,
            namespace = %cfg.namespace,
            interface = %if cfg.network_interface.is_empty() { "every interface" } else { &cfg.network_interface },
            commands = cfg.accept_commands,
            routes = cfg.accept_routes,
            "ROS 2 face up"
        );
        Ok(Self {
            cfg,
            config_path: config_path.to_path_buf(),
            inputs,
            out,
            services,
            routes,
            _node: node,
            path,
            status: None,
            robot: None,
            fix: None,
            last_cycle: None,
            last_fix: None,
            last_diagnostics: None,
            sent_path: None,
            generation: None,
        })
    }

    /// One tick: takes the newest samples, publishes what is new, answers the services.
    pub fn tick(&mut self) {
        if let Ok(Some(s)) = self.inputs.status.latest() {
            self.status = Some(s);
        }
        if let Ok(Some(r)) = self.inputs.robot.latest() {
            self.robot = Some(r);
        }
        if let Ok(Some(f)) = self.inputs.fix.latest() {
            self.fix = Some(f);
        }
        self.publish_cycle();
        self.publish_fix();
        self.publish_diagnostics();
        self.watch_generation();
        self.publish_path();
        self.serve();
        self.take_route();
    }

    fn publish_cycle(&mut self) {
        let Some(s) = self.status.filter(|s| self.last_cycle != Some(s.cycle)) else { return };
        self.last_cycle = Some(s.cycle);
        let stamp = unix_ns_of_mono(s.t_ns);
        let fix = self.fix.as_ref();
        if s.pose.iter().all(|x| x.is_finite()) {
            let _ = self.out.odom.publish(convert::odometry(&s, self.robot.as_ref(), fix, stamp));
            let _ = self.out.tf.publish(TfMessage { transforms: vec![convert::map_to_body(s.pose, stamp)] });
        }
        if s.reference.iter().all(|x| x.is_finite()) {
            let _ = self.out.reference.publish(convert::pose_stamped(s.reference, stamp));
        }
        let _ = self.out.cmd_vel.publish(convert::command(s.u, stamp));
    }

    fn publish_fix(&mut self) {
        let Some(f) = self.fix.filter(|f| self.last_fix != Some(f.seq)) else { return };
        self.last_fix = Some(f.seq);
        let _ = self.out.fix.publish(convert::nav_sat_fix(&f, unix_ns_of_mono(f.t_rx_ns)));
    }

    fn publish_diagnostics(&mut self) {
        if self.last_diagnostics.is_some_and(|t| t.elapsed() < DIAGNOSTICS_EVERY) {
            return;
        }
        let Some(s) = self.status else { return };
        self.last_diagnostics = Some(Instant::now());
        let stamp = unix_ns_of_mono(obqac_ipc::mono_ns());
        let _ = self.out.diagnostics.publish(convert::diagnostics(&s, self.robot.as_ref(), stamp));
    }

    /// Re-reads the path when the controller's configuration generation changed (a reload).
    fn watch_generation(&mut self) {
        if self.generation.is_some_and(|(t, _)| t.elapsed() < GENERATION_EVERY) {
            return;
        }
        let Ok(reply) = self.inputs.ctl.call(CtlCommand::Status, Duration::from_millis(200)) else { return };
        let changed = self.generation.is_some_and(|(_, g)| g != reply.config_generation);
        self.generation = Some((Instant::now(), reply.config_generation));
        if changed {
            info!(generation = reply.config_generation, "the controller reloaded: path read again");
            self.path = PathSource::read(&self.config_path);
            self.sent_path = None;
        }
    }

    /// Publishes the path once (transient-local keeps it for late subscribers) and again when
    /// its anchor moved; a `start_pose` path only once the controller reports an anchored reference.
    fn publish_path(&mut self) {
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
        // anchors from successive cycles differ by rounding only: compare them to 1 mm
        let key = anchor.unwrap_or_default().map(|x| (x * 1000.0).round() as i64);
        if self.sent_path == Some(key) {
            return;
        }
        let poses = view::path_poses(&src.reference, anchor);
        let stamp = unix_ns_of_mono(obqac_ipc::mono_ns());
        if self.out.path.publish(convert::path(&poses, stamp)).is_ok() {
            self.sent_path = Some(key);
        }
    }

    /// Answers every pending start/stop/resume with the controller's reply.
    fn serve(&mut self) {
        let Some(services) = &mut self.services else { return };
        for (command, server) in &mut services.servers {
            while let Ok(Some((id, _))) = server.receive_request() {
                let response = match self.inputs.ctl.call(*command, CTL_TIMEOUT) {
                    Ok(r) => {
                        let outcome = CtlOutcome::from_u8(r.outcome);
                        TriggerResponse {
                            success: outcome == CtlOutcome::Accepted,
                            message: format!("{}: {}", command.name(), outcome.describe()),
                        }
                    }
                    Err(e) => TriggerResponse { success: false, message: format!("{}: {e}", command.name()) },
                };
                info!(command = command.name(), success = response.success, "ROS 2 service call");
                if let Err(e) = server.send_response(id, response) {
                    warn!("cannot answer a {} call: {e:?}", command.name());
                }
            }
        }
    }

    /// Takes the newest route sent, or follows the reload of the one taken before.
    fn take_route(&mut self) {
        let Some(input) = &mut self.routes else { return };
        if let Some(p) = input.pending.take() {
            let still = self.follow_reload(p);
            self.routes.as_mut().expect("checked above").pending = still;
            return;
        }
        let mut newest = None;
        while let Ok(Some((m, _))) = input.routes.take() {
            newest = Some(m);
        }
        let Some(sent) = newest else { return };
        match self.send_route(&sent) {
            Ok(p) => self.routes.as_mut().expect("checked above").pending = Some(p),
            Err(e) => self.routes.as_ref().expect("checked above").report(format!("refused: {e}")),
        }
    }

    /// Checks `sent`, puts it in place of the route file and asks the controller to reload.
    fn send_route(&mut self, sent: &Path) -> Result<PendingReload, RouteError> {
        let input = self.routes.as_ref().expect("routes are on");
        let text = route::waypoints(sent)?;
        let candidate = route::stage(&self.config_path, &input.route_file, &text)?;
        let before = route::commit(&candidate, &input.route_file)?;
        let refused = |e: String| {
            input.restore(before.as_deref());
            RouteError::Config(e)
        };
        let reply =
            self.inputs.ctl.call(CtlCommand::Reload, CTL_TIMEOUT).map_err(|e| refused(e.to_string()))?;
        if CtlOutcome::from_u8(reply.outcome) != CtlOutcome::Accepted {
            return Err(refused(format!("reload: {}", CtlOutcome::from_u8(reply.outcome).describe())));
        }
        Ok(PendingReload { sent: reply, since: Instant::now(), points: sent.poses.len(), before })
    }

    /// The outcome of a route's reload once the controller processed it (`None`), or the pending
    /// reload to look at again next tick.
    fn follow_reload(&mut self, p: PendingReload) -> Option<PendingReload> {
        let input = self.routes.as_ref().expect("routes are on");
        let r = self.inputs.ctl.call(CtlCommand::Status, Duration::from_millis(200)).ok();
        let processed = r.filter(|r| r.reloads_processed > p.sent.reloads_processed);
        match processed {
            Some(r) if r.reload_failures > p.sent.reload_failures => {
                input.restore(p.before.as_deref());
                input.report("refused: the controller refused the reload (its log says why); the running route is kept".into());
            }
            Some(r) if r.config_generation >= r.accepted_generation => {
                input.report(format!("accepted: {} points, generation {}", p.points, r.config_generation));
                self.path = PathSource::read(&self.config_path);
                self.sent_path = None;
            }
            _ if p.since.elapsed() > RELOAD_TIMEOUT => {
                input.restore(p.before.as_deref());
                input.report("refused: the controller did not process the reload in time".into());
            }
            _ => return Some(p),
        }
        None
    }

    /// Ticks at `ros2.rate_hz` until `stop` is set.
    pub fn run(&mut self, stop: &AtomicBool) {
        obqac_ipc::tick_at(self.cfg.rate_hz, stop, || self.tick());
    }
}
