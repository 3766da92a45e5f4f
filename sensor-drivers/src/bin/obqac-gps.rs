//! `obqac-gps`: the RTK GNSS driver. Reads NMEA from the receiver's serial port (or a recording),
//! publishes a `GnssFix` per GGA epoch and a `DriverStatus` about once a second.

use std::process::ExitCode;

use clap::Parser;
use obqac_ipc::IpcConfig;
use obqac_ipc::config::Validate;
use obqac_sensors::cli::{self, DriverArgs, DriverError, parse_datum};
use obqac_sensors::config::GpsConfig;
use obqac_sensors::driver::{GpsDevice, PortSettings, drive, init_logging};

#[derive(Debug, Parser)]
#[command(version, about = "RTK GNSS (NMEA 0183) driver of the obqac stack")]
struct Args {
    #[command(flatten)]
    common: DriverArgs,
    /// Datum `LAT,LON[,HEIGHT]` (degrees, degrees, ellipsoidal metres), overriding `[gps]`.
    #[arg(long, value_parser = parse_datum, allow_hyphen_values = true)]
    datum: Option<[f64; 3]>,
    /// Lowest accepted GGA quality, overriding `gps.min_quality`.
    #[arg(long)]
    min_quality: Option<u8>,
}

fn main() -> ExitCode {
    init_logging();
    let args = Args::parse();
    cli::exit("obqac-gps", run(args))
}

fn run(args: Args) -> Result<(), DriverError> {
    let file = args.common.load()?;
    let mut cfg = GpsConfig::from_file(&file)?;
    let ipc: IpcConfig = file.section("ipc")?;
    if let Some(d) = &args.common.device {
        cfg.device = d.clone();
    }
    if let Some(b) = args.common.baud {
        cfg.baud = b;
    }
    if let Some([lat, lon, h]) = args.datum {
        (cfg.datum_lat_deg, cfg.datum_lon_deg, cfg.datum_height_m) = (lat, lon, h);
    }
    if let Some(q) = args.min_quality {
        cfg.min_quality = q;
    }
    cfg.validate().map_err(DriverError::overridden)?;
    if cfg.datum_lat_deg == 0.0 && cfg.datum_lon_deg == 0.0 {
        tracing::warn!("gps.datum_lat_deg/datum_lon_deg are 0,0: ENU positions will be millions of metres");
    }

    Ok(drive(GpsDevice::new(&cfg), &args.common, &PortSettings::from(&cfg), &ipc)?)
}
