//! The edge of every binary of the stack: exit statuses and standard output, the same way
//! everywhere.
//!
//! * Exit status 2 for an invalid configuration (unreadable or unparsable file, unknown section or
//!   key, wrong type, value out of range) or command line (an override that makes the
//!   configuration invalid, an argument out of its range); 1 for any other failure. Either way one
//!   line `<program>: <message>` on stderr, naming the key, and never a backtrace, whatever
//!   `RUST_BACKTRACE` says.
//! * Standard output ends quietly when its reader goes away: a broken pipe is not a failure.

use std::io::Write;
use std::process::ExitCode;

use crate::config::ConfigError;

/// Why a binary stopped with a failure.
#[derive(Debug, thiserror::Error)]
pub enum ExitError {
    /// The configuration file is unreadable or invalid: exit status 2.
    #[error("invalid configuration: {0}")]
    Config(Box<ConfigError>),
    /// A command-line override made the configuration invalid: exit status 2.
    #[error("invalid configuration after command-line overrides: {0}")]
    Override(Box<ConfigError>),
    /// A command-line argument out of its range: exit status 2.
    #[error("invalid command line: {0}")]
    Usage(String),
    /// Anything else (ports, sockets, shared memory, signals, stdout): exit status 1.
    #[error("{}", chain(.0))]
    Runtime(#[from] anyhow::Error),
}

impl From<ConfigError> for ExitError {
    fn from(e: ConfigError) -> Self {
        ExitError::Config(Box::new(e))
    }
}

impl ExitError {
    /// A command-line override made the configuration invalid.
    pub fn overridden(e: ConfigError) -> Self {
        ExitError::Override(Box::new(e))
    }

    /// The process exit status of this failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            ExitError::Config(_) | ExitError::Override(_) | ExitError::Usage(_) => 2,
            ExitError::Runtime(_) => 1,
        }
    }

    /// The message on one line (the TOML parser's multi-line messages joined).
    pub fn message(&self) -> String {
        let text = self.to_string();
        text.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
    }
}

/// The end of `main`: 0 on success, else one line `<program>: <message>` on stderr (a closed
/// stderr is ignored) and the failure's status.
pub fn exit(program: &str, result: Result<(), ExitError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "{program}: {}", e.message());
            ExitCode::from(e.exit_code())
        }
    }
}

/// Writes to stdout and flushes. A reader that went away (broken pipe) is not an error: the output
/// just ends. Any other write error is returned.
pub fn write_stdout(args: std::fmt::Arguments) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

/// [`write_stdout`] of `text`, a write error other than a broken pipe as a runtime failure.
pub fn print_stdout(text: &str) -> Result<(), ExitError> {
    write_stdout(format_args!("{text}"))
        .map_err(|e| ExitError::Runtime(anyhow::Error::new(e).context("writing to stdout")))
}

/// `outer: cause: cause…`, leaving out a cause that its outer message already shows (errors that
/// print their `source` in their own message, like `cannot bind …: <os error>`).
fn chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.is_empty() {
            text = part;
        } else if !text.contains(&part) {
            text = format!("{text}: {part}");
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_and_usage_errors_exit_2_runtime_errors_1() {
        let bad = ConfigError::invalid("bridge.rate_hz", 0, "must be a finite number in [50, 1000]");
        assert_eq!(ExitError::from(bad.clone()).exit_code(), 2);
        assert_eq!(ExitError::overridden(bad).exit_code(), 2);
        assert_eq!(ExitError::Usage("--measure 0".into()).exit_code(), 2);
        assert_eq!(ExitError::from(anyhow::anyhow!("bind")).exit_code(), 1);
    }

    #[test]
    fn messages_are_one_line_naming_the_key() {
        let e = ExitError::overridden(ConfigError::invalid("bridge.rate_hz", 0, "must be in [50, 1000]"));
        assert_eq!(
            e.message(),
            "invalid configuration after command-line overrides: bridge.rate_hz = 0: must be in [50, 1000]"
        );
        let syntax =
            ConfigError::Syntax { context: "f.toml [bridge]".into(), reason: "line 2\n  |\nbad\n".into() };
        assert_eq!(ExitError::from(syntax).message(), "invalid configuration: f.toml [bridge]: line 2 | bad");
        let chain = anyhow::anyhow!("os error").context("binding");
        assert_eq!(ExitError::from(chain).message(), "binding: os error");
    }
}
