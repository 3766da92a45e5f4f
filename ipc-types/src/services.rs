//! The one place where iceoryx2 services are named and their QoS is set, so every process opens the same
//! service the same way (on open, iceoryx2 treats the QoS as minimum requirements and rejects a mismatch).
//!
//! Every topic is a publish-subscribe service plus an event service of the same name: publishers notify
//! after each sample, so a process can sleep on the event instead of polling.

use core::fmt::Debug;
use core::marker::PhantomData;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::config::IpcConfig;
use crate::samples::{
    ControllerStatus, CtlReply, CtlRequest, DriverStatus, GnssFix, GroundTruth, ImuSample, RemoteInput,
    RobotState, VelocityCommand,
};

/// Version of the sample layouts; it is part of every service name, so processes of different
/// versions never connect.
pub const PROTOCOL_VERSION: u32 = 5;

/// The iceoryx2 service flavour every process uses (inter-process shared memory, ports not `Send`).
pub type Svc = ipc::Service;

/// Quality-of-service settings of one topic.
#[derive(Debug, Clone, Copy)]
pub struct Qos {
    /// Publishers allowed at once.
    pub max_publishers: usize,
    /// Subscribers allowed at once.
    pub max_subscribers: usize,
    /// Samples a late subscriber receives on connect.
    pub history: usize,
    /// Samples buffered per subscriber (newest overwrite oldest).
    pub buffer: usize,
}

/// QoS for state-like topics: the newest sample is what matters, a late joiner gets it at once.
const LATEST: Qos = Qos { max_publishers: 2, max_subscribers: 8, history: 1, buffer: 4 };

/// QoS for per-cycle telemetry: observers (`obqac demo`, tests, UIs) want every cycle, so a
/// subscriber may fall up to 64 cycles (3.2 s at 20 Hz) behind before losing any.
const EVERY_CYCLE: Qos = Qos { max_publishers: 2, max_subscribers: 8, history: 1, buffer: 64 };

/// A named topic carrying samples of type `P`.
#[derive(Debug)]
pub struct Topic<P> {
    /// Service name without the protocol version.
    pub name: &'static str,
    /// QoS of the service.
    pub qos: Qos,
    _payload: PhantomData<fn() -> P>,
}

impl<P> Clone for Topic<P> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<P> Copy for Topic<P> {}

impl<P> Topic<P> {
    const fn new(name: &'static str, qos: Qos) -> Self {
        Self { name, qos, _payload: PhantomData }
    }

    /// The full service name, with the protocol version.
    pub fn service_name(&self) -> String {
        format!("obqac/v{PROTOCOL_VERSION}/{}", self.name)
    }
}

/// GNSS epochs from `obqac-gps`.
pub const GNSS_FIX: Topic<GnssFix> = Topic::new("gnss/fix", LATEST);
/// Health of `obqac-gps`.
pub const GNSS_STATUS: Topic<DriverStatus> = Topic::new("gnss/status", LATEST);
/// Attitude samples from `obqac-imu`.
pub const IMU_SAMPLE: Topic<ImuSample> = Topic::new("imu/sample", LATEST);
/// Health of `obqac-imu`.
pub const IMU_STATUS: Topic<DriverStatus> = Topic::new("imu/status", LATEST);
/// The robot's state from `obqac-bridge`.
pub const ROBOT_STATE: Topic<RobotState> = Topic::new("robot/state", LATEST);
/// Velocity commands from `obqac-controller` (or a test) to `obqac-bridge`.
pub const VELOCITY_COMMAND: Topic<VelocityCommand> = Topic::new("cmd/velocity", LATEST);
/// Per-cycle status of `obqac-controller`.
pub const CONTROLLER_STATUS: Topic<ControllerStatus> = Topic::new("controller/status", EVERY_CYCLE);
/// True pose of the fake Go1 (simulation only).
pub const GROUND_TRUTH: Topic<GroundTruth> = Topic::new("sim/ground_truth", LATEST);
/// The fake Go1's simulated remote (simulation only).
pub const REMOTE_INPUT: Topic<RemoteInput> = Topic::new("sim/remote", LATEST);

