//! The edge of the two binaries: exit statuses and standard output, as every binary of the stack
//! has them (`obqac_ipc::exit`).
//!
//! * Exit status 2 for an invalid configuration (unreadable or unparsable file, unknown section or
//!   key, wrong type, value out of range) or an invalid command line (an override that makes the
//!   configuration invalid, such as `--rate-hz 0`; `--measure 0`); 1 for any other failure. Either
//!   way one line `<program>: <message>` on stderr, naming the key, and never a backtrace, whatever
//!   `RUST_BACKTRACE` says. (clap's own errors, e.g. an unknown flag or `--rate-hz abc`, also exit 2.)
//! * Standard output that ends quietly when its reader goes away: a broken pipe is not a failure
//!   (`obqac-bridge --check-config | head -3` exits 0); other write errors are (status 1).

pub use obqac_ipc::exit::{ExitError as CliError, exit, print_stdout};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bind_error_prints_its_os_error_once() {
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
