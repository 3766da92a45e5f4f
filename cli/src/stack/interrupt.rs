//! The launcher's own stop request: SIGTERM, SIGINT and SIGHUP to the launcher (from `timeout`,
//! `kill`, a CI job, a service manager or a closed terminal) are caught, so that it stops its
//! stack in order and exits with 128 + the signal's number instead of dying and orphaning it.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// The signals that ask the launcher to stop.
pub const STOP_SIGNALS: [i32; 3] = [SIGTERM, SIGINT, SIGHUP];

/// The last stop signal received, if any.
#[derive(Debug, Clone)]
pub struct Interrupt(Arc<AtomicUsize>);

impl Interrupt {
    /// Catches [`STOP_SIGNALS`] for the rest of the process's life.
    pub fn install() -> std::io::Result<Self> {
        let last = Arc::new(AtomicUsize::new(0));
        for sig in STOP_SIGNALS {
            signal_hook::flag::register_usize(sig, Arc::clone(&last), sig as usize)?;
        }
        Ok(Self(last))
    }

    /// The signal that asked to stop, if one came.
    pub fn signal(&self) -> Option<i32> {
        match self.0.load(Ordering::Relaxed) {
            0 => None,
            sig => Some(sig as i32),
        }
    }
}

/// The conventional name of a stop signal, for messages.
pub fn signal_name(sig: i32) -> &'static str {
    match sig {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
