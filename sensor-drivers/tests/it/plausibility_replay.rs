//! Physically implausible values and unchecked ASCII lines, through the binaries' public
//! interface (`--replay FILE --json`): the driver keeps running, never reports such a sample as a
//! valid position or attitude, counts it, and still decodes the good samples around it.

use std::path::{Path, PathBuf};
use std::process::Command;

use obqac_sensors::nmea::frame::xor_checksum;
use obqac_sensors::vectornav::ascii::{push_with_crc, push_with_xor};
use obqac_sensors::vectornav::binary::{BinaryPacket, common, encode_common};
use serde_json::Value;

const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");

struct Run {
    lines: Vec<Value>,
    stderr: String,
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn replay(exe: &str, config: &Path, rec: &Path, extra: &[&str]) -> Run {
    let out = Command::new(exe)
        .arg("--config")
        .arg(config)
        .arg("--replay")
        .arg(rec)
        .arg("--json")
        .args(extra)
        .env("RUST_LOG", "info")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{exe}: {:?}\n{stderr}", out.status);
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    Run { lines, stderr }
}

fn nmea(body: &str) -> String {
    format!("${body}*{:02X}\r\n", xor_checksum(body.as_bytes()))
}

fn config(dir: &Path, extra: &str) -> PathBuf {
    let text = format!("[ipc]\nprefix = \"t_sens_plaus_{}\"\n{extra}", std::process::id());
    write(dir, "config.toml", text.as_bytes())
}

#[test]
fn gps_implausible_heights_are_never_valid_and_the_driver_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        config(dir.path(), "[gps]\ndatum_lat_deg = 41.575\ndatum_lon_deg = -93.75\ndatum_height_m = 250\n");
    let fix = |t: &str, hdop: &str, alt: &str, sep: &str| {
        nmea(&format!("GNGGA,{t},4134.50180205,N,09345.03586649,W,4,19,{hdop},{alt},M,{sep},M,1.0,0002"))
    };
    let text = [
        fix("133859.80", "0.7", "280.827", "-31.442"),
        fix("133859.90", "0.7", "280.827", "-100000000000000000"), // geoid separation -1e17 m
        fix("133900.00", "0.7", "100000000000000000", "-31.442"),  // altitude 1e17 m
        fix("133900.10", "0.7", "-6400000", "-31.442"),            // altitude -6400 km
        fix("133900.20", "0.7", "280.827", "150.0"),               // no geoid is 150 m off
        fix("133900.30", "0.7", "25000.0", "-31.442"),             // not a ground robot
        fix("133900.40", "250.0", "280.827", "-31.442"),           // HDOP beyond the field
        fix("133900.50", "0.7", "280.827", "-31.442"),
    ]
    .concat();
    let rec = write(dir.path(), "gps.nmea", text.as_bytes());
    let run = replay(GPS, &cfg, &rec, &[]);
    assert_eq!(run.lines.len(), 8, "every GGA is still published (the controller sees the epoch)");
    let (first, last) = (&run.lines[0], &run.lines[7]);
    for good in [first, last] {
        assert_eq!(good["valid"], true, "{good}");
        assert!(good["east"].as_f64().unwrap().abs() < 100.0 && good["up"].as_f64().unwrap().abs() < 10.0);
    }
    for bad in &run.lines[1..7] {
        assert_eq!(bad["valid"], false, "{bad}");
        for key in ["lat", "lon", "alt_msl", "geoid_sep", "east", "north", "up"] {
            assert!(bad[key].is_null(), "{key} must be withheld: {bad}");
        }
        assert_eq!((bad["quality"].as_u64(), bad["sats"].as_u64()), (Some(4), Some(19)));
    }
    assert!(run.stderr.contains("implausible GGA"), "{}", run.stderr);
    assert!(run.stderr.contains("implausible=6"), "counted in the summary: {}", run.stderr);
}

fn packet(fields: u16, p: &BinaryPacket) -> Vec<u8> {
    let mut v = vec![];
    encode_common(fields, p, &mut v);
    v
}

