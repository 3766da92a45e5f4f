//! `obqac-fake-go1`: a simulated Go1 sport service on UDP for tests and demos. Prints
//! `listening on ADDR` on stdout once it is ready. Exit status 2 on an invalid configuration or
//! command line, 1 on other failures (see `obqac_unitree::cli`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use obqac_ipc::{IpcConfig, Validate, config::load_or_default};
use obqac_unitree::cli::{self, CliError};
use obqac_unitree::fake_go1::{CommandLoss, FakeGo1Config, ReplyCrc, run};
use obqac_unitree::rt;

/// A fake Unitree Go1 speaking the high-level UDP protocol, with a kinematic body and fault injection.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Stack configuration file (TOML, sections [ipc] and [fake_go1]); defaults when absent.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override fake_go1.bind_addr (host:port; port 0 picks a free port).
    #[arg(long, value_name = "HOST:PORT")]
    bind: Option<String>,
    /// Keep executing the last command when commands stop (on_command_loss = "keep_last").
    #[arg(long, conflicts_with = "stop_on_loss")]
    keep_last: bool,
    /// Stop when commands stop (on_command_loss = "stop").
    #[arg(long)]
    stop_on_loss: bool,
    /// Override fake_go1.command_loss_timeout_s.
    #[arg(long, value_name = "S")]
    command_loss_timeout_s: Option<f64>,
    /// Override fake_go1.velocity_tau_s.
    #[arg(long, value_name = "S")]
    tau: Option<f64>,
    /// Override fake_go1.physics_rate_hz.
    #[arg(long, value_name = "HZ")]
    physics_hz: Option<f64>,
    /// Override fake_go1.loss_rate.
    #[arg(long, value_name = "P")]
    loss_rate: Option<f64>,
    /// Override fake_go1.corrupt_crc_rate.
    #[arg(long, value_name = "P")]
    corrupt_rate: Option<f64>,
    /// Override fake_go1.reply_delay_s.
    #[arg(long, value_name = "S")]
    reply_delay_s: Option<f64>,
    /// Override fake_go1.reply_level_flag (0..255).
    #[arg(long, value_name = "FLAG")]
    reply_level_flag: Option<i64>,
    /// Override fake_go1.reply_crc.
    #[arg(long, value_name = "plain|encrypted")]
    reply_crc: Option<String>,
    /// Override fake_go1.developer.
    #[arg(long, value_name = "BOOL")]
    developer: Option<bool>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    obqac_ipc::logging::init("info");
    cli::exit("obqac-fake-go1", fake_go1(a))
}

fn fake_go1(a: Args) -> Result<(), CliError> {
    let file = load_or_default(a.config.as_deref())?;
    let ipc: IpcConfig = file.section("ipc")?;
    let mut cfg: FakeGo1Config = file.section("fake_go1")?;
    if let Some(b) = a.bind {
        cfg.bind_addr = b;
    }
    if a.keep_last {
        cfg.on_command_loss = CommandLoss::KeepLast;
    }
    if a.stop_on_loss {
        cfg.on_command_loss = CommandLoss::Stop;
    }
    macro_rules! set {
        ($($arg:ident => $field:ident),*) => { $(if let Some(v) = a.$arg { cfg.$field = v; })* };
    }
    set!(command_loss_timeout_s => command_loss_timeout_s, tau => velocity_tau_s, physics_hz => physics_rate_hz,
        loss_rate => loss_rate, corrupt_rate => corrupt_crc_rate, reply_delay_s => reply_delay_s,
        reply_level_flag => reply_level_flag, developer => developer);
    if let Some(c) = a.reply_crc {
        cfg.reply_crc = match c.as_str() {
            "plain" => ReplyCrc::Plain,
            "encrypted" => ReplyCrc::Encrypted,
            _ => return Err(CliError::Usage(format!("--reply-crc {c}: must be plain or encrypted"))),
        };
    }
    cfg.validate().map_err(CliError::overridden)?;
    let stop = rt::termination_flag().context("installing SIGTERM/SIGINT handlers")?;
    let nothing = obqac_ipc::rt_thread::RtRequest::NOTHING;
    for w in obqac_ipc::rt_thread::setup_this_thread(nothing).failures() {
        tracing::warn!("real-time setup: {w}");
    }
    run(&cfg, &ipc, &stop, |addr| {
        // Nobody may be reading (a closed pipe): the robot runs on regardless.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on {addr}");
        let _ = out.flush();
    })
    .map_err(anyhow::Error::from)?;
    Ok(())
}
