//! Geographic route files: GeoJSON, GPX 1.1, KML 2.2 and QGC WPL 110, recognised by their
//! content (the extension only shapes the message when nothing matches), read into
//! latitude/longitude points. Heights are read but not kept: the robot walks on the ground.

use std::path::Path;

use roxmltree::{Document, Node};

use super::geojson::{self, clip};
use super::{Datum, GeoError, GeoFormat, GeoPoint, read_bounded, require_distinct, strip_bom};

/// The most points a route may hold (the waypoint files' limit).
pub const MAX_ROUTE_POINTS: usize = crate::path::csv::MAX_WAYPOINTS;

/// The most XML nodes (elements, texts, comments) a document may hold: bounds roxmltree's tree,
/// well above the 1.8 M nodes of a 200,000-point GPX track with elevation and time.
const MAX_XML_NODES: u32 = 4_000_000;

/// The formats tried, in the words of the "not recognised" message.
const TRIED: &str = "GeoJSON, GPX 1.1, KML 2.2 or QGC WPL 110";

/// The MAVLink command of a plain waypoint, the only row a QGC WPL route is made of.
const MAV_CMD_NAV_WAYPOINT: u16 = 16;

/// MAVLink frames whose LAT and LON are degrees (global, relative-altitude, terrain; float and
/// int variants); the others hold local metres.
const GLOBAL_FRAMES: [u8; 6] = [0, 3, 5, 6, 10, 11];

/// The columns of a QGC WPL 110 row.
const WPL_COLUMNS: usize = 12;

/// A route read from a geographic file.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoRoute {
    /// The format recognised.
    pub format: GeoFormat,
    /// The points in order (at least two distinct; repeats kept as they are in the file).
    pub points: Vec<GeoPoint>,
}

impl GeoRoute {
    /// East and north about `datum` of every point, m (each put at the datum's height).
    pub fn to_enu(&self, datum: &Datum) -> Vec<[f64; 2]> {
        self.points.iter().map(|p| datum.to_east_north(*p)).collect()
    }
}

/// Reads a route file (at most [`super::MAX_FILE_BYTES`], checked before reading).
pub fn load_route(path: &Path) -> Result<GeoRoute, GeoError> {
    let (file, text) = read_bounded(path)?;
    parse_route(&text, &file)
}

/// Parses route text in any of the four formats; `file` names it in errors (its extension only
/// shapes the message when the content matches no format). What counts as the route:
///
/// - GeoJSON: a LineString, a Feature with one, or the one LineString feature of a
///   FeatureCollection (other geometries are ignored; none or two is an error).
/// - GPX: the one `trk` (its `trkseg/trkpt` in order) or the one `rte` (`rtept`).
/// - KML: the one `LineString` of the document, its `coordinates` tuples `lon,lat[,alt]`.
/// - QGC WPL 110: the NAV_WAYPOINT rows (command 16) after the home row (index 0), other
///   commands skipped; indices must increase.
///
/// The route needs at least two distinct points and may hold [`MAX_ROUTE_POINTS`].
pub fn parse_route(text: &str, file: &str) -> Result<GeoRoute, GeoError> {
    let text = strip_bom(text);
    let body = text.trim_start();
    if body.is_empty() {
        return Err(GeoError::Empty { file: file.into() });
    }
    let (format, points) = if body.starts_with('{') {
        (GeoFormat::GeoJson, geojson_route(text, file)?)
    } else if body.starts_with('<') {
        xml_route(text, file)?
    } else if body.starts_with("QGC WPL") {
        (GeoFormat::QgcWpl, wpl_route(text, file)?)
    } else {
        return Err(unrecognised(body, file));
    };
    require_distinct(&points, 2, file, "the route")?;
    Ok(GeoRoute { format, points })
}

/// The format a file name suggests, for the message when nothing matched.
fn format_from_name(file: &str) -> Option<GeoFormat> {
    let ext = Path::new(file).extension()?.to_str()?.to_ascii_lowercase();
    match ext.as_str() {
        "json" | "geojson" => Some(GeoFormat::GeoJson),
        "gpx" => Some(GeoFormat::Gpx),
        "kml" => Some(GeoFormat::Kml),
        "waypoints" | "wpl" => Some(GeoFormat::QgcWpl),
        _ => None,
    }
}

