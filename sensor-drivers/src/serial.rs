//! The driver side of a serial port: open with `serialport`, read with a short timeout so the
//! loop stays responsive, and on any failure (device unplugged, pty gone: EOF, EIO, hang-up) close
//! and reopen with exponential back-off ([`crate::backoff`]). Never gives up, never exits.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use obqac_ipc::mono_ns;
use serialport::{ClearBuffer, SerialPort, TTYPort};

use crate::backoff::ReopenSchedule;
use crate::config::Backoff;

/// What one read gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadOutcome {
    /// `n` bytes at the front of the buffer.
    Data(usize),
    /// Nothing within the timeout (or the port is closed and not yet due for a retry).
    Idle,
    /// The port failed and was closed; it will be reopened after the back-off.
    Closed,
}

/// A serial port that reopens itself.
pub struct SerialLink {
    path: PathBuf,
    baud: u32,
    timeout: Duration,
    port: Option<TTYPort>,
    schedule: ReopenSchedule,
    /// Times the port was opened successfully.
    pub open_count: u64,
    last_error: Option<String>,
}

impl SerialLink {
    /// A link to `path` at `baud`; not opened until the first read.
    pub fn new(path: &Path, baud: u32, backoff: Backoff) -> Self {
        Self {
            path: path.to_path_buf(),
            baud,
            timeout: Duration::from_millis(20),
            port: None,
            schedule: ReopenSchedule::new(backoff),
            open_count: 0,
            last_error: None,
        }
    }

    /// True while the port is open.
    pub fn is_open(&self) -> bool {
        self.port.is_some()
    }

    /// Opens the port if it is closed and the back-off allows; true when it just opened.
    pub fn poll_open(&mut self) -> bool {
        if self.port.is_some() || !self.schedule.due(mono_ns()) {
            return false;
        }
        let result = serialport::new(self.path.to_string_lossy(), self.baud)
            .timeout(self.timeout)
            // Shared access: a killed driver must not leave the device locked for its successor.
            .exclusive(false)
            .open_native();
        match result {
            Ok(port) => {
                // Bytes queued before we opened are stale.
                let _ = port.clear(ClearBuffer::Input);
                self.port = Some(port);
                self.open_count += 1;
                self.schedule.opened();
                self.last_error = None;
                tracing::info!(device = %self.path.display(), baud = self.baud, "serial port open");
                true
            }
            Err(e) => {
                let msg = e.to_string();
                if self.last_error.as_deref() != Some(msg.as_str()) {
                    tracing::warn!(device = %self.path.display(), "cannot open serial port: {msg}; retrying");
                    self.last_error = Some(msg);
                }
                self.schedule.failed(mono_ns());
                false
            }
        }
    }

    fn fail(&mut self, why: &str) {
        tracing::warn!(device = %self.path.display(), "serial port lost ({why}); reopening");
        self.port = None;
        self.schedule.failed(mono_ns());
    }

    /// Reads into `buf`: data, idle (timeout or waiting to reopen), or closed (just failed).
    pub fn read(&mut self, buf: &mut [u8]) -> ReadOutcome {
        self.poll_open();
        let Some(port) = self.port.as_mut() else {
            // Sleep a little so a closed port does not spin the loop.
            let wait = Duration::from_nanos(self.schedule.wait_ns(mono_ns()));
            std::thread::sleep(self.timeout.min(wait));
            return ReadOutcome::Idle;
        };
        match port.read(buf) {
            Ok(0) => {
                self.fail("end of file");
                ReadOutcome::Closed
            }
            Ok(n) => ReadOutcome::Data(n),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted) => {
                ReadOutcome::Idle
            }
            Err(e) => {
                self.fail(&e.to_string());
                ReadOutcome::Closed
            }
        }
    }

    /// Writes all of `bytes` (commands to the device); a failure closes the port.
    pub fn write_all(&mut self, bytes: &[u8]) -> bool {
        let Some(port) = self.port.as_mut() else { return false };
        match port.write_all(bytes).and_then(|_| port.flush()) {
            Ok(()) => true,
            Err(e) => {
                self.fail(&e.to_string());
                false
            }
        }
    }
}
