//! The `obqac` command-line tool: one module per subcommand.

pub mod bound;
pub mod compare;
pub mod config_check;
pub mod config_keys;
pub mod controllers;
pub mod ctl;
pub mod demo;
pub mod doctor;
pub mod fake_remote;
pub mod output;
pub mod path;
pub mod reach;
pub mod replay;
pub mod report;
pub mod sim;
pub mod sweep;
pub mod train;
pub mod tune;

use std::path::PathBuf;

use obqac_ipc::ConfigFile;

/// `println!` that ends quietly when the reader went away (`obqac ctl status | head -1`): a broken
/// pipe stops the printing, never the command (the demo still stops its processes).
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => { $crate::commands::print_out(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` with the same rule as [`outln!`].
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::commands::print_out(format_args!($($t)*)) };
}

/// Writes to standard output ([`obqac_ipc::exit::write_stdout`]: a closed pipe is not an error,
/// the reader has what it wanted); any other write error is reported once on standard error.
pub fn print_out(args: std::fmt::Arguments) {
    use std::sync::atomic::{AtomicBool, Ordering};
    static CLOSED: AtomicBool = AtomicBool::new(false);
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    if let Err(e) = obqac_ipc::exit::write_stdout(args) {
        CLOSED.store(true, Ordering::Relaxed);
        eprintln!("warning: standard output: {e}; output stops here");
    }
}

/// A failure of a subcommand, split by who must act: bad input (exit status 2) or a runtime fault
/// (exit status 1).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Invalid configuration or arguments.
    #[error("{0}")]
    Usage(String),
    /// Anything else.
    #[error(transparent)]
    Runtime(#[from] anyhow::Error),
    /// Stopped by a signal (SIGTERM, SIGINT, SIGHUP) after cleaning up: exit status 128 + signal.
    #[error("stopped by {}", crate::stack::interrupt::signal_name(*.0))]
    Interrupted(i32),
}

impl CliError {
    /// Wraps any displayable error as bad input.
    pub fn usage(e: impl std::fmt::Display) -> Self {
        Self::Usage(e.to_string())
    }

    /// The process exit status for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Usage(_) => 2,
            Self::Runtime(_) => 1,
            Self::Interrupted(sig) => u8::try_from(128 + sig).unwrap_or(1),
        }
    }
}

/// Loads `--config FILE`, or an empty configuration.
pub fn load_config(path: Option<&PathBuf>) -> Result<ConfigFile, CliError> {
    obqac_ipc::config::load_or_default(path.map(|p| p.as_path())).map_err(CliError::usage)
}