/// The error for content that none of the formats starts like.
fn unrecognised(body: &str, file: &str) -> GeoError {
    let first = body.lines().next().unwrap_or("");
    let mut hint = format!(": the text starts with `{}`", clip(first));
    if let Some(f) = format_from_name(file) {
        let start = match f {
            GeoFormat::GeoJson => "`{`",
            GeoFormat::Gpx | GeoFormat::Kml => "`<` (XML)",
            GeoFormat::QgcWpl => "the line `QGC WPL 110`",
        };
        hint.push_str(&format!("; the name suggests {f}, which starts with {start}"));
    }
    GeoError::Unrecognised { file: file.into(), tried: TRIED.into(), hint }
}

/// Appends a point unless the route is full.
fn push_point(points: &mut Vec<GeoPoint>, p: GeoPoint, file: &str) -> Result<(), GeoError> {
    if points.len() == MAX_ROUTE_POINTS {
        return Err(GeoError::TooManyPoints { file: file.into(), limit: MAX_ROUTE_POINTS });
    }
    points.push(p);
    Ok(())
}

// ---- GeoJSON --------------------------------------------------------------------------------

/// The points of a GeoJSON LineString (alone, in a Feature, or the one in a FeatureCollection).
fn geojson_route(text: &str, file: &str) -> Result<Vec<GeoPoint>, GeoError> {
    let root = geojson::parse(text, file)?;
    let coordinates = geojson::coordinates(&root, "LineString", file)?;
    geojson::positions(coordinates, MAX_ROUTE_POINTS, file, "the LineString's coordinates", &|i| {
        format!("point {i}")
    })
}

// ---- XML: GPX and KML -----------------------------------------------------------------------

/// The points of a GPX or KML document, told apart by the root element's local name.
fn xml_route(text: &str, file: &str) -> Result<(GeoFormat, Vec<GeoPoint>), GeoError> {
    let options = roxmltree::ParsingOptions { nodes_limit: MAX_XML_NODES, ..Default::default() };
    let doc = Document::parse_with_options(text, options).map_err(|e| xml_error(&e, text, file))?;
    let root = doc.root_element();
    match root.tag_name().name() {
        "gpx" => Ok((GeoFormat::Gpx, gpx_points(&doc, root, file)?)),
        "kml" => Ok((GeoFormat::Kml, kml_points(&doc, root, file)?)),
        other => Err(GeoError::Unrecognised {
            file: file.into(),
            tried: TRIED.into(),
            hint: format!(": an XML document whose root element is `{}`, not `gpx` or `kml`", clip(other)),
        }),
    }
}

/// roxmltree's message; for a document that just stops, where it stops.
fn xml_error(e: &roxmltree::Error, text: &str, file: &str) -> GeoError {
    let reason = match e {
        roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => {
            let line = text.split('\n').count();
            let col = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("{e} (the text ends at {line}:{col})")
        }
        _ => e.to_string(),
    };
    GeoError::Syntax { file: file.into(), syntax: "XML", reason }
}

/// The child elements of `node` with local name `name` (any namespace: GPX and KML files use
/// several, or none).
fn children<'a, 'i>(node: Node<'a, 'i>, name: &'static str) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(move |c| c.is_element() && c.tag_name().name() == name)
}

/// The 1-based line an element starts on.
fn line_of(doc: &Document, node: Node) -> u32 {
    doc.text_pos_at(node.range().start).row
}

/// A Structure error of a GPX or KML file.
fn structure(file: &str, format: GeoFormat, reason: String) -> GeoError {
    GeoError::Structure { file: file.into(), format, reason }
}