/// What went wrong while opening a node, service or port. Only returned at set-up, never in a loop.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The configured prefix is not a valid file name.
    #[error("ipc.prefix `{0}` is not a valid iceoryx2 file name (letters, digits, '_', '-', '.')")]
    BadPrefix(String),
    /// The node could not be created.
    #[error("cannot create iceoryx2 node `{name}`: {reason}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// A service could not be opened or created (QoS or type mismatch, resources).
    #[error("cannot open service `{name}`: {reason}")]
    Service {
        /// Service name.
        name: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// A publisher, subscriber, notifier or listener could not be created.
    #[error("cannot create {port} on `{name}`: {reason}")]
    Port {
        /// Kind of port.
        port: &'static str,
        /// Service name.
        name: String,
        /// iceoryx2's error.
        reason: String,
    },
    /// Sending or receiving failed (the peer's shared memory is gone or corrupt). Carries
    /// iceoryx2's own error values, so the real-time loop formats nothing when it happens.
    #[error("transfer on `{name}` failed: {failure:?}")]
    Transfer {
        /// Service name.
        name: &'static str,
        /// What failed.
        failure: TransferFailure,
    },
    /// An operator request could not be sent or its reply not received (client side, not
    /// real-time).
    #[error("request on `{name}` failed: {reason}")]
    Request {
        /// Service name.
        name: &'static str,
        /// iceoryx2's error.
        reason: String,
    },
}

/// The iceoryx2 error behind an [`IpcError::Transfer`] (`Copy`: no allocation, no formatting).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransferFailure {
    /// Publishing a sample failed.
    Send(iceoryx2::port::SendError),
    /// Taking a sample or a request failed.
    Receive(iceoryx2::port::ReceiveError),
}

/// Creates the process's iceoryx2 node inside the configured prefix, with iceoryx2's signal handling
/// disabled so that the process owns SIGTERM/SIGINT/SIGHUP (iceoryx2's handler would replace ours).
pub fn create_node(ipc_cfg: &IpcConfig, node_name: &str) -> Result<Node<Svc>, IpcError> {
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = Config::global_config().clone();
    config.global.prefix =
        FileName::new(ipc_cfg.prefix.as_bytes()).map_err(|_| IpcError::BadPrefix(ipc_cfg.prefix.clone()))?;
    let node_err = |reason: String| IpcError::Node { name: node_name.to_string(), reason };
    let name: NodeName = node_name.try_into().map_err(|e| node_err(format!("{e:?}")))?;
    NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| node_err(format!("{e:?}")))
}

type PubSubFactory<P> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, P, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Svc>;

fn open_services<P>(node: &Node<Svc>, topic: Topic<P>) -> Result<(PubSubFactory<P>, EventFactory), IpcError>
where
    P: Debug + ZeroCopySend + 'static,
{
    let full = topic.service_name();
    let svc_err = |reason: String| IpcError::Service { name: full.clone(), reason };
    let name: ServiceName = full.as_str().try_into().map_err(|e| svc_err(format!("{e:?}")))?;
    let q = topic.qos;
    let pubsub = node
        .service_builder(&name)
        .publish_subscribe::<P>()
        .max_publishers(q.max_publishers)
        .max_subscribers(q.max_subscribers)
        .max_nodes(q.max_publishers + q.max_subscribers + 2)
        .history_size(q.history)
        .subscriber_max_buffer_size(q.buffer)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| svc_err(format!("{e:?}")))?;
    let event = node
        .service_builder(&name)
        .event()
        .max_notifiers(q.max_publishers)
        .max_listeners(q.max_subscribers)
        .max_nodes(q.max_publishers + q.max_subscribers + 2)
        .open_or_create()
        .map_err(|e| svc_err(format!("{e:?}")))?;
    Ok((pubsub, event))
}

/// Publishes samples of one topic and wakes its listeners.
pub struct TopicPublisher<P: Debug + ZeroCopySend + 'static> {
    name: &'static str,
    publisher: Publisher<Svc, P, ()>,
    notifier: Notifier<Svc>,
}

