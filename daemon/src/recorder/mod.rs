//! The recorder: every cycle record (and every event) of the loop into MCAP files with JSON
//! schemas, optionally CSV beside them, with size-based rotation. Each file starts with the
//! effective configuration as a `config` metadata record, so a file on its own can be reported and
//! replayed. Beside the records it writes the live view's Foxglove channels ([`super::view`]: the
//! poses, `/tf`, the path, the GNSS fix, command, errors, state, timing, input ages, power, remote),
//! built from the same cycle records, and the drivers channel, which the main thread takes from
//! the drivers' own status ([`super::driver_watch`]), so a recording opens in Foxglove with the
//! live view's layout. Runs on the non-RT thread only: the loop hands over its records as before
//! and does no extra work.

mod config;
mod reader;
mod schema;
mod writer;

pub use config::{MIN_FILE_MB, RECORDER_KEYS, RecorderConfig};
pub use reader::{Recording, read, read_channel};
pub use schema::{CONFIG_METADATA, CYCLE_TOPIC, EVENT_TOPIC, EventRecord};
pub use writer::Recorder;

use std::path::{Path, PathBuf};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::CycleRecord;
    use crate::view;
    use std::collections::BTreeMap;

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
        let circle =
            obqac_core::path::PathConfig { kind: obqac_core::path::PathKind::Circle, ..Default::default() };
        let reference = circle.reference(0.05, 1).unwrap();
        // The records' anchor is finite: the path (and the route) are drawn anchored at it.
        let start = view::path_points(&reference, Some(record(0).anchor))[0];
        r.set_reference(reference);
        let datum = obqac_core::geo::Datum { lat_deg: 47.3769, lon_deg: 8.5417, height_m: 408.0 };
        r.set_datum(datum);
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
        let mut route = None;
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
                    if topic == view::ROUTE {
                        route = Some(foxglove::messages::GeoJson::decode(&*data).unwrap().geojson);
                    }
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
        assert_eq!(count[view::ROUTE], 1, "the route with the path");
        // The route's first point is the drawn path's first point.
        let route: serde_json::Value = serde_json::from_str(&route.unwrap()).unwrap();
        let first = &route["features"][0]["geometry"]["coordinates"][0];
        let (lon, lat) = (first[0].as_f64().unwrap(), first[1].as_f64().unwrap());
        let [e, n, _] = datum.to_enu(lat, lon, datum.height_m);
        assert!((e - start[0]).abs() < 1e-6 && (n - start[1]).abs() < 1e-6, "{e}, {n} vs {start:?}");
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
}