/// The points of the one `trk` (all its segments in order) or the one `rte` of a GPX document.
fn gpx_points(doc: &Document, root: Node, file: &str) -> Result<Vec<GeoPoint>, GeoError> {
    let tracks = children(root, "trk").count();
    let routes = children(root, "rte").count();
    let nodes: Box<dyn Iterator<Item = Node>> = match (tracks, routes) {
        (1, 0) => Box::new(
            children(root, "trk").flat_map(|t| children(t, "trkseg")).flat_map(|s| children(s, "trkpt")),
        ),
        (0, 1) => Box::new(children(root, "rte").flat_map(|r| children(r, "rtept"))),
        (0, 0) => {
            let wpt = children(root, "wpt").count();
            return Err(structure(
                file,
                GeoFormat::Gpx,
                format!("no trk or rte element (found {wpt} wpt waypoints, which are not a route)"),
            ));
        }
        _ => {
            return Err(structure(
                file,
                GeoFormat::Gpx,
                format!("{tracks} trk and {routes} rte elements; expected exactly one track or route"),
            ));
        }
    };
    let mut points = Vec::new();
    for node in nodes {
        let p = gpx_point(node).map_err(|reason| GeoError::Point {
            file: file.into(),
            format: GeoFormat::Gpx,
            at: format!("point {} (line {})", points.len() + 1, line_of(doc, node)),
            reason,
        })?;
        push_point(&mut points, p, file)?;
    }
    Ok(points)
}

/// One `trkpt`/`rtept` from its `lat` and `lon` attributes.
fn gpx_point(node: Node) -> Result<GeoPoint, String> {
    let attr = |name: &str| -> Result<f64, String> {
        let v = node.attribute(name).ok_or_else(|| format!("no `{name}` attribute"))?;
        v.trim().parse().map_err(|_| format!("`{name}` = \"{}\" is not a number", clip(v)))
    };
    let p = GeoPoint { lat_deg: attr("lat")?, lon_deg: attr("lon")? };
    p.check()?;
    Ok(p)
}

/// The points of the one `LineString` of a KML document.
fn kml_points(doc: &Document, root: Node, file: &str) -> Result<Vec<GeoPoint>, GeoError> {
    let mut lines = root.descendants().filter(|n| n.is_element() && n.tag_name().name() == "LineString");
    let Some(line_string) = lines.next() else {
        return Err(structure(
            file,
            GeoFormat::Kml,
            "no LineString element; a route is one Placemark/LineString".into(),
        ));
    };
    let more = lines.count();
    if more > 0 {
        return Err(structure(
            file,
            GeoFormat::Kml,
            format!("{} LineString elements; expected exactly one", more + 1),
        ));
    }
    let Some(coordinates) = children(line_string, "coordinates").next() else {
        return Err(structure(
            file,
            GeoFormat::Kml,
            format!("the LineString at line {} has no coordinates element", line_of(doc, line_string)),
        ));
    };
    let text_node = coordinates.children().find(|n| n.is_text());
    let first_line = text_node.map_or_else(|| line_of(doc, coordinates), |t| line_of(doc, t)) as usize;
    let mut points = Vec::new();
    let tuples = text_node.and_then(|t| t.text()).unwrap_or("");
    for (k, line) in tuples.lines().enumerate() {
        for tuple in line.split_whitespace() {
            let p = kml_tuple(tuple).map_err(|reason| GeoError::Point {
                file: file.into(),
                format: GeoFormat::Kml,
                at: format!("point {} (line {})", points.len() + 1, first_line + k),
                reason,
            })?;
            push_point(&mut points, p, file)?;
        }
    }
    Ok(points)
}

/// One KML tuple `lon,lat[,alt]`; the altitude must be a number but is not kept.
fn kml_tuple(tuple: &str) -> Result<GeoPoint, String> {
    let bad = || format!("`{}` is not lon,lat[,alt]", clip(tuple));
    let mut fields = tuple.split(',');
    let mut num = || -> Result<Option<f64>, String> {
        fields.next().map(|f| f.parse::<f64>().map_err(|_| bad())).transpose()
    };
    let (Some(lon_deg), Some(lat_deg)) = (num()?, num()?) else {
        return Err(bad());
    };
    num()?;
    if num()?.is_some() {
        return Err(bad());
    }
    let p = GeoPoint { lat_deg, lon_deg };
    p.check()?;
    Ok(p)
}

