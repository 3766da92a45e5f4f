//! Each serial device: it exists, the service's user may read and write it, bytes arrive at the configured
//! baud, and the expected protocol is recognised: NMEA sentences (talkers and types) with the
//! GNSS fix quality against `gps.min_quality` on the GPS port, VectorNav frames and their rate on
//! the IMU port. Doctor only listens (it never configures the IMU).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use obqac_ipc::ConfigFile;
use obqac_sensors::config::{GpsConfig, ImuConfig};
use obqac_sensors::framing::Step;
use obqac_sensors::nmea::{self, Sentence};
use obqac_sensors::serial::{ReadOutcome, SerialLink};
use obqac_sensors::vectornav;

use super::{Check, Users, service_user};

/// Bytes kept from a port while listening.
const MAX_BYTES: usize = 256 * 1024;

/// The device's path exists (else the failing check, and nothing more is checked), and whether
/// the service's user may read and write it: its own line, `NAME access`, naming the user checked.
fn access(name: &str, key: &str, path: &Path, unit: &str, users: &Users) -> Result<Check, Check> {
    if std::fs::metadata(path).is_err() {
        return Err(Check::fail(
            name,
            format!("{} does not exist", path.display()),
            format!("plug the device in, check its udev link, or set {key}"),
        ));
    }
    let line = format!("{name} access");
    let who = match users.of(unit, &line) {
        Ok(w) => w,
        Err(c) => return Ok(c),
    };
    Ok(match service_user::denied(&who, path) {
        None => Check::ok(&line, format!("{}: {} may read and write it", path.display(), who.describe())),
        Some(why) => Check::fail(
            &line,
            format!("{} is not readable and writable by {}: {why}", path.display(), who.describe()),
            format!(
                "add {} to the device's group (usually dialout: SupplementaryGroups= of {unit}), as systemd/install.sh does",
                who.account.name
            ),
        ),
    })
}

