//! Paths and the reference trajectory: built-in shapes, waypoint files and geographic routes
//! (`[path]`), resampled at constant speed.

#![forbid(unsafe_code)]

pub mod csv;
pub mod fit;
pub mod reference;
pub mod shapes;
pub mod teach;

use crate::config::schema::{Allowed, Apply, Keys, key};
use std::path::PathBuf;

use crate::config::{ConfigError, ConfigFile, Validate};
use crate::geo::{Datum, GeoError};
use serde::{Deserialize, Serialize};

pub use reference::{End, Heading, Reference};
pub use shapes::Polyline;

/// Built-in path shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Lemniscate of eq. 21.
    #[default]
    Lemniscate,
    /// Circle, radius 2 m.
    Circle,
    /// Rectangle 5 m x 4 m, clockwise.
    Rectangle,
    /// Straight line of 100 m.
    Line,
    /// Waypoints from `path.csv_file`.
    Csv,
    /// A route in latitude/longitude from `path.geo_file` (GeoJSON, GPX, KML or a QGC WPL
    /// mission), converted to ENU about the datum.
    Geo,
}

/// Reference heading modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HeadingMode {
    /// Direction of travel.
    #[default]
    Tangent,
    /// Face `path.face_point`.
    FacePoint,
    /// `path.constant_heading_rad`.
    Constant,
    /// The heading column of the waypoint file.
    File,
}

/// End-of-path behaviour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EndMode {
    /// Stay at the last point; the robot comes to rest.
    #[default]
    Stop,
    /// Run `path.laps` laps of a closed path.
    Loop,
}

/// Where the path is in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Anchor {
    /// The path is given in the world ENU frame.
    #[default]
    Absolute,
    /// The path is moved and rotated so that it begins at the robot's pose when tracking starts.
    StartPose,
}

/// `[path]`: which path, how fast, which heading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathConfig {
    /// Shape.
    pub kind: PathKind,
    /// Waypoint file for `kind = "csv"`.
    pub csv_file: Option<PathBuf>,
    /// Geographic route file for `kind = "geo"`.
    pub geo_file: Option<PathBuf>,
    /// Translation applied after scaling and rotating, metres.
    pub centre: [f64; 2],
    /// Scale factor of the shape.
    pub scale: f64,
    /// Rotation of the shape about its own origin, rad.
    pub rotation_rad: f64,
    /// Reference speed `v_r`, m/s.
    pub speed_mps: f64,
    /// Heading mode.
    pub heading: HeadingMode,
    /// Point to face for `heading = "face_point"`.
    pub face_point: [f64; 2],
    /// Heading for `heading = "constant"`, rad.
    pub constant_heading_rad: f64,
    /// Body-height reference, m.
    pub z_m: f64,
    /// End-of-path behaviour.
    pub end: EndMode,
    /// Laps for `end = "loop"`.
    pub laps: u32,
    /// Anchoring (used by the daemon; the simulator always starts the path where it is defined).
    pub anchor: Anchor,
    /// The site's datum ([`crate::geo::site::datum`]), which a geographic route needs to become
    /// ENU metres. Not a key of `[path]`: set by [`PathConfig::from_file`].
    #[serde(skip)]
    pub datum: Option<Datum>,
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            kind: PathKind::Lemniscate,
            csv_file: None,
            geo_file: None,
            centre: [0.0, 0.0],
            scale: 1.0,
            rotation_rad: 0.0,
            speed_mps: 0.35,
            heading: HeadingMode::Tangent,
            face_point: [0.0, 0.0],
            constant_heading_rad: 0.0,
            z_m: 0.29,
            end: EndMode::Stop,
            laps: 1,
            anchor: Anchor::Absolute,
            datum: None,
        }
    }
}

/// The most reference samples a configuration may imply (16 MB of poses; 6.9 h at 20 Hz). The
/// reference is built in full before a run, so its size is checked before anything is allocated.
pub const MAX_REFERENCE_POINTS: usize = 500_000;

