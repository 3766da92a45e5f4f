//! Logging set-up shared by every binary of the stack: `tracing` to stderr, the level from
//! `RUST_LOG` (or the given default), colours only on a terminal (journald and log files get
//! plain text).

use std::io::IsTerminal;

/// Installs the process's `tracing` subscriber. Safe to call twice (the second call does nothing).
pub fn init(default_level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        // a closed stderr (`... 2>&1 | head -1`) must not end the process: a log line that
        // cannot be written is dropped, not reported with a panicking eprintln!
        .log_internal_errors(false)
        .try_init();
}
