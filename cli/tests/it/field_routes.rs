//! Field routes through the real `obqac` tool: `path check` on a route that fits and on one with
//! a corner too tight for the limits, `path export`/`import` round trips, every bad route file a
//! clear error naming the file, the datum from the route's start, and `sim`/`compare` on a
//! geographic route.

use std::path::{Path, PathBuf};
use std::process::Command;

use obqac_core::geo::Datum;

const DATUM: Datum = Datum { lat_deg: 47.3769, lon_deg: 8.5417, height_m: 408.0 };

use crate::scratch::Dir;

/// Runs the tool: (exit code, stdout, stderr).
fn obqac(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_obqac")).args(args).output().expect("run obqac");
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(!e.contains("panicked") && !o.contains("panicked"), "{args:?}: {e}");
    (out.status.code().unwrap_or(-1), o, e)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A GeoJSON LineString of ENU points about [`DATUM`].
fn geojson_of(enu: &[[f64; 2]]) -> String {
    let coords: Vec<String> = enu
        .iter()
        .map(|p| {
            let (lat, lon, _) = DATUM.to_geodetic([p[0], p[1], 0.0]);
            format!("[{lon:.10}, {lat:.10}]")
        })
        .collect();
    format!(r#"{{"type": "LineString", "coordinates": [{}]}}"#, coords.join(", "))
}

/// A config with a geographic route file and the datum keys of [`DATUM`] (`extra` appended).
fn geo_config(dir: &Dir, route: &Path, extra: &str) -> PathBuf {
    dir.file(
        "c.toml",
        &format!(
            "[gps]\ndatum_lat_deg = {}\ndatum_lon_deg = {}\ndatum_height_m = {}\n[path]\nkind = \"geo\"\n\
             geo_file = {:?}\n{extra}",
            DATUM.lat_deg,
            DATUM.lon_deg,
            DATUM.height_m,
            s(route)
        ),
    )
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn path_check_passes_a_route_that_fits_and_names_a_corner_too_tight() {
    let d = Dir::new("routes", "check");
    // A 20 m circle of radius 3 m as a geographic route: fits at 0.35 m/s.
    let circle: Vec<[f64; 2]> =
        (0..=360).map(|i| (i as f64).to_radians()).map(|a| [3.0 * a.cos(), 3.0 * a.sin()]).collect();
    let c = geo_config(&d, &d.file("circle.geojson", &geojson_of(&circle)), "");
    let (code, out, err) = obqac(&["path", "check", "--config", s(&c), "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let j = json(&out);
    assert_eq!(
        (j["fits"].as_bool(), j["closed"].as_bool(), j["points"].as_u64()),
        (Some(true), Some(true), Some(361))
    );
    // A polygon of 1-degree chords: the three-point radius over 0.5 m is within a few percent.
    assert!((j["min_turn_radius_m"].as_f64().unwrap() - 3.0).abs() < 0.1, "{j}");
    assert!((j["length_m"].as_f64().unwrap() - 6.0 * std::f64::consts::PI).abs() < 0.01, "{j}");
    assert!((j["lap_time_s"].as_f64().unwrap() - 6.0 * std::f64::consts::PI / 0.35).abs() < 0.1, "{j}");
    let lat = j["bbox_lat_lon_deg"][0][0].as_f64().unwrap();
    assert!((lat - DATUM.lat_deg).abs() < 1e-4, "{j}");

    // An L with a right angle at (10, 0): at 0.45 m/s the corner needs more turn rate than pi/2.
    let mut l: Vec<[f64; 2]> = (0..=100).map(|i| [i as f64 * 0.1, 0.0]).collect();
    l.extend((1..=100).map(|i| [10.0, i as f64 * 0.1]));
    let c = geo_config(&d, &d.file("l.geojson", &geojson_of(&l)), "speed_mps = 0.45\n");
    let (code, out, err) = obqac(&["path", "check", "--config", s(&c), "--json"]);
    assert_eq!(code, 1, "{out}{err}");
    let j = json(&out);
    assert_eq!(j["fits"].as_bool(), Some(false));
    let over = &j["over"][0];
    assert_eq!(over["what"].as_str(), Some("turn rate"), "{j}");
    let at = &over["at"]["enu"];
    let (e, n) = (at[0].as_f64().unwrap(), at[1].as_f64().unwrap());
    assert!((e - 10.0).hypot(n) < 0.3, "the worst place ({e}, {n}) is not the corner");
    assert!(over["at"]["lat_lon"][0].as_f64().is_some(), "{over}");
    let (code, out, _) = obqac(&["path", "check", "--config", s(&c)]);
    assert_eq!(code, 1);
    assert!(out.contains("turn rate") && out.contains("OVER") && out.contains("DOES NOT FIT"), "{out}");
    // The same corner walked slowly fits.
    let c = geo_config(&d, &d.file("l.geojson", &geojson_of(&l)), "speed_mps = 0.1\n");
    assert_eq!(obqac(&["path", "check", "--config", s(&c)]).0, 0);
}

#[test]
fn export_and_import_round_trip_every_format_to_a_millimetre() {
    let d = Dir::new("routes", "export");
    let c = d.file(
        "c.toml",
        &format!("[gps]\ndatum_lat_deg = {}\ndatum_lon_deg = {}\n[path]\nkind = \"lemniscate\"\ncentre = [6.5, 4.5]\n", DATUM.lat_deg, DATUM.lon_deg),
    );
    let csv = d.0.join("enu.csv");
    assert_eq!(obqac(&["path", "export", "--config", s(&c), "--out", s(&csv)]).0, 0);
    let want = std::fs::read_to_string(&csv).unwrap();
    let rows = |text: &str| -> Vec<[f64; 2]> {
        text.lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                [v[0], v[1]]
            })
            .collect()
    };
    let want = rows(&want);
    assert!(want.len() > 1000 && (want[0][0] - (6.5 + 2.475)).abs() < 1e-3, "{:?}", want[0]);
    for ext in ["geojson", "gpx", "kml"] {
        let f = d.0.join(format!("route.{ext}"));
        let (code, out, err) = obqac(&["path", "export", "--config", s(&c), "--out", s(&f)]);
        assert_eq!(code, 0, "{ext}: {out}{err}");
        let back = d.0.join(format!("back_{ext}.csv"));
        let (code, out, err) = obqac(&["path", "import", s(&f), "--out", s(&back), "--config", s(&c)]);
        assert_eq!(code, 0, "{ext}: {out}{err}");
        let got = rows(&std::fs::read_to_string(&back).unwrap());
        assert_eq!(got.len(), want.len(), "{ext}");
        let worst = got.iter().zip(&want).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
        assert!(worst < 1e-3, "{ext}: {worst} m");
    }
    // No datum: a lat/lon export is refused with how to fix it; no file is left behind.
    let c0 = d.file("c0.toml", "[path]\nkind = \"circle\"\n");
    let f = d.0.join("none.geojson");
    let (code, _, err) = obqac(&["path", "export", "--config", s(&c0), "--out", s(&f)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("datum_lat_deg") && !f.exists(), "{err}");
    let (code, _, err) = obqac(&["path", "export", "--config", s(&c0), "--out", s(&d.0.join("x.shp"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(".geojson, .gpx, .kml or .csv"), "{err}");
}

#[test]
fn every_bad_route_file_is_a_clear_error_naming_the_file() {
    let d = Dir::new("routes", "bad");
    let ok_line = geojson_of(&[[0.0, 0.0], [10.0, 0.0]]);
    let cases: Vec<(&str, String, &str)> = vec![
        ("empty.geojson", String::new(), "empty"),
        ("lat.geojson", r#"{"type":"LineString","coordinates":[[8.5,95.0],[8.5,47.0]]}"#.into(), "latitude"),
        ("nan.gpx", r#"<gpx version="1.1"><trk><trkseg><trkpt lat="abc" lon="8"/><trkpt lat="47" lon="8"/></trkseg></trk></gpx>"#.into(), "lat"),
        ("one.geojson", r#"{"type":"LineString","coordinates":[[8.5,47.0],[8.5,47.0],[8.5,47.0]]}"#.into(), "distinct"),
        ("two.kml", "<kml><Document><Placemark><LineString><coordinates>8.5,47 8.6,47</coordinates></LineString></Placemark>\
          <Placemark><LineString><coordinates>8.5,47 8.6,47</coordinates></LineString></Placemark></Document></kml>".into(), "LineString"),
        ("open.gpx", r#"<gpx version="1.1"><trk><trkseg><trkpt lat="47" lon="8">"#.into(), "XML"),
        ("point.geojson", r#"{"type":"Point","coordinates":[8.5,47.0]}"#.into(), "Point"),
    ];
    for (name, text, wanted) in &cases {
        let route = d.file(name, text);
        let c = geo_config(&d, &route, "");
        let (code, out, err) = obqac(&["config", "check", s(&c)]);
        assert_eq!(code, 2, "{name}: {out}{err}");
        assert!(err.contains(name) && err.contains(wanted), "{name}: `{wanted}` missing:\n{err}");
        let (code, _, err) = obqac(&["path", "check", "--config", s(&c)]);
        assert_eq!(code, 2, "{name}: {err}");
    }
    // 200 MB: refused by its size without being read.
    let big = d.0.join("big.geojson");
    std::fs::File::create(&big).unwrap().set_len(200 * 1024 * 1024).unwrap();
    let (code, _, err) = obqac(&["config", "check", s(&geo_config(&d, &big, ""))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("big.geojson") && err.contains("larger than"), "{err}");
    // The placement keys of a shape do not apply; a geo route needs a datum.
    let route = d.file("ok.geojson", &ok_line);
    let (code, _, err) = obqac(&["config", "check", s(&geo_config(&d, &route, "scale = 2.0\n"))]);
    assert!(code == 2 && err.contains("path.scale") && err.contains("placed by its coordinates"), "{err}");
    let c = d.file("nodatum.toml", &format!("[path]\nkind = \"geo\"\ngeo_file = {:?}\n", s(&route)));
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("route_start") && err.contains("datum_lat_deg"), "{err}");
    let c = d.file("nofile.toml", "[path]\nkind = \"geo\"\n");
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("path.geo_file") && err.contains("required"), "{err}");
}

#[test]
fn route_start_puts_the_datum_on_the_first_point_and_sim_and_compare_run_on_it() {
    let d = Dir::new("routes", "start");
    let circle: Vec<[f64; 2]> = (0..=180)
        .map(|i| (2.0 * i as f64).to_radians())
        .map(|a| [2.0 * a.cos() - 2.0, 2.0 * a.sin()])
        .collect();
    let route = d.file("r.geojson", &geojson_of(&circle));
    let c = d.file(
        "c.toml",
        &format!(
            "[gps]\ndatum = \"route_start\"\ndatum_height_m = 408.0\n[path]\nkind = \"geo\"\ngeo_file = {:?}\n\
             end = \"loop\"\n[sim]\nstart = \"gaussian\"\nstart_sigma_m = 0.1\n",
            s(&route)
        ),
    );
    let (code, out, err) = obqac(&["path", "check", "--config", s(&c), "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    let j = json(&out);
    let first = DATUM.to_geodetic([0.0, 0.0, 0.0]);
    assert!((j["datum"]["lat_deg"].as_f64().unwrap() - first.0).abs() < 1e-9, "{j}");
    assert!((j["datum"]["lon_deg"].as_f64().unwrap() - first.1).abs() < 1e-9, "{j}");
    assert!((j["max_distance_from_datum_m"].as_f64().unwrap() - 4.0).abs() < 0.01, "{j}");
    let (code, out, err) = obqac(&["sim", "--config", s(&c), "--trials", "2"]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) =
        obqac(&["compare", "--config", s(&c), "--trials", "2", "--controllers", "obqac,lqr", "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("obqac"), "{out}");
}

#[test]
fn a_bad_route_stops_the_controller_and_the_gps_driver_at_start_naming_the_file() {
    let d = Dir::new("routes", "start_bad");
    let route = d.file("field.kml", "<kml><Document><Placemark><LineString><coordinates>8.5,47 8.6,47");
    let c = d.file(
        "c.toml",
        &format!(
            "[ipc]\nprefix = \"t_routes_start_bad_{}\"\n[gps]\ndatum = \"route_start\"\n[path]\nkind = \"geo\"\n\
             geo_file = {:?}\n",
            std::process::id(),
            s(&route)
        ),
    );
    for bin in ["obqac-controller", "obqac-gps"] {
        let out = Command::new(obqac::stack::test_binary(bin)).arg("--config").arg(&c).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bin}: {err}");
        assert!(err.contains("field.kml") && !err.contains("panicked"), "{bin}: {err}");
    }
}

/// A GeoJSON Polygon of ENU points about [`DATUM`] (`holes` as further rings).
fn polygon_of(rings: &[&[[f64; 2]]]) -> String {
    let ring = |r: &[[f64; 2]]| {
        let mut v: Vec<String> = r
            .iter()
            .map(|p| {
                let (lat, lon, _) = DATUM.to_geodetic([p[0], p[1], 0.0]);
                format!("[{lon:.10}, {lat:.10}]")
            })
            .collect();
        v.push(v[0].clone());
        format!("[{}]", v.join(", "))
    };
    let rings: Vec<String> = rings.iter().map(|r| ring(r)).collect();
    format!(r#"{{"type": "Polygon", "coordinates": [{}]}}"#, rings.join(", "))
}

#[test]
fn config_check_refuses_a_route_leaving_the_fence_naming_its_first_point_outside() {
    let dir = Dir::new("routes", "fence_route");
    let route = dir.file("r.geojson", &geojson_of(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]));
    let big = [[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]];
    let fence = dir.file("big.geojson", &polygon_of(&[&big]));
    let ok = geo_config(&dir, &route, &format!("[geofence]\nfile = {:?}\n", s(&fence)));
    let (code, out, err) = obqac(&["config", "check", s(&ok)]);
    assert_eq!(code, 0, "{out}{err}");
    // the fence ends at x = 5 m: the route leaves it on its first leg
    let small = [[-2.0, -2.0], [5.0, -2.0], [5.0, 12.0], [-2.0, 12.0]];
    let fence = dir.file("small.geojson", &polygon_of(&[&small]));
    let bad = geo_config(&dir, &route, &format!("[geofence]\nfile = {:?}\nmargin_m = 0.5\n", s(&fence)));
    let (code, _, err) = obqac(&["config", "check", s(&bad)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("outside the geofence") && err.contains("reference point"), "{err}");
    assert!(err.contains("lat 47.") && err.contains("lon 8.5"), "{err}");
    // the same in ENU keys
    let enu = geo_config(&dir, &route, "[geofence]\npolygon_enu = [[-2, -2], [5, -2], [5, 12], [-2, 12]]\n");
    let (code, _, err) = obqac(&["config", "check", s(&enu)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("outside the geofence"), "{err}");
    // holes, self-intersections and both sources are refused with the key
    let hole = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0]];
    let holed = dir.file("holed.geojson", &polygon_of(&[&big, &hole]));
    let c = geo_config(&dir, &route, &format!("[geofence]\nfile = {:?}\n", s(&holed)));
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("geofence.file") && err.contains("hole"), "{err}");
    let c = geo_config(&dir, &route, "[geofence]\npolygon_enu = [[0, 0], [30, 30], [30, 0], [0, 30]]\n");
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("intersects itself"), "{err}");
    let c = geo_config(&dir, &route, "[geofence]\nmargin_m = -1\n");
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("geofence.margin_m"), "{err}");
    let c = geo_config(&dir, &route, "[geofence]\nmargin = 1\n");
    let (code, _, err) = obqac(&["config", "check", s(&c)]);
    assert!(code == 2 && err.contains("margin"), "unknown key: {err}");
}
