//! Geographic polygons (a geofence): a GeoJSON Polygon, alone, in a Feature, or the one in a
//! FeatureCollection. Rings are kept without their closing repeat of the first vertex.

use std::path::Path;

use super::geojson::{self, clip};
use super::{Datum, GeoError, GeoPoint, read_bounded, require_distinct, strip_bom};

/// The most vertices a polygon may hold, its outer ring and holes together.
pub const MAX_POLYGON_VERTICES: usize = 10_000;

/// A polygon read from a GeoJSON file.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoPolygon {
    /// The outer boundary (at least three distinct vertices, no closing repeat).
    pub outer: Vec<GeoPoint>,
    /// The holes, each as the outer ring.
    pub holes: Vec<Vec<GeoPoint>>,
}

impl GeoPolygon {
    /// East and north about `datum` of the outer ring and of each hole, m (vertices at the
    /// datum's height).
    pub fn to_enu(&self, datum: &Datum) -> (Vec<[f64; 2]>, Vec<Vec<[f64; 2]>>) {
        let ring = |r: &[GeoPoint]| r.iter().map(|p| datum.to_east_north(*p)).collect::<Vec<_>>();
        (ring(&self.outer), self.holes.iter().map(|h| ring(h)).collect())
    }
}

/// Reads a polygon file (at most [`super::MAX_FILE_BYTES`], checked before reading).
pub fn load_polygon(path: &Path) -> Result<GeoPolygon, GeoError> {
    let (file, text) = read_bounded(path)?;
    parse_polygon(&text, &file)
}

