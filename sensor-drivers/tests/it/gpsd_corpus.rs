//! The gpsd regression corpus (`../shared/testdata/gpsd`): real receiver logs and gpsd's decoded
//! output. Our framer must accept exactly the sentences gpsd accepted (so bad-checksum, doubled-`$`,
//! merged and garbage lines are rejected without losing their neighbours), and every GGA fix gpsd
//! reports must match ours in latitude, longitude (1e-9 deg), MSL altitude and fix status.

use std::path::{Path, PathBuf};

use obqac_sensors::framing::Reject;
use obqac_sensors::geodesy::Datum;
use obqac_sensors::gps::{Gate, GpsDecoder, GpsEvent};

fn corpus_dir() -> Option<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/testdata/gpsd"));
    if dir.is_dir() {
        Some(dir.to_path_buf())
    } else {
        // CI has the corpus beside the clone: there a missing corpus is a failure, not a pass.
        assert!(std::env::var_os("CI").is_none(), "gpsd corpus missing at {} under CI", dir.display());
        println!("SKIP: gpsd corpus not found at {} (it is not part of a user's clone)", dir.display());
        None
    }
}

/// gpsd's `status` for a GGA quality (`include/gps.h`): 3 = RTK fixed (q 4), 4 = RTK float (q 5).
fn gpsd_status(quality: u8) -> i64 {
    match quality {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 9,
        4 => 3,
        5 => 4,
        6 => 5,
        8 => 8,
        _ => -1,
    }
}

#[derive(Debug)]
struct OurFix {
    quality: u8,
    lat: f64,
    lon: f64,
    alt_msl: f64,
    valid: bool,
}

struct Decoded {
    /// Every frame whose checksum held, in order (GGA ones carry the fix).
    accepted: Vec<(String, Option<OurFix>)>,
    rejected: Vec<Reject>,
}

fn decode_log(data: &[u8]) -> Decoded {
    // gpsfake drops the `#` comment header lines; so do we (one of them quotes a sentence).
    let mut stream = Vec::new();
    for line in data.split_inclusive(|&b| b == b'\n') {
        if !line.starts_with(b"#") {
            stream.extend_from_slice(line);
        }
    }
    let gate = Gate { min_quality: 1, max_correction_age_s: 3600.0, require_correction_age: false };
    let mut dec = GpsDecoder::with(gate, Datum { lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0 }, 1.5);
    let mut out = Decoded { accepted: vec![], rejected: vec![] };
    // Feed in uneven chunks so sentences straddle reads.
    let sizes = [1usize, 7, 64, 3, 200, 17, 90];
    let (mut at, mut k) = (0, 0);
    while at < stream.len() {
        let n = sizes[k % sizes.len()].min(stream.len() - at);
        k += 1;
        dec.push_events(&stream[at..at + n], k as u64, |ev| match ev {
            GpsEvent::Fix(f, line) => out.accepted.push((
                String::from_utf8_lossy(line).into_owned(),
                Some(OurFix {
                    quality: f.quality,
                    lat: f.lat_deg,
                    lon: f.lon_deg,
                    alt_msl: f.alt_msl_m,
                    valid: f.position_valid(),
                }),
            )),
            GpsEvent::Sentence(_, line) => {
                out.accepted.push((String::from_utf8_lossy(line).into_owned(), None))
            }
            // Checksum held but fields did not: gpsd still lists such sentences.
            GpsEvent::Rejected(Reject::Syntax, line) => {
                out.accepted.push((String::from_utf8_lossy(line).into_owned(), None))
            }
            GpsEvent::Rejected(why, _) => out.rejected.push(why),
        });
        at += n;
    }
    out
}

struct Tpv {
    status: i64,
    lat: f64,
    lon: f64,
    alt_msl: Option<f64>,
}

/// The `.chk`: the sentences gpsd accepted, each with the first TPV carrying a position that gpsd
/// emitted after it and before the next sentence of the same epoch's GGA.
fn read_chk(text: &str) -> (Vec<String>, Vec<(usize, Tpv)>) {
    let mut sentences = vec![];
    let mut gga_tpv = vec![];
    let mut open_gga: Option<usize> = None;
    for line in text.lines() {
        if line.starts_with('{') {
            let v: serde_json::Value = serde_json::from_str(line).expect("chk JSON");
            if v["class"] == "TPV"
                && v.get("lat").is_some()
                && let Some(i) = open_gga.take()
            {
                let mode = v["mode"].as_i64().unwrap_or(0);
                let status =
                    v.get("status").and_then(|s| s.as_i64()).unwrap_or(if mode >= 2 { 1 } else { 0 });
                gga_tpv.push((
                    i,
                    Tpv {
                        status,
                        lat: v["lat"].as_f64().unwrap(),
                        lon: v["lon"].as_f64().unwrap(),
                        alt_msl: v.get("altMSL").and_then(|a| a.as_f64()),
                    },
                ));
            }
        } else if let Some(p) = line.rfind('$') {
            let s = &line[p..];
            if s.len() > 6 && &s[3..6] == "GGA" {
                open_gga = Some(sentences.len());
            }
            sentences.push(s.to_string());
        }
    }
    (sentences, gga_tpv)
}

