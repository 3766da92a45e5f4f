//! Geographic route files end to end: one route known in ENU metres, turned into latitude and
//! longitude by an independent WGS-84 implementation written here, hand-formatted as GeoJSON, GPX,
//! KML and QGC WPL, read back with `parse_route`/`load_route` and `Datum::to_enu`; and every bad
//! input named in the module's contract refused with an error naming the file.

use std::path::{Path, PathBuf};

use obqac_core::geo::{
    Datum, GeoFormat, GeoPoint, MAX_ROUTE_POINTS, load_polygon, load_route, parse_route, to_geojson, to_gpx,
    to_kml,
};

// ---- An independent WGS-84 reference ---------------------------------------------------------

/// WGS-84 semi-major axis, m.
const A: f64 = 6_378_137.0;
/// WGS-84 flattening.
const F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared.
const E2: f64 = F * (2.0 - F);

/// Geodetic (deg, deg, m) to ECEF, the closed form with the prime-vertical radius N.
fn geodetic_to_ecef(lat_deg: f64, lon_deg: f64, h: f64) -> [f64; 3] {
    let (lat, lon) = (lat_deg.to_radians(), lon_deg.to_radians());
    let n = A / (1.0 - E2 * lat.sin().powi(2)).sqrt();
    [(n + h) * lat.cos() * lon.cos(), (n + h) * lat.cos() * lon.sin(), (n * (1.0 - E2) + h) * lat.sin()]
}

/// ECEF to geodetic by the fixed-point iteration `lat = atan2(z + e² N sin lat, p)`; the height
/// is the pole-safe `p cos lat + z sin lat - a sqrt(1 - e² sin² lat)`.
fn ecef_to_geodetic(x: [f64; 3]) -> (f64, f64, f64) {
    let p = x[0].hypot(x[1]);
    let lon = x[1].atan2(x[0]);
    let mut lat = x[2].atan2(p * (1.0 - E2));
    for _ in 0..10 {
        let n = A / (1.0 - E2 * lat.sin().powi(2)).sqrt();
        lat = (x[2] + E2 * n * lat.sin()).atan2(p);
    }
    let h = p * lat.cos() + x[2] * lat.sin() - A * (1.0 - E2 * lat.sin().powi(2)).sqrt();
    (lat.to_degrees(), lon.to_degrees(), h)
}

/// ENU about an origin to ECEF: the transposed rotation, then the origin's ECEF.
fn enu_to_geodetic(enu: [f64; 3], origin: (f64, f64, f64)) -> (f64, f64, f64) {
    let (lat, lon) = (origin.0.to_radians(), origin.1.to_radians());
    let o = geodetic_to_ecef(origin.0, origin.1, origin.2);
    let [e, n, u] = enu;
    let dx = -lon.sin() * e - lat.sin() * lon.cos() * n + lat.cos() * lon.cos() * u;
    let dy = lon.cos() * e - lat.sin() * lon.sin() * n + lat.cos() * lon.sin() * u;
    let dz = lat.cos() * n + lat.sin() * u;
    ecef_to_geodetic([o[0] + dx, o[1] + dy, o[2] + dz])
}

/// Geodetic to ENU about an origin: the ECEF difference, rotated.
fn geodetic_to_enu(p: (f64, f64, f64), origin: (f64, f64, f64)) -> [f64; 3] {
    let (lat, lon) = (origin.0.to_radians(), origin.1.to_radians());
    let o = geodetic_to_ecef(origin.0, origin.1, origin.2);
    let x = geodetic_to_ecef(p.0, p.1, p.2);
    let d = [x[0] - o[0], x[1] - o[1], x[2] - o[2]];
    [
        -lon.sin() * d[0] + lon.cos() * d[1],
        -lat.sin() * lon.cos() * d[0] - lat.sin() * lon.sin() * d[1] + lat.cos() * d[2],
        lat.cos() * lon.cos() * d[0] + lat.cos() * lon.sin() * d[1] + lat.sin() * d[2],
    ]
}

