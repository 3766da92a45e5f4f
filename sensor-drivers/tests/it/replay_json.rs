//! `--replay FILE --json` of both drivers, as users debug recorded logs: on the gpsd corpus and on
//! recordings generated here (so the test also runs where the corpus is missing), plus
//! `--realtime` pacing.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use crate::common::Stack;
use obqac_sensors::fake::output::{self, Epoch, ImuOut};
use obqac_sensors::geodesy::Datum;
use obqac_sensors::vectornav::binary::common as fields;
use serde_json::Value;

const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");

fn run_json(exe: &str, args: &[&str]) -> Vec<Value> {
    let out = Command::new(exe).args(args).env("RUST_LOG", "warn").output().unwrap();
    assert!(out.status.success(), "{exe} {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect()
}

#[test]
fn gps_replay_of_the_trimble_rtk_log() {
    let log = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/testdata/gpsd/nmea-rtk.log"));
    if !log.exists() {
        // CI has the corpus beside the clone: there a missing log is a failure, not a pass.
        assert!(std::env::var_os("CI").is_none(), "{} missing under CI", log.display());
        println!("SKIP: {} not found (the gpsd corpus is not part of a user's clone)", log.display());
        return;
    }
    let st = Stack::new("replay_rtk", "[gps]\nmax_correction_age_s = 10.0\nmin_quality = 4\n");
    let cfg = st.config.to_str().unwrap();
    let lines = run_json(
        GPS,
        &["--config", cfg, "--replay", log.to_str().unwrap(), "--json", "--datum", "41.575,-93.75,250"],
    );
    assert_eq!(lines.len(), 122, "one line per GGA");
    for key in ["time", "lat", "lon", "alt_msl", "quality", "sats", "hdop", "age", "east", "north", "up"] {
        assert!(lines.iter().all(|l| l.get(key).is_some()), "missing {key}");
    }
    let first = &lines[0];
    assert!((first["lat"].as_f64().unwrap() - 41.574965910).abs() < 1e-9);
    assert_eq!(
        (first["quality"].as_u64(), first["sats"].as_u64(), first["hdop"].as_f64()),
        (Some(2), Some(10), Some(0.9))
    );
    assert_eq!(first["age"].as_f64(), Some(6.6));
    assert!(first["time"].is_null(), "no RMC date before the first GGA");
    assert_eq!(lines[1]["time"].as_str(), Some("2020-03-18T13:28:19.700Z"));
    // ENU about the --datum, from lat/lon/ellipsoidal height.
    let d = Datum { lat_deg: 41.575, lon_deg: -93.75, height_m: 250.0 };
    for l in &lines {
        let h = l["alt_msl"].as_f64().unwrap() + l["geoid_sep"].as_f64().unwrap();
        let enu = d.to_enu(l["lat"].as_f64().unwrap(), l["lon"].as_f64().unwrap(), h);
        assert!(
            (l["east"].as_f64().unwrap() - enu[0]).abs() < 1e-6
                && (l["up"].as_f64().unwrap() - enu[2]).abs() < 1e-6
        );
    }
    // The gate: quality 2 is below min_quality 4, the RTK-fixed part passes.
    let q4: Vec<&Value> = lines.iter().filter(|l| l["quality"] == 4).collect();
    assert_eq!(q4.len(), 18);
    assert!(
        q4.iter().all(|l| l["valid"] == true)
            && lines.iter().filter(|l| l["quality"] == 2).all(|l| l["valid"] == false)
    );
}

fn recorded_gps(path: &Path, epochs: usize, garbage: bool) -> Datum {
    let datum = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
    let mut bytes = vec![];
    for i in 0..epochs {
        let lla = datum.to_geodetic([i as f64, 2.0 * i as f64, 0.25]);
        let e = Epoch::rtk_fixed_at(i, lla);
        output::rmc(&e, &mut bytes);
        if garbage {
            bytes.extend_from_slice(b"\x00\xff$GPGGA,12\xfa$$GNGSA*00\r\n$GNGGA,1*77\r\n");
        }
        output::gst(&e, &mut bytes);
        output::gga(&e, &mut bytes);
    }
    std::fs::write(path, bytes).unwrap();
    datum
}

#[test]
fn gps_replay_of_a_generated_recording_with_garbage() {
    let st = Stack::new(
        "replay_gen",
        "[gps]\ndatum_lat_deg = 47.3\ndatum_lon_deg = 8.5\ndatum_height_m = 400.0\n",
    );
    let rec = st.path("gps.nmea");
    recorded_gps(&rec, 10, true);
    let lines = run_json(
        GPS,
        &["--config", st.config.to_str().unwrap(), "--replay", rec.to_str().unwrap(), "--json"],
    );
    assert_eq!(lines.len(), 10, "every epoch survives the garbage between them");
    for (i, l) in lines.iter().enumerate() {
        assert!((l["east"].as_f64().unwrap() - i as f64).abs() < 1e-4, "{l}");
        assert!((l["north"].as_f64().unwrap() - 2.0 * i as f64).abs() < 1e-4);
        assert!((l["up"].as_f64().unwrap() - 0.25).abs() < 2e-3);
        assert_eq!(
            (l["valid"].as_bool(), l["station"].as_u64(), l["age"].as_f64()),
            (Some(true), Some(12), Some(0.8))
        );
        assert_eq!(l["sigma_u"].as_f64(), Some(0.02));
        assert_eq!(l["time"].as_str().unwrap()[..10], *"2026-03-14");
    }
}

fn recorded_imu(path: &Path, n: usize, period_s: f64) {
    let mut bytes = vec![];
    for i in 0..n {
        let m = ImuOut {
            ins_status: 0x8086,
            gps_time: (1000.0 + i as f64 * period_s, 2400),
            ..ImuOut::at_rest_at(i, period_s)
        };
        let f =
            fields::TIME_STARTUP | fields::YPR | fields::ANGULAR_RATE | fields::ACCEL | fields::INS_STATUS;
        output::vn_binary(&m, f, &mut bytes);
        if i % 3 == 0 {
            output::vnins(&m, &mut bytes);
            bytes.extend_from_slice(b"\xfa\x81garbage");
        }
    }
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn imu_replay_of_binary_and_ascii() {
    let st = Stack::new("replay_imu", "");
    let rec = st.path("imu.vn");
    recorded_imu(&rec, 9, 0.01);
    let lines = run_json(
        IMU,
        &["--config", st.config.to_str().unwrap(), "--replay", rec.to_str().unwrap(), "--json"],
    );
    assert_eq!(lines.len(), 12, "9 binary + 3 $VNINS");
    for key in ["sensor_time", "yaw_ned_deg", "pitch_deg", "roll_deg", "heading_enu_rad", "gyro", "status"] {
        assert!(lines.iter().all(|l| l.get(key).is_some()), "missing {key}");
    }
    let bin: Vec<&Value> = lines.iter().filter(|l| l["source"] == "binary").collect();
    assert_eq!(bin.len(), 9);
    let b = bin[0];
    assert!((b["sensor_time"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert!((b["yaw_ned_deg"].as_f64().unwrap() + 120.0).abs() < 1e-4);
    assert!((b["heading_enu_rad"].as_f64().unwrap().to_degrees() + 150.0).abs() < 1e-4);
    assert!((b["pitch_flu_rad"].as_f64().unwrap().to_degrees() + 5.0).abs() < 1e-4);
    let g: Vec<f64> = b["gyro"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(
        (g[0] - 0.01).abs() < 1e-6 && (g[1] + 0.02).abs() < 1e-6 && (g[2] + 0.3).abs() < 1e-6,
        "FRD -> FLU: {g:?}"
    );
    assert_eq!(b["status"].as_u64(), Some(0x0006), "reserved bit 15 masked");
    let ins = lines.iter().find(|l| l["source"] == "vnins").unwrap();
    assert!(ins["sensor_time"].is_null() && ins["gps_tow"].as_f64() == Some(1000.0) && ins["gyro"].is_null());
}

#[test]
fn realtime_replay_is_paced_by_the_sensor_clock() {
    let st = Stack::new("replay_rt", "[gps]\ndatum_lat_deg = 47.3\ndatum_lon_deg = 8.5\n");
    let imu_rec = st.path("imu.vn");
    recorded_imu(&imu_rec, 31, 0.01); // 0.3 s of sensor time
    let gps_rec = st.path("gps.nmea");
    recorded_gps(&gps_rec, 4, false); // 0.3 s of UTC time
    let cfg = st.config.to_str().unwrap();
    for (exe, rec, n) in [(IMU, &imu_rec, 42), (GPS, &gps_rec, 4)] {
        let fast = Instant::now();
        assert_eq!(run_json(exe, &["--config", cfg, "--replay", rec.to_str().unwrap(), "--json"]).len(), n);
        let fast = fast.elapsed().as_secs_f64();
        let t = Instant::now();
        let lines =
            run_json(exe, &["--config", cfg, "--replay", rec.to_str().unwrap(), "--json", "--realtime"]);
        let paced = t.elapsed().as_secs_f64();
        assert_eq!(lines.len(), n);
        assert!(paced >= 0.29, "{exe}: realtime replay took {paced} s");
        assert!(paced < fast + 1.5, "{exe}: {paced} s");
    }
}
