//! Exit statuses of the sensor binaries: a bad configuration (unknown key, value out of range,
//! unreadable file, bad command-line override) exits with status 2 and one line naming the key,
//! never a backtrace, even with `RUST_BACKTRACE=1`; other failures keep status 1.

use std::path::Path;
use std::process::Command;

const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");
const FAKE: &str = env!("CARGO_BIN_EXE_obqac-fake-sensors");

struct Outcome {
    code: Option<i32>,
    stderr: String,
}

fn run(exe: &str, args: &[&str]) -> Outcome {
    let out = Command::new(exe)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .env("RUST_LOG", "info")
        .output()
        .unwrap_or_else(|e| panic!("running {exe}: {e}"));
    Outcome { code: out.status.code(), stderr: String::from_utf8_lossy(&out.stderr).into_owned() }
}

fn assert_config_error(exe: &str, args: &[&str], names: &[&str]) {
    let o = run(exe, args);
    let name = Path::new(exe).file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(o.code, Some(2), "{name} {args:?}: exit status\n{}", o.stderr);
    for n in names {
        assert!(o.stderr.contains(n), "{name} {args:?}: the message must name {n}:\n{}", o.stderr);
    }
    assert!(
        !o.stderr.to_lowercase().contains("stack backtrace"),
        "{name} {args:?}: backtrace:\n{}",
        o.stderr
    );
    assert!(!o.stderr.contains("panicked"), "{name} {args:?}:\n{}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{name} {args:?}: one message line, got:\n{}", o.stderr);
    assert!(lines[0].starts_with(&format!("{name}: ")), "{name}: {}", lines[0]);
}

#[test]
fn bad_configurations_exit_2_naming_the_key_without_a_backtrace() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let rec = write("empty.rec", "");
    let unknown_gps = write("unknown_gps.toml", "[gps]\nbaudrate = 9600\n");
    let unknown_imu = write("unknown_imu.toml", "[imu]\naccept_ascii_without_crc = true\n");
    let unknown_fake = write("unknown_fake.toml", "[fake_sensors]\ngps_rate = 5.0\n");
    let unknown_gps2 = write("unknown_gps2.toml", "[ipc]\nprefix = \"x\"\n[gps]\ngeoid = 1\n");
    let range_baud = write("range_baud.toml", "[gps]\nbaud = 5\n");
    let range_imu = write("range_imu.toml", "[imu]\nbinary_rate_divisor = 0\n");
    let range_fake = write("range_fake.toml", "[fake_sensors]\ngps_rate_hz = 500.0\n");
    let wrong_type = write("type.toml", "[imu]\naccept_ascii_without_checksum = \"yes\"\n");
    let section = write("section.toml", "[gsp]\nbaud = 9600\n");
    let missing = dir.path().join("does-not-exist.toml");
    let missing = missing.to_str().unwrap();
    let ok = write("ok.toml", "[ipc]\nprefix = \"t_sens_exit\"\n");

    for (exe, args, names) in [
        // Unknown keys.
        (GPS, vec!["--config", &unknown_gps, "--replay", &rec], vec!["baudrate"]),
        (IMU, vec!["--config", &unknown_imu, "--replay", &rec], vec!["accept_ascii_without_crc"]),
        (FAKE, vec!["--config", &unknown_fake, "--duration", "0"], vec!["gps_rate"]),
        (GPS, vec!["--config", &unknown_gps2, "--replay", &rec], vec!["geoid"]),
        // Out of range.
        (GPS, vec!["--config", &range_baud, "--replay", &rec], vec!["gps.baud"]),
        (IMU, vec!["--config", &range_imu, "--replay", &rec], vec!["imu.binary_rate_divisor"]),
        (FAKE, vec!["--config", &range_fake, "--duration", "0"], vec!["fake_sensors.gps_rate_hz"]),
        // Wrong type, unknown section (every binary checks the file's sections).
        (IMU, vec!["--config", &wrong_type, "--replay", &rec], vec!["accept_ascii_without_checksum"]),
        (FAKE, vec!["--config", &wrong_type, "--duration", "0"], vec!["accept_ascii_without_checksum"]),
        (GPS, vec!["--config", &section, "--replay", &rec], vec!["[gsp]"]),
        // Unreadable file.
        (GPS, vec!["--config", missing, "--replay", &rec], vec![missing]),
        (IMU, vec!["--config", missing, "--replay", &rec], vec![missing]),
        (FAKE, vec!["--config", missing, "--duration", "0"], vec![missing]),
        // Command-line overrides that make the configuration invalid.
        (GPS, vec!["--config", &ok, "--replay", &rec, "--baud", "5"], vec!["gps.baud"]),
        (GPS, vec!["--config", &ok, "--replay", &rec, "--min-quality", "6"], vec!["gps.min_quality"]),
        (GPS, vec!["--config", &ok, "--replay", &rec, "--datum", "95,0"], vec!["gps.datum_lat_deg"]),
        (
            IMU,
            vec!["--config", &ok, "--replay", &rec, "--mount-yaw-offset", "7"],
            vec!["imu.mount_yaw_offset_rad"],
        ),
        (IMU, vec!["--config", &ok, "--replay", &rec, "--baud", "0"], vec!["imu.baud"]),
    ] {
        assert_config_error(exe, &args, &names);
    }
}

#[test]
fn bad_command_line_values_exit_2() {
    // clap's own usage errors already exit 2; durations must be finite and not negative.
    for (exe, args) in [
        (GPS, vec!["--exit-after=-1"]),
        (IMU, vec!["--exit-after", "nan"]),
        (FAKE, vec!["--duration", "inf"]),
        (GPS, vec!["--min-quality", "300"]),
        (IMU, vec!["--no-such-flag"]),
        (FAKE, vec!["--gps-link", ""]),
        (FAKE, vec!["--trajectory", "spiral"]),
    ] {
        let o = run(exe, &args);
        assert_eq!(o.code, Some(2), "{exe} {args:?}:\n{}", o.stderr);
        assert!(!o.stderr.to_lowercase().contains("stack backtrace"), "{}", o.stderr);
    }
}

#[test]
fn other_failures_keep_status_1_without_a_backtrace() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-recording.nmea");
    for exe in [GPS, IMU] {
        let o = run(exe, &["--replay", missing.to_str().unwrap()]);
        assert_eq!(o.code, Some(1), "{exe}:\n{}", o.stderr);
        assert!(o.stderr.contains("no-recording.nmea"), "{}", o.stderr);
        assert!(!o.stderr.to_lowercase().contains("stack backtrace"), "{}", o.stderr);
    }
}