impl<P: Debug + ZeroCopySend + Copy + 'static> TopicPublisher<P> {
    /// Opens (or creates) the topic's services and a publisher on them.
    pub fn new(node: &Node<Svc>, topic: Topic<P>) -> Result<Self, IpcError> {
        let (pubsub, event) = open_services(node, topic)?;
        let port_err = |port, reason: String| IpcError::Port { port, name: topic.service_name(), reason };
        let publisher = pubsub
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| port_err("publisher", format!("{e:?}")))?;
        let notifier =
            event.notifier_builder().create().map_err(|e| port_err("notifier", format!("{e:?}")))?;
        // Connections are lazy: make subscribers that already exist visible now.
        let _ = publisher.update_connections();
        Ok(Self { name: topic.name, publisher, notifier })
    }

    /// Copies `sample` into shared memory, delivers it and notifies listeners. Allocation-free.
    /// Returns the number of subscribers reached.
    pub fn publish(&self, sample: P) -> Result<usize, IpcError> {
        let delivered = self
            .publisher
            .send_copy(sample)
            .map_err(|e| IpcError::Transfer { name: self.name, failure: TransferFailure::Send(e) })?;
        let _ = self.notifier.notify();
        Ok(delivered)
    }
}

/// Receives samples of one topic.
pub struct TopicSubscriber<P: Debug + ZeroCopySend + 'static> {
    name: &'static str,
    subscriber: Subscriber<Svc, P, ()>,
    listener: Listener<Svc>,
}

impl<P: Debug + ZeroCopySend + Copy + 'static> TopicSubscriber<P> {
    /// Opens (or creates) the topic's services and a subscriber on them.
    pub fn new(node: &Node<Svc>, topic: Topic<P>) -> Result<Self, IpcError> {
        let (pubsub, event) = open_services(node, topic)?;
        let port_err = |port, reason: String| IpcError::Port { port, name: topic.service_name(), reason };
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(topic.qos.buffer)
            .create()
            .map_err(|e| port_err("subscriber", format!("{e:?}")))?;
        let listener =
            event.listener_builder().create().map_err(|e| port_err("listener", format!("{e:?}")))?;
        Ok(Self { name: topic.name, subscriber, listener })
    }

    /// Takes the next buffered sample, if any. Allocation-free on success.
    pub fn next(&self) -> Result<Option<P>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::Transfer { name: self.name, failure: TransferFailure::Receive(e) }),
        }
    }

    /// Drains the buffer and returns the newest sample, if any arrived since the last call.
    pub fn latest(&self) -> Result<Option<P>, IpcError> {
        let mut newest = None;
        while let Some(s) = self.next()? {
            newest = Some(s);
        }
        Ok(newest)
    }

    /// Drains the buffer, calling `f` on every sample in order of arrival.
    pub fn drain(&self, mut f: impl FnMut(P)) -> Result<usize, IpcError> {
        let mut n = 0;
        while let Some(s) = self.next()? {
            f(s);
            n += 1;
        }
        Ok(n)
    }

    /// Sleeps until a publisher notifies or `timeout` passes; returns true when notified.
    /// Spurious wake-ups are possible: always drain afterwards.
    pub fn wait(&self, timeout: Duration) -> bool {
        let mut woken = false;
        let _ = self.listener.timed_wait(|_| woken = true, timeout);
        woken
    }

    /// Clears pending notifications without sleeping.
    pub fn clear_notifications(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    /// The listener, for attaching to a WaitSet.
    pub fn listener(&self) -> &Listener<Svc> {
        &self.listener
    }
}

/// Name (without the protocol version) of the operator command service of `obqac-controller`.
pub const CONTROLLER_CTL: &str = "controller/ctl";

/// QoS of the operator command service: one server (a second daemon in the same prefix cannot
/// create it, so two controllers never run in one stack), a few operator clients.
const CTL_MAX_SERVERS: usize = 1;
const CTL_MAX_CLIENTS: usize = 4;
const CTL_ACTIVE_REQUESTS_PER_CLIENT: usize = 2;

/// Full service name of [`CONTROLLER_CTL`].
pub fn ctl_service_name() -> String {
    format!("obqac/v{PROTOCOL_VERSION}/{CONTROLLER_CTL}")
}

type CtlFactory =
    iceoryx2::service::port_factory::request_response::PortFactory<Svc, CtlRequest, (), CtlReply, ()>;