/// Every point of a path (waypoints, the shape after scaling, rotating and moving, the face point)
/// lies within this distance of the ENU origin (the datum) on each axis, m. Farther out the
/// datum's tangent plane is no longer a good model of the ground.
pub const MAX_COORDINATE_M: f64 = 100_000.0;

/// A path shorter than this is degenerate (every waypoint the same point), m.
pub const MIN_PATH_LENGTH_M: f64 = 1e-3;

/// A problem building the path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// Invalid configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad waypoint file.
    #[error(transparent)]
    Csv(#[from] csv::CsvError),
    /// Bad geographic route file.
    #[error("path.geo_file {0}")]
    Geo(#[from] GeoError),
    /// The keys together imply a reference larger than [`MAX_REFERENCE_POINTS`].
    #[error(
        "path.*: the reference would have {points:.0} points (limit {limit}); it is implied by {keys}: \
         shorten the path or the laps, or raise the speed or the period"
    )]
    TooLong {
        /// Points the configuration implies.
        points: f64,
        /// [`MAX_REFERENCE_POINTS`].
        limit: usize,
        /// The keys and values that imply it.
        keys: String,
    },
    /// The path has (almost) no length.
    #[error("path.{source_key}: the path is degenerate: every point is the same ({length_m:.2e} m long)")]
    Degenerate {
        /// `kind`/`scale` or `csv_file`.
        source_key: &'static str,
        /// Its length, m.
        length_m: f64,
    },
    /// A point of the transformed path is too far from the datum.
    #[error(
        "path.{source_key}: the path reaches ({x:.3e}, {y:.3e}) m, farther than {limit} m from the datum \
         on an axis (path.centre, path.scale and the waypoints together)"
    )]
    OutOfRange {
        /// `centre`/`scale` or `csv_file`.
        source_key: &'static str,
        /// Offending point, m.
        x: f64,
        /// Offending point, m.
        y: f64,
        /// [`MAX_COORDINATE_M`].
        limit: f64,
    },
}

impl Validate for PathConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        PATH_KEYS.numbers("centre", &self.centre, None)?;
        PATH_KEYS.number("scale", self.scale)?;
        PATH_KEYS.number("rotation_rad", self.rotation_rad)?;
        PATH_KEYS.number("speed_mps", self.speed_mps)?;
        PATH_KEYS.number("z_m", self.z_m)?;
        PATH_KEYS.number("constant_heading_rad", self.constant_heading_rad)?;
        PATH_KEYS.numbers("face_point", &self.face_point, None)?;
        PATH_KEYS.integer("laps", self.laps as i64)?;
        self.validate_files()?;
        if self.heading == HeadingMode::File && self.kind != PathKind::Csv {
            return Err(ConfigError::invalid(
                "path.heading",
                "\"file\"",
                "needs path.kind = \"csv\" with a heading column",
            ));
        }
        Ok(())
    }
}