// ---- QGC WPL 110 ----------------------------------------------------------------------------

/// The NAV_WAYPOINT rows of a QGC WPL 110 file in order, without the home row (index 0).
fn wpl_route(text: &str, file: &str) -> Result<Vec<GeoPoint>, GeoError> {
    let line_err = |line: usize, reason: String| GeoError::Line {
        file: file.into(),
        format: GeoFormat::QgcWpl,
        line,
        reason,
    };
    let mut rows = text.lines().enumerate().map(|(i, l)| (i + 1, l)).filter(|(_, l)| !l.trim().is_empty());
    if let Some((line, header)) = rows.next()
        && strip_bom(header).trim() != "QGC WPL 110"
    {
        return Err(line_err(
            line,
            format!("the header is `{}`; only `QGC WPL 110` is read", clip(strip_bom(header).trim())),
        ));
    }
    let mut points = Vec::new();
    let mut previous: Option<u64> = None;
    for (line, raw) in rows {
        let row = WplRow::parse(raw).map_err(|reason| line_err(line, reason))?;
        if let Some(prev) = previous
            && row.index <= prev
        {
            return Err(line_err(
                line,
                format!("index {} does not increase (the row before has index {prev})", row.index),
            ));
        }
        previous = Some(row.index);
        if row.index == 0 || row.command != MAV_CMD_NAV_WAYPOINT {
            continue;
        }
        if !GLOBAL_FRAMES.contains(&row.frame) {
            return Err(line_err(
                line,
                format!("frame {} is not a global frame (LAT/LON would be local metres)", row.frame),
            ));
        }
        let p = row.point().map_err(|reason| GeoError::Point {
            file: file.into(),
            format: GeoFormat::QgcWpl,
            at: format!("point {} (line {line})", points.len() + 1),
            reason,
        })?;
        push_point(&mut points, p, file)?;
    }
    Ok(points)
}

/// The fields of a QGC WPL row that a route needs.
struct WplRow<'a> {
    index: u64,
    frame: u8,
    command: u16,
    lat: &'a str,
    lon: &'a str,
    alt: &'a str,
}

impl<'a> WplRow<'a> {
    /// Splits `INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE` (tabs or spaces).
    fn parse(raw: &'a str) -> Result<Self, String> {
        let mut f = [""; WPL_COLUMNS];
        let mut n = 0;
        for field in raw.split_whitespace() {
            if n < WPL_COLUMNS {
                f[n] = field;
            }
            n += 1;
        }
        if n != WPL_COLUMNS {
            return Err(format!(
                "{n} fields; a row is INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE"
            ));
        }
        let int = |name: &str, v: &str| format!("{name} `{}` is not a whole number in range", clip(v));
        Ok(WplRow {
            index: f[0].parse().map_err(|_| int("INDEX", f[0]))?,
            frame: f[2].parse().map_err(|_| int("FRAME", f[2]))?,
            command: f[3].parse().map_err(|_| int("COMMAND", f[3]))?,
            lat: f[8],
            lon: f[9],
            alt: f[10],
        })
    }

    /// The checked point of a waypoint row; ALT must be a number but is not kept.
    fn point(&self) -> Result<GeoPoint, String> {
        let num = |name: &str, v: &str| -> Result<f64, String> {
            v.parse().map_err(|_| format!("{name} `{}` is not a number", clip(v)))
        };
        let p = GeoPoint { lat_deg: num("LAT", self.lat)?, lon_deg: num("LON", self.lon)? };
        num("ALT", self.alt)?;
        p.check()?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const GEOJSON: &str = r#"{"type":"FeatureCollection","features":[
        {"type":"Feature","properties":{},"geometry":{"type":"Point","coordinates":[8.5,47.3]}},
        {"type":"Feature","properties":{"name":"r"},"geometry":{"type":"LineString",
         "coordinates":[[8.5,47.3,400],[8.501,47.3],[8.501,47.301,401.5]]}}]}"#;

    const GPX: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1">
  <wpt lat="1" lon="1"/>
  <trk><name>r</name>
    <trkseg><trkpt lat="47.3" lon="8.5"><ele>400</ele></trkpt><trkpt lat="47.3" lon="8.501"/></trkseg>
    <trkseg><trkpt lat="47.301" lon="8.501"/></trkseg>
  </trk>
