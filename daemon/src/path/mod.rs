//! Paths and the reference trajectory: built-in shapes and waypoint files (`[path]`), resampled
//! at constant speed.

pub mod csv;
pub mod reference;
pub mod shapes;

use std::path::PathBuf;

use obqac_ipc::config::{ConfigError, Validate, check_int, check_positive, check_range};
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
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            kind: PathKind::Lemniscate,
            csv_file: None,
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
        }
    }
}

/// A problem building the path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// Invalid configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad waypoint file.
    #[error(transparent)]
    Csv(#[from] csv::CsvError),
}

impl Validate for PathConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        for (i, c) in self.centre.iter().enumerate() {
            check_range(&format!("path.centre[{i}]"), *c, -1e7, 1e7)?;
        }
        check_positive("path.scale", self.scale, 1e4)?;
        check_range("path.rotation_rad", self.rotation_rad, -10.0, 10.0)?;
        check_positive("path.speed_mps", self.speed_mps, 5.0)?;
        check_range("path.z_m", self.z_m, 0.0, 1.0)?;
        check_range("path.constant_heading_rad", self.constant_heading_rad, -10.0, 10.0)?;
        for (i, c) in self.face_point.iter().enumerate() {
            check_range(&format!("path.face_point[{i}]"), *c, -1e7, 1e7)?;
        }
        check_int("path.laps", self.laps as i64, 1, 1000)?;
        if self.kind == PathKind::Csv && self.csv_file.is_none() {
            return Err(ConfigError::invalid(
                "path.csv_file",
                "(missing)",
                "required when path.kind = \"csv\"",
            ));
        }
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
    /// The polyline in the world frame.
    pub fn polyline(&self) -> Result<Polyline, PathError> {
        let mut line = match self.kind {
            PathKind::Lemniscate => shapes::lemniscate(),
            PathKind::Circle => shapes::circle(),
            PathKind::Rectangle => shapes::rectangle(),
            PathKind::Line => shapes::line(),
            PathKind::Csv => csv::load(self.csv_file.as_deref().expect("validated: csv_file is set"))?,
        };
        line.transform(self.scale, self.rotation_rad, self.centre);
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

    /// Builds the reference at period `ts`, with `pad` look-ahead samples.
    pub fn reference(&self, ts: f64, pad: usize) -> Result<Reference, PathError> {
        let line = self.polyline()?;
        let end = match self.end {
            EndMode::Stop => End::Stop,
            EndMode::Loop if line.is_closed() => End::Loop(self.laps),
            EndMode::Loop => {
                return Err(ConfigError::invalid(
                    "path.end",
                    "\"loop\"",
                    "needs a closed path (first point = last point)",
                )
                .into());
            }
        };
        let heading = match self.heading {
            HeadingMode::Tangent => Heading::Tangent,
            HeadingMode::FacePoint => Heading::FacePoint(self.face_point),
            HeadingMode::Constant => Heading::Constant(self.constant_heading_rad),
            HeadingMode::File => Heading::FromFile,
        };
        Ok(Reference::build(&line, self.speed_mps, ts, heading, self.z_m, end, pad))
    }
}
