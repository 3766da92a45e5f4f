//! Teach and repeat through the whole stack: while the daemon drives the fake Go1 round the field
//! circle, `obqac path record` listens to the GPS and IMU drivers and writes the route; afterwards
//! `obqac path from-recording` makes one from the controller's MCAP. Both must lie on the circle
//! (within 5 cm), in latitude/longitude about the stack's datum. Then `obqac demo --route` tracks
//! the taught route.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use obqac::stack::DEMO_DATUM;
use obqac_core::geo::{Datum, load_route};
use obqac_core::sim::Scenario;

/// The field circle: centre and radius (`Scenario::FieldCircle`).
const CENTRE: [f64; 2] = [5.5, 4.5];
const RADIUS_M: f64 = 2.0;

fn datum() -> Datum {
    Datum { lat_deg: DEMO_DATUM[0], lon_deg: DEMO_DATUM[1], height_m: DEMO_DATUM[2] }
}

/// The largest distance of the route's points from the circle, m, and their number.
fn off_circle(route: &Path) -> (f64, usize) {
    let r = load_route(route).unwrap_or_else(|e| panic!("{e}"));
    let d = datum();
    let off = |[e, n]: [f64; 2]| ((e - CENTRE[0]).hypot(n - CENTRE[1]) - RADIUS_M).abs();
    let points: Vec<[f64; 2]> = r.points.iter().map(|p| d.to_east_north(*p)).collect();
    let (i, worst) =
        points.iter().map(|p| off(*p)).enumerate().fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    eprintln!("{}: worst {worst:.4} m at point {i} of {} ({:.2?})", route.display(), points.len(), points[i]);
    (worst, r.points.len())
}

fn tool() -> PathBuf {
    obqac::stack::test_binary("obqac")
}

fn mcap_in(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir.join("recordings"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .expect("a recording")
}

#[test]
fn a_route_taught_on_the_circle_lies_on_it_from_the_drivers_and_from_the_recording() {
    let _one = common::shared();
    // Start on the path (a 5 mm spread), so the recording holds the circle and no approach; at
    // 0.25 m/s the start from rest (the reference leaves at speed, the robot accelerates at
    // 0.25 m/s^2 and then catches up across the arc) stays within a few centimetres of the circle.
    let on_path = "[sim]\nstart_sigma_m = 0.005\n[path]\nspeed_mps = 0.25\n\
                   [controller]\nmax_lateness_s = 0.05\nbudget_s = 0.05\n";
    let mut h = common::launch("teach", Scenario::FieldCircle, &[on_path], 5);
    h.start_tracking();
    h.wait_for(Duration::from_secs(20), "the robot walking on the circle", |o| {
        o.records.len() > 60 && o.records[o.records.len() - 20..].iter().all(|r| r.pos_err() < 0.03)
    });
    let dir = h.stack.spec.run_dir.clone();
    let taught = dir.join("taught.geojson");
    let mut record = Command::new(tool())
        .args(["path", "record", "--config"])
        .arg(&h.stack.config_path)
        .args(["--duration", "20", "--out"])
        .arg(&taught)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = record.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(40), "obqac path record did not end");
        h.run_for(Duration::from_millis(100));
    };
    let out = record.wait_with_output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(status.success(), "{text}");
    let (worst, n) = off_circle(&taught);
    eprintln!("record: {n} points, {worst:.4} m off the circle");
    // 20 s at 0.25 m/s: 5 m, a point every 0.25 m.
    assert!((15..=24).contains(&n), "{n} points\n{text}");
    assert!(worst < 0.05, "the taught route is {worst} m off the circle");

    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "{bad:?}");
    let repeated = dir.join("repeated.geojson");
    let out = Command::new(tool())
        .args(["path", "from-recording"])
        .arg(mcap_in(&dir))
        .arg("--out")
        .arg(&repeated)
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    let (worst, n) = off_circle(&repeated);
    eprintln!("from-recording: {n} points, {worst:.4} m off the circle");
    assert!(n >= 20 && worst < 0.05, "{n} points, {worst} m off the circle\n{text}");

    // Repeat it: the demo on the taught route (its datum the route's first point).
    let demo_dir = dir.join("demo");
    let out = Command::new(tool())
        .args(["demo", "--no-build", "--duration", "8", "--route"])
        .arg(&repeated)
        .arg("--out")
        .arg(&demo_dir)
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    assert!(text.contains("repeated.geojson"), "{text}");
}

#[test]
fn nothing_recorded_writes_no_file() {
    // No drivers run on this prefix: the recording ends empty and writes nothing.
    let dir = std::env::temp_dir().join(format!("obqac-teach-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let prefix = format!("t_teach_empty_{}", std::process::id());
    let _guard = obqac_ipc::cleanup::PrefixGuard::new(&prefix);
    let config = dir.join("c.toml");
    std::fs::write(&config, format!("[ipc]\nprefix = \"{prefix}\"\n")).unwrap();
    let out_file = dir.join("none.geojson");
    let out = Command::new(tool())
        .args(["path", "record", "--duration", "0.5", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out_file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("nothing recorded") && !out_file.exists(), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