#[test]
fn imu_implausible_attitudes_are_dropped_and_the_driver_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), "");
    let fields = common::TIME_STARTUP
        | common::YPR
        | common::QUATERNION
        | common::ANGULAR_RATE
        | common::ACCEL
        | common::INS_STATUS;
    let good = BinaryPacket {
        time_startup_ns: Some(1_000_000_000),
        ypr_deg: Some([30.0, 1.0, 2.0]),
        quaternion_xyzw: Some([0.0, 0.0, 0.0, 1.0]),
        angular_rate: Some([0.0, 0.0, 0.1]),
        accel: Some([0.0, 0.0, -9.8]),
        ins_status: Some(0x0006),
        ..Default::default()
    };
    let mut bytes = packet(fields, &good);
    let bad = [
        BinaryPacket { ypr_deg: Some([1e30, 0.0, 0.0]), ..good },
        BinaryPacket { ypr_deg: Some([0.0, 500.0, 0.0]), ..good },
        BinaryPacket { ypr_deg: Some([0.0, 0.0, -1e30]), ..good },
        BinaryPacket { quaternion_xyzw: Some([0.0, 0.0, 0.0, 3.0]), ..good },
        BinaryPacket { angular_rate: Some([f32::NAN, 0.0, 0.0]), ..good },
        BinaryPacket { accel: Some([0.0, 0.0, f32::INFINITY]), ..good },
    ];
    for p in &bad {
        bytes.extend(packet(fields, p));
    }
    // Quaternion-only packets: off the unit sphere is refused, 0.4 % off is normalised.
    let q_only = common::TIME_STARTUP | common::QUATERNION;
    bytes.extend(packet(q_only, &BinaryPacket { quaternion_xyzw: Some([0.0, 0.0, 0.5, 0.5]), ..good }));
    let h = 15f32.to_radians();
    bytes.extend(packet(
        q_only,
        &BinaryPacket { quaternion_xyzw: Some([0.0, 0.0, 1.004 * h.sin(), 1.004 * h.cos()]), ..good },
    ));
    // ASCII out of range.
    push_with_xor(
        "VNYMR,+000.000,+500.000,+000.000,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551",
        &mut bytes,
    );
    push_with_xor(
        "VNQMR,+0.000000,+0.000000,+0.000000,+1.500000,+00.2000,+00.0000,+00.4500,+0.000,+0.000,-9.800,+0.000000,+0.000000,+0.000000",
        &mut bytes,
    );
    bytes.extend(packet(fields, &good));
    let rec = write(dir.path(), "imu.vn", &bytes);
    let run = replay(IMU, &cfg, &rec, &[]);
    let yaws: Vec<f64> = run.lines.iter().map(|l| l["yaw_ned_deg"].as_f64().unwrap()).collect();
    assert_eq!(run.lines.len(), 3, "only the plausible samples: {yaws:?}");
    assert!((yaws[0] - 30.0).abs() < 1e-4 && (yaws[2] - 30.0).abs() < 1e-4);
    assert!((yaws[1] - 30.0).abs() < 1e-3, "the nearly unit quaternion is normalised: {}", yaws[1]);
    for l in &run.lines {
        let h = l["heading_enu_rad"].as_f64().unwrap();
        assert!(h.abs() <= std::f64::consts::PI, "{l}");
    }
    assert!(run.stderr.contains("implausible VectorNav sample"), "{}", run.stderr);
    assert!(run.stderr.contains("implausible=9"), "counted in the summary: {}", run.stderr);
}

const YMR: &str = "VNYMR,+100.949,-007.330,+000.715,-00.0049,-00.2449,+00.5397,-01.258,-00.100,-09.701,-00.000018,+00.001122,-00.000551";

#[test]
fn imu_ascii_checksums_are_checked_and_unchecked_lines_need_the_config_key() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = vec![];
    push_with_xor(YMR, &mut bytes); // 8-bit XOR *69
    push_with_crc(YMR, &mut bytes); // CRC-16 *hhhh
    for unchecked in [format!("${YMR}*XX\r\n"), format!("${YMR}\r\n")] {
        bytes.extend_from_slice(unchecked.as_bytes());
    }
    for wrong in ["*68", "*ZZ", "*xx", "*0000", "*6"] {
        bytes.extend_from_slice(format!("${YMR}{wrong}\r\n").as_bytes());
    }
    let rec = write(dir.path(), "imu.vn", &bytes);
    let sources = |run: &Run| run.lines.iter().filter(|l| l["source"] == "vnymr").count();

    let strict = replay(IMU, &config(dir.path(), ""), &rec, &[]);
    assert_eq!(sources(&strict), 2, "only the two checksummed lines by default");
    assert!(
        strict.stderr.contains("no_checksum=2") && strict.stderr.contains("checksum=5"),
        "{}",
        strict.stderr
    );

    let off = replay(IMU, &config(dir.path(), "[imu]\naccept_ascii_without_checksum = false\n"), &rec, &[]);
    assert_eq!(sources(&off), 2);

    let lenient =
        replay(IMU, &config(dir.path(), "[imu]\naccept_ascii_without_checksum = true\n"), &rec, &[]);
    assert_eq!(sources(&lenient), 4, "with the key, lines without a checksum too; never a wrong one");
    assert!(lenient.lines.iter().all(|l| l["yaw_ned_deg"].as_f64() == Some(100.949)));
    assert!(lenient.stderr.contains("checksum=5"), "{}", lenient.stderr);
}
