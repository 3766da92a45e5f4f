//! Writers that export a route to check it on a map: GeoJSON, GPX 1.1 and KML 2.2, coordinates
//! with 9 decimals (0.1 mm). Each parses back with [`super::parse_route`] to the same points when
//! they are valid and at least two are distinct.

use std::fmt::Write as _;

use super::GeoPoint;

/// A GeoJSON Feature with a LineString, its `name` property set.
pub fn to_geojson(points: &[GeoPoint], name: &str) -> String {
    let mut out = String::with_capacity(100 + 32 * points.len());
    let name = serde_json::Value::from(name);
    out.push_str("{\"type\":\"Feature\",\"properties\":{\"name\":");
    let _ = write!(out, "{name}");
    out.push_str("},\"geometry\":{\"type\":\"LineString\",\"coordinates\":[");
    for (i, p) in points.iter().enumerate() {
        let sep = if i == 0 { "\n" } else { ",\n" };
        let _ = write!(out, "{sep}[{:.9},{:.9}]", p.lon_deg, p.lat_deg);
    }
    out.push_str("\n]}}\n");
    out
}

/// A GPX 1.1 document with one track of one segment.
pub fn to_gpx(points: &[GeoPoint], name: &str) -> String {
    let mut out = String::with_capacity(300 + 48 * points.len());
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str("<gpx version=\"1.1\" creator=\"obqac\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n");
    let _ = writeln!(out, "  <trk>\n    <name>{}</name>\n    <trkseg>", xml_escape(name));
    for p in points {
        let _ = writeln!(out, "      <trkpt lat=\"{:.9}\" lon=\"{:.9}\"/>", p.lat_deg, p.lon_deg);
    }
    out.push_str("    </trkseg>\n  </trk>\n</gpx>\n");
    out
}

/// A KML 2.2 document with one Placemark holding a LineString.
pub fn to_kml(points: &[GeoPoint], name: &str) -> String {
    let mut out = String::with_capacity(400 + 32 * points.len());
    let name = xml_escape(name);
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str("<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n");
    let _ =
        writeln!(out, "  <Document>\n    <name>{name}</name>\n    <Placemark>\n      <name>{name}</name>");
    out.push_str("      <LineString>\n        <tessellate>1</tessellate>\n        <coordinates>\n");
    for p in points {
        let _ = writeln!(out, "          {:.9},{:.9}", p.lon_deg, p.lat_deg);
    }
    out.push_str("        </coordinates>\n      </LineString>\n    </Placemark>\n  </Document>\n</kml>\n");
    out
}

/// Text for XML content or attributes: `&<>"'` escaped, and the characters XML 1.0 forbids even
/// as references (controls other than tab, newline and return; U+FFFE, U+FFFF) dropped.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if c.is_control() && (c as u32) < 0x20 => {}
            '\u{fffe}' | '\u{ffff}' => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::{GeoFormat, parse_route};
    use super::*;
    use proptest::prelude::*;

    fn route() -> Vec<GeoPoint> {
        [(47.397741912, 8.545593812), (47.3981, 8.5461), (-33.8688, 151.2093), (0.0, -179.999999999)]
            .iter()
            .map(|&(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg })
            .collect()
    }

    fn assert_same(got: &[GeoPoint], want: &[GeoPoint]) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g.lat_deg - w.lat_deg).abs() <= 1e-9 && (g.lon_deg - w.lon_deg).abs() <= 1e-9,
                "{g:?} vs {w:?}"
            );
        }
    }

    #[test]
    fn each_writer_parses_back_to_the_same_points() {
        let name = "Tom's <route> & \"more\"";
        for (text, format) in [
            (to_geojson(&route(), name), GeoFormat::GeoJson),
            (to_gpx(&route(), name), GeoFormat::Gpx),
            (to_kml(&route(), name), GeoFormat::Kml),
        ] {
            let r = parse_route(&text, "out").unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(r.format, format);
            assert_same(&r.points, &route());
        }
    }

    #[test]
    fn names_are_escaped_for_xml() {
        assert_eq!(xml_escape("a&b<c>d\"e'f"), "a&amp;b&lt;c&gt;d&quot;e&apos;f");
        assert_eq!(xml_escape("x\u{1}\u{7f}y\u{fffe}\tz"), "x\u{7f}y\tz");
        let gpx = to_gpx(&route(), "</name><trk>");
        assert!(gpx.contains("<name>&lt;/name&gt;&lt;trk&gt;</name>"), "{gpx}");
        let json = to_geojson(&route(), "a\"b\\c\n");
        assert!(json.contains(r#""name":"a\"b\\c\n""#), "{json}");
    }

    #[test]
    fn coordinates_have_nine_decimals() {
        let p = [GeoPoint { lat_deg: 1.0, lon_deg: 2.0 }];
        assert!(to_geojson(&p, "").contains("[2.000000000,1.000000000]"));
        assert!(to_gpx(&p, "").contains("lat=\"1.000000000\" lon=\"2.000000000\""));
        assert!(to_kml(&p, "").contains("2.000000000,1.000000000\n"));
    }

    proptest! {
        #[test]
        fn any_name_and_valid_points_round_trip(
            name in "\\PC*|[\\x00-\\x1f&<>\"']{0,12}",
            pts in proptest::collection::vec((-90.0f64..=90.0, -180.0f64..=180.0), 2..20),
        ) {
            let mut pts: Vec<GeoPoint> = pts.into_iter().map(|(lat_deg, lon_deg)| GeoPoint { lat_deg, lon_deg }).collect();
            pts[1].lat_deg = if pts[0].lat_deg > 0.0 { -1.0 } else { 1.0 };
            for text in [to_geojson(&pts, &name), to_gpx(&pts, &name), to_kml(&pts, &name)] {
                let r = parse_route(&text, "out");
                prop_assert!(r.is_ok(), "{r:?}\n{text}");
                let r = r.unwrap();
                prop_assert_eq!(r.points.len(), pts.len());
                for (g, w) in r.points.iter().zip(&pts) {
                    prop_assert!((g.lat_deg - w.lat_deg).abs() <= 1e-9 && (g.lon_deg - w.lon_deg).abs() <= 1e-9);
                }
            }
        }
    }
}