/// Parses a GeoJSON polygon; `file` names it in errors. A ring may be closed (its last position
/// repeating the first, as RFC 7946 asks) or not.
pub fn parse_polygon(text: &str, file: &str) -> Result<GeoPolygon, GeoError> {
    let text = strip_bom(text);
    let body = text.trim_start();
    if body.is_empty() {
        return Err(GeoError::Empty { file: file.into() });
    }
    if !body.starts_with('{') {
        return Err(GeoError::Unrecognised {
            file: file.into(),
            tried: "a GeoJSON Polygon".into(),
            hint: format!(
                ": the text starts with `{}`, and a GeoJSON file starts with `{{`",
                clip(body.lines().next().unwrap_or(""))
            ),
        });
    }
    let root = geojson::parse(text, file)?;
    let rings = geojson::coordinates(&root, "Polygon", file)?;
    let rings = rings.as_array().map_or(&[][..], Vec::as_slice);
    let mut budget = MAX_POLYGON_VERTICES;
    let mut read = Vec::with_capacity(rings.len().min(MAX_POLYGON_VERTICES / 3 + 1));
    for (r, ring) in rings.iter().enumerate() {
        let name = if r == 0 { "the outer ring".to_string() } else { format!("hole {r}") };
        // One more than the budget: the closing repeat is dropped before counting.
        let mut points = geojson::positions(ring, budget.saturating_add(1), file, &name, &|i| {
            format!("{name}, vertex {i}")
        })?;
        if points.len() >= 2 && points.first() == points.last() {
            points.pop();
        }
        if points.len() > budget {
            return Err(GeoError::TooManyPoints { file: file.into(), limit: MAX_POLYGON_VERTICES });
        }
        budget -= points.len();
        require_distinct(&points, 3, file, &name)?;
        read.push(points);
    }
    let mut read = read.into_iter();
    let Some(outer) = read.next() else {
        return Err(GeoError::TooFewPoints {
            file: file.into(),
            what: "the outer ring".into(),
            needed: 3,
            found: 0,
        });
    };
    Ok(GeoPolygon { outer, holes: read.collect() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const SQUARE: &str = r#"{"type":"Polygon","coordinates":[
        [[8.5,47.3],[8.51,47.3],[8.51,47.31],[8.5,47.31],[8.5,47.3]],
        [[8.502,47.302],[8.504,47.302],[8.504,47.304]]]}"#;

    fn err(text: &str) -> String {
        parse_polygon(text, "fence.geojson").unwrap_err().to_string()
    }

    #[test]
    fn closing_vertex_is_dropped_and_holes_are_kept() {
        let p = parse_polygon(SQUARE, "fence.geojson").unwrap();
        assert_eq!(p.outer.len(), 4);
        assert_eq!(p.outer[3], GeoPoint { lat_deg: 47.31, lon_deg: 8.5 });
        assert_eq!(p.holes.len(), 1);
        assert_eq!(p.holes[0].len(), 3);
        let d = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 0.0 };
        let (outer, holes) = p.to_enu(&d);
        assert!(outer[0][0].abs() < 1e-9 && outer[1][0] > 700.0 && holes[0].len() == 3);
    }

    #[test]
    fn feature_and_collection_forms_are_read() {
        let f = format!(r#"{{"type":"Feature","properties":{{}},"geometry":{SQUARE}}}"#);
        assert_eq!(parse_polygon(&f, "f.json").unwrap().outer.len(), 4);
        let c = format!(
            r#"{{"type":"FeatureCollection","features":[{f},{{"type":"Feature","geometry":{{"type":"Point","coordinates":[1,2]}}}}]}}"#
        );
        assert_eq!(parse_polygon(&c, "f.json").unwrap().holes.len(), 1);
        let two = format!(r#"{{"type":"FeatureCollection","features":[{f},{f}]}}"#);
        assert!(parse_polygon(&two, "f.json").unwrap_err().to_string().contains("2 Polygon features"));
    }

    #[test]
    fn bad_polygons_are_named() {
        assert!(
            err(r#"{"type":"MultiPolygon","coordinates":[]}"#).contains("a MultiPolygon; expected a Polygon")
        );
        assert_eq!(
            err(r#"{"type":"Polygon","coordinates":[[[8.5,47.3],[8.6,47.3],[8.5,47.3]]]}"#),
            "fence.geojson: the outer ring needs at least 3 distinct points, found 2"
        );
        assert_eq!(
            err(r#"{"type":"Polygon","coordinates":[]}"#),
            "fence.geojson: the outer ring needs at least 3 distinct points, found 0"
        );
        assert_eq!(
            err(r#"{"type":"Polygon","coordinates":[[[8.5,47.3],[8.6,47.3],[8.6,-97]]]}"#),
            "fence.geojson: GeoJSON, the outer ring, vertex 3: latitude -97 deg is outside [-90, 90]"
        );
        assert!(
            err(r#"{"type":"Polygon","coordinates":[[[8.5,47.3],[8.6,47.3],[8.6,47]],7]}"#)
                .contains("hole 1 is a number, not an array of positions")
        );
        assert!(err("<kml/>").contains("not recognised as a GeoJSON Polygon"));
        assert_eq!(err(""), "fence.geojson: the file is empty");
    }

    #[test]
    fn too_many_vertices_in_all_is_an_error() {
        let ring = |n: usize, lat: f64| {
            let v: Vec<String> = (0..n).map(|i| format!("[{},{lat}]", 8.0 + i as f64 * 1e-5)).collect();
            format!("[{}]", v.join(","))
        };
        let ok = format!(r#"{{"type":"Polygon","coordinates":[{},{}]}}"#, ring(6000, 47.0), ring(4000, 47.1));
        assert!(parse_polygon(&ok, "f").is_ok());
        let over =
            format!(r#"{{"type":"Polygon","coordinates":[{},{}]}}"#, ring(6000, 47.0), ring(4001, 47.1));
        assert_eq!(parse_polygon(&over, "f").unwrap_err().to_string(), "f: more than 10000 points");
    }

    proptest! {
        #[test]
        fn random_and_mutated_input_never_panics(
            bytes in proptest::collection::vec(any::<u8>(), 0..400),
            cut in 0usize..400,
            insert in any::<u8>(),
        ) {
            let _ = parse_polygon(&String::from_utf8_lossy(&bytes), "f");
            let mut s = SQUARE.as_bytes().to_vec();
            let at = cut % s.len();
            s.insert(at, insert);
            s.truncate(s.len() - cut % 7);
            let _ = parse_polygon(&String::from_utf8_lossy(&s), "f");
        }
    }
}
