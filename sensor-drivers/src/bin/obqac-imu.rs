//! `obqac-imu`: the VectorNav VN-200 driver. Reads binary or ASCII output from the sensor's serial
//! port (or a recording), optionally configures the output registers first, and publishes an
//! `ImuSample` per message plus a `DriverStatus` about once a second.

use std::process::ExitCode;

use clap::Parser;
use obqac_ipc::IpcConfig;
use obqac_ipc::config::Validate;
use obqac_sensors::cli::{self, DriverArgs, DriverError};
use obqac_sensors::config::ImuConfig;
use obqac_sensors::driver::{ImuDevice, PortSettings, drive, init_logging};

#[derive(Debug, Parser)]
#[command(version, about = "VectorNav VN-200 driver of the obqac stack")]
struct Args {
    #[command(flatten)]
    common: DriverArgs,
    /// Write the output registers at start, overriding `imu.configure_device`.
    #[arg(long)]
    configure: bool,
    /// Mounting yaw offset (rad), overriding `imu.mount_yaw_offset_rad`.
    #[arg(long, allow_hyphen_values = true)]
    mount_yaw_offset: Option<f64>,
}

fn main() -> ExitCode {
    init_logging();
    let args = Args::parse();
    cli::exit("obqac-imu", run(args))
}

fn run(args: Args) -> Result<(), DriverError> {
    let file = args.common.load()?;
    let mut cfg: ImuConfig = file.section("imu")?;
    let ipc: IpcConfig = file.section("ipc")?;
    if let Some(d) = &args.common.device {
        cfg.device = d.clone();
    }
    if let Some(b) = args.common.baud {
        cfg.baud = b;
    }
    if let Some(o) = args.mount_yaw_offset {
        cfg.mount_yaw_offset_rad = o;
    }
    cfg.configure_device |= args.configure;
    cfg.validate().map_err(DriverError::overridden)?;
    Ok(drive(ImuDevice::new(&cfg), &args.common, &PortSettings::from(&cfg), &ipc)?)
}
