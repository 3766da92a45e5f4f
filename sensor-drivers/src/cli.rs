//! Command-line pieces both drivers share.

use std::path::{Path, PathBuf};

use anyhow::Context;
use obqac_ipc::config::{ConfigFile, load_or_default};

use crate::config::Backoff;
use crate::driver::{Replay, Source};

/// Flags common to `obqac-gps` and `obqac-imu`.
#[derive(Debug, Clone, clap::Args)]
pub struct DriverArgs {
    /// Stack configuration file (TOML); defaults apply when absent.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Serial device, overriding the config's `device`.
    #[arg(long, value_name = "PATH")]
    pub device: Option<PathBuf>,
    /// Baud rate, overriding the config's `baud`.
    #[arg(long)]
    pub baud: Option<u32>,
    /// Read the byte stream from a recording instead of the serial port; exits at its end.
    #[arg(long, value_name = "FILE")]
    pub replay: Option<PathBuf>,
    /// With --replay: pace the recording in real time (by the samples' clock, else the baud rate).
    #[arg(long, requires = "replay")]
    pub realtime: bool,
    /// Print every decoded sample as one JSON line on stdout.
    #[arg(long)]
    pub json: bool,
    /// With --replay: also publish the samples over iceoryx2 (replay alone only decodes).
    #[arg(long, requires = "replay")]
    pub publish: bool,
    /// Do not publish over iceoryx2 (inspect a live port with --json).
    #[arg(long, conflicts_with = "publish")]
    pub no_publish: bool,
    /// Measure receive-to-publish latency and report percentiles at exit and with each status.
    #[arg(long)]
    pub latency_report: bool,
    /// Exit after this many seconds (benchmarks, demos).
    #[arg(long, value_name = "SECONDS")]
    pub exit_after: Option<f64>,
}

impl DriverArgs {
    /// Loads the configuration file (or defaults).
    pub fn load(&self) -> anyhow::Result<ConfigFile> {
        load_or_default(self.config.as_deref()).context("loading configuration")
    }

    /// The byte source: the `--replay` file, else the serial device (opened lazily, reopened with
    /// `backoff`).
    pub fn open_source(&self, device: &Path, baud: u32, backoff: Backoff) -> anyhow::Result<Source> {
        Ok(match &self.replay {
            Some(path) => Source::Replay(
                Replay::open(path, self.realtime, baud)
                    .with_context(|| format!("opening replay file {}", path.display()))?,
            ),
            None => Source::serial(device, baud, backoff),
        })
    }

    /// True when samples go to iceoryx2.
    pub fn publishes(&self) -> bool {
        if self.replay.is_some() { self.publish } else { !self.no_publish }
    }
}

/// Parses `LAT,LON[,HEIGHT]` (degrees, degrees, metres).
pub fn parse_datum(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("`{x}`: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [lat, lon] => Ok([*lat, *lon, 0.0]),
        [lat, lon, h] => Ok([*lat, *lon, *h]),
        _ => Err("expected LAT,LON or LAT,LON,HEIGHT".into()),
    }
}
