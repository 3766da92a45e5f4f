//! The device-specific part of a driver ([`Device`]: how bytes become samples, what is
//! published, the optional set-up step) and where its samples go ([`Publish`]: iceoryx2 in the
//! binaries, a recorder in tests).

use std::fmt::Debug;
use std::path::Path;

use iceoryx2::prelude::ZeroCopySend;
use obqac_ipc::services::{Svc, TransferFailure};
use obqac_ipc::{DriverKind, DriverStatus, IpcConfig, IpcError, Topic, TopicPublisher, create_node};

use crate::framing::RejectCounts;

/// Logs under the binary's target (`obqac_gps`, `obqac_imu`), where these lines have always been,
/// so `RUST_LOG=obqac_imu=debug` still selects them. Tracing targets are constants of each log
/// call site, so the loop, generic over the device, picks the call site by the driver's kind.
macro_rules! driver_log {
    ($kind:expr, $level:ident, $($arg:tt)+) => {
        match $kind {
            obqac_ipc::DriverKind::Gnss => tracing::$level!(target: "obqac_gps", $($arg)+),
            obqac_ipc::DriverKind::Imu => tracing::$level!(target: "obqac_imu", $($arg)+),
            obqac_ipc::DriverKind::Unknown => tracing::$level!($($arg)+),
        }
    };
}
pub(crate) use driver_log;

/// Who a driver is: its kind, its names and its two topics.
#[derive(Debug, Clone, Copy)]
pub struct Identity<S: 'static> {
    /// The kind in its [`DriverStatus`].
    pub kind: DriverKind,
    /// Short name, in the latency report (`gps`, `imu`).
    pub name: &'static str,
    /// Name of the sample type, in a publish failure's log line.
    pub sample_type: &'static str,
    /// iceoryx2 node name.
    pub node: &'static str,
    /// The topic of the samples.
    pub samples: Topic<S>,
    /// The topic of the [`DriverStatus`] samples.
    pub status: Topic<DriverStatus>,
}

/// What the driver loop ([`super::DriverLoop`]) needs from a device. The loop owns the port, the
/// status, the outputs and the signals; the device turns bytes into samples and may talk back
/// to the device after each (re)open.
pub trait Device {
    /// The sample published per decoded message.
    type Sample: Copy + Debug + ZeroCopySend + 'static;
    /// What else a decoded sample brings for its `--json` line and the replay pacing (the IMU:
    /// the message it came from and its GPS time of week).
    type Extra: Copy;

    /// Kind, names and topics.
    const ID: Identity<Self::Sample>;

    /// Frames and decodes the bytes of one read, received at `t_rx_ns`, and calls `on_sample`
    /// for each sample (stamped and numbered). Everything else (rejects, device replies) stays
    /// inside the device.
    fn decode(&mut self, bytes: &[u8], t_rx_ns: u64, on_sample: impl FnMut(Self::Sample, Self::Extra));

    /// Forgets partial input: the port closed.
    fn reset(&mut self);

    /// Accepted and rejected frames so far.
    fn counts(&self) -> &RejectCounts;

    /// The receive time of a sample (`t_rx_ns`), which a paced replay restamps after its wait.
    fn rx_time(sample: &mut Self::Sample) -> &mut u64;

    /// True when the sample is valid for [`DriverStatus::last_valid_age_ns`].
    fn is_valid(sample: &Self::Sample) -> bool;

    /// The clock a `--realtime` replay is paced by, as `(clock id, seconds)`; the first clock
    /// seen paces (see [`super::Pacer::sample`]).
    fn replay_clock(sample: &Self::Sample, extra: &Self::Extra) -> Option<(u8, f64)>;

    /// The sample's `--json` line.
    fn json(sample: &Self::Sample, extra: &Self::Extra) -> serde_json::Value;

    /// Logs the driver's start line.
    fn log_running(&self, device: &Path);

    /// The serial port (re)opened: a set-up step starts over. Not called on replays.
    fn opened(&mut self) {}

    /// Bytes to write to the open serial port now (the set-up's next command or a retry), at
    /// most one line per call. Not called on replays.
    fn poll_setup(&mut self, _now_ns: u64) -> Option<&[u8]> {
        None
    }
}

/// Why a sample or a status was not published: values only, so nothing is formatted or
/// allocated when it happens in the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PublishError {
    /// iceoryx2 could not deliver the sample (the shared memory is gone or corrupt).
    #[error("transfer on `{topic}` failed: {failure:?}")]
    Transfer {
        /// Topic name.
        topic: &'static str,
        /// iceoryx2's error.
        failure: TransferFailure,
    },
    /// The publisher failed in a way sending never does (the port itself is broken).
    #[error("publisher of `{topic}` failed")]
    Port {
        /// Topic name.
        topic: &'static str,
    },
}

impl PublishError {
    /// The error of a failed [`TopicPublisher::publish`] on `topic`.
    pub fn from_ipc(topic: &'static str, e: IpcError) -> Self {
        match e {
            IpcError::Transfer { name, failure } => PublishError::Transfer { topic: name, failure },
            _ => PublishError::Port { topic },
        }
    }
}

/// Where a driver's samples and statuses go.
pub trait Publish<S> {
    /// Publishes one sample.
    fn sample(&mut self, sample: S) -> Result<(), PublishError>;
    /// Publishes one status.
    fn status(&mut self, status: DriverStatus) -> Result<(), PublishError>;
}

/// The driver's iceoryx2 node and its two publishers.
pub struct IpcPorts<S: Debug + ZeroCopySend + Copy + 'static> {
    _node: iceoryx2::node::Node<Svc>,
    samples: TopicPublisher<S>,
    status: TopicPublisher<DriverStatus>,
    names: (&'static str, &'static str),
}

impl<S: Debug + ZeroCopySend + Copy + 'static> IpcPorts<S> {
    /// Creates the node and opens both topics (set-up only).
    pub fn open(ipc: &IpcConfig, id: &Identity<S>) -> Result<Self, IpcError> {
        let node = create_node(ipc, id.node)?;
        let samples = TopicPublisher::new(&node, id.samples)?;
        let status = TopicPublisher::new(&node, id.status)?;
        Ok(Self { _node: node, samples, status, names: (id.samples.name, id.status.name) })
    }
}

impl<S: Debug + ZeroCopySend + Copy + 'static> Publish<S> for IpcPorts<S> {
    fn sample(&mut self, sample: S) -> Result<(), PublishError> {
        self.samples.publish(sample).map(drop).map_err(|e| PublishError::from_ipc(self.names.0, e))
    }

    fn status(&mut self, status: DriverStatus) -> Result<(), PublishError> {
        self.status.publish(status).map(drop).map_err(|e| PublishError::from_ipc(self.names.1, e))
    }
}