impl PathConfig {
    /// Reads `[path]` of `file` with the site's datum, which a geographic route needs (the one
    /// way every process builds the path from a file).
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let mut path: PathConfig = file.section("path")?;
        if path.kind == PathKind::Geo {
            path.datum = Some(crate::geo::site::datum(file)?);
        }
        Ok(path)
    }

    /// Each file key with its kind, and the keys that do not apply to a geographic route.
    fn validate_files(&self) -> Result<(), ConfigError> {
        for (kind, key, value) in
            [(PathKind::Csv, "csv_file", &self.csv_file), (PathKind::Geo, "geo_file", &self.geo_file)]
        {
            let name = format!("{kind:?}").to_lowercase();
            match (self.kind == kind, value) {
                (true, None) => {
                    let why = format!("required when path.kind = \"{name}\"");
                    return Err(ConfigError::invalid(format!("path.{key}"), "(missing)", why));
                }
                (false, Some(f)) if kind == PathKind::Geo => {
                    let why = format!("applies only to path.kind = \"{name}\"; remove it or set the kind");
                    return Err(ConfigError::invalid(format!("path.{key}"), format!("{f:?}"), why));
                }
                _ => {}
            }
        }
        if self.kind == PathKind::Geo {
            let placed = "does not apply to path.kind = \"geo\": a geographic route is placed by its \
                          coordinates (remove the key)";
            if self.scale != 1.0 {
                return Err(ConfigError::invalid("path.scale", self.scale, placed));
            }
            if self.rotation_rad != 0.0 {
                return Err(ConfigError::invalid("path.rotation_rad", self.rotation_rad, placed));
            }
            if self.centre != [0.0, 0.0] {
                return Err(ConfigError::invalid("path.centre", format!("{:?}", self.centre), placed));
            }
        }
        Ok(())
    }

    /// The key that names where the path's points come from, for messages.
    fn source_key(&self) -> &'static str {
        match self.kind {
            PathKind::Csv => "csv_file",
            PathKind::Geo => "geo_file",
            _ => "scale",
        }
    }

    /// The polyline in the world frame.
    pub fn polyline(&self) -> Result<Polyline, PathError> {
        let mut line = match self.kind {
            PathKind::Lemniscate => shapes::lemniscate(),
            PathKind::Circle => shapes::circle(),
            PathKind::Rectangle => shapes::rectangle(),
            PathKind::Line => shapes::line(),
            PathKind::Csv => csv::load(self.csv_file.as_deref().expect("validated: csv_file is set"))?,
            PathKind::Geo => self.geo_polyline()?,
        };
        line.transform(self.scale, self.rotation_rad, self.centre);
        let source_key = self.source_key();
        if let Some(p) =
            line.xy.iter().find(|p| !(p[0].abs() <= MAX_COORDINATE_M && p[1].abs() <= MAX_COORDINATE_M))
        {
            let source_key = if source_key == "scale" { "centre" } else { source_key };
            return Err(PathError::OutOfRange { source_key, x: p[0], y: p[1], limit: MAX_COORDINATE_M });
        }
        let length_m = line.length();
        if length_m.is_nan() || length_m < MIN_PATH_LENGTH_M {
            return Err(PathError::Degenerate { source_key, length_m });
        }
        if self.heading == HeadingMode::File && line.heading.is_none() {
            return Err(ConfigError::invalid(
                "path.heading",
                "\"file\"",
                "the waypoint file has no heading column",
            )
            .into());
        }
        Ok(line)
    }

    /// The geographic route in ENU metres about the datum (refused with the placeholder datum).
    fn geo_polyline(&self) -> Result<Polyline, PathError> {
        let file = self.geo_file.as_deref().expect("validated: geo_file is set");
        let Some(datum) = self.datum.filter(|d| !d.is_placeholder()) else {
            return Err(ConfigError::invalid(
                "gps.datum_lat_deg",
                "0.0 (the placeholder)",
                format!(
                    "path.kind = \"geo\" ({}) needs the site's datum: set [gps] datum = \"route_start\" \
                     (the route's first point) or datum_lat_deg and datum_lon_deg",
                    file.display()
                ),
            )
            .into());
        };
        let route = crate::geo::load_route(file)?;
        let xy: Vec<[f64; 2]> = route.points.iter().map(|p| datum.to_east_north(*p)).collect();
        Ok(Polyline { xy, z: None, heading: None })
    }

    /// Builds the reference at period `ts`, with `pad` look-ahead samples, after checking that
    /// its size stays within [`MAX_REFERENCE_POINTS`].
    pub fn reference(&self, ts: f64, pad: usize) -> Result<Reference, PathError> {
        let line = self.polyline()?;
        self.check_size(line.length(), ts, pad)?;
        if self.end == EndMode::Loop && !line.is_closed() {
            return Err(ConfigError::invalid(
                "path.end",
                "\"loop\"",
                "needs a closed path (first point = last point)",
            )
            .into());
        }
        let end = self.reference_end();
        Ok(Reference::build(&line, self.speed_mps, ts, self.reference_heading(), self.z_m, end, pad))
    }

    /// The reference heading rule of `heading`.
    pub fn reference_heading(&self) -> Heading {
        match self.heading {
            HeadingMode::Tangent => Heading::Tangent,
            HeadingMode::FacePoint => Heading::FacePoint(self.face_point),
            HeadingMode::Constant => Heading::Constant(self.constant_heading_rad),
            HeadingMode::File => Heading::FromFile,
        }
    }

    /// The number of samples a reference of a path `length_m` long implies (as
    /// [`Reference::build`] lays them), checked against [`MAX_REFERENCE_POINTS`].
    pub(crate) fn check_size(&self, length_m: f64, ts: f64, pad: usize) -> Result<(), PathError> {
        let points = Reference::points_for(length_m, self.speed_mps, ts, self.reference_end(), pad);
        if points <= MAX_REFERENCE_POINTS as f64 {
            return Ok(());
        }
        let shape = match self.kind {
            PathKind::Csv => {
                format!("path.csv_file = {:?}", self.csv_file.as_deref().unwrap_or(std::path::Path::new("")))
            }
            PathKind::Geo => {
                format!("path.geo_file = {:?}", self.geo_file.as_deref().unwrap_or(std::path::Path::new("")))
            }
            kind => {
                format!("path.kind = {:?}, path.scale = {}", format!("{kind:?}").to_lowercase(), self.scale)
            }
        };
        let laps = match self.end {
            EndMode::Loop => format!(", path.laps = {} (end = \"loop\")", self.laps),
            EndMode::Stop => String::new(),
        };
        let keys = format!(
            "{shape} ({length_m:.1} m){laps}, path.speed_mps = {}, controller.period_s = {ts}",
            self.speed_mps
        );
        Err(PathError::TooLong { points, limit: MAX_REFERENCE_POINTS, keys })
    }

    fn reference_end(&self) -> End {
        match self.end {
            EndMode::Stop => End::Stop,
            EndMode::Loop => End::Loop(self.laps),
        }
    }
}