#[test]
fn the_reference_wgs84_implementation_matches_published_values() {
    // pymap3d's test point (42, -82, 200) and PROJ's value of it.
    let x = geodetic_to_ecef(42.0, -82.0, 200.0);
    let want = [660_675.251_824_734, -4_700_948.683_162_266, 4_245_737.662_222_386];
    for k in 0..3 {
        assert!((x[k] - want[k]).abs() < 1e-6, "{x:?}");
    }
    let (lat, lon, h) = ecef_to_geodetic(want);
    assert!((lat - 42.0).abs() < 1e-11 && (lon + 82.0).abs() < 1e-11 && (h - 200.0).abs() < 1e-6);
    // pymap3d's axis cases: one metre inside the ellipsoid on each axis (b = 6 356 752.314 245 m).
    let b = 6_356_752.314_245;
    for (ecef, geo) in [
        ([A - 1.0, 0.0, 0.0], (0.0, 0.0, -1.0)),
        ([0.0, A - 1.0, 0.0], (0.0, 90.0, -1.0)),
        ([0.0, 0.0, b - 1.0], (90.0, 0.0, -1.0)),
    ] {
        let (lat, lon, h) = ecef_to_geodetic(ecef);
        assert!(
            (lat - geo.0).abs() < 1e-9 && (lon - geo.1).abs() < 1e-9 && (h - geo.2).abs() < 1e-6,
            "{ecef:?}"
        );
    }
    // pymap3d's ENU pair: azimuth 33 deg, elevation 70 deg, range 1000 m from (42, -82, 200)
    // lands at (42.002582, -81.997752, 1139.7018), published to six decimals.
    let (az, el) = (33f64.to_radians(), 70f64.to_radians());
    let enu = [1000.0 * el.cos() * az.sin(), 1000.0 * el.cos() * az.cos(), 1000.0 * el.sin()];
    let (lat, lon, h) = enu_to_geodetic(enu, (42.0, -82.0, 200.0));
    assert!((lat - 42.002582).abs() < 5e-7 && (lon + 81.997752).abs() < 5e-7 && (h - 1139.7018).abs() < 1e-3);
    // The pymap3d table of the geodesy tests, forward and back.
    let table: [([f64; 6], [f64; 3]); 3] = [
        ([41.574965910, -93.750571901, 246.719, 41.575, -93.75, 250.0], [-47.698276, -3.786196, -3.281179]),
        ([-33.8688, 151.2093, 10.0, -33.8700, 151.2000, 0.0], [860.498513, 133.065324, 9.940621]),
        ([48.149988333, 11.584663333, 506.2, 48.15, 11.58, 500.0], [347.020438, -1.286875, 6.190578]),
    ];
    for (p, want) in table {
        let origin = (p[3], p[4], p[5]);
        let got = geodetic_to_enu((p[0], p[1], p[2]), origin);
        assert!((0..3).all(|k| (got[k] - want[k]).abs() < 1e-5), "{got:?} vs {want:?}");
        let (lat, lon, h) = enu_to_geodetic(want, origin);
        assert!((lat - p[0]).abs() < 1e-9 && (lon - p[1]).abs() < 1e-9 && (h - p[2]).abs() < 1e-4);
    }
}

// ---- The route --------------------------------------------------------------------------------

/// The datum (PX4's Zürich test site).
const DATUM: Datum = Datum { lat_deg: 47.397_742, lon_deg: 8.545_594, height_m: 488.0 };

/// The known route, east and north of the datum, m: a loop of about 400 m with a tight turn.
const ENU_ROUTE: [[f64; 2]; 9] = [
    [0.0, 0.0],
    [25.0, 0.0],
    [50.25, 10.5],
    [75.5, 40.25],
    [80.0, 90.0],
    [40.125, 120.75],
    [-30.0, 110.5],
    [-60.5, 60.0],
    [-20.0, 5.0],
];

/// The route's points at the datum's height, by the reference implementation: for each (e, n),
/// the up that puts it on the datum's ellipsoid height, found by a few Newton-like steps.
fn reference_points() -> Vec<(f64, f64)> {
    let origin = (DATUM.lat_deg, DATUM.lon_deg, DATUM.height_m);
    ENU_ROUTE
        .iter()
        .map(|&[e, n]| {
            let mut u = 0.0;
            for _ in 0..5 {
                let (_, _, h) = enu_to_geodetic([e, n, u], origin);
                u -= h - DATUM.height_m;
            }
            let (lat, lon, h) = enu_to_geodetic([e, n, u], origin);
            assert!((h - DATUM.height_m).abs() < 1e-6);
            (lat, lon)
        })
        .collect()
}

