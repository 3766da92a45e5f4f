//! The DDS side of both processes, on rustdds: a participant kept on one network interface, and
//! the robot's topics with the QoS Unitree's SDK gets from CycloneDDS's defaults (writers
//! RELIABLE, readers BEST_EFFORT, both VOLATILE, KEEP_LAST). A BEST_EFFORT reader matches any
//! writer, so it does not matter whether the robot's writers are reliable.

use std::io;
use std::net::IpAddr;

use rustdds::no_key::{DataReaderCdr, DataWriterCdr};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, TopicKind};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Set-up failures of the DDS side.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    /// The interface could not be listed.
    #[error("cannot list the network interfaces: {0}")]
    Interfaces(io::Error),
    /// The configured interface has no IPv4 address (or does not exist).
    #[error("go2.network_interface `{0}` has no IPv4 address (is it up, and is this its name?)")]
    NoAddress(String),
    /// rustdds refused to create an entity.
    #[error("cannot create the DDS {what}: {reason}")]
    Create {
        /// The entity.
        what: String,
        /// rustdds's message.
        reason: String,
    },
}

fn create<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> DdsError {
    let what = what.into();
    move |e| DdsError::Create { what, reason: format!("{e:?}") }
}

/// A participant on `domain` that uses only the IPv4 addresses of `interface` for discovery and
/// data (its unicast sockets still bind the wildcard address: rustdds has no stricter filter).
pub fn participant(domain: u16, interface: &str) -> Result<DomainParticipant, DdsError> {
    let addrs = obqac_ipc::dds_domain::interface_ipv4(interface).map_err(DdsError::Interfaces)?;
    if addrs.is_empty() {
        return Err(DdsError::NoAddress(interface.to_string()));
    }
    DomainParticipantBuilder::new(domain)
        .with_only_networks(addrs.into_iter().map(IpAddr::V4))
        .build()
        .map_err(create(format!("participant on domain {domain}")))
}

/// Cyclone's default writer QoS (RELIABLE with 100 ms blocking, VOLATILE, KEEP_LAST 1), with a
/// shorter blocking time (a writer of the loop must never wait long) and `depth` samples kept:
/// with 1, a `StopMove` written just before a `Move` can be replaced before it was delivered.
pub fn writer_qos(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(10) })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
        .build()
}

/// BEST_EFFORT, VOLATILE, KEEP_LAST `depth`.
pub fn reader_qos(depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
        .build()
}

/// The publisher and subscriber of one process on one participant (dropped before it: fields drop
/// in declaration order).
pub struct Endpoints {
    publisher: rustdds::Publisher,
    subscriber: rustdds::Subscriber,
    participant: DomainParticipant,
}

impl Endpoints {
    /// A publisher and a subscriber on `participant`.
    pub fn new(participant: DomainParticipant) -> Result<Self, DdsError> {
        let publisher = participant.create_publisher(&writer_qos(1)).map_err(create("publisher"))?;
        let subscriber = participant.create_subscriber(&reader_qos(1)).map_err(create("subscriber"))?;
        Ok(Self { publisher, subscriber, participant })
    }

    /// The participant.
    pub fn participant(&self) -> &DomainParticipant {
        &self.participant
    }

    fn topic(&self, name: &str, type_name: &str, qos: &QosPolicies) -> Result<rustdds::Topic, DdsError> {
        self.participant
            .create_topic(name.into(), type_name.into(), qos, TopicKind::NoKey)
            .map_err(create(format!("topic {name}")))
    }

    /// A RELIABLE writer of `T` on topic `name` with wire type name `type_name`, keeping `depth`.
    pub fn writer<T: Serialize>(
        &self,
        name: &str,
        type_name: &str,
        depth: i32,
    ) -> Result<DataWriterCdr<T>, DdsError> {
        let qos = writer_qos(depth);
        let topic = self.topic(name, type_name, &qos)?;
        self.publisher
            .create_datawriter_no_key_cdr(&topic, Some(qos))
            .map_err(create(format!("writer of {name}")))
    }

    /// A BEST_EFFORT reader of `T` keeping the newest `depth` samples.
    pub fn reader<T: DeserializeOwned + 'static>(
        &self,
        name: &str,
        type_name: &str,
        depth: i32,
    ) -> Result<DataReaderCdr<T>, DdsError> {
        let qos = reader_qos(depth);
        let topic = self.topic(name, type_name, &qos)?;
        self.subscriber
            .create_datareader_no_key_cdr(&topic, Some(qos))
            .map_err(create(format!("reader of {name}")))
    }
}

/// Samples taken from a reader, and how many could not be read (rustdds reports samples that do
/// not deserialize as errors).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Taken {
    /// Samples taken.
    pub samples: u64,
    /// Read or decode failures.
    pub errors: u64,
}

/// Takes every waiting sample from `reader`, calling `each` on each; never blocks.
pub fn take_all<T: DeserializeOwned + 'static>(
    reader: &mut DataReaderCdr<T>,
    mut each: impl FnMut(T),
) -> Taken {
    let mut t = Taken::default();
    // Bounded: a flood cannot keep the loop here.
    for _ in 0..256 {
        match reader.take_next_sample() {
            Ok(Some(s)) => {
                t.samples += 1;
                each(s.into_value());
            }
            Ok(None) => break,
            Err(_) => t.errors += 1,
        }
    }
    t
}