</gpx>
"#;

    const KML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2"><Document><Placemark><name>r</name>
<Point><coordinates>1,1</coordinates></Point>
<LineString><coordinates>
  8.5,47.3,400 8.501,47.3
  8.501,47.301
</coordinates></LineString></Placemark></Document></kml>
"#;

    const WPL: &str = "QGC WPL 110\n\
0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t400\t1\n\
1\t0\t3\t16\t0\t0\t0\t0\t47.3\t8.5\t10\t1\n\
2\t0\t3\t178\t0\t1.5\t0\t0\t0\t0\t0\t1\n\
3\t0\t3\t16\t0\t0\t0\t0\t47.3\t8.501\t10\t1\n\
5 0 3 16 0 0 0 0 47.301 8.501 10 1\n";

    fn expected() -> Vec<GeoPoint> {
        [(47.3, 8.5), (47.3, 8.501), (47.301, 8.501)]
            .iter()
            .map(|&(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
            .collect()
    }

    fn err(text: &str) -> String {
        parse_route(text, "r.x").unwrap_err().to_string()
    }

    #[test]
    fn each_format_is_recognised_by_its_content() {
        for (text, format) in [
            (GEOJSON, GeoFormat::GeoJson),
            (GPX, GeoFormat::Gpx),
            (KML, GeoFormat::Kml),
            (WPL, GeoFormat::QgcWpl),
        ] {
            // A misleading name does not matter.
            let r = parse_route(text, "route.txt").unwrap();
            assert_eq!(r.format, format);
            assert_eq!(r.points, expected(), "{format}");
        }
    }

    #[test]
    fn a_byte_order_mark_and_leading_blank_lines_are_accepted() {
        let r = parse_route(&format!("\u{feff}\n\n{WPL}"), "r.waypoints").unwrap();
        assert_eq!(r.points, expected());
        assert!(parse_route(&format!("\u{feff}{GPX}"), "r.gpx").is_ok());
    }

    #[test]
    fn geojson_geometry_and_feature_forms_are_read() {
        let ls = r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.501,47.3]]}"#;
        assert_eq!(parse_route(ls, "r.geojson").unwrap().points.len(), 2);
        let f = format!(r#"{{"type":"Feature","properties":null,"geometry":{ls}}}"#);
        assert_eq!(parse_route(&f, "r.geojson").unwrap().points.len(), 2);
    }

    #[test]
    fn geojson_with_the_wrong_number_of_linestrings_says_what_it_found() {
        let two = GEOJSON.replace(
            r#"{"type":"Point","coordinates":[8.5,47.3]}"#,
            r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.6,47.3]]}"#,
        );
        let e = err(&two);
        assert!(e.contains("a FeatureCollection with 2 LineString features; expected exactly one"), "{e}");
        let none = r#"{"type":"FeatureCollection","features":[{"type":"Feature","geometry":{"type":"Point","coordinates":[1,2]}}]}"#;
        let e = err(none);
        assert!(e.contains("with 0 LineString features (other features: 1 Point)"), "{e}");
        let e = err(r#"{"type":"MultiLineString","coordinates":[]}"#);
        assert!(e.starts_with("r.x: GeoJSON: a MultiLineString; expected a LineString"), "{e}");
        let e = err(r#"{"type":"Feature","geometry":null}"#);
        assert!(e.contains("a Feature without a geometry"), "{e}");
        let e = err(r#"{"fileType":"Plan","mission":{}}"#);
        assert!(e.contains(".plan file"), "{e}");
    }

    #[test]
    fn geojson_bad_positions_name_the_point() {
        let e = err(r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.5,"x"]]}"#);
        assert_eq!(e, "r.x: GeoJSON, point 2: the latitude is a string, not a number");
        let e = err(r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.5,95]]}"#);
        assert_eq!(e, "r.x: GeoJSON, point 2: latitude 95 deg is outside [-90, 90]");
        let e = err(r#"{"type":"LineString","coordinates":[[8.5,47.3,1,2],[8.5,45]]}"#);
        assert!(e.contains("point 1: has 4 elements"), "{e}");
        let e = err(r#"{"type":"LineString","coordinates":[[8.5"#);
        assert!(e.starts_with("r.x: JSON error: ") && e.contains("line 1 column"), "{e}");
    }

    #[test]
    fn gpx_with_two_tracks_or_a_track_and_a_route_is_refused() {
        let two = GPX.replace("</trk>", "</trk><trk><trkseg/></trk>");
        assert!(err(&two).contains("2 trk and 0 rte elements; expected exactly one"), "{}", err(&two));
        let both = GPX.replace("</trk>", "</trk><rte/>");
        assert!(err(&both).contains("1 trk and 1 rte elements"), "{}", err(&both));
        let e = err(r#"<gpx><wpt lat="1" lon="2"/></gpx>"#);
        assert!(e.contains("no trk or rte element (found 1 wpt"), "{e}");
    }

    #[test]
    fn gpx_routes_and_foreign_namespaces_are_read() {
        let rte = r#"<g:gpx xmlns:g="urn:x"><g:rte><g:rtept lat="1" lon="2"/><g:rtept lat="1.5" lon="2"/></g:rte></g:gpx>"#;
        let r = parse_route(rte, "r.gpx").unwrap();
        assert_eq!(r.format, GeoFormat::Gpx);
        assert_eq!(r.points[1], GeoPoint { lat_deg: 1.5, lon_deg: 2.0 });
    }

    #[test]
    fn gpx_bad_points_name_the_point_and_line() {
        let e = err(&GPX.replace(r#"lon="8.501"/></trkseg>"#, r#"lon="east"/></trkseg>"#));
        assert_eq!(e, "r.x: GPX 1.1, point 2 (line 5): `lon` = \"east\" is not a number");
        let e = err(&GPX.replace(r#"lat="47.301""#, r#"lat="-91""#));
        assert_eq!(e, "r.x: GPX 1.1, point 3 (line 6): latitude -91 deg is outside [-90, 90]");
        let e = err(&GPX.replace(r#"lat="47.301" "#, ""));
        assert!(e.contains("point 3 (line 6): no `lat` attribute"), "{e}");
    }

    #[test]
    fn kml_needs_exactly_one_linestring() {
        let two = KML.replace("</Placemark>", "</Placemark><Placemark><LineString/></Placemark>");
        assert!(err(&two).contains("KML 2.2: 2 LineString elements; expected exactly one"), "{}", err(&two));
        let e = err(r#"<kml><Placemark><Point><coordinates>1,2</coordinates></Point></Placemark></kml>"#);
        assert!(e.contains("no LineString element"), "{e}");
        let e = err("<kml>\n<LineString></LineString></kml>");
        assert!(e.contains("the LineString at line 2 has no coordinates"), "{e}");
    }

    #[test]
    fn kml_bad_tuples_name_the_point_and_line() {
        let e = err(&KML.replace("8.501,47.301", "8.501;47.301"));
        assert_eq!(e, "r.x: KML 2.2, point 3 (line 6): `8.501;47.301` is not lon,lat[,alt]");
        let e = err(&KML.replace("8.501,47.3\n", "181,47.3\n"));
        assert_eq!(e, "r.x: KML 2.2, point 2 (line 5): longitude 181 deg is outside [-180, 180]");
        assert!(err(&KML.replace("8.501,47.301", "8.501,47.301,1,1")).contains("point 3"));
    }

    #[test]
    fn wpl_rows_are_checked_and_named_by_line() {
        let e = err(&WPL.replace("3\t0\t3\t16", "1\t0\t3\t16"));
        assert_eq!(e, "r.x: QGC WPL 110, line 5: index 1 does not increase (the row before has index 2)");
        let e = err(&WPL.replace("47.301", "north"));
        assert_eq!(e, "r.x: QGC WPL 110, point 3 (line 6): LAT `north` is not a number");
        let e = err(&WPL.replace("8.501\t10", "200\t10"));
        assert!(e.contains("point 2 (line 5): longitude 200 deg"), "{e}");
        let e = err(&WPL.replace("\t10\t1\n2", "\t1\n2"));
        assert!(e.contains("line 3: 11 fields"), "{e}");
        let e = err(&WPL.replace("1\t0\t3\t16", "1\t0\t1\t16"));
        assert!(e.contains("line 3: frame 1 is not a global frame"), "{e}");
        let e = err(&WPL.replace("QGC WPL 110", "QGC WPL 120"));
        assert!(e.contains("line 1: the header is `QGC WPL 120`"), "{e}");
    }

    #[test]
    fn unrecognised_content_says_what_was_tried_and_what_the_name_suggested() {
        let e = parse_route("lat,lon\n1,2\n", "r.gpx").unwrap_err().to_string();
        assert_eq!(
            e,
            "r.gpx: not recognised as GeoJSON, GPX 1.1, KML 2.2 or QGC WPL 110: the text starts with \
             `lat,lon`; the name suggests GPX 1.1, which starts with `<` (XML)"
        );
        let e = err("<svg></svg>");
        assert!(e.contains("root element is `svg`, not `gpx` or `kml`"), "{e}");
    }

    #[test]
    fn empty_short_and_unterminated_inputs_are_errors() {
        assert_eq!(err(" \n\t"), "r.x: the file is empty");
        let e = err(r#"{"type":"LineString","coordinates":[[8.5,47.3],[8.5,47.3]]}"#);
        assert_eq!(e, "r.x: the route needs at least 2 distinct points, found 1");
        let e = err("<gpx>\n<trk><trkseg>\n<trkpt lat=\"1\" lon=\"2\"/>");
        assert!(e.starts_with("r.x: XML error: ") && e.contains("(the text ends at 3:25)"), "{e}");
        let e = err("<gpx><trk></gpx>");
        assert!(e.contains("expected 'trk' tag, not 'gpx' at 1:11"), "{e}");
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let json = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
        assert!(err(&format!("{{\"type\":{json}}}")).contains("JSON error"));
        let xml = format!("<gpx>{}{}</gpx>", "<a>".repeat(100_000), "</a>".repeat(100_000));
        assert!(err(&xml).contains("no trk or rte"));
    }

    #[test]
    fn too_many_points_is_an_error() {
        let mut wpl = String::from("QGC WPL 110\n");
        for i in 1..=MAX_ROUTE_POINTS + 1 {
            wpl.push_str(&format!("{i} 0 0 16 0 0 0 0 {} 8.5 0 1\n", 47.0 + i as f64 * 1e-6));
        }
        assert_eq!(err(&wpl), format!("r.x: more than {MAX_ROUTE_POINTS} points"));
    }

    /// Valid files of each format, the seeds of the mutations.
    fn seeds() -> [&'static str; 4] {
        [GEOJSON, GPX, KML, WPL]
    }

    /// A mutation of a byte string: replace, insert, delete a range, or duplicate a range.
    fn mutate(mut bytes: Vec<u8>, ops: &[(u8, usize, usize, u8)]) -> Vec<u8> {
        for &(op, a, b, byte) in ops {
            let n = bytes.len();
            let (i, j) = (a % (n + 1), b % (n + 1));
            let (lo, hi) = (i.min(j), i.max(j));
            match op % 5 {
                0 if i < n => bytes[i] = byte,
                1 => bytes.insert(i, byte),
                2 => {
                    bytes.drain(lo..hi);
                }
                3 => {
                    let chunk = bytes[lo..hi].to_vec();
                    bytes.splice(i..i, chunk);
                }
                _ => bytes.truncate(i),
            }
        }
        bytes
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let text = String::from_utf8_lossy(&bytes);
            let _ = parse_route(&text, "r.bin");
        }

        #[test]
        fn mutated_valid_files_never_panic(
            seed in 0usize..4,
            ops in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>(), any::<u8>()), 1..8),
        ) {
            let bytes = mutate(seeds()[seed].as_bytes().to_vec(), &ops);
            let text = String::from_utf8_lossy(&bytes);
            let _ = parse_route(&text, "r.mut");
        }
    }
}
