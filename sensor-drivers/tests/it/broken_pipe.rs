//! `--json` output whose reader goes away (`obqac-gps --replay F --json | head -1`): the drivers
//! stop at the next failed write and exit 0 without a panic, instead of running on (a paced
//! replay or a live port would otherwise run for as long as its input lasts).

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use obqac_sensors::fake::output::{self, Epoch, ImuOut};
use obqac_sensors::geodesy::Datum;
use obqac_sensors::vectornav::binary::common as fields;

const GPS: &str = env!("CARGO_BIN_EXE_obqac-gps");
const IMU: &str = env!("CARGO_BIN_EXE_obqac-imu");

/// Kills the child if the test fails before it exited.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn gps_recording(path: &Path, epochs: usize) {
    let datum = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
    let mut bytes = vec![];
    for i in 0..epochs {
        let e = Epoch::rtk_fixed_at(i, datum.to_geodetic([0.01 * i as f64, 0.0, 0.0]));
        output::rmc(&e, &mut bytes);
        output::gga(&e, &mut bytes);
    }
    std::fs::write(path, bytes).unwrap();
}

fn imu_recording(path: &Path, n: usize, period_s: f64) {
    let mut bytes = vec![];
    for i in 0..n {
        let m = ImuOut::at_rest_at(i, period_s);
        let f =
            fields::TIME_STARTUP | fields::YPR | fields::ANGULAR_RATE | fields::ACCEL | fields::INS_STATUS;
        output::vn_binary(&m, f, &mut bytes);
    }
    std::fs::write(path, bytes).unwrap();
}

/// Runs `exe args`, reads one line of its stdout, closes the pipe and waits for the exit.
fn read_one_line_then_close(exe: &str, args: &[&str], stderr_path: &Path, limit: Duration) -> (i32, String) {
    let child = Command::new(exe)
        .args(args)
        .env("RUST_LOG", "info")
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(stderr_path).unwrap())
        .spawn()
        .unwrap();
    let mut guard = Guard(child);
    let mut stdout = BufReader::new(guard.0.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.starts_with('{'), "{exe}: first line {first:?}");
    drop(stdout); // the reader goes away, like `head -1`
    let t = Instant::now();
    let status = loop {
        if let Some(s) = guard.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t.elapsed() < limit,
            "{exe} {args:?} still running {limit:?} after its stdout was closed:\n{}",
            std::fs::read_to_string(stderr_path).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stderr = String::new();
    std::fs::File::open(stderr_path).unwrap().read_to_string(&mut stderr).unwrap();
    (status.code().unwrap_or(-1), stderr)
}

fn assert_quiet(exe: &str, code: i32, stderr: &str) {
    assert_eq!(code, 0, "{exe}: exit status after the reader went away:\n{stderr}");
    assert!(!stderr.contains("panicked"), "{exe}: {stderr}");
    assert!(!stderr.contains("ERROR"), "{exe}: a closed stdout is no error: {stderr}");
}

#[test]
fn a_paced_replay_stops_when_its_reader_goes_away() {
    let dir = tempfile::tempdir().unwrap();
    let gps = dir.path().join("gps.nmea");
    gps_recording(&gps, 300); // 30 s of receiver time
    let imu = dir.path().join("imu.vn");
    imu_recording(&imu, 3000, 0.01); // 30 s of sensor time
    let limit = Duration::from_secs(12);
    for (exe, rec) in [(GPS, &gps), (IMU, &imu)] {
        let args = ["--replay", rec.to_str().unwrap(), "--json", "--realtime", "--datum", "47.3,8.5,400"];
        let args = if exe == GPS { &args[..] } else { &args[..4] };
        let (code, stderr) = read_one_line_then_close(exe, args, &dir.path().join("stderr.log"), limit);
        assert_quiet(exe, code, &stderr);
    }
}

#[test]
fn a_fast_replay_with_a_latency_report_ends_quietly_on_a_closed_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let gps = dir.path().join("gps.nmea");
    gps_recording(&gps, 3000); // ~1.3 MB of JSON: far more than a pipe holds
    let imu = dir.path().join("imu.vn");
    imu_recording(&imu, 5000, 0.01);
    for (exe, rec) in [(GPS, &gps), (IMU, &imu)] {
        let args = ["--replay", rec.to_str().unwrap(), "--json", "--latency-report"];
        let (code, stderr) =
            read_one_line_then_close(exe, &args, &dir.path().join("stderr.log"), Duration::from_secs(30));
        assert_quiet(exe, code, &stderr);
        assert!(
            stderr.contains("receive-to-publish latency"),
            "{exe}: the report still goes to stderr: {stderr}"
        );
    }
}
