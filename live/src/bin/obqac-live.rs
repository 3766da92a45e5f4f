//! `obqac-live`: the live Foxglove view of the stack (see the crate docs). Prints the URL to open
//! once it serves; SIGTERM or SIGINT stop it.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use clap::Parser;
use obqac_ipc::sd_notify::SdNotify;
use obqac_live::server::Live;

#[derive(Debug, Parser)]
#[command(version, about = "Live Foxglove view of the obqac stack (Foxglove WebSocket protocol)")]
struct Args {
    /// The stack's configuration file (reads [ipc], [live], [controller] and [path]).
    #[arg(long, default_value = obqac_ipc::config::DEFAULT_CONFIG_PATH)]
    config: PathBuf,
}

fn main() -> anyhow::Result<()> {
    obqac_ipc::logging::init("info");
    let args = Args::parse();
    let file = obqac_ipc::ConfigFile::load(&args.config)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing the signal handlers")?;
    }
    let mut live = Live::start(&file)?;
    let url = format!("ws://{}", live.local_addr());
    // One line on stdout that scripts (and `obqac demo --live`) read; the rest goes to the log.
    obqac_ipc::exit::write_stdout(format_args!("obqac-live: serving {url}\n")).ok();
    tracing::info!("serving the Foxglove WebSocket protocol on {url}; open it in Foxglove (Open connection)");
    SdNotify::from_env().ready(&format!("serving {url}"));
    live.run(&stop);
    tracing::info!("stopping");
    live.stop();
    Ok(())
}
