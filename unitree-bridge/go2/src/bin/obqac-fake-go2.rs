//! `obqac-fake-go2`: a simulated Go2 EDU on DDS (tests and demos only). Reads `[ipc]`, `[go2]`
//! (its domain and interface) and `[fake_go2]`; prints `ready on domain D interface I` once its
//! ports exist. Exit status 2 on an invalid configuration, 1 on other failures.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use obqac_go2::config::{FakeGo2Config, Go2Config};
use obqac_go2::fake_go2::run;
use obqac_ipc::{IpcConfig, config::load_or_default};
use obqac_unitree::cli::{self, CliError};
use obqac_unitree::rt;

/// A simulated Unitree Go2 EDU speaking unitree_sdk2's DDS topics.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Stack configuration file (TOML, sections [ipc], [go2] and [fake_go2]).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    obqac_ipc::logging::init("info");
    cli::exit("obqac-fake-go2", fake(args))
}

fn fake(args: Args) -> Result<(), CliError> {
    let file = load_or_default(args.config.as_deref())?;
    let ipc: IpcConfig = file.section("ipc")?;
    let go2: Go2Config = file.section("go2")?;
    let cfg: FakeGo2Config = file.section("fake_go2")?;
    let stop = rt::termination_flag().context("installing SIGTERM/SIGINT handlers")?;
    run(&go2, &cfg, &ipc, &stop, || {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "ready on domain {} interface {}", go2.domain_id, go2.network_interface);
        let _ = out.flush();
    })
    .map_err(anyhow::Error::from)?;
    Ok(())
}