/// Listens on `path` at `baud` for `timeout`: the bytes and how long it took.
fn listen(path: &Path, baud: u32, timeout: Duration) -> Result<(Vec<u8>, Duration), String> {
    let backoff = obqac_sensors::config::Backoff { min_s: 0.05, max_s: 0.2 };
    let mut link = SerialLink::new(path, baud, backoff);
    let t0 = Instant::now();
    let mut bytes = Vec::new();
    let mut buf = [0u8; 4096];
    while t0.elapsed() < timeout && bytes.len() < MAX_BYTES {
        link.poll_open();
        if !link.is_open() {
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        if let ReadOutcome::Data(n) = link.read(&mut buf) {
            bytes.extend_from_slice(&buf[..n.min(buf.len())]);
        }
    }
    if link.open_count == 0 {
        return Err(format!("{} could not be opened at {baud} baud", path.display()));
    }
    Ok((bytes, t0.elapsed()))
}

/// Frames of `bytes` with `extract`: (valid frames as byte ranges, rejected frames).
fn frames(bytes: &[u8], extract: impl Fn(&[u8]) -> Step) -> (Vec<(usize, usize)>, usize) {
    let (mut at, mut ok, mut bad) = (0usize, vec![], 0usize);
    while at < bytes.len() {
        match extract(&bytes[at..]) {
            Step::Frame { start, end, consumed } => {
                ok.push((at + start, at + end));
                at += consumed.max(1);
            }
            Step::Reject { consumed, .. } => {
                bad += 1;
                at += consumed.max(1);
            }
            Step::Skip { consumed, .. } => at += consumed.max(1),
            Step::NeedMore { .. } => break,
        }
    }
    (ok, bad)
}

fn no_bytes(name: &str, path: &Path, baud: u32, t: Duration, key: &str) -> Check {
    Check::fail(
        name,
        format!("no byte from {} in {:.1} s at {baud} baud", path.display(), t.as_secs_f64()),
        format!("check the device's power, cable and output configuration, and {key}"),
    )
}

/// The GPS port: NMEA sentences, then the fix quality against `gps.min_quality`.
fn gps(cfg: &GpsConfig, timeout: Duration, users: &Users) -> Vec<Check> {
    match access("gps device", "gps.device", &cfg.device, "obqac-gps.service", users) {
        Ok(access) => std::iter::once(access).chain(gps_stream(cfg, timeout)).collect(),
        Err(c) => vec![c],
    }
}

/// What arrives on the GPS port (doctor opens it itself).
fn gps_stream(cfg: &GpsConfig, timeout: Duration) -> Vec<Check> {
    const NAME: &str = "gps device";
    let (bytes, t) = match listen(&cfg.device, cfg.baud, timeout) {
        Ok(x) => x,
        Err(e) => return vec![Check::fail(NAME, e, "check gps.device and gps.baud")],
    };
    if bytes.is_empty() {
        return vec![no_bytes(NAME, &cfg.device, cfg.baud, t, "gps.baud")];
    }
    let (ok, bad) = frames(&bytes, nmea::frame::extract);
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    let mut quality = None;
    for (a, b) in &ok {
        let Some((body, _)) = nmea::frame::split_sentence(&bytes[*a..*b]) else { continue };
        let tag: String = body.iter().take_while(|c| **c != b',').map(|c| *c as char).collect();
        *kinds.entry(tag).or_default() += 1;
        if let Ok(Sentence::Gga(g)) = nmea::parse(body) {
            quality = Some(g.quality.unwrap_or(0));
        }
    }
    if ok.is_empty() {
        return vec![Check::fail(
            NAME,
            format!("{} bytes but no NMEA sentence with a valid checksum ({bad} rejected)", bytes.len()),
            format!(
                "wrong baud (gps.baud = {}) or not an NMEA stream: check the receiver's port settings",
                cfg.baud
            ),
        )];
    }
    let seen: Vec<String> = kinds.iter().map(|(k, n)| format!("{k} x{n}")).collect();
    let mut out = vec![Check::ok(
        NAME,
        format!(
            "{} at {} baud: {} sentences ({bad} rejected): {}",
            cfg.device.display(),
            cfg.baud,
            ok.len(),
            seen.join(", ")
        ),
    )];
    out.push(match quality {
        None => Check::fail(
            "gnss fix",
            "no GGA sentence seen",
            "enable GGA output on the receiver (the driver needs it)",
        ),
        Some(q) if obqac_core::gnss::passes(q, cfg.min_quality) => {
            Check::ok("gnss fix", format!("GGA quality {q}, meets gps.min_quality = {}", cfg.min_quality))
        }
        Some(q) => Check::warn(
            "gnss fix",
            format!("GGA quality {q}, below gps.min_quality = {} (the controller holds)", cfg.min_quality),
            "wait for RTK fixed: check the corrections link, the base station and the sky view",
        ),
    });
    out
}

/// The IMU port: VectorNav binary packets or ASCII messages, and their rate.
fn imu(cfg: &ImuConfig, timeout: Duration, users: &Users) -> Vec<Check> {
    match access("imu device", "imu.device", &cfg.device, "obqac-imu.service", users) {
        Ok(access) => std::iter::once(access).chain(imu_stream(cfg, timeout)).collect(),
        Err(c) => vec![c],
    }
}

/// What arrives on the IMU port (doctor opens it itself).
fn imu_stream(cfg: &ImuConfig, timeout: Duration) -> Vec<Check> {
    const NAME: &str = "imu device";
    let (bytes, t) = match listen(&cfg.device, cfg.baud, timeout) {
        Ok(x) => x,
        Err(e) => return vec![Check::fail(NAME, e, "check imu.device and imu.baud")],
    };
    if bytes.is_empty() {
        return vec![no_bytes(NAME, &cfg.device, cfg.baud, t, "imu.baud")];
    }
    let (ok, bad) = frames(&bytes, vectornav::frame::extract);
    if ok.is_empty() {
        return vec![Check::fail(
            NAME,
            format!("{} bytes but no VectorNav frame with a valid checksum ({bad} rejected)", bytes.len()),
            format!(
                "wrong baud (imu.baud = {}) or not a VectorNav: check the sensor's serial settings",
                cfg.baud
            ),
        )];
    }
    let binary = ok
        .iter()
        .filter(|(a, b)| vectornav::frame::kind(&bytes[*a..*b]) == vectornav::frame::Kind::Binary)
        .count();
    let rate = ok.len() as f64 / t.as_secs_f64();
    vec![Check::ok(
        NAME,
        format!(
            "{} at {} baud: {} VectorNav frames ({binary} binary, {} ASCII, {bad} rejected), {rate:.0} Hz",
            cfg.device.display(),
            cfg.baud,
            ok.len(),
            ok.len() - binary
        ),
    )]
}

/// The serial checks of both drivers.
pub fn checks(file: &ConfigFile, timeout: Duration, users: &Users) -> Vec<Check> {
    let mut out = match GpsConfig::from_file(file) {
        Ok(c) => gps(&c, timeout, users),
        Err(e) => vec![Check::fail("gps device", e.to_string(), "fix [gps]")],
    };
    out.extend(match file.section::<ImuConfig>("imu") {
        Ok(c) => imu(&c, timeout, users),
        Err(e) => vec![Check::fail("imu device", e.to_string(), "fix [imu]")],
    });
    out
}
