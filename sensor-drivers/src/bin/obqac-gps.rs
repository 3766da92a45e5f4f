//! `obqac-gps`: the RTK GNSS driver. Reads NMEA from the receiver's serial port (or a recording),
//! publishes a `GnssFix` per GGA epoch and a `DriverStatus` about once a second.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use obqac_ipc::config::Validate;
use obqac_ipc::services::{GNSS_FIX, GNSS_STATUS};
use obqac_ipc::{DriverKind, IpcConfig, TopicPublisher, create_node, mono_ns};
use obqac_sensors::cli::{self, DriverArgs, DriverError, JsonOut, parse_datum};
use obqac_sensors::config::GpsConfig;
use obqac_sensors::driver::{
    Latency, ServiceManager, Source, StatusTracker, init_logging, stop_flag, stopped,
};
use obqac_sensors::gps::GpsDecoder;
use obqac_sensors::json;
use obqac_sensors::serial::ReadOutcome;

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
    let mut cfg: GpsConfig = file.section("gps")?;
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

    Ok(drive(&args, &cfg, &ipc)?)
}

fn drive(args: &Args, cfg: &GpsConfig, ipc: &IpcConfig) -> anyhow::Result<()> {
    let stop = stop_flag().context("installing signal handlers")?;
    let mut source = args.common.open_source(&cfg.device, cfg.baud, cfg.backoff())?;
    let ipc_ports = if args.common.publishes() {
        let node = create_node(ipc, "obqac_gps")?;
        let fixes = TopicPublisher::new(&node, GNSS_FIX)?;
        let status = TopicPublisher::new(&node, GNSS_STATUS)?;
        Some((node, fixes, status))
    } else {
        None
    };
    let mut decoder = GpsDecoder::new(cfg);
    let mut status = StatusTracker::new(DriverKind::Gnss, cfg.status_period_s);
    let mut latency = Latency::new(if args.common.latency_report { 1 << 20 } else { 0 });
    let live = args.common.replay.is_none();
    let mut out = JsonOut::stdout(live);
    let deadline = args.common.exit_after.map(|s| mono_ns() + (s * 1e9) as u64);
    let mut buf = [0u8; 4096];
    let mut manager = ServiceManager::from_env();
    manager.ready(if matches!(source, Source::Replay(_)) {
        "replaying"
    } else {
        "running; opening the port"
    });
    tracing::info!(device = %cfg.device.display(), min_quality = cfg.min_quality, "obqac-gps running");

    while !stopped(&stop) && deadline.is_none_or(|d| mono_ns() < d) {
        manager.tick(mono_ns(), source.is_open());
        match source.read(&mut buf) {
            ReadOutcome::Data(n) => {
                let t = mono_ns();
                status.bytes(n);
                decoder.push(&buf[..n], t, |fix| {
                    let mut fix = *fix;
                    if let Some(p) = source.pacer() {
                        p.sample(0, fix.utc_time_s);
                        fix.t_rx_ns = mono_ns();
                    }
                    if let Some((_, pubr, _)) = &ipc_ports
                        && let Err(e) = pubr.publish(fix)
                    {
                        tracing::error!("publishing GnssFix: {e}");
                    }
                    if args.common.latency_report {
                        latency.record(mono_ns().saturating_sub(fix.t_rx_ns));
                    }
                    if fix.position_valid() {
                        status.last_valid_ns = fix.t_rx_ns;
                    }
                    if args.common.json {
                        out.write(&json::gnss_fix(&fix));
                    }
                });
            }
            ReadOutcome::Idle => {}
            ReadOutcome::Closed => {
                decoder.reset();
                if source.finished() {
                    break;
                }
            }
        }
        if out.closed() {
            break; // the --json reader went away (`| head`): stop quietly
        }
        if let Some(s) = status.due(mono_ns(), source.is_open(), &decoder.counts, source.open_count()) {
            if let Some((_, _, pubs)) = &ipc_ports
                && let Err(e) = pubs.publish(s)
            {
                tracing::error!("publishing DriverStatus: {e}");
            }
            if args.common.latency_report && live {
                tracing::info!("{}", latency.report("gps"));
            }
        }
    }
    if stopped(&stop) {
        manager.stopping();
    }
    tracing::info!("frames: {}", decoder.counts.summary());
    if args.common.latency_report {
        cli::report_line(&latency.report("gps"));
    }
    out.finish()
}
