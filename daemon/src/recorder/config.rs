//! `[recorder]`: its settings, their declarations and their validation.

use std::path::PathBuf;

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};
use obqac_ipc::config::{ConfigError, Validate};
use serde::{Deserialize, Serialize};

/// The smallest `recorder.max_file_mb`.
pub const MIN_FILE_MB: f64 = 1.0;

/// `[recorder]`: where and how the daemon records its cycles. All keys are restart-only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// Directory of the recordings (created when missing).
    pub dir: PathBuf,
    /// Record at all.
    pub enabled: bool,
    /// A file is closed and the next one begun beyond this size, MiB.
    pub max_file_mb: f64,
    /// Also write a CSV file of the cycle records beside each MCAP file.
    pub csv: bool,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        Self { dir: PathBuf::from("/var/lib/obqac/runs"), enabled: true, max_file_mb: 256.0, csv: false }
    }
}

impl Validate for RecorderConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        // A file holds the configuration and ~1 kB per cycle: below 1 MiB it would rotate every
        // few seconds (every cycle for a tiny value), flooding the directory.
        RECORDER_KEYS.number("max_file_mb", self.max_file_mb)?;
        if self.dir.as_os_str().is_empty() {
            return Err(ConfigError::invalid("recorder.dir", "\"\"", "must be a directory path"));
        }
        Ok(())
    }
}

/// The declared keys of `[recorder]`.
pub const RECORDER_KEYS: Keys = Keys {
    section: "recorder",
    keys: &[
        key(
            "dir",
            Some("\"/var/lib/obqac/runs\""),
            Allowed::Rule("a non-empty path"),
            Apply::Restart,
            "Where and how obqac-controller records its cycles (MCAP)",
        ),
        key("enabled", Some("true"), Allowed::Bool, Apply::Restart, "Record at all"),
        key(
            "max_file_mb",
            Some("256.0"),
            Allowed::closed(MIN_FILE_MB, 1e6),
            Apply::Restart,
            "A file is closed and the next one begun beyond this size, MiB",
        ),
        key(
            "csv",
            Some("false"),
            Allowed::Bool,
            Apply::Restart,
            "Also write a CSV file of the cycle records beside each MCAP file",
        ),
    ],
};
