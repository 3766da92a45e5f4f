//! `obqac-bridge`: velocity commands from iceoryx2 to the Go1's HighCmd, HighState back to
//! `RobotState`. Prints `listening on ADDR` on stdout once it is ready. Exit status 2 on an invalid
//! configuration or command line, 1 on other failures (see `obqac_unitree::cli`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

use anyhow::Context;
use clap::Parser;
use obqac_ipc::rt_floor::{self, Floor};
use obqac_ipc::sd_notify::SdNotify;
use obqac_ipc::{IpcConfig, Validate, config::load_or_default};
use obqac_unitree::bridge::{BridgeConfig, RunOptions, measure, run};
use obqac_unitree::cli::{self, CliError};
use obqac_unitree::rt;

/// The real-time thread's small allocations (iceoryx2's loan records) come from a fixed pool.
#[global_allocator]
static ALLOCATOR: obqac_ipc::pool_alloc::PoolAllocator =
    obqac_ipc::pool_alloc::PoolAllocator::new(std::alloc::System);

/// Bridge between the obqac controller (iceoryx2) and a Unitree Go1 (high-level UDP).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Stack configuration file (TOML, sections [ipc] and [bridge]); built-in defaults when absent.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override bridge.robot_addr (host:port).
    #[arg(long, value_name = "HOST:PORT")]
    robot: Option<String>,
    /// Override bridge.bind_addr (host:port; port 0 picks a free port).
    #[arg(long, value_name = "HOST:PORT")]
    bind: Option<String>,
    /// Override bridge.rate_hz.
    #[arg(long, value_name = "HZ")]
    rate_hz: Option<f64>,
    /// Run for SECONDS with an internal 50 Hz command source, then print send-period jitter and
    /// command-to-wire latency beside the platform's floor (a bare thread with the same set-up and
    /// period, SECONDS before and SECONDS after the run) and exit.
    #[arg(long, value_name = "SECONDS")]
    measure: Option<f64>,
    /// Validate the configuration, print the effective [bridge] section and exit.
    #[arg(long)]
    check_config: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    obqac_ipc::logging::init("info");
    cli::exit("obqac-bridge", bridge(args))
}

fn bridge(args: Args) -> Result<(), CliError> {
    let file = load_or_default(args.config.as_deref())?;
    let ipc: IpcConfig = file.section("ipc")?;
    let mut cfg: BridgeConfig = file.section("bridge")?;
    if let Some(r) = args.robot {
        cfg.robot_addr = r;
    }
    if let Some(b) = args.bind {
        cfg.bind_addr = b;
    }
    if let Some(r) = args.rate_hz {
        cfg.rate_hz = r;
    }
    cfg.validate().map_err(CliError::overridden)?;
    if args.check_config {
        return cli::print_stdout(&format!("{cfg:#?}\n"));
    }
    let measure_ns = match args.measure {
        Some(s) if s.is_finite() && s > 0.0 && s <= 3600.0 => Some((s * 1e9) as u64),
        Some(s) => return Err(CliError::Usage(format!("--measure {s}: must be in (0, 3600] seconds"))),
        None => None,
    };

    let stop = rt::termination_flag().context("installing SIGTERM/SIGINT handlers")?;
    // Holds the CPU latency request until this function returns, i.e. until exit.
    let rt_setup = obqac_ipc::rt_thread::setup_this_thread(cfg.rt_request());
    for w in rt_setup.failures() {
        tracing::warn!("real-time setup: {w} (continuing without it)");
    }
    // Debug, not info: a runtime failure (a bad bind address) must stay one line on stderr; a
    // request that is not held is a warning above.
    tracing::debug!("CPU latency request {}", rt_setup.cpu_latency_text());

    // The platform's floor at the bridge's period, set-up and duration, before and after the run.
    let floor = |when| -> Result<Option<Floor>, CliError> {
        let Some(ns) = measure_ns else { return Ok(None) };
        let f = rt_floor::measure(cfg.rt_request(), cfg.period_ns(), ns)
            .with_context(|| format!("measuring the platform's floor {when} the run"))?;
        Ok(Some(f))
    };
    let before = floor("before")?;
    let source_stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let source = measure_ns.map(|_| measure::spawn_command_source(ipc.clone(), source_stop.clone()));
    let opts = RunOptions { stop, measure_ns, sd: std::sync::Arc::new(SdNotify::from_env()) };
    let summary = run(&cfg, &ipc, &opts, |addr| {
        // Nobody may be reading (a closed pipe): the bridge runs on regardless.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on {addr}");
        let _ = out.flush();
    })
    .map_err(anyhow::Error::from)?;
    source_stop.store(true, Ordering::Relaxed);
    // start-up, connections and log lines; the steady state adds none (measured: 18 after 5 s and 12 s)
    tracing::info!("real-time thread: {} allocations outside the pool", obqac_ipc::pool_alloc::fallbacks());
    if let Some(h) = source {
        let _ = h.join();
    }
    if let Some(report) = summary.measure {
        let after = floor("after")?;
        let s = summary.stats;
        let floor_text = match (&before, &after) {
            (Some(b), Some(a)) => measure::floor_report(&report, b, a),
            _ => String::new(),
        };
        cli::print_stdout(&format!(
            "{report}packets: sent={} received={} crc_errors={} overruns={}\n{floor_text}",
            s.sent, s.received, s.crc_errors, s.overruns
        ))?;
    }
    drop(rt_setup);
    Ok(())
}