fn hand_geojson(points: &[(f64, f64)]) -> String {
    let coords: Vec<String> =
        points.iter().map(|(lat, lon)| format!("[{lon:.10}, {lat:.10}, 12.5]")).collect();
    format!(
        "{{\"type\": \"FeatureCollection\", \"features\": [\n\
         {{\"type\": \"Feature\", \"properties\": {{\"name\": \"start\"}},\n  \"geometry\": {{\"type\": \"Point\", \"coordinates\": [8.5, 47.3]}}}},\n\
         {{\"type\": \"Feature\", \"properties\": {{\"name\": \"loop\"}},\n  \"geometry\": {{\"type\": \"LineString\", \"coordinates\": [\n    {}\n  ]}}}}\n]}}\n",
        coords.join(",\n    ")
    )
}

fn hand_gpx(points: &[(f64, f64)]) -> String {
    let pt = |(lat, lon): &(f64, f64)| {
        format!("      <trkpt lat=\"{lat:.10}\" lon=\"{lon:.10}\"><ele>500.0</ele></trkpt>\n")
    };
    let (first, rest) = points.split_at(4);
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <gpx version=\"1.1\" creator=\"hand\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n\
         <metadata><name>loop</name></metadata>\n\
         <wpt lat=\"47.3\" lon=\"8.5\"><name>not part of the track</name></wpt>\n\
         <trk><name>loop</name>\n    <trkseg>\n{}    </trkseg>\n    <trkseg>\n{}    </trkseg>\n</trk>\n</gpx>\n",
        first.iter().map(pt).collect::<String>(),
        rest.iter().map(pt).collect::<String>()
    )
}

fn hand_kml(points: &[(f64, f64)]) -> String {
    let tuples: Vec<String> = points.iter().map(|(lat, lon)| format!("{lon:.10},{lat:.10},0")).collect();
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <kml xmlns=\"http://www.opengis.net/kml/2.2\" xmlns:gx=\"http://www.google.com/kml/ext/2.2\">\n\
         <Document><name>loop</name><Folder>\n\
         <Placemark><name>start</name><Point><coordinates>8.5,47.3,0</coordinates></Point></Placemark>\n\
         <Placemark><name>loop</name><LineString><tessellate>1</tessellate><coordinates>\n{}\n</coordinates></LineString></Placemark>\n\
         </Folder></Document></kml>\n",
        tuples.join("\n")
    )
}

fn hand_wpl(points: &[(f64, f64)]) -> String {
    let mut out = format!(
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t{:.10}\t{:.10}\t488.0\t1\n",
        DATUM.lat_deg, DATUM.lon_deg
    );
    let mut index = 1;
    for (k, (lat, lon)) in points.iter().enumerate() {
        if k == 3 {
            // A speed change between waypoints: not part of the route.
            out.push_str(&format!("{index}\t0\t2\t178\t1\t1.5\t-1\t0\t0\t0\t0\t1\n"));
            index += 1;
        }
        out.push_str(&format!("{index}\t0\t3\t16\t0\t0\t0\t0\t{lat:.10}\t{lon:.10}\t10.000000\t1\n"));
        index += 1;
    }
    out
}

