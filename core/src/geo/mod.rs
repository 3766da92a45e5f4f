//! The stack's one place for geographic facts: the datum and the WGS-84 transform to the local
//! ENU frame, latitude/longitude checks, and the geographic route and polygon files (GeoJSON, GPX
//! 1.1, KML 2.2, QGC WPL 110) with writers to check a route on a map.
//!
//! The transform goes through `map_3d` (checked against reference values to well below 1 mm in
//! the tests). Files are read whole (at most [`MAX_FILE_BYTES`], checked before reading) and
//! parsed without panicking on any bytes; every error names the file.

#![forbid(unsafe_code)]

pub mod fence;
mod geojson;
mod polygon;
mod route;
pub mod site;
mod write;

use std::path::Path;

use map_3d::Ellipsoid;

pub use fence::{Fence, FenceError, GEOFENCE_KEYS, GeofenceConfig};
pub use polygon::{GeoPolygon, MAX_POLYGON_VERTICES, load_polygon, parse_polygon};
pub use route::{GeoRoute, MAX_ROUTE_POINTS, load_route, parse_route};
pub use write::{to_geojson, to_gpx, to_kml};

/// The largest geographic file read, bytes (the waypoint files' limit).
pub const MAX_FILE_BYTES: u64 = crate::path::csv::MAX_FILE_BYTES;

/// Origin of the local ENU frame: latitude, longitude (degrees) and ellipsoidal height (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum {
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
}

impl Datum {
    /// ENU metres of a geodetic point (ellipsoidal height).
    pub fn to_enu(&self, lat_deg: f64, lon_deg: f64, height_m: f64) -> [f64; 3] {
        let (e, n, u) = map_3d::geodetic2enu(
            lat_deg.to_radians(),
            lon_deg.to_radians(),
            height_m,
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.height_m,
            Ellipsoid::WGS84,
        );
        [e, n, u]
    }

    /// Geodetic point (lat deg, lon deg, ellipsoidal height m) of ENU metres (the simulator's way).
    pub fn to_geodetic(&self, enu: [f64; 3]) -> (f64, f64, f64) {
        let (lat, lon, h) = map_3d::enu2geodetic(
            enu[0],
            enu[1],
            enu[2],
            self.lat_deg.to_radians(),
            self.lon_deg.to_radians(),
            self.height_m,
            Ellipsoid::WGS84,
        );
        (lat.to_degrees(), lon.to_degrees(), h)
    }

    /// East and north of a point at the datum's height: route and fence files carry no height
    /// that the ground robot could use, so every point is put on the datum's ellipsoid height.
    pub fn to_east_north(&self, p: GeoPoint) -> [f64; 2] {
        let [e, n, _] = self.to_enu(p.lat_deg, p.lon_deg, self.height_m);
        [e, n]
    }

    /// True for the configuration's default datum (latitude 0, longitude 0), which means "not
    /// set": no robot of this stack works in the Gulf of Guinea.
    pub fn is_placeholder(&self) -> bool {
        self.lat_deg == 0.0 && self.lon_deg == 0.0
    }

    /// Checks latitude and longitude (as [`GeoPoint::check`]) and that the height is finite.
    pub fn check(&self) -> Result<(), String> {
        GeoPoint { lat_deg: self.lat_deg, lon_deg: self.lon_deg }.check()?;
        if !self.height_m.is_finite() {
            return Err(format!("height {} m must be a finite number", self.height_m));
        }
        Ok(())
    }
}

/// A WGS-84 latitude and longitude, degrees (heights of file points are read but not kept).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoPoint {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
}

impl GeoPoint {
    /// Checks that both are finite, latitude in [-90, 90] and longitude in [-180, 180]; the error
    /// says which one is wrong and by what value.
    pub fn check(&self) -> Result<(), String> {
        for (name, v, limit) in [("latitude", self.lat_deg, 90.0), ("longitude", self.lon_deg, 180.0)] {
            if !v.is_finite() {
                return Err(format!("{name} {v} is not a finite number"));
            }
            if v.abs() > limit {
                return Err(format!("{name} {v} deg is outside [-{limit}, {limit}]"));
            }
        }
        Ok(())
    }
}

/// The formats of geographic files, recognised by their content.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeoFormat {
    /// RFC 7946 GeoJSON: positions `[lon, lat(, alt)]`.
    GeoJson,
    /// GPX 1.1: `trk/trkseg/trkpt` or `rte/rtept` with `lat`/`lon` attributes.
    Gpx,
    /// KML 2.2: `Placemark/LineString/coordinates`, tuples `lon,lat[,alt]`.
    Kml,
    /// QGC WPL 110, the `.waypoints` files of Mission Planner and QGroundControl.
    QgcWpl,
}