fn open_ctl(node: &Node<Svc>) -> Result<CtlFactory, IpcError> {
    let full = ctl_service_name();
    let svc_err = |reason: String| IpcError::Service { name: full.clone(), reason };
    let name: ServiceName = full.as_str().try_into().map_err(|e| svc_err(format!("{e:?}")))?;
    node.service_builder(&name)
        .request_response::<CtlRequest, CtlReply>()
        .max_servers(CTL_MAX_SERVERS)
        .max_clients(CTL_MAX_CLIENTS)
        .max_nodes(CTL_MAX_SERVERS + CTL_MAX_CLIENTS + 2)
        .max_active_requests_per_client(CTL_ACTIVE_REQUESTS_PER_CLIENT)
        .max_response_buffer_size(2)
        .max_loaned_requests(1)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .open_or_create()
        .map_err(|e| svc_err(format!("{e:?}")))
}

/// The daemon's side of the operator command service. Polled once per control cycle.
pub struct CtlServer {
    server: iceoryx2::port::server::Server<Svc, CtlRequest, (), CtlReply, ()>,
}

impl CtlServer {
    /// Creates the server; fails when another daemon already serves this prefix.
    pub fn new(node: &Node<Svc>) -> Result<Self, IpcError> {
        let factory = open_ctl(node)?;
        let server = factory.server_builder().create().map_err(|e| IpcError::Port {
            port: "server",
            name: ctl_service_name(),
            reason: format!("{e:?} (is another obqac-controller running with this ipc.prefix?)"),
        })?;
        Ok(Self { server })
    }

    /// Answers every pending request with `answer(request)`, without blocking. Returns the number
    /// of requests served. Allocation-free on the success path.
    pub fn serve(&self, mut answer: impl FnMut(&CtlRequest) -> CtlReply) -> Result<usize, IpcError> {
        let mut n = 0;
        loop {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => return Ok(n),
                Err(e) => {
                    return Err(IpcError::Transfer {
                        name: CONTROLLER_CTL,
                        failure: TransferFailure::Receive(e),
                    });
                }
            };
            let reply = answer(active.payload());
            // A client that went away is not the daemon's problem.
            let _ = active.send_copy(reply);
            n += 1;
        }
    }
}

/// What went wrong when asking the daemon.
#[derive(Debug, thiserror::Error)]
pub enum CtlError {
    /// The service could not be opened.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// No daemon serves this prefix.
    #[error("no obqac-controller is running with ipc.prefix `{0}`")]
    NoDaemon(String),
    /// The daemon did not answer in time.
    #[error("obqac-controller did not answer within {0:?}")]
    Timeout(Duration),
}

/// The operator's side of the command service (`obqac ctl`).
pub struct CtlClient {
    client: iceoryx2::port::client::Client<Svc, CtlRequest, (), CtlReply, ()>,
    prefix: String,
    seq: u64,
}

impl CtlClient {
    /// Opens the service and creates a client.
    pub fn new(node: &Node<Svc>, ipc_cfg: &IpcConfig) -> Result<Self, CtlError> {
        let factory = open_ctl(node)?;
        let client = factory.client_builder().create().map_err(|e| IpcError::Port {
            port: "client",
            name: ctl_service_name(),
            reason: format!("{e:?}"),
        })?;
        let _ = client.update_connections();
        Ok(Self { client, prefix: ipc_cfg.prefix.clone(), seq: u64::from(std::process::id()) << 32 })
    }

    /// Sends `command` and waits up to `timeout` for the reply.
    pub fn call(
        &mut self,
        command: crate::samples::CtlCommand,
        timeout: Duration,
    ) -> Result<CtlReply, CtlError> {
        self.seq += 1;
        let request = CtlRequest { seq: self.seq, command: command as u8, _pad: [0; 7] };
        let transfer = |e: String| CtlError::Ipc(IpcError::Request { name: CONTROLLER_CTL, reason: e });
        let pending = self.client.send_copy(request).map_err(|e| transfer(format!("{e:?}")))?;
        if pending.number_of_server_connections() == 0 {
            return Err(CtlError::NoDaemon(self.prefix.clone()));
        }
        let deadline = std::time::Instant::now() + timeout;
        loop {
            match pending.receive() {
                Ok(Some(reply)) if reply.payload().seq == self.seq => return Ok(*reply.payload()),
                Ok(Some(_)) => continue,
                Ok(None) => {}
                Err(e) => return Err(transfer(format!("{e:?}"))),
            }
            if !pending.is_connected() {
                return Err(CtlError::NoDaemon(self.prefix.clone()));
            }
            if std::time::Instant::now() >= deadline {
                return Err(CtlError::Timeout(timeout));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