/// The declared keys of `[path]`.
pub const PATH_KEYS: Keys = Keys {
    section: "path",
    keys: &[
        key(
            "kind",
            Some("\"lemniscate\""),
            Allowed::OneOf(&["lemniscate", "circle", "rectangle", "line", "csv", "geo"]),
            Apply::Reload,
            "A reload that changes anything here after a start holds the robot until `obqac ctl resume`, which continues from the new path's point nearest the robot (within the lap it was in)",
        ),
        key(
            "csv_file",
            None,
            Allowed::Rule("a waypoint file; required with kind = \"csv\", absent otherwise"),
            Apply::Reload,
            "Waypoint file for kind = \"csv\" (required then; absent otherwise)",
        ),
        key(
            "geo_file",
            None,
            Allowed::Rule("a route file; required with kind = \"geo\", absent otherwise"),
            Apply::Reload,
            "Route in WGS-84 latitude/longitude for kind = \"geo\": GeoJSON (one LineString), GPX 1.1 (one track or route), KML 2.2 (one LineString) or a QGC WPL 110 mission (NAV_WAYPOINT rows), recognised by content; heights are ignored (the body height is z_m); scale, rotation_rad and centre do not apply",
        ),
        key(
            "centre",
            Some("[0.0, 0.0]"),
            Allowed::closed(-MAX_COORDINATE_M, MAX_COORDINATE_M),
            Apply::Reload,
            "Translation applied after scaling and rotating, [east, north] m",
        ),
        key("scale", Some("1.0"), Allowed::positive(1e4), Apply::Reload, "Scale factor of the shape"),
        key(
            "rotation_rad",
            Some("0.0"),
            Allowed::closed(-10.0, 10.0),
            Apply::Reload,
            "Rotation of the shape about its own origin, rad",
        ),
        key("speed_mps", Some("0.35"), Allowed::positive(5.0), Apply::Reload, "Reference speed v_r, m/s"),
        key(
            "heading",
            Some("\"tangent\""),
            Allowed::OneOf(&["tangent", "face_point", "constant", "file"]),
            Apply::Reload,
            "Heading mode: \"tangent\" (direction of travel), \"face_point\" (face face_point), \"constant\" (constant_heading_rad) or \"file\" (the heading column of the waypoint file; needs kind = \"csv\")",
        ),
        key(
            "face_point",
            Some("[0.0, 0.0]"),
            Allowed::closed(-MAX_COORDINATE_M, MAX_COORDINATE_M),
            Apply::Reload,
            "Point to face for heading = \"face_point\", [east, north] m",
        ),
        key(
            "constant_heading_rad",
            Some("0.0"),
            Allowed::closed(-10.0, 10.0),
            Apply::Reload,
            "Heading for heading = \"constant\", rad",
        ),
        key("z_m", Some("0.29"), Allowed::closed(0.0, 1.0), Apply::Reload, "Body-height reference, m"),
        key(
            "end",
            Some("\"stop\""),
            Allowed::OneOf(&["stop", "loop"]),
            Apply::Reload,
            "End-of-path behaviour: \"stop\" (stay at the last point; the robot comes to rest) or \"loop\" (run `laps` laps of a closed path)",
        ),
        key("laps", Some("1"), Allowed::int(1, 1000), Apply::Reload, "Laps for end = \"loop\""),
        key(
            "anchor",
            Some("\"absolute\""),
            Allowed::OneOf(&["absolute", "start_pose"]),
            Apply::Reload,
            "Anchoring: \"absolute\" (the path is given in the world ENU frame) or \"start_pose\" (the path is moved and rotated so that it begins at the robot's pose when tracking starts)",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(f: impl FnOnce(&mut PathConfig)) -> PathConfig {
        let mut c = PathConfig::default();
        f(&mut c);
        c.validate().unwrap();
        c
    }

    #[test]
    fn an_astronomical_reference_is_refused_before_it_is_built() {
        let c = cfg(|c| {
            c.scale = 10_000.0;
            c.speed_mps = 0.01;
            c.end = EndMode::Loop;
            c.laps = 1000;
        });
        let e = c.reference(0.05, 1).unwrap_err();
        let PathError::TooLong { points, limit, .. } = &e else { panic!("{e}") };
        assert!(*points > 1e10 && *limit == MAX_REFERENCE_POINTS, "{e}");
        let msg = e.to_string();
        for key in ["path.scale = 10000", "path.laps = 1000", "path.speed_mps = 0.01", "controller.period_s"]
        {
            assert!(msg.contains(key), "{key} missing: {msg}");
        }
        assert!(msg.starts_with("path.*: the reference would have"), "{msg}");
        // a small speed alone does it too
        let c = cfg(|c| c.speed_mps = 1e-9);
        assert!(matches!(c.reference(0.05, 1), Err(PathError::TooLong { .. })));
    }

    #[test]
    fn the_largest_allowed_reference_is_built_and_one_more_is_not() {
        // a 100 m line at 0.35 m/s and 20 Hz: 5715 steps; find a speed just inside the limit
        let line = cfg(|c| c.kind = PathKind::Line);
        let steps = MAX_REFERENCE_POINTS as f64 - 2.0 - 1.0;
        let fits = cfg(|c| {
            c.kind = PathKind::Line;
            c.speed_mps = 100.0 / (steps * 0.05) * 1.000_001;
        });
        let r = fits.reference(0.05, 1).unwrap();
        assert!(r.poses().len() <= MAX_REFERENCE_POINTS && r.poses().len() > MAX_REFERENCE_POINTS - 10);
        let over = PathConfig { speed_mps: fits.speed_mps / 1.001, ..line };
        assert!(matches!(over.reference(0.05, 1), Err(PathError::TooLong { .. })));
    }

    #[test]
    fn far_and_degenerate_paths_are_errors() {
        let c = cfg(|c| {
            c.centre = [99_000.0, 0.0];
            c.scale = 10_000.0;
        });
        let e = c.reference(0.05, 1).unwrap_err().to_string();
        assert!(e.starts_with("path.centre") && e.contains("100000 m"), "{e}");
        let dir = std::env::temp_dir().join(format!("obqac_path_degenerate_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("w.csv");
        std::fs::write(&file, "x,y\n3,4\n3,4\n3,4\n").unwrap();
        let c = cfg(|c| {
            c.kind = PathKind::Csv;
            c.csv_file = Some(file.clone());
        });
        let e = c.reference(0.05, 1).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.starts_with("path.csv_file") && e.contains("degenerate"), "{e}");
    }
}