/// A fresh directory for one test's files.
fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("obqac_geo_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Asserts each ENU point within 1 mm of the known route.
fn assert_on_route(enu: &[[f64; 2]], what: &str) {
    assert_eq!(enu.len(), ENU_ROUTE.len(), "{what}");
    for (got, want) in enu.iter().zip(&ENU_ROUTE) {
        let err = (got[0] - want[0]).hypot(got[1] - want[1]);
        assert!(err < 1e-3, "{what}: {got:?} vs {want:?} ({err:.2e} m)");
    }
}

#[test]
fn one_route_in_four_formats_lands_on_the_known_enu_points_to_a_millimetre() {
    let points = reference_points();
    let dir = temp_dir("four_formats");
    for (name, text, format) in [
        ("loop.geojson", hand_geojson(&points), GeoFormat::GeoJson),
        ("loop.gpx", hand_gpx(&points), GeoFormat::Gpx),
        ("loop.kml", hand_kml(&points), GeoFormat::Kml),
        ("loop.waypoints", hand_wpl(&points), GeoFormat::QgcWpl),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, &text).unwrap();
        let route = load_route(&path).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(route.format, format, "{name}");
        assert_on_route(&route.to_enu(&DATUM), name);
        assert_eq!(parse_route(&text, name).unwrap(), route, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_writers_export_the_route_so_that_it_reads_back_to_a_millimetre() {
    let points: Vec<GeoPoint> =
        reference_points().into_iter().map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg }).collect();
    for (text, format) in [
        (to_geojson(&points, "loop"), GeoFormat::GeoJson),
        (to_gpx(&points, "loop"), GeoFormat::Gpx),
        (to_kml(&points, "loop"), GeoFormat::Kml),
    ] {
        let route = parse_route(&text, "export").unwrap();
        assert_eq!(route.format, format);
        assert_on_route(&route.to_enu(&DATUM), format.name());
    }
}

#[test]
fn a_fence_polygon_file_is_read_about_the_datum() {
    let dir = temp_dir("fence");
    let corners: Vec<(f64, f64)> = [[-100.0, -50.0], [150.0, -50.0], [150.0, 200.0], [-100.0, 200.0]]
        .iter()
        .map(|&[e, n]| {
            let (lat, lon, _) = enu_to_geodetic([e, n, 0.0], (DATUM.lat_deg, DATUM.lon_deg, DATUM.height_m));
            (lat, lon)
        })
        .collect();
    let mut ring: Vec<String> = corners.iter().map(|(lat, lon)| format!("[{lon:.10},{lat:.10}]")).collect();
    ring.push(ring[0].clone());
    let path = dir.join("fence.geojson");
    let text = format!(
        "{{\"type\":\"Feature\",\"properties\":{{}},\"geometry\":{{\"type\":\"Polygon\",\"coordinates\":[[{}]]}}}}",
        ring.join(",")
    );
    std::fs::write(&path, text).unwrap();
    let fence = load_polygon(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let (outer, holes) = fence.to_enu(&DATUM);
    assert!(holes.is_empty());
    assert_eq!(outer.len(), 4);
    // Tangent-plane corners put at the datum height move by under a millimetre this close.
    assert!((outer[2][0] - 150.0).abs() < 1e-3 && (outer[2][1] - 200.0).abs() < 1e-3, "{outer:?}");
}

// ---- Bad inputs ---------------------------------------------------------------------------------

/// A route of `n` WPL waypoints along a meridian.
fn many_waypoints(n: usize) -> String {
    let mut s = String::from("QGC WPL 110\n");
    for i in 1..=n {
        s.push_str(&format!("{i}\t0\t3\t16\t0\t0\t0\t0\t{:.7}\t8.5\t10\t1\n", 47.0 + i as f64 * 1e-6));
    }
    s
}

#[test]
fn every_bad_input_is_an_error_naming_the_file() {
    let gpx_track = "<trk><trkseg><trkpt lat=\"1\" lon=\"2\"/><trkpt lat=\"1.1\" lon=\"2\"/></trkseg></trk>";
    let ls = r#"{"type":"Feature","geometry":{"type":"LineString","coordinates":[[8.5,47.3],[8.6,47.3]]}}"#;
    let pt = r#"{"type":"Feature","geometry":{"type":"Point","coordinates":[8.5,47.3]}}"#;
    let cases: Vec<(&str, String, &str)> = vec![
        ("empty.gpx", "\n  \n".into(), "the file is empty"),
        ("notes.txt", "hello, world\n".into(), "not recognised as GeoJSON, GPX 1.1, KML 2.2 or QGC WPL 110"),
        ("svg.kml", "<svg/>".into(), "root element is `svg`"),
        (
            "two.geojson",
            format!(r#"{{"type":"FeatureCollection","features":[{ls},{pt},{ls}]}}"#),
            "a FeatureCollection with 2 LineString features (other features: 1 Point); expected exactly one",
        ),
        (
            "none.geojson",
            format!(r#"{{"type":"FeatureCollection","features":[{pt}]}}"#),
            "a FeatureCollection with 0 LineString features",
        ),
        ("two_trk.gpx", format!("<gpx>{gpx_track}{gpx_track}</gpx>"), "2 trk and 0 rte elements"),
        (
            "trk_rte.gpx",
            format!("<gpx>{gpx_track}<rte><rtept lat=\"1\" lon=\"2\"/></rte></gpx>"),
            "1 trk and 1 rte elements",
        ),
        (
            "two.kml",
            "<kml><Placemark><LineString><coordinates>1,2 3,4</coordinates></LineString></Placemark>\
             <Placemark><LineString><coordinates>1,2 3,4</coordinates></LineString></Placemark></kml>"
                .into(),
            "2 LineString elements; expected exactly one",
        ),
        (
            "order.waypoints",
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t0\t1\n2\t0\t3\t16\t0\t0\t0\t0\t47\t8\t0\t1\n\
             1\t0\t3\t16\t0\t0\t0\t0\t47.1\t8\t0\t1\n"
                .into(),
            "line 4: index 1 does not increase",
        ),
        (
            "lat.geojson",
            r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.5,147.3]]}"#.into(),
            "point 2: latitude 147.3 deg is outside [-90, 90]",
        ),
        (
            "lon.gpx",
            "<gpx><rte><rtept lat=\"1\" lon=\"2\"/>\n<rtept lat=\"1\" lon=\"-190\"/></rte></gpx>".into(),
            "point 2 (line 2): longitude -190 deg is outside [-180, 180]",
        ),
        (
            "nan.kml",
            "<kml><LineString><coordinates>8.5,47.3 8.5,north</coordinates></LineString></kml>".into(),
            "point 2 (line 1): `8.5,north` is not lon,lat[,alt]",
        ),
        (
            "nan.waypoints",
            "QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\t47\t8\t0\t1\n2\t0\t3\t16\t0\t0\t0\t0\t47\teast\t0\t1\n"
                .into(),
            "point 2 (line 3): LON `east` is not a number",
        ),
        (
            "inf.waypoints",
            "QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\t47\t8\t0\t1\n2\t0\t3\t16\t0\t0\t0\t0\tinf\t8\t0\t1\n"
                .into(),
            "point 2 (line 3): latitude inf is not a finite number",
        ),
        (
            "one.gpx",
            "<gpx><trk><trkseg><trkpt lat=\"1\" lon=\"2\"/><trkpt lat=\"1\" lon=\"2\"/></trkseg></trk></gpx>"
                .into(),
            "the route needs at least 2 distinct points, found 1",
        ),
        (
            "cut.gpx",
            "<gpx>\n<trk><trkseg>\n<trkpt lat=\"1\" lon=\"2\"/>".into(),
            "XML error: the root node was opened but never closed (the text ends at 3:25)",
        ),
        (
            "bad.kml",
            "<kml><Placemark></kml>".into(),
            "XML error: expected 'Placemark' tag, not 'kml' at 1:17",
        ),
        (
            "cut.geojson",
            r#"{"type":"LineString","coordinates":[[8.5,47"#.into(),
            "JSON error: EOF while parsing",
        ),
        ("many.waypoints", many_waypoints(MAX_ROUTE_POINTS + 1), "more than 200000 points"),
    ];
    let dir = temp_dir("bad_inputs");
    for (name, text, want) in cases {
        let path = dir.join(name);
        std::fs::write(&path, &text).unwrap();
        let e = load_route(&path).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: ", path.display())), "{name}: {e}");
        assert!(e.contains(want), "{name}: {e}\nwanted: {want}");
        let e = parse_route(&text, name).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{name}: ")) && e.contains(want), "{name}: {e}");
    }
    // Not text at all: a KMZ is a zip archive.
    let path = dir.join("route.kmz");
    std::fs::write(&path, b"PK\x03\x04\x14\x00\x00\x00\x08\x00\xff\xfe").unwrap();
    let e = load_route(&path).unwrap_err().to_string();
    assert!(e.starts_with(&path.display().to_string()) && e.contains("not UTF-8 text"), "{e}");
    assert!(e.contains("doc.kml"), "{e}");
    let e = load_route(&dir.join("missing.gpx")).unwrap_err().to_string();
    assert!(e.contains("missing.gpx"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_200_mb_file_is_refused_by_its_size_without_being_read() {
    let dir = temp_dir("huge");
    let path: &Path = &dir.join("huge.gpx");
    let f = std::fs::File::create(path).unwrap();
    // Sparse: no 200 MB written, and a read would take seconds and the memory.
    f.set_len(200 * 1024 * 1024).unwrap();
    drop(f);
    let started = std::time::Instant::now();
    let e = load_route(path).unwrap_err().to_string();
    let polygon = load_polygon(path).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(e, format!("{}: larger than the limit of 16777216 bytes", path.display()));
    assert_eq!(polygon, e);
    assert!(started.elapsed().as_secs_f64() < 1.0, "{:?}", started.elapsed());
}
