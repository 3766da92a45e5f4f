//! The `obqac` command-line tool: one module per subcommand.

pub mod compare;
pub mod config_check;
pub mod ctl;
pub mod demo;
pub mod output;
pub mod reach;
pub mod replay;
pub mod report;
pub mod sim;

use std::path::PathBuf;

use obqac_ipc::ConfigFile;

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
        }
    }
}

/// Loads `--config FILE`, or an empty configuration.
pub fn load_config(path: Option<&PathBuf>) -> Result<ConfigFile, CliError> {
    obqac_ipc::config::load_or_default(path.map(|p| p.as_path())).map_err(CliError::usage)
}
