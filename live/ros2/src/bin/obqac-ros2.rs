//! `obqac-ros2`: the ROS 2 face of the stack (see the crate docs). SIGTERM or SIGINT stop it.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use clap::Parser;
use obqac_ipc::sd_notify::SdNotify;
use obqac_ros2::node::Face;

#[derive(Debug, Parser)]
#[command(version, about = "ROS 2 face of the obqac stack (DDS, no ROS install needed)")]
struct Args {
    /// The stack's configuration file (reads [ipc], [ros2], [controller] and [path]).
    #[arg(long, default_value = obqac_ipc::config::DEFAULT_CONFIG_PATH)]
    config: PathBuf,
}

fn main() -> anyhow::Result<()> {
    obqac_ipc::logging::init("info");
    let args = Args::parse();
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("installing the signal handlers")?;
    }
    let mut face = Face::start(&args.config)?;
    SdNotify::from_env().ready("publishing");
    face.run(&stop);
    tracing::info!("stopping");
    Ok(())
}
