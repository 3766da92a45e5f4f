//! `obqac-go2-bridge`: velocity commands from iceoryx2 to the Go2's sport service over DDS, the
//! robot's state topics back to `RobotState`. Prints `ready on domain D interface I` on stdout
//! once its ports exist. Exit status 2 on an invalid configuration or command line, 1 on other
//! failures (see `obqac_unitree::cli`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use obqac_go2::bridge::{RunOptions, run};
use obqac_go2::config::Go2Config;
use obqac_ipc::{IpcConfig, Validate, config::load_or_default};
use obqac_unitree::cli::{self, CliError};
use obqac_unitree::rt;

/// Bridge between the obqac controller (iceoryx2) and a Unitree Go2 EDU (unitree_sdk2 over DDS).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Stack configuration file (TOML, sections [ipc] and [go2]); built-in defaults when absent.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override go2.domain_id.
    #[arg(long, value_name = "ID")]
    domain_id: Option<i64>,
    /// Override go2.network_interface.
    #[arg(long, value_name = "NAME")]
    interface: Option<String>,
    /// Validate the configuration, print the effective [go2] section and exit.
    #[arg(long)]
    check_config: bool,
    /// Listen to the robot for up to SECONDS without commanding it (no request writer exists),
    /// print what arrived as one JSON line and exit (what `obqac doctor` runs on a Go2).
    #[arg(long, value_name = "SECONDS")]
    probe: Option<f64>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    obqac_ipc::logging::init("info");
    cli::exit("obqac-go2-bridge", bridge(args))
}

fn bridge(args: Args) -> Result<(), CliError> {
    let file = load_or_default(args.config.as_deref())?;
    let ipc: IpcConfig = file.section("ipc")?;
    let mut cfg: Go2Config = file.section("go2")?;
    if let Some(d) = args.domain_id {
        cfg.domain_id = d;
    }
    if let Some(i) = args.interface {
        cfg.network_interface = i;
    }
    cfg.validate().map_err(CliError::overridden)?;
    if args.check_config {
        return cli::print_stdout(&format!("{cfg:#?}\n"));
    }
    if let Some(s) = args.probe {
        if !(s.is_finite() && s > 0.0 && s <= 60.0) {
            return Err(CliError::Usage(format!("--probe {s}: must be in (0, 60] seconds")));
        }
        let report = obqac_go2::probe::probe(&cfg, std::time::Duration::from_secs_f64(s))
            .map_err(anyhow::Error::from)?;
        let line = serde_json::to_string(&report).context("encoding the probe report")?;
        return cli::print_stdout(&format!("{line}\n"));
    }
    let stop = rt::termination_flag().context("installing SIGTERM/SIGINT handlers")?;
    // Set up once the DDS participant exists: rustdds's own threads keep the default policy.
    let mut rt_setup = None;
    let opts = RunOptions { stop, sd: std::sync::Arc::new(obqac_ipc::sd_notify::SdNotify::from_env()) };
    let stats = run(&cfg, &ipc, &opts, || {
        let setup = obqac_ipc::rt_thread::setup_this_thread(cfg.rt_request());
        for w in setup.failures() {
            tracing::warn!("real-time setup: {w} (continuing without it)");
        }
        rt_setup = Some(setup);
        // Nobody may be reading (a closed pipe): the bridge runs on regardless.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "ready on domain {} interface {}", cfg.domain_id, cfg.network_interface);
        let _ = out.flush();
    })
    .map_err(anyhow::Error::from)?;
    tracing::debug!(?stats, "final counters");
    drop(rt_setup);
    Ok(())
}