/// Rejections our framer must make per log (an independent scan of the logs finds the same;
/// the cold-boot log includes two checksum-valid GSAs run into the next sentence without a line
/// end, which gpsd rejects too).
const EXPECTED_REJECTS: &[(&str, usize)] = &[
    ("firefly-II.log", 23),
    ("gp-320fw-2019-04-07-coldboot.log", 46),
    ("hemi.log", 0),
    ("nmea-rtk.log", 0),
    ("st-teseo-liv4f.log", 331),
    ("triton400.log", 1),
];

#[test]
fn every_gga_fix_matches_gpsd_and_bad_lines_lose_no_neighbours() {
    let Some(dir) = corpus_dir() else { return };
    let mut logs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "log"))
        .collect();
    logs.sort();
    assert!(!logs.is_empty(), "no .log files in {}", dir.display());
    let (mut compared, mut rtk_fixed) = (0, 0);
    for log in &logs {
        let name = log.file_name().unwrap().to_string_lossy().into_owned();
        let chk =
            std::fs::read(log.with_extension("log.chk")).unwrap_or_else(|_| panic!("{name}.chk missing"));
        let (gpsd_sentences, gga_tpv) = read_chk(&String::from_utf8_lossy(&chk));
        let ours = decode_log(&std::fs::read(log).unwrap());

        let our_sentences: Vec<&str> = ours.accepted.iter().map(|(s, _)| s.as_str()).collect();
        assert_eq!(
            our_sentences.len(),
            gpsd_sentences.len(),
            "{name}: accepted sentence count differs from gpsd's"
        );
        for (i, (a, b)) in our_sentences.iter().zip(&gpsd_sentences).enumerate() {
            assert_eq!(a, b, "{name}: sentence #{i} differs");
        }
        if let Some((_, n)) = EXPECTED_REJECTS.iter().find(|(f, _)| *f == name) {
            assert_eq!(ours.rejected.len(), *n, "{name}: rejected frames {:?}", ours.rejected);
        }

        for (i, tpv) in &gga_tpv {
            let (line, fix) = &ours.accepted[*i];
            let fix = fix.as_ref().unwrap_or_else(|| panic!("{name}: GGA {line} produced no fix"));
            assert!((fix.lat - tpv.lat).abs() <= 1e-9, "{name}: {line}: lat {} vs gpsd {}", fix.lat, tpv.lat);
            assert!((fix.lon - tpv.lon).abs() <= 1e-9, "{name}: {line}: lon {} vs gpsd {}", fix.lon, tpv.lon);
            assert_eq!(gpsd_status(fix.quality), tpv.status, "{name}: {line}: status");
            if let Some(alt) = tpv.alt_msl {
                assert!((fix.alt_msl - alt).abs() < 1e-3, "{name}: {line}: altMSL {} vs {alt}", fix.alt_msl);
            }
            assert!(fix.valid, "{name}: {line}: a fix gpsd reports must pass a min_quality=1 gate");
            compared += 1;
            rtk_fixed += (fix.quality == 4) as usize;
        }
        println!(
            "{name}: {} sentences, {} GGA fixes compared, {} rejected",
            gpsd_sentences.len(),
            gga_tpv.len(),
            ours.rejected.len()
        );
    }
    assert!(compared >= 140, "only {compared} GGA fixes compared");
    assert!(rtk_fixed >= 18, "only {rtk_fixed} RTK-fixed GGAs compared");
}

#[test]
fn no_fix_gga_never_yields_a_position() {
    let Some(dir) = corpus_dir() else { return };
    // hemi.log starts with 194 quality-0 GGAs with empty fields; firefly-II has GGAs with an
    // empty quality whose checksums are wrong anyway.
    let ours = decode_log(&std::fs::read(dir.join("hemi.log")).unwrap());
    let no_fix: Vec<_> =
        ours.accepted.iter().filter_map(|(_, f)| f.as_ref()).filter(|f| f.quality == 0).collect();
    assert!(no_fix.len() > 100);
    assert!(no_fix.iter().all(|f| !f.valid && f.lat.is_nan()));
}
