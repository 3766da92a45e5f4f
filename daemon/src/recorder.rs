//! The recorder: every cycle record (and every event) of the loop into MCAP files with JSON
//! schemas, optionally CSV beside them, with size-based rotation. Each file starts with the
//! effective configuration as a `config` metadata record, so a file on its own can be reported and
//! replayed. Beside the records it writes the live view's Foxglove channels ([`super::view`]: the
//! poses, `/tf`, the path, the GNSS fix, command, errors, state, timing, input ages, power, remote),
//! built from the same cycle records, and the drivers channel, which the main thread takes from
//! the drivers' own status ([`super::driver_watch`]), so a recording opens in Foxglove with the
//! live view's layout. Runs on the non-RT thread only: the loop hands over its records as before
//! and does no extra work.

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use obqac_ipc::config::{ConfigError, Validate};
use serde::{Deserialize, Serialize};

use super::telemetry::CycleRecord;
use super::view;

/// The smallest `recorder.max_file_mb`.
pub const MIN_FILE_MB: f64 = 1.0;

/// `[recorder]`: where and how the daemon records its cycles. All keys are restart-only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// Directory of the recordings (created when missing).
    pub dir: PathBuf,
    /// Record at all.
    pub enabled: bool,
    /// A file is closed and the next one begun beyond this size, MiB.
    pub max_file_mb: f64,
    /// Also write a CSV file of the cycle records beside each MCAP file.
    pub csv: bool,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self { dir: PathBuf::from("/var/lib/obqac/runs"), enabled: true, max_file_mb: 256.0, csv: false }
    }
}

impl Validate for RecorderConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        // A file holds the configuration and ~1 kB per cycle: below 1 MiB it would rotate every
        // few seconds (every cycle for a tiny value), flooding the directory.
        RECORDER_KEYS.number("max_file_mb", self.max_file_mb)?;
        if self.dir.as_os_str().is_empty() {
            return Err(ConfigError::invalid("recorder.dir", "\"\"", "must be a directory path"));
        }
        Ok(())
    }
}

