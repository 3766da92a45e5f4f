//! The GeoJSON reading that routes and polygons share: the one geometry of the wanted type out of
//! a geometry, a Feature or a FeatureCollection, and its positions `[lon, lat(, alt)]`.

use std::collections::BTreeMap;

use serde_json::Value;

use super::{GeoError, GeoFormat, GeoPoint};

/// Parses JSON text (serde_json limits nesting to 128 levels, so no stack overflow).
pub(super) fn parse(text: &str, file: &str) -> Result<Value, GeoError> {
    serde_json::from_str(text).map_err(|e| GeoError::Syntax {
        file: file.into(),
        syntax: "JSON",
        reason: e.to_string(),
    })
}

/// A Structure error of a GeoJSON file.
fn structure(file: &str, reason: String) -> GeoError {
    GeoError::Structure { file: file.into(), format: GeoFormat::GeoJson, reason }
}

/// The `type` member of an object.
fn type_of(v: &Value) -> Option<&str> {
    v.get("type").and_then(Value::as_str)
}

/// What a JSON value is, for messages (never the value itself, which may be huge).
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// At most this many characters of a name from the file go into a message.
const NAME_CHARS: usize = 40;

/// A name from the file, shortened for a message.
pub(super) fn clip(s: &str) -> String {
    let mut out: String = s.chars().take(NAME_CHARS).flat_map(char::escape_debug).collect();
    if s.chars().nth(NAME_CHARS).is_some() {
        out.push('…');
    }
    out
}

/// The geometry type of a feature, for counting: `None` when it has no geometry object.
fn feature_geometry_type(f: &Value) -> Option<&str> {
    f.get("geometry").and_then(type_of)
}

/// "2 Point, 1 Polygon" for the geometries that are not the wanted one (the first few kinds).
fn summary(others: &BTreeMap<&str, usize>) -> String {
    let mut parts: Vec<String> = others.iter().take(5).map(|(t, n)| format!("{n} {}", clip(t))).collect();
    if others.len() > 5 {
        parts.push("…".into());
    }
    if parts.is_empty() { String::new() } else { format!(" (other features: {})", parts.join(", ")) }
}

/// The one geometry of type `wanted` in a FeatureCollection.
fn from_collection<'a>(root: &'a Value, wanted: &str, file: &str) -> Result<&'a Value, GeoError> {
    let features = root
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| structure(file, "a FeatureCollection without a \"features\" array".into()))?;
    let mut found = None;
    let mut count = 0usize;
    let mut others: BTreeMap<&str, usize> = BTreeMap::new();
    for f in features {
        match feature_geometry_type(f) {
            Some(t) if t == wanted => {
                count += 1;
                found = found.or(f.get("geometry"));
            }
            other => *others.entry(other.unwrap_or("without geometry")).or_default() += 1,
        }
    }
    match found {
        Some(g) if count == 1 => Ok(g),
        _ => Err(structure(
            file,
            format!(
                "a FeatureCollection with {count} {wanted} features{}; expected exactly one",
                summary(&others)
            ),
        )),
    }
}

/// The `coordinates` array of the one geometry of type `wanted` ("LineString", "Polygon"): the
/// document is that geometry, a Feature with one, or a FeatureCollection with exactly one.
pub(super) fn coordinates<'a>(root: &'a Value, wanted: &str, file: &str) -> Result<&'a Value, GeoError> {
    let expected = format!(
        "expected a {wanted}, a Feature with one, or a FeatureCollection with exactly one {wanted} feature"
    );
    let geometry = match type_of(root) {
        Some("FeatureCollection") => from_collection(root, wanted, file)?,
        Some("Feature") => match root.get("geometry") {
            Some(g) if type_of(g) == Some(wanted) => g,
            Some(g) if g.is_object() => {
                let t = clip(type_of(g).unwrap_or("geometry without a type"));
                return Err(structure(file, format!("a Feature whose geometry is a {t}; {expected}")));
            }
            _ => return Err(structure(file, format!("a Feature without a geometry; {expected}"))),
        },
        Some(t) if t == wanted => root,
        Some(t) => return Err(structure(file, format!("a {}; {expected}", clip(t)))),
        None if root.get("fileType").and_then(Value::as_str) == Some("Plan") => {
            return Err(structure(
                file,
                "a QGroundControl .plan file, not GeoJSON; export the mission as a .waypoints \
                 file (QGC WPL 110)"
                    .into(),
            ));
        }
        None => {
            return Err(structure(
                file,
                format!("{} without a \"type\" member, so not GeoJSON; {expected}", kind(root)),
            ));
        }
    };
    match geometry.get("coordinates") {
        Some(c) if c.is_array() => Ok(c),
        _ => Err(structure(file, format!("the {wanted} has no \"coordinates\" array"))),
    }
}

/// One position `[lon, lat(, alt)]`, checked; the altitude must be a number but is not kept.
fn position(v: &Value) -> Result<GeoPoint, String> {
    let a = v.as_array().ok_or_else(|| format!("is {}, not a position [lon, lat(, alt)]", kind(v)))?;
    if !(2..=3).contains(&a.len()) {
        return Err(format!("has {} elements; a position is [lon, lat] or [lon, lat, alt]", a.len()));
    }
    let num = |i: usize, name: &str| {
        a[i].as_f64().ok_or_else(|| format!("the {name} is {}, not a number", kind(&a[i])))
    };
    let p = GeoPoint { lon_deg: num(0, "longitude")?, lat_deg: num(1, "latitude")? };
    if a.len() == 3 {
        num(2, "altitude")?;
    }
    p.check()?;
    Ok(p)
}

/// An array of at most `limit` positions; `what` names the array in messages and `at(i)` the
/// 1-based position `i`.
pub(super) fn positions(
    v: &Value,
    limit: usize,
    file: &str,
    what: &str,
    at: &dyn Fn(usize) -> String,
) -> Result<Vec<GeoPoint>, GeoError> {
    let a = v
        .as_array()
        .ok_or_else(|| structure(file, format!("{what} is {}, not an array of positions", kind(v))))?;
    if a.len() > limit {
        return Err(GeoError::TooManyPoints { file: file.into(), limit });
    }
    let mut out = Vec::with_capacity(a.len());
    for (i, p) in a.iter().enumerate() {
        let p = position(p).map_err(|reason| GeoError::Point {
            file: file.into(),
            format: GeoFormat::GeoJson,
            at: at(i + 1),
            reason,
        })?;
        out.push(p);
    }
    Ok(out)
}
