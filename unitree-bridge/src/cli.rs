//! The edge of the two binaries: exit statuses and standard output.
//!
//! * Exit status 2 for an invalid configuration (unreadable or unparsable file, unknown section or
//!   key, wrong type, value out of range) or an invalid command line (an override that makes the
//!   configuration invalid, such as `--rate-hz 0`; `--measure 0`); 1 for any other failure. Either
//!   way one line `<program>: <message>` on stderr, naming the key, and never a backtrace, whatever
//!   `RUST_BACKTRACE` says. (clap's own errors, e.g. an unknown flag or `--rate-hz abc`, also exit 2.)
//! * Standard output that ends quietly when its reader goes away: a broken pipe is not a failure
//!   (`obqac-bridge --check-config | head -3` exits 0); other write errors are (status 1).

use std::io::Write;
use std::process::ExitCode;

use obqac_ipc::ConfigError;

/// Why a binary stopped with a failure.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The configuration file is unreadable or invalid: exit status 2.
    #[error("invalid configuration: {0}")]
    Config(Box<ConfigError>),
    /// A command-line override made the configuration invalid: exit status 2.
    #[error("invalid configuration after command-line overrides: {0}")]
    Override(Box<ConfigError>),
    /// A command-line argument out of its range: exit status 2.
    #[error("invalid command line: {0}")]
    Usage(String),
    /// Anything else (socket, timer, iceoryx2, signals, stdout): exit status 1.
    #[error("{}", chain(.0))]
    Runtime(#[from] anyhow::Error),
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        CliError::Config(Box::new(e))
    }
}

impl CliError {
    /// A command-line override made the configuration invalid.
    pub fn overridden(e: ConfigError) -> Self {
        CliError::Override(Box::new(e))
    }

    /// The process exit status of this failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Config(_) | CliError::Override(_) | CliError::Usage(_) => 2,
            CliError::Runtime(_) => 1,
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
pub fn exit(program: &str, result: Result<(), CliError>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "{program}: {}", e.message());
            ExitCode::from(e.exit_code())
        }
    }
}

/// Writes `text` to stdout and flushes. A reader that went away (broken pipe) is not a failure:
/// the output just ends. Any other write error is a runtime failure.
pub fn print_stdout(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
            tracing::debug!("stdout closed by its reader; output ended");
            Ok(())
        }
        Err(e) => Err(CliError::Runtime(anyhow::Error::new(e).context("writing to stdout"))),
    }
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
        assert_eq!(CliError::from(bad.clone()).exit_code(), 2);
        assert_eq!(CliError::overridden(bad).exit_code(), 2);
        assert_eq!(CliError::Usage("--measure 0".into()).exit_code(), 2);
        assert_eq!(CliError::from(anyhow::anyhow!("bind")).exit_code(), 1);
    }

    #[test]
    fn messages_are_one_line_naming_the_key() {
        let e = CliError::overridden(ConfigError::invalid("bridge.rate_hz", 0, "must be in [50, 1000]"));
        assert_eq!(
            e.message(),
            "invalid configuration after command-line overrides: bridge.rate_hz = 0: must be in [50, 1000]"
        );
        let syntax =
            ConfigError::Syntax { context: "f.toml [bridge]".into(), reason: "line 2\n  |\nbad\n".into() };
        assert_eq!(CliError::from(syntax).message(), "invalid configuration: f.toml [bridge]: line 2 | bad");
        let chain = anyhow::anyhow!("os error").context("binding");
        assert_eq!(CliError::from(chain).message(), "binding: os error");
        // a source the error already prints is not repeated
        let bind = crate::bridge::RunError::Bind {
            addr: "h:1".into(),
            source: std::io::Error::from(std::io::ErrorKind::AddrInUse),
        };
        assert_eq!(
            CliError::from(anyhow::Error::from(bind)).message(),
            "cannot bind bridge.bind_addr `h:1`: address in use"
        );
    }
}
