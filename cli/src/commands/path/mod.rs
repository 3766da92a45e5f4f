//! `obqac path`: the configured route before anyone walks it (`check`), on a map (`export`),
//! from a map tool into an ENU CSV (`import`), and taught by walking (`record`,
//! `from-recording`).

mod check;
mod files;
mod teach;

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::CliError;

pub use files::write_atomically;

/// `obqac path` subcommands.
#[derive(Subcommand, Debug, Clone)]
pub enum PathCommand {
    /// The configured route as the controller builds it, and whether it fits the limits (exit 0
    /// when it fits, 1 when some part needs more than the limits, 2 on a bad configuration).
    Check(CheckArgs),
    /// Write the configured route (any kind) in latitude/longitude (GeoJSON, GPX, KML) or ENU (CSV).
    Export(ExportArgs),
    /// Convert a geographic route (GeoJSON, GPX, KML, QGC WPL) to an ENU CSV about the configured datum.
    Import(ImportArgs),
    /// Teach a route by walking the robot along it with its own remote: records the pose from the
    /// running GPS and IMU drivers (nothing is commanded) and writes a GeoJSON route.
    Record(RecordArgs),
    /// A GeoJSON route from a controller recording (the robot's pose of every cycle with a valid pose).
    FromRecording(FromRecordingArgs),
}

/// Arguments of `obqac path record`.
#[derive(Args, Debug, Clone)]
pub struct RecordArgs {
    /// Configuration file of the running drivers (`[ipc]`, `[gps]`, `[controller]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output GeoJSON file, written once the recording ends (only when something was recorded).
    #[arg(long)]
    pub out: PathBuf,
    /// Distance between the route's points, m.
    #[arg(long, default_value_t = 0.25)]
    pub spacing: f64,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// Arguments of `obqac path from-recording`.
#[derive(Args, Debug, Clone)]
pub struct FromRecordingArgs {
    /// The controller's MCAP recording.
    pub recording: PathBuf,
    /// Output GeoJSON file.
    #[arg(long)]
    pub out: PathBuf,
    /// Distance between the route's points, m.
    #[arg(long, default_value_t = 0.25)]
    pub spacing: f64,
    /// Take the datum from this configuration instead of the recorded one.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Arguments of `obqac path check`.
#[derive(Args, Debug, Clone)]
pub struct CheckArgs {
    /// Configuration file (default: the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `obqac path export`.
#[derive(Args, Debug, Clone)]
pub struct ExportArgs {
    /// Configuration file (default: the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output file; its extension chooses the format: .geojson (or .json), .gpx, .kml, .csv.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `obqac path import`.
#[derive(Args, Debug, Clone)]
pub struct ImportArgs {
    /// The geographic route (format recognised by content).
    pub file: PathBuf,
    /// Output CSV (`x,y` in metres about the configured datum).
    #[arg(long)]
    pub out: PathBuf,
    /// Configuration file whose datum to use (`[gps]`).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs `obqac path ...`.
pub fn run(cmd: &PathCommand) -> Result<(), CliError> {
    match cmd {
        PathCommand::Check(a) => check::run(a),
        PathCommand::Export(a) => files::export(a),
        PathCommand::Import(a) => files::import(a),
        PathCommand::Record(a) => teach::record(a),
        PathCommand::FromRecording(a) => teach::from_recording(a),
    }
}
