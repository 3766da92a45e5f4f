//! `obqac-fake-sensors`: a simulated RTK receiver and VN-200 on pseudo-terminals, following the
//! fake Go1's ground truth (or a scripted trajectory) with configurable faults.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use obqac_ipc::config::{Validate, load_or_default};
use obqac_ipc::services::GROUND_TRUTH;
use obqac_ipc::{IpcConfig, TopicSubscriber, create_node};
use obqac_sensors::cli::{self, DriverError, parse_seconds};
use obqac_sensors::config::{FakeSensorsConfig, GpsConfig, ImuConfig, ImuFormat, Trajectory};
use obqac_sensors::driver::{init_logging, stop_flag};
use obqac_sensors::fake::FakeSensors;

#[derive(Debug, Parser)]
#[command(version, about = "Simulated RTK GNSS receiver and VN-200 on pseudo-terminals")]
struct Args {
    /// Stack configuration file (TOML); reads [fake_sensors], [gps] (datum, lever arm), [imu] and [ipc].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// GPS pty link, overriding `fake_sensors.gps_link`.
    #[arg(long, value_name = "PATH")]
    gps_link: Option<PathBuf>,
    /// IMU pty link, overriding `fake_sensors.imu_link`.
    #[arg(long, value_name = "PATH")]
    imu_link: Option<PathBuf>,
    /// Scripted trajectory, overriding `fake_sensors.trajectory`.
    #[arg(long, value_enum)]
    trajectory: Option<Trajectory>,
    /// IMU output format, overriding `fake_sensors.imu_format`.
    #[arg(long, value_enum)]
    imu_format: Option<ImuFormat>,
    /// Random seed, overriding `fake_sensors.seed`.
    #[arg(long)]
    seed: Option<u64>,
    /// Ignore the fake Go1's ground truth; follow the script only.
    #[arg(long)]
    no_ground_truth: bool,
    /// Exit after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    duration: Option<f64>,
}

fn main() -> ExitCode {
    init_logging();
    let args = Args::parse();
    cli::exit("obqac-fake-sensors", run(args))
}

fn run(args: Args) -> Result<(), DriverError> {
    let file = load_or_default(args.config.as_deref())?;
    let mut cfg: FakeSensorsConfig = file.section("fake_sensors")?;
    let gps = GpsConfig::from_file(&file)?;
    let imu: ImuConfig = file.section("imu")?;
    let ipc: IpcConfig = file.section("ipc")?;
    if let Some(p) = &args.gps_link {
        cfg.gps_link = p.clone();
    }
    if let Some(p) = &args.imu_link {
        cfg.imu_link = p.clone();
    }
    if let Some(t) = args.trajectory {
        cfg.trajectory = t;
    }
    if let Some(f) = args.imu_format {
        cfg.imu_format = f;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if args.no_ground_truth {
        cfg.use_ground_truth = false;
    }
    cfg.validate().map_err(DriverError::overridden)?;
    Ok(simulate(&args, &cfg, &gps, &imu, &ipc)?)
}

fn simulate(
    args: &Args,
    cfg: &FakeSensorsConfig,
    gps: &GpsConfig,
    imu: &ImuConfig,
    ipc: &IpcConfig,
) -> anyhow::Result<()> {
    let stop = stop_flag().context("installing signal handlers")?;
    let node = if cfg.use_ground_truth { Some(create_node(ipc, "obqac_fake_sensors")?) } else { None };
    let gt = match &node {
        Some(n) => Some(TopicSubscriber::new(n, GROUND_TRUTH)?),
        None => None,
    };
    let mut sim = FakeSensors::new(cfg, gps, imu)?;
    tracing::info!(gps = %cfg.gps_link.display(), imu = %cfg.imu_link.display(), "obqac-fake-sensors running");
    sim.run(gt.as_ref(), &stop, args.duration);
    Ok(())
}
