//! The site's datum: the origin of the ENU world frame. Every process of the stack (drivers,
//! controller, live view, tools) takes it from here, from the one configuration file, so a route,
//! a fence and the GNSS fixes are all converted about the same point.
//!
//! `[gps] datum = "keys"` (the default) reads `datum_lat_deg`, `datum_lon_deg` and
//! `datum_height_m`; `datum = "route_start"` takes latitude and longitude from the first point of
//! `[path] geo_file` (with `datum_height_m`), so a user with a geographic route never types one.

use std::path::Path;

use crate::config::{ConfigError, ConfigFile, check_range};

use super::{Datum, load_route};

/// `[gps] datum`: where the datum comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DatumSource {
    /// `datum_lat_deg`, `datum_lon_deg`, `datum_height_m`.
    #[default]
    Keys,
    /// The first point of `[path] geo_file` (`kind = "geo"`), at `datum_height_m`.
    RouteStart,
}

/// The allowed values of `[gps] datum`, for the key declarations.
pub const DATUM_SOURCES: &[&str] = &["keys", "route_start"];

/// The datum of the configuration `file` (see the module's doc). Fails with the key at fault: a
/// key out of range, `route_start` without a geographic route, or a route file that cannot be read.
pub fn datum(file: &ConfigFile) -> Result<Datum, ConfigError> {
    let height_m = number(file, "datum_height_m", -1000.0, 1e4)?;
    match source(file)? {
        DatumSource::Keys => Ok(Datum {
            lat_deg: number(file, "datum_lat_deg", -90.0, 90.0)?,
            lon_deg: number(file, "datum_lon_deg", -180.0, 180.0)?,
            height_m,
        }),
        DatumSource::RouteStart => {
            let route_start = "\"route_start\"";
            if file.get("path", "kind").and_then(|v| v.as_str()) != Some("geo") {
                let why = "needs path.kind = \"geo\": the datum is the first point of path.geo_file";
                return Err(ConfigError::invalid("gps.datum", route_start, why));
            }
            let Some(route) = file.get("path", "geo_file").and_then(|v| v.as_str()) else {
                let why = "required when path.kind = \"geo\" (and by gps.datum = \"route_start\")";
                return Err(ConfigError::invalid("path.geo_file", "(missing)", why));
            };
            let route = load_route(Path::new(route)).map_err(|e| {
                ConfigError::invalid(
                    "gps.datum",
                    route_start,
                    format!("cannot take the route's first point: {e}"),
                )
            })?;
            let first = route.points[0];
            Ok(Datum { lat_deg: first.lat_deg, lon_deg: first.lon_deg, height_m })
        }
    }
}

/// `[gps] datum`, checked.
pub fn source(file: &ConfigFile) -> Result<DatumSource, ConfigError> {
    match file.get("gps", "datum") {
        None => Ok(DatumSource::Keys),
        Some(v) => match v.as_str() {
            Some("keys") => Ok(DatumSource::Keys),
            Some("route_start") => Ok(DatumSource::RouteStart),
            _ => Err(ConfigError::invalid("gps.datum", v, "must be \"keys\" or \"route_start\"")),
        },
    }
}

/// A number of `[gps]` (0 when absent, as the section's defaults), within `[lo, hi]`.
fn number(file: &ConfigFile, key: &str, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    let name = format!("gps.{key}");
    let Some(v) = file.get("gps", key) else { return Ok(0.0) };
    let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let x = x.ok_or_else(|| ConfigError::invalid(&name, v, "must be a number"))?;
    check_range(&name, x, lo, hi)?;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> ConfigFile {
        ConfigFile::parse(text, "t.toml").unwrap()
    }

    #[test]
    fn the_keys_give_the_datum_and_absent_keys_the_placeholder() {
        let d =
            datum(&file("[gps]\ndatum_lat_deg = 47.5\ndatum_lon_deg = 8\ndatum_height_m = 400\n")).unwrap();
        assert_eq!(d, Datum { lat_deg: 47.5, lon_deg: 8.0, height_m: 400.0 });
        assert!(datum(&file("")).unwrap().is_placeholder());
        let e = datum(&file("[gps]\ndatum_lat_deg = 91\n")).unwrap_err().to_string();
        assert!(e.contains("gps.datum_lat_deg") && e.contains("90"), "{e}");
        let e = datum(&file("[gps]\ndatum = \"north_pole\"\n")).unwrap_err().to_string();
        assert!(e.contains("gps.datum") && e.contains("route_start"), "{e}");
    }

    #[test]
    fn route_start_takes_the_first_point_of_the_route() {
        let dir = std::env::temp_dir().join(format!("obqac_site_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let route = dir.join("r.geojson");
        std::fs::write(&route, r#"{"type":"LineString","coordinates":[[8.5,47.25,430],[8.501,47.25]]}"#)
            .unwrap();
        let text = format!(
            "[gps]\ndatum = \"route_start\"\ndatum_lat_deg = 1\ndatum_height_m = 410\n\
             [path]\nkind = \"geo\"\ngeo_file = {:?}\n",
            route.display().to_string()
        );
        let d = datum(&file(&text)).unwrap();
        assert_eq!(d, Datum { lat_deg: 47.25, lon_deg: 8.5, height_m: 410.0 });
        let e = datum(&file("[gps]\ndatum = \"route_start\"\n")).unwrap_err().to_string();
        assert!(e.contains("path.kind = \"geo\""), "{e}");
        std::fs::write(&route, "").unwrap();
        let e = datum(&file(&text)).unwrap_err().to_string();
        assert!(e.contains("gps.datum") && e.contains("r.geojson"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