impl GeoFormat {
    /// The name used in messages.
    pub const fn name(self) -> &'static str {
        match self {
            GeoFormat::GeoJson => "GeoJSON",
            GeoFormat::Gpx => "GPX 1.1",
            GeoFormat::Kml => "KML 2.2",
            GeoFormat::QgcWpl => "QGC WPL 110",
        }
    }
}

impl std::fmt::Display for GeoFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A problem with a geographic file; every variant names the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeoError {
    /// The file could not be opened or read, or is not UTF-8 text.
    #[error("{file}: {reason}")]
    Read {
        /// File name.
        file: String,
        /// OS error.
        reason: String,
    },
    /// The file is over [`MAX_FILE_BYTES`] (checked before reading, so a huge file costs nothing).
    #[error("{file}: larger than the limit of {limit} bytes")]
    TooLarge {
        /// File name.
        file: String,
        /// The limit, bytes.
        limit: u64,
    },
    /// Nothing but whitespace.
    #[error("{file}: the file is empty")]
    Empty {
        /// File name.
        file: String,
    },
    /// The content is none of the formats tried.
    #[error("{file}: not recognised as {tried}{hint}")]
    Unrecognised {
        /// File name.
        file: String,
        /// The formats tried, in words.
        tried: String,
        /// What the content looks like instead (and what the extension suggested), or empty.
        hint: String,
    },
    /// Not well-formed JSON or XML (or XML with a DTD, or of more nodes than a route needs): the
    /// parser's message, with its line and column.
    #[error("{file}: {syntax} error: {reason}")]
    Syntax {
        /// File name.
        file: String,
        /// "JSON" or "XML".
        syntax: &'static str,
        /// The parser's message.
        reason: String,
    },
    /// Well-formed, but not one route or polygon of the format (none, two, another geometry).
    #[error("{file}: {format}: {reason}")]
    Structure {
        /// File name.
        file: String,
        /// The format recognised.
        format: GeoFormat,
        /// What was found instead.
        reason: String,
    },
    /// A malformed row of a line-based file (QGC WPL).
    #[error("{file}: {format}, line {line}: {reason}")]
    Line {
        /// File name.
        file: String,
        /// The format recognised.
        format: GeoFormat,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A point whose latitude or longitude is missing, not a number or out of range.
    #[error("{file}: {format}, {at}: {reason}")]
    Point {
        /// File name.
        file: String,
        /// The format recognised.
        format: GeoFormat,
        /// Which point: "point 3" (1-based), with the line or ring where known.
        at: String,
        /// What is wrong.
        reason: String,
    },
    /// More points than a route or polygon may hold.
    #[error("{file}: more than {limit} points")]
    TooManyPoints {
        /// File name.
        file: String,
        /// The limit.
        limit: usize,
    },
    /// Too few distinct points for a route (2) or a polygon ring (3).
    #[error("{file}: {what} needs at least {needed} distinct points, found {found}")]
    TooFewPoints {
        /// File name.
        file: String,
        /// "the route", or which ring.
        what: String,
        /// The least number.
        needed: usize,
        /// Distinct points found.
        found: usize,
    },
}

/// Reads a whole file of at most [`MAX_FILE_BYTES`]; returns its display name and text.
fn read_bounded(path: &Path) -> Result<(String, String), GeoError> {
    use std::io::Read;
    let file = path.display().to_string();
    let read_err = |e: std::io::Error| GeoError::Read { file: file.clone(), reason: e.to_string() };
    let f = std::fs::File::open(path).map_err(read_err)?;
    let too_big = || GeoError::TooLarge { file: file.clone(), limit: MAX_FILE_BYTES };
    if f.metadata().map_err(read_err)?.len() > MAX_FILE_BYTES {
        return Err(too_big());
    }
    // The size is checked again while reading: a file may grow, or be a pipe.
    let mut bytes = Vec::new();
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(read_err)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_big());
    }
    match String::from_utf8(bytes) {
        Ok(text) => Ok((file, text)),
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let zip = e.as_bytes().starts_with(b"PK\x03\x04");
            let hint = if zip { " (a zip archive: a .kmz holds its route as doc.kml inside)" } else { "" };
            Err(GeoError::Read { file, reason: format!("not UTF-8 text (byte {at}){hint}") })
        }
    }
}

/// The number of distinct points, counted up to `needed` (beyond it the exact count is not needed).
fn distinct_up_to(points: &[GeoPoint], needed: usize) -> usize {
    let mut seen: Vec<GeoPoint> = Vec::with_capacity(needed);
    for p in points {
        if !seen.contains(p) {
            seen.push(*p);
            if seen.len() == needed {
                break;
            }
        }
    }
    seen.len()
}

/// Fails with [`GeoError::TooFewPoints`] unless `points` holds `needed` distinct points.
fn require_distinct(points: &[GeoPoint], needed: usize, file: &str, what: &str) -> Result<(), GeoError> {
    let found = distinct_up_to(points, needed);
    if found < needed {
        return Err(GeoError::TooFewPoints { file: file.into(), what: what.into(), needed, found });
    }
    Ok(())
}

