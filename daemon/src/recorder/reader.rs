//! Reading a recording back (also one cut short by a crash), for the report, replay and tests.

use std::collections::BTreeMap;
use std::path::Path;

use super::schema::{CONFIG_METADATA, CYCLE_TOPIC, EVENT_TOPIC, EventRecord};
use super::{RecorderError, io_err, mcap_err};
use crate::telemetry::CycleRecord;
#[cfg(doc)]
use crate::view;

/// A recording read back.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Configurations by generation, in file order.
    pub configs: Vec<(u64, String)>,
    /// Cycle records in file order.
    pub cycles: Vec<CycleRecord>,
    /// Events in file order.
    pub events: Vec<EventRecord>,
    /// The file ended early (the daemon was killed): everything up to the cut was read.
    pub truncated: bool,
}

impl Recording {
    /// The configuration of `generation` (the last one recorded with that number).
    pub fn config(&self, generation: u64) -> Option<&str> {
        self.configs.iter().rev().find(|(g, _)| *g == generation).map(|(_, t)| t.as_str())
    }
}

/// Reads a recording (also one cut short by a crash).
pub fn read(path: &Path) -> Result<Recording, RecorderError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let reader =
        mcap::read::LinearReader::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(mcap_err(path))?;
    let mut out = Recording::default();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    for record in reader {
        let record = match record {
            Ok(r) => r,
            Err(_) => {
                out.truncated = true;
                break;
            }
        };
        let json = |data: &[u8]| RecorderError::Json {
            path: path.to_path_buf(),
            reason: String::from_utf8_lossy(data).into(),
        };
        match record {
            mcap::records::Record::Channel(c) => {
                topics.insert(c.id, c.topic.clone());
            }
            mcap::records::Record::Metadata(m) if m.name == CONFIG_METADATA => {
                let generation = m.metadata.get("generation").and_then(|g| g.parse().ok()).unwrap_or(0);
                out.configs.push((generation, m.metadata.get("toml").cloned().unwrap_or_default()));
            }
            mcap::records::Record::Message { header, data } => match topics
                .get(&header.channel_id)
                .map(String::as_str)
            {
                Some(CYCLE_TOPIC) => out.cycles.push(serde_json::from_slice(&data).map_err(|_| json(&data))?),
                Some(EVENT_TOPIC) => out.events.push(serde_json::from_slice(&data).map_err(|_| json(&data))?),
                _ => {}
            },
            _ => {}
        }
    }
    Ok(out)
}

/// The messages of one channel of a recording (log time, payload) in file order, e.g. a view
/// channel such as [`view::DRIVERS`]; a file cut short is read up to the cut.
pub fn read_channel(path: &Path, topic: &str) -> Result<Vec<(u64, Vec<u8>)>, RecorderError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let reader =
        mcap::read::LinearReader::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(mcap_err(path))?;
    let mut ids = Vec::new();
    let mut out = Vec::new();
    for record in reader {
        match record {
            Ok(mcap::records::Record::Channel(c)) if c.topic == topic => ids.push(c.id),
            Ok(mcap::records::Record::Message { header, data }) if ids.contains(&header.channel_id) => {
                out.push((header.log_time, data.into_owned()));
            }
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(out)
}
