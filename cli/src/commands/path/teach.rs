//! `obqac path record` and `from-recording`: a route taught by walking, written as a GeoJSON
//! `LineString` in latitude/longitude (so it survives a change of datum). Nothing here commands
//! the robot: `record` only listens to the GPS and IMU drivers.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use obqac_core::geo::{self, Datum, GeoPoint};
use obqac_core::gnss;
use obqac_core::path::teach::{MIN_SPACING_M, Taught, Teach};
use obqac_core::setup::{ControllerConfig, PoseSource};
use obqac_daemon::pose::{Inputs, PoseConfig, assemble};
use obqac_ipc::services::{GNSS_FIX, IMU_SAMPLE};
use obqac_ipc::{ControllerStatus, IpcConfig, TopicSubscriber, create_node, mono_ns};

use super::files::write_atomically;
use super::{CliError, FromRecordingArgs, RecordArgs};
use crate::commands::load_config;
use crate::stack::Interrupt;

/// The GGA quality a taught position needs: RTK fixed.
const RTK_FIXED: u8 = 4;

/// How often the live line is redrawn.
const LINE_EVERY: Duration = Duration::from_millis(500);

fn check_spacing(spacing: f64) -> Result<(), CliError> {
    if spacing.is_finite() && (MIN_SPACING_M..=100.0).contains(&spacing) {
        Ok(())
    } else {
        Err(CliError::Usage(format!("--spacing {spacing}: must be within [{MIN_SPACING_M}, 100] m")))
    }
}

/// Writes the taught route, or fails without writing when nothing was taught.
fn write_route(out: &Path, taught: &Taught, datum: &Datum, walked: &Teach) -> Result<(), CliError> {
    if taught.points.len() < 2 {
        return Err(CliError::Runtime(anyhow::anyhow!(
            "nothing recorded: {} usable positions over {:.2} m (a route needs at least one spacing); \
             {} not written",
            walked.len(),
            walked.length_m(),
            out.display()
        )));
    }
    let points: Vec<GeoPoint> = taught
        .points
        .iter()
        .map(|p| {
            let (lat_deg, lon_deg, _) = datum.to_geodetic([p[0], p[1], 0.0]);
            GeoPoint { lat_deg, lon_deg }
        })
        .collect();
    let name = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    write_atomically(out, &geo::to_geojson(&points, &name))
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing {}: {e}", out.display())))?;
    crate::outln!(
        "{}: {} points, {:.2} m walked{}",
        out.display(),
        taught.points.len(),
        walked.length_m(),
        if taught.closed { ", closed (it ended within 2 x spacing of its start)" } else { ", open" }
    );
    Ok(())
}

/// The pose rules of the controller for teaching: the GNSS and IMU only (no robot state, the
/// bridge need not run), RTK fixed only.
fn teaching_pose(file: &obqac_ipc::ConfigFile) -> Result<PoseConfig, CliError> {
    let controller: ControllerConfig = file.section("controller").map_err(CliError::usage)?;
    let arm = obqac_daemon::prepared::lever_arm(file).map_err(CliError::usage)?;
    let mut cfg = PoseConfig::new(&controller, arm);
    cfg.source = PoseSource::GnssImu;
    cfg.require_robot_state = false;
    cfg.min_gnss_quality = RTK_FIXED;
    Ok(cfg)
}