/// The text without a UTF-8 byte-order mark (some Windows tools write one).
fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values computed independently with pymap3d 3.x (`geodetic2enu`, WGS-84).
    const REFERENCE: [([f64; 6], [f64; 3]); 5] = [
        ([41.574965910, -93.750571901, 246.719, 41.575, -93.75, 250.0], [-47.698276, -3.786196, -3.281179]),
        ([41.58, -93.74, 260.0, 41.575, -93.75, 250.0], [833.967258, 555.396417, 9.921325]),
        ([-33.8688, 151.2093, 10.0, -33.8700, 151.2000, 0.0], [860.498513, 133.065324, 9.940621]),
        ([0.0, 0.001, 0.0, 0.0, 0.0, 0.0], [111.319491, 0.0, -0.000971]),
        ([48.149988333, 11.584663333, 506.2, 48.15, 11.58, 500.0], [347.020438, -1.286875, 6.190578]),
    ];

    #[test]
    fn enu_matches_reference_values_to_a_millimetre() {
        for (p, want) in REFERENCE {
            let d = Datum { lat_deg: p[3], lon_deg: p[4], height_m: p[5] };
            let got = d.to_enu(p[0], p[1], p[2]);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-3, "{p:?}: {got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn closed_form_cases() {
        // On the equator, 0.001 deg east: e = a sin(dlon), u = a (cos(dlon) - 1).
        let a = 6_378_137.0;
        let d = Datum { lat_deg: 0.0, lon_deg: 0.0, height_m: 0.0 };
        let dl = 0.001f64.to_radians();
        let got = d.to_enu(0.0, 0.001, 0.0);
        assert!((got[0] - a * dl.sin()).abs() < 1e-6 && got[1].abs() < 1e-6);
        assert!((got[2] - a * (dl.cos() - 1.0)).abs() < 1e-6);
        // Straight above the datum: pure up.
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let got = d.to_enu(47.3, 8.5, 412.5);
        assert!(got[0].abs() < 1e-6 && got[1].abs() < 1e-6 && (got[2] - 12.5).abs() < 1e-6);
    }

    #[test]
    fn round_trip_through_geodetic() {
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let (lat, lon, h) = d.to_geodetic([12.345, -67.89, 1.5]);
        let back = d.to_enu(lat, lon, h);
        assert!(
            (back[0] - 12.345).abs() < 1e-6 && (back[1] + 67.89).abs() < 1e-6 && (back[2] - 1.5).abs() < 1e-6
        );
    }

    #[test]
    fn east_north_puts_the_point_at_the_datum_height() {
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
        let (lat, lon, _) = d.to_geodetic([30.0, -40.0, 0.0]);
        let [e, n] = d.to_east_north(GeoPoint { lat_deg: lat, lon_deg: lon });
        assert!((e - 30.0).abs() < 1e-4 && (n + 40.0).abs() < 1e-4, "{e} {n}");
    }

    #[test]
    fn the_default_datum_is_a_placeholder() {
        assert!(Datum { lat_deg: 0.0, lon_deg: 0.0, height_m: 12.0 }.is_placeholder());
        assert!(!Datum { lat_deg: 0.0, lon_deg: 8.5, height_m: 0.0 }.is_placeholder());
        assert!(!Datum { lat_deg: 47.3, lon_deg: 0.0, height_m: 0.0 }.is_placeholder());
    }

    #[test]
    fn points_out_of_range_or_not_finite_are_named() {
        let p = |lat_deg, lon_deg| GeoPoint { lat_deg, lon_deg };
        assert!(p(90.0, -180.0).check().is_ok() && p(-90.0, 180.0).check().is_ok());
        assert_eq!(p(90.5, 0.0).check().unwrap_err(), "latitude 90.5 deg is outside [-90, 90]");
        assert_eq!(p(0.0, -181.0).check().unwrap_err(), "longitude -181 deg is outside [-180, 180]");
        assert!(p(f64::NAN, 0.0).check().unwrap_err().contains("latitude NaN is not a finite"));
        assert!(p(0.0, f64::INFINITY).check().unwrap_err().contains("longitude inf"));
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: f64::NAN };
        assert!(d.check().unwrap_err().contains("height"));
        assert!(Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 }.check().is_ok());
    }

    #[test]
    fn distinct_points_are_counted_up_to_the_need() {
        let a = GeoPoint { lat_deg: 1.0, lon_deg: 2.0 };
        let b = GeoPoint { lat_deg: 1.0, lon_deg: 2.5 };
        assert_eq!(distinct_up_to(&[a, a, a], 2), 1);
        assert_eq!(distinct_up_to(&[a, a, b, a], 3), 2);
        assert_eq!(distinct_up_to(&[], 2), 0);
    }
}
