//! Command-line pieces the sensor binaries share: the common flags, the exit statuses (2 for an
//! invalid configuration, 1 for other failures, with one plain line on stderr and never a
//! backtrace) and the `--json` output that ends quietly when its reader goes away.

use std::io::Write;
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
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    pub exit_after: Option<f64>,
}

impl DriverArgs {
    /// Loads the configuration file (or defaults).
    pub fn load(&self) -> Result<ConfigFile, DriverError> {
        Ok(load_or_default(self.config.as_deref())?)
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

/// Parses a duration in seconds: a finite number >= 0.
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number of seconds >= 0")),
        Err(e) => Err(e.to_string()),
    }
}

/// Why a sensor binary stopped, and the end of its `main`: the stack's shared exit statuses (2 for
/// an invalid configuration, 1 for other failures, one line on stderr, never a backtrace).
pub use obqac_ipc::exit::{ExitError as DriverError, exit};

/// The `--json` output (stdout in the binaries): one line per sample, flushed per line when
/// following a live stream. A failed write closes it: a reader that went away (`| head`, broken
/// pipe) ends the output and the program quietly; other errors are reported by
/// [`JsonOut::finish`].
pub struct JsonOut<W: Write = std::io::StdoutLock<'static>> {
    out: std::io::BufWriter<W>,
    flush_each: bool,
    error: Option<std::io::Error>,
}

impl JsonOut {
    /// Stdout, flushed after each line when `flush_each`.
    pub fn stdout(flush_each: bool) -> Self {
        Self::new(std::io::stdout().lock(), flush_each)
    }
}

impl<W: Write> JsonOut<W> {
    /// Output to `w`, flushed after each line when `flush_each`.
    pub fn new(w: W, flush_each: bool) -> Self {
        Self { out: std::io::BufWriter::new(w), flush_each, error: None }
    }

    /// Writes one JSON line; false once the output is closed (this or an earlier write failed).
    pub fn write(&mut self, value: &impl serde::Serialize) -> bool {
        if self.error.is_none()
            && let Err(e) = crate::json::write_line(&mut self.out, value, self.flush_each)
        {
            self.error = Some(e);
        }
        self.error.is_none()
    }

    /// True once a write failed.
    pub fn closed(&self) -> bool {
        self.error.is_some()
    }

    /// Flushes; a reader that went away is not a failure, any other write error is.
    pub fn finish(mut self) -> anyhow::Result<()> {
        if self.error.is_none()
            && let Err(e) = self.out.flush()
        {
            self.error = Some(e);
        }
        match self.error {
            Some(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                tracing::debug!("stdout closed by its reader; --json output ended");
                Ok(())
            }
            Some(e) => Err(anyhow::Error::new(e).context("writing --json output to stdout")),
            None => Ok(()),
        }
    }
}

/// Writes a line to stderr, ignoring a closed stderr (reports at exit must not panic).
pub fn report_line(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}