/// Runs `obqac path record`.
pub fn record(args: &RecordArgs) -> Result<(), CliError> {
    check_spacing(args.spacing)?;
    if let Some(d) = args.duration.filter(|d| !(d.is_finite() && *d > 0.0 && *d <= 86_400.0)) {
        return Err(CliError::Usage(format!("--duration {d}: must be within (0, 86400] s")));
    }
    let file = load_config(args.config.as_ref())?;
    let datum = geo::site::datum(&file).map_err(CliError::usage)?;
    let pose_cfg = teaching_pose(&file)?;
    let ipc: IpcConfig = file.section("ipc").map_err(CliError::usage)?;
    let rt = |e: obqac_ipc::IpcError| CliError::Runtime(anyhow::anyhow!("iceoryx2: {e}"));
    let node = create_node(&ipc, "obqac_path_record").map_err(rt)?;
    let fixes = TopicSubscriber::new(&node, GNSS_FIX).map_err(rt)?;
    let imu = TopicSubscriber::new(&node, IMU_SAMPLE).map_err(rt)?;
    let stop = Interrupt::install().map_err(|e| CliError::Runtime(e.into()))?;
    eprintln!("obqac path record: walk the route (Ctrl-C ends it); nothing is commanded to the robot");
    let t0 = Instant::now();
    let mut walk = Teach::new();
    let mut inputs = Inputs::default();
    let mut last_line = Instant::now() - LINE_EVERY;
    let mut full = false;
    while stop.signal().is_none() && args.duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) && !full {
        fixes.wait(Duration::from_millis(50));
        if let Some(s) = imu.latest().map_err(rt)? {
            inputs.imu = Some(s);
        }
        fixes
            .drain(|f| {
                inputs.gnss = Some(f);
                let p = assemble(&pose_cfg, &inputs, mono_ns());
                if p.causes == 0 && gnss::passes(f.quality, RTK_FIXED) {
                    full |= !walk.push([p.q[1], p.q[2]]);
                }
            })
            .map_err(rt)?;
        if last_line.elapsed() >= LINE_EVERY {
            live_line(&walk, &inputs);
            last_line = Instant::now();
        }
    }
    eprintln!();
    if full {
        eprintln!("obqac path record: the most positions one teaching keeps were reached; stopping");
    }
    write_route(&args.out, &walk.route(args.spacing), &datum, &walk)
}

/// The live line: points, length, fix quality and the age of the newest fix.
fn live_line(walk: &Teach, inputs: &Inputs) {
    let (quality, age) = match inputs.gnss {
        Some(f) => {
            (f.quality.to_string(), format!("{:.1} s", obqac_ipc::age_ns(f.t_rx_ns, mono_ns()) as f64 / 1e9))
        }
        None => ("-".into(), "no fix yet".into()),
    };
    let heading = if inputs.imu.is_some() { "" } else { ", no IMU sample yet" };
    eprint!(
        "\r  {} positions, {:.2} m, fix quality {quality} (4 = RTK fixed), last fix {age}{heading}      ",
        walk.len(),
        walk.length_m()
    );
    let _ = std::io::stderr().flush();
}

/// The input hold causes: a cycle with none of them had a valid pose.
const POSE_CAUSES: u32 =
    ControllerStatus::HOLD_POSE_STALE | ControllerStatus::HOLD_GNSS_QUALITY | ControllerStatus::HOLD_IMU;

/// Runs `obqac path from-recording`.
pub fn from_recording(args: &FromRecordingArgs) -> Result<(), CliError> {
    check_spacing(args.spacing)?;
    let rec = obqac_daemon::recorder::read(&args.recording).map_err(CliError::usage)?;
    let datum = match &args.config {
        Some(p) => geo::site::datum(&load_config(Some(p))?).map_err(CliError::usage)?,
        None => {
            let (_, toml) = rec.configs.first().ok_or_else(|| {
                CliError::Usage(format!(
                    "{}: no configuration recorded (give --config)",
                    args.recording.display()
                ))
            })?;
            let file =
                obqac_ipc::ConfigFile::parse(toml, "the recorded configuration").map_err(CliError::usage)?;
            geo::site::datum(&file).map_err(|e| {
                CliError::Usage(format!("the recorded configuration's datum: {e} (give --config)"))
            })?
        }
    };
    let mut walk = Teach::new();
    for c in rec.cycles.iter().filter(|c| c.hold_causes & POSE_CAUSES == 0) {
        walk.push([c.pose[1], c.pose[2]]);
    }
    write_route(&args.out, &walk.route(args.spacing), &datum, &walk)
}
