//! Writing recordings: one MCAP file after the other (rotated by size), each with the
//! configuration, the cycle records, the events and the live view's channels, and a CSV beside it
//! when asked.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use obqac_core::geo::Datum;
use obqac_core::path::Reference;

use super::config::RecorderConfig;
use super::schema::{
    CONFIG_METADATA, CSV_HEADER, CYCLE_TOPIC, EVENT_SCHEMA, EVENT_TOPIC, EventRecord, csv_line, cycle_schema,
};
use super::{RecorderError, io_err, mcap_err};
use crate::telemetry::CycleRecord;
use crate::view;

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
    /// The unanchored reference of the recorded configuration, for the path channel (None: not
    /// given, no path written).
    reference: Option<Reference>,
    /// The site's datum, for the route in latitude/longitude (None: not recorded).
    datum: Option<Datum>,
    files: Vec<PathBuf>,
}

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
            reference: None,
            datum: None,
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

    /// Records a new configuration generation (after a reload); its path comes with
    /// [`Self::set_reference`].
    pub fn config(&mut self, generation: u64, toml: &str) -> Result<(), RecorderError> {
        self.config = (generation, toml.to_string());
        self.write_config(generation, toml)
    }

    /// The unanchored reference of the recorded configuration: the path channel draws it. Taken
    /// from the configuration the loop runs, so the recording shows the path the loop tracks.
    pub fn set_reference(&mut self, reference: Reference) {
        self.reference = Some(reference);
    }

    /// The site's datum, so the path is also recorded in latitude/longitude for the Map panel
    /// (fixed for the process's life, as the drivers' datum is).
    pub fn set_datum(&mut self, datum: Datum) {
        self.datum = Some(datum);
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
            let line = csv_line(r);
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
            let points = view::path_points(reference, anchored);
            let route = self.datum.and_then(|d| view::route_message(&points, &d));
            self.view_message(&view::path_message(&points, t), t)?;
            if let Some(msg) = route {
                self.view_message(&msg, t)?;
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_time_of_known_instants() {
        assert_eq!(civil_time(0), "19700101-000000");
        assert_eq!(civil_time(1_700_000_000), "20231114-221320");
    }
}