/// A recording problem.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// File system.
    #[error("{path}: {source}")]
    Io {
        /// File or directory.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// MCAP encoding or decoding.
    #[error("{path}: MCAP: {reason}")]
    Mcap {
        /// File.
        path: PathBuf,
        /// The library's message.
        reason: String,
    },
    /// A message is not the JSON the recorder writes.
    #[error("{path}: bad record: {reason}")]
    Json {
        /// File.
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
}

impl RecorderError {
    /// The OS error number behind the error, when there is one (full disk, read-only directory).
    pub fn os_error(&self) -> Option<i32> {
        match self {
            Self::Io { source, .. } => raw_os_error(source),
            Self::Mcap { .. } | Self::Json { .. } => None,
        }
    }
}

/// The OS error number of an I/O error, also when a writer layer wrapped the OS error in an error
/// of its own (mcap writes message headers through binrw and wraps binrw's error in an I/O error).
fn raw_os_error(e: &std::io::Error) -> Option<i32> {
    let mut e: &(dyn std::error::Error + 'static) = e;
    loop {
        if let Some(io) = e.downcast_ref::<std::io::Error>() {
            if let Some(n) = io.raw_os_error() {
                return Some(n);
            }
            e = io.get_ref()?;
        } else if let Some(binrw::Error::Io(io)) = e.downcast_ref::<binrw::Error>() {
            e = io;
        } else {
            e = e.source()?;
        }
    }
}

/// Topic of the cycle records.
pub const CYCLE_TOPIC: &str = "/obqac/cycle";
/// Topic of the events.
pub const EVENT_TOPIC: &str = "/obqac/event";
/// Name of the metadata record holding the configuration.
pub const CONFIG_METADATA: &str = "config";

const VEC4: &str = r#"{"type":"array","items":{"type":["number","null"]},"minItems":4,"maxItems":4}"#;

fn cycle_schema() -> String {
    let ints = [
        "cycle",
        "t_grid_ns",
        "t_wake_ns",
        "t_pub_ns",
        "lateness_ns",
        "compute_ns",
        "state",
        "hold_causes",
        "flags",
        "generation",
        "ref_index",
        "overruns",
        "missed_cycles",
        "remote_buttons",
    ];
    let vecs = ["pose", "anchor", "reference", "reference_next", "u_prev", "u_ctrl", "u", "slack"];
    let mut props: Vec<String> = ints.iter().map(|k| format!(r#""{k}":{{"type":"integer"}}"#)).collect();
    props.extend(vecs.iter().map(|k| format!(r#""{k}":{VEC4}"#)));
    props.push(r#""power_w":{"type":["number","null"]}"#.to_string());
    for k in ["input_age_ns", "input_seq"] {
        props.push(format!(r#""{k}":{{"type":"array","items":{{"type":"integer"}}}}"#));
    }
    format!(r#"{{"title":"obqac.CycleRecord","type":"object","properties":{{{}}}}}"#, props.join(","))
}

const EVENT_SCHEMA: &str = r#"{"title":"obqac.Event","type":"object","properties":{"cycle":{"type":"integer"},"kind":{"type":"string"},"text":{"type":"string"}}}"#;

/// One event as recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// Cycle.
    pub cycle: u64,
    /// Kind (`state`, `ctl`, `deadline`, `missed`, `reload`, ...).
    pub kind: String,
    /// Human-readable description.
    pub text: String,
}

struct OpenFile {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    csv: Option<BufWriter<File>>,
    cycle_channel: u16,
    event_channel: u16,
    /// The view's channels by topic.
    view_channels: Vec<(&'static str, u16)>,
    /// The path was written into this file for this (generation, anchor).
    path_written: Option<(u64, [u64; 4])>,
    /// Sequence number of the last GNSS fix written.
    fix_seq: Option<u64>,
    bytes: u64,
    sequence: u32,
}

impl OpenFile {
    fn view_channel(&self, topic: &str) -> Option<u16> {
        self.view_channels.iter().find(|(t, _)| *t == topic).map(|(_, id)| *id)
    }
}

/// Writes recordings; rotates by size.
pub struct Recorder {
    cfg: RecorderConfig,
    stem: String,
    index: u32,
    file: Option<OpenFile>,
    config: (u64, String),
    /// The unanchored reference of the recorded configuration (None when it cannot be built).
    reference: Option<obqac_core::path::Reference>,
    files: Vec<PathBuf>,
}

/// The unanchored reference of a recorded configuration, for the path channel.
fn reference_of(toml: &str) -> Option<obqac_core::path::Reference> {
    let file = obqac_ipc::ConfigFile::parse(toml, "recording").ok()?;
    let cfg = super::prepared::DaemonConfig::from_file(&file).ok()?;
    cfg.setup.path.reference(cfg.controller().period_s, 1).ok()
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecorderError + '_ {
    move |source| RecorderError::Io { path: path.to_path_buf(), source }
}

fn mcap_err(path: &Path) -> impl FnOnce(mcap::McapError) -> RecorderError + '_ {
    move |e| match e {
        // keep the OS error (a full disk, a read-only directory) so that it can be reported
        mcap::McapError::Io(source) => RecorderError::Io { path: path.to_path_buf(), source },
        // records written straight to the file go through binrw, which wraps the OS error
        mcap::McapError::Parse(binrw::Error::Io(source)) => {
            RecorderError::Io { path: path.to_path_buf(), source }
        }
        e => RecorderError::Mcap { path: path.to_path_buf(), reason: e.to_string() },
    }
}

const CSV_HEADER: &str = "cycle,t_grid_ns,t_wake_ns,t_pub_ns,lateness_ns,compute_ns,state,hold_causes,flags,\
generation,ref_index,theta,x,y,z,ref_theta,ref_x,ref_y,ref_z,u_omega,u_vx,u_vy,u_vz,\
gnss_age_ns,imu_age_ns,robot_age_ns,overruns,missed_cycles\n";

impl Recorder {
    /// Starts a recording in `cfg.dir` named after the current time and `tag`.
    pub fn create(
        cfg: &RecorderConfig,
        tag: &str,
        generation: u64,
        config_toml: &str,
    ) -> Result<Self, RecorderError> {
        std::fs::create_dir_all(&cfg.dir).map_err(io_err(&cfg.dir))?;
        let secs =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
        let mut r = Self {
            cfg: cfg.clone(),
            stem: format!("{tag}-{}-{}", civil_time(secs), std::process::id()),
            index: 0,
            file: None,
            config: (generation, config_toml.to_string()),
            reference: reference_of(config_toml),
            files: Vec::new(),
        };
        r.open_next()?;
        Ok(r)
    }

    /// Files written so far (the last one is open).
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    fn open_next(&mut self) -> Result<(), RecorderError> {
        self.close()?;
        let path = self.cfg.dir.join(format!("{}-{:03}.mcap", self.stem, self.index));
        self.index += 1;
        let f = File::create(&path).map_err(io_err(&path))?;
        let mut mcap = mcap::WriteOptions::new()
            .compression(None)
            .use_chunks(false)
            .profile("")
            .create(BufWriter::new(f))
            .map_err(mcap_err(&path))?;
        let cycle_schema = mcap
            .add_schema("obqac.CycleRecord", "jsonschema", cycle_schema().as_bytes())
            .map_err(mcap_err(&path))?;
        let event_schema =
            mcap.add_schema("obqac.Event", "jsonschema", EVENT_SCHEMA.as_bytes()).map_err(mcap_err(&path))?;
        let none = BTreeMap::new();
        let cycle_channel =
            mcap.add_channel(cycle_schema, CYCLE_TOPIC, "json", &none).map_err(mcap_err(&path))?;
        let event_channel =
            mcap.add_channel(event_schema, EVENT_TOPIC, "json", &none).map_err(mcap_err(&path))?;
        // The schemas are written twice (before their channel's first message, and in the
        // summary): counted towards the file's size with the records' framing.
        let mut schema_bytes = 2 * (self::cycle_schema().len() + EVENT_SCHEMA.len() + 2 * 64) as u64;
        let mut view_channels = Vec::new();
        for spec in view::channels() {
            schema_bytes += 2
                * (spec.schema.name.len() + spec.schema.encoding.len() + spec.schema.data.len() + 64) as u64;
            let schema = mcap
                .add_schema(&spec.schema.name, &spec.schema.encoding, &spec.schema.data)
                .map_err(mcap_err(&path))?;
            let id = mcap.add_channel(schema, spec.topic, &spec.encoding, &none).map_err(mcap_err(&path))?;
            view_channels.push((spec.topic, id));
        }
        let csv = if self.cfg.csv {
            let csv_path = path.with_extension("csv");
            let mut w = BufWriter::new(File::create(&csv_path).map_err(io_err(&csv_path))?);
            w.write_all(CSV_HEADER.as_bytes()).map_err(io_err(&csv_path))?;
            Some(w)
        } else {
            None
        };
        self.files.push(path.clone());
        self.file = Some(OpenFile {
            path,
            mcap,
            csv,
            cycle_channel,
            event_channel,
            view_channels,
            path_written: None,
            fix_seq: None,
            bytes: schema_bytes,
            sequence: 0,
        });
        let (generation, toml) = self.config.clone();
        self.write_config(generation, &toml)
    }

    fn write_config(&mut self, generation: u64, toml: &str) -> Result<(), RecorderError> {
        let Some(f) = self.file.as_mut() else { return Ok(()) };
        let metadata = BTreeMap::from([
            ("generation".to_string(), generation.to_string()),
            ("toml".to_string(), toml.to_string()),
        ]);
        f.mcap
            .write_metadata(&mcap::records::Metadata { name: CONFIG_METADATA.into(), metadata })
            .map_err(mcap_err(&f.path))?;
        f.bytes += toml.len() as u64 + 64;
        Ok(())
    }

    /// Records a new configuration generation (after a reload).
    pub fn config(&mut self, generation: u64, toml: &str) -> Result<(), RecorderError> {
        self.config = (generation, toml.to_string());
        self.reference = reference_of(toml);
        self.write_config(generation, toml)
    }

    fn message(
        &mut self,
        channel: impl Fn(&OpenFile) -> Option<u16>,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), RecorderError> {
        let max = (self.cfg.max_file_mb * 1024.0 * 1024.0) as u64;
        if self.file.as_ref().is_some_and(|f| f.bytes >= max) {
            self.open_next()?;
        }
        let Some(f) = self.file.as_mut() else { return Ok(()) };
        let Some(channel_id) = channel(f) else { return Ok(()) };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: f.sequence,
            log_time,
            publish_time: log_time,
        };
        f.sequence = f.sequence.wrapping_add(1);
        f.mcap.write_to_known_channel(&header, data).map_err(mcap_err(&f.path))?;
        f.bytes += data.len() as u64 + 31;
        Ok(())
    }

    /// Records one cycle.
    pub fn cycle(&mut self, r: &CycleRecord) -> Result<(), RecorderError> {
        let json = serde_json::to_vec(r).expect("a CycleRecord always serialises");
        self.message(|f| Some(f.cycle_channel), r.t_wake_ns, &json)?;
        self.view(r)?;
        if let Some(f) = self.file.as_mut()
            && let Some(csv) = f.csv.as_mut()
        {
            let v = |a: &[f64; 4]| a.map(|x| x.to_string()).join(",");
            let line = format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                r.cycle,
                r.t_grid_ns,
                r.t_wake_ns,
                r.t_pub_ns,
                r.lateness_ns,
                r.compute_ns,
                r.state,
                r.hold_causes,
                r.flags,
                r.generation,
                r.ref_index,
                v(&r.pose),
                v(&r.reference),
                v(&r.u),
                r.input_age_ns[0],
                r.input_age_ns[1],
                r.input_age_ns[2],
                r.overruns,
                r.missed_cycles,
            );
            csv.write_all(line.as_bytes()).map_err(io_err(&f.path))?;
        }
        Ok(())
    }

    /// Records one event.
    pub fn event(&mut self, t_ns: u64, e: &EventRecord) -> Result<(), RecorderError> {
        let json = serde_json::to_vec(e).expect("an EventRecord always serialises");
        self.message(|f| Some(f.event_channel), t_ns, &json)
    }

    /// The Foxglove view of one cycle, stamped with the cycle's wake-up time (the recording's
    /// clock); the path once per file and whenever the generation or the anchor changes, the GNSS
    /// fix whenever a new one was used.
    fn view(&mut self, r: &CycleRecord) -> Result<(), RecorderError> {
        let t = r.t_wake_ns;
        let path_key = (r.generation, r.anchor.map(f64::to_bits));
        if self.file.as_ref().is_some_and(|f| f.path_written != Some(path_key))
            && let Some(reference) = &self.reference
        {
            let anchored = r.anchor.iter().all(|x| x.is_finite()).then_some(r.anchor);
            let msg = view::path_message(&view::path_points(reference, anchored), t);
            self.view_message(&msg, t)?;
            if let Some(f) = self.file.as_mut() {
                f.path_written = Some(path_key);
            }
        }
        for msg in view::cycle_messages(&r.into(), t) {
            self.view_message(&msg, t)?;
        }
        let fix_seq = r.input_seq[0];
        if self.file.as_ref().is_some_and(|f| f.fix_seq != Some(fix_seq))
            && let Some(msg) = view::fix_message(&recorded_fix(r), t)
        {
            self.view_message(&msg, t)?;
            if let Some(f) = self.file.as_mut() {
                f.fix_seq = Some(fix_seq);
            }
        }
        Ok(())
    }

    /// Records one message of a view channel (the drivers channel comes this way: the cycle
    /// records do not carry the drivers' status).
    pub fn view_message(&mut self, msg: &view::Message, log_time: u64) -> Result<(), RecorderError> {
        self.message(|f| f.view_channel(msg.topic), log_time, &msg.data)
    }

    /// Flushes buffered data to the file (the summary is written by [`Self::close`]).
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        if let Some(f) = self.file.as_mut() {
            f.mcap.flush().map_err(mcap_err(&f.path))?;
            if let Some(csv) = f.csv.as_mut() {
                csv.flush().map_err(io_err(&f.path))?;
            }
        }
        Ok(())
    }

    /// Finishes the open file (summary, footer).
    pub fn close(&mut self) -> Result<(), RecorderError> {
        if let Some(mut f) = self.file.take() {
            f.mcap.finish().map_err(mcap_err(&f.path))?;
            if let Some(mut csv) = f.csv.take() {
                csv.flush().map_err(io_err(&f.path))?;
            }
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The fix a cycle used, as far as the record keeps it (position and GST sigmas).
fn recorded_fix(r: &CycleRecord) -> obqac_ipc::GnssFix {
    let [lat, lon, h] = r.gnss_llh;
    let has_gst = r.gnss_sigma_enu.iter().all(|s| s.is_finite());
    obqac_ipc::GnssFix {
        seq: r.input_seq[0],
        lat_deg: lat,
        lon_deg: lon,
        alt_msl_m: h,
        geoid_sep_m: 0.0,
        sigma_enu: r.gnss_sigma_enu,
        flags: if has_gst { obqac_ipc::GnssFix::FLAG_HAS_GST } else { 0 },
        ..obqac_ipc::GnssFix::default()
    }
}

/// `YYYYmmdd-HHMMSS` (UTC) of Unix seconds.
fn civil_time(secs: u64) -> String {
    let (y, m, d) = obqac_core::time::civil_from_days((secs / 86_400) as i64);
    let rem = secs % 86_400;
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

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

/// The declared keys of `[recorder]`.
pub const RECORDER_KEYS: Keys = Keys {
    section: "recorder",
    keys: &[
        key(
            "dir",
            Some("\"/var/lib/obqac/runs\""),
            Allowed::Rule("a non-empty path"),
            Apply::Restart,
            "Where and how obqac-controller records its cycles (MCAP)",
        ),
        key("enabled", Some("true"), Allowed::Bool, Apply::Restart, "Record at all"),
        key(
            "max_file_mb",
            Some("256.0"),
            Allowed::closed(MIN_FILE_MB, 1e6),
            Apply::Restart,
            "A file is closed and the next one begun beyond this size, MiB",
        ),
        key(
            "csv",
            Some("false"),
            Allowed::Bool,
            Apply::Restart,
            "Also write a CSV file of the cycle records beside each MCAP file",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_os_error_inside_an_mcap_error_keeps_its_number() {
        let efbig = || std::io::Error::from_raw_os_error(libc::EFBIG);
        let path = Path::new("/x.mcap");
        // as mcap's writer wraps a failed message header write
        let wrapped = || std::io::Error::other(binrw::Error::Io(efbig()));
        for e in [
            mcap::McapError::Io(efbig()),
            mcap::McapError::Parse(binrw::Error::Io(efbig())),
            mcap::McapError::Io(wrapped()),
        ] {
            assert_eq!(mcap_err(path)(e).os_error(), Some(libc::EFBIG));
        }
        assert_eq!(mcap_err(path)(mcap::McapError::TooManyChannels).os_error(), None);
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("obqac_rec_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn record(cycle: u64) -> CycleRecord {
        CycleRecord {
            cycle,
            t_wake_ns: 1_000 + cycle,
            pose: [0.1 * cycle as f64, 1.0 / 3.0, f64::NAN, 0.29],
            u: [1e-17, -0.25, 0.0, 0.0],
            input_age_ns: [u64::MAX, 5, 6],
            ..CycleRecord::default()
        }
    }

    #[test]
    fn write_read_round_trip_with_config_and_events() {
        let dir = tmp("rt");
        let cfg = RecorderConfig { dir: dir.clone(), csv: true, ..RecorderConfig::default() };
        let mut r = Recorder::create(&cfg, "run", 1, "[controller]\nperiod_s = 0.05\n").unwrap();
        for c in 0..50 {
            r.cycle(&record(c)).unwrap();
        }
        r.event(5, &EventRecord { cycle: 3, kind: "state".into(), text: "idle -> tracking".into() }).unwrap();
        r.config(2, "[obqac]\nk = 0.9\n").unwrap();
        r.cycle(&record(50)).unwrap();
        r.close().unwrap();
        let files = r.files().to_vec();
        assert_eq!(files.len(), 1);
        let back = read(&files[0]).unwrap();
        assert!(!back.truncated);
        assert_eq!(back.cycles.len(), 51);
        for (i, c) in back.cycles.iter().enumerate() {
            let want = record(i as u64);
            assert_eq!(c.cycle, want.cycle);
            assert_eq!(c.input_age_ns, want.input_age_ns);
            for j in 0..4 {
                assert_eq!(c.pose[j].to_bits(), want.pose[j].to_bits());
                assert_eq!(c.u[j].to_bits(), want.u[j].to_bits());
            }
        }
        assert_eq!(back.events[0].text, "idle -> tracking");
        assert_eq!(back.config(1), Some("[controller]\nperiod_s = 0.05\n"));
        assert_eq!(back.config(2), Some("[obqac]\nk = 0.9\n"));
        let csv = std::fs::read_to_string(files[0].with_extension("csv")).unwrap();
        assert_eq!(csv.lines().count(), 52);
        let header_cols = csv.lines().next().unwrap().split(',').count();
        assert!(csv.lines().all(|l| l.split(',').count() == header_cols), "{csv}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn rotation_by_size_repeats_the_config() {
        let dir = tmp("rot");
        let cfg = RecorderConfig { dir: dir.clone(), max_file_mb: 0.05, ..RecorderConfig::default() };
        let mut r = Recorder::create(&cfg, "run", 3, "cfg").unwrap();
        for c in 0..400 {
            r.cycle(&record(c)).unwrap();
        }
        r.close().unwrap();
        let files = r.files().to_vec();
        assert!(files.len() >= 3, "{files:?}");
        let mut total = 0;
        for f in &files {
            assert!(std::fs::metadata(f).unwrap().len() < 80 * 1024, "{f:?} too big");
            let rec = read(f).unwrap();
            assert_eq!(rec.config(3), Some("cfg"));
            total += rec.cycles.len();
        }
        assert_eq!(total, 400);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_cut_short_is_read_up_to_the_cut() {
        let dir = tmp("cut");
        let cfg = RecorderConfig { dir: dir.clone(), ..RecorderConfig::default() };
        let mut r = Recorder::create(&cfg, "run", 1, "cfg").unwrap();
        for c in 0..20 {
            r.cycle(&record(c)).unwrap();
        }
        r.flush().unwrap();
        let path = r.files()[0].clone();
        std::mem::forget(r);
        let bytes = std::fs::read(&path).unwrap();
        // Cut inside the last cycle record (the view's messages of that cycle follow it).
        let last = b"{\"cycle\":19,\"t_grid_ns\"";
        let at = bytes.windows(last.len()).rposition(|w| w == last).unwrap();
        std::fs::write(&path, &bytes[..at + 10]).unwrap();
        let back = read(&path).unwrap();
        assert!(back.truncated);
        assert_eq!(back.cycles.len(), 19);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_live_views_channels_are_recorded_with_its_schemas() {
        use foxglove::Decode;
        let dir = tmp("view");
        let cfg = RecorderConfig { dir: dir.clone(), ..RecorderConfig::default() };
        let toml = "[path]\nkind = \"circle\"\n";
        let mut r = Recorder::create(&cfg, "run", 1, toml).unwrap();
        for c in 0..10 {
            let mut rec = record(c);
            rec.pose = [0.5, 1.0 + c as f64, 2.0, 0.29];
            rec.reference = [0.5, 1.0, 2.0, 0.29];
            rec.gnss_llh = [47.3769, 8.5417, 408.0];
            rec.gnss_sigma_enu = [0.01, 0.01, 0.02];
            rec.input_seq = [c / 2, c, c];
            r.cycle(&rec).unwrap();
        }
        r.close().unwrap();
        let bytes = std::fs::read(&r.files()[0]).unwrap();
        let (mut schemas, mut topics) = (BTreeMap::new(), BTreeMap::new());
        let mut count: BTreeMap<String, usize> = BTreeMap::new();
        let mut xs = vec![];
        for rec in mcap::read::LinearReader::new(&bytes).unwrap() {
            match rec.unwrap() {
                mcap::records::Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, data.into_owned()));
                }
                mcap::records::Record::Channel(c) => {
                    topics.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                }
                mcap::records::Record::Message { header, data } => {
                    let topic = &topics[&header.channel_id].0;
                    *count.entry(topic.clone()).or_default() += 1;
                    if topic == view::POSE {
                        let p = foxglove::messages::PoseInFrame::decode(&*data).unwrap();
                        xs.push(p.pose.unwrap().position.unwrap().x);
                    }
                }
                _ => {}
            }
        }
        for spec in view::channels() {
            let (_, schema_id, encoding) =
                topics.values().find(|(t, ..)| t == spec.topic).unwrap_or_else(|| panic!("{}", spec.topic));
            assert_eq!(encoding, &spec.encoding);
            assert_eq!(
                schemas[schema_id],
                (spec.schema.name.clone(), spec.schema.data.to_vec()),
                "{}",
                spec.topic
            );
        }
        assert_eq!(xs, (0..10).map(|c| 1.0 + c as f64).collect::<Vec<_>>());
        assert_eq!(count[view::PATH], 1, "the path once per file and anchor");
        assert_eq!(count[view::FIX], 5, "the fix once per new fix: {count:?}");
        assert_eq!(count[CYCLE_TOPIC], 10);
        // report and replay read the cycle records as before
        assert_eq!(read(&r.files()[0]).unwrap().cycles.len(), 10);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_drivers_channel_is_recorded_beside_the_cycles() {
        let dir = tmp("drivers");
        let cfg = RecorderConfig { dir: dir.clone(), ..RecorderConfig::default() };
        let mut r = Recorder::create(&cfg, "run", 1, "cfg").unwrap();
        let now = 10_000_000_000;
        let gnss = obqac_ipc::DriverStatus {
            t_ns: now - 500_000_000,
            seq: 7,
            frames_ok: 120,
            port_open: 1,
            ..Default::default()
        };
        let fix =
            obqac_ipc::GnssFix { t_rx_ns: now - 20_000_000, quality: 4, sats: 17, ..Default::default() };
        let mut drivers = view::Drivers { gnss: Some(gnss), fix: Some(fix), ..Default::default() };
        drivers.robot_seen(obqac_ipc::RobotState { seq: 3, packets_received: 99, ..Default::default() }, now);
        r.cycle(&record(0)).unwrap();
        r.view_message(&view::drivers_message(&drivers, now), now).unwrap();
        // 4 s later the GNSS driver's status is stale: not alive.
        r.view_message(&view::drivers_message(&drivers, now + 4_000_000_000), now + 4_000_000_000).unwrap();
        r.close().unwrap();
        let got: Vec<(u64, serde_json::Value)> = read_channel(&r.files()[0], view::DRIVERS)
            .unwrap()
            .into_iter()
            .map(|(t, data)| (t, serde_json::from_slice(&data).unwrap()))
            .collect();
        assert_eq!(got.len(), 2);
        let (t, d) = &got[0];
        assert_eq!(*t, now);
        assert_eq!(d["gnss"]["alive"], true);
        assert_eq!(d["gnss"]["port_open"], 1);
        assert_eq!(d["gnss"]["frames_ok"], 120);
        assert_eq!(d["gnss"]["fix_quality"], 4);
        assert_eq!(d["gnss"]["fix_sats"], 17);
        assert!((d["gnss"]["status_age_s"].as_f64().unwrap() - 0.5).abs() < 1e-9);
        assert_eq!(d["imu"], serde_json::Value::Null, "no IMU status seen");
        assert_eq!(d["robot"]["alive"], true);
        assert_eq!(d["robot"]["packets_received"], 99);
        assert_eq!(got[1].1["gnss"]["alive"], false);
        assert_eq!(got[1].1["robot"]["alive"], false);
        // report and replay read the cycle records as before
        assert_eq!(read(&r.files()[0]).unwrap().cycles.len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn civil_time_of_known_instants() {
        assert_eq!(civil_time(0), "19700101-000000");
        assert_eq!(civil_time(1_700_000_000), "20231114-221320");
    }
}
