//! The process around a driver loop: the systemd notifications, the stop flag and logging.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use obqac_ipc::sd_notify::{SdNotify, WatchdogPacer};

/// The driver's side of the systemd protocol: `READY=1` once the services are open (the port may
/// still be absent: it is reopened with back-off), `WATCHDOG=1` from the loop, `STATUS=` when the
/// port opens or closes and `STOPPING=1` on a stop request. Without `NOTIFY_SOCKET` every call is
/// a branch; nothing allocates either way.
#[derive(Debug)]
pub struct ServiceManager {
    sd: SdNotify,
    pacer: WatchdogPacer,
    port_open: Option<bool>,
}

impl ServiceManager {
    /// Connects to `$NOTIFY_SOCKET`, if set.
    pub fn from_env() -> Self {
        Self::new(SdNotify::from_env())
    }

    /// Wraps a notifier.
    pub fn new(sd: SdNotify) -> Self {
        let pacer = WatchdogPacer::new(&sd);
        Self { sd, pacer, port_open: None }
    }

    /// `READY=1` with a status line.
    pub fn ready(&self, status: &str) {
        self.sd.ready(status);
    }

    /// Called once per loop iteration (the loop wakes at least every serial read timeout).
    #[inline]
    pub fn tick(&mut self, now_ns: u64, port_open: bool) {
        self.pacer.tick(&self.sd, now_ns);
        if self.port_open != Some(port_open) {
            self.port_open = Some(port_open);
            self.sd.status(if port_open { "port open" } else { "port closed; reopening with back-off" });
        }
    }

    /// `STOPPING=1`.
    pub fn stopping(&self) {
        self.sd.stopping();
        self.sd.status("stopping");
    }
}

/// The stop flag, set by SIGTERM and SIGINT (iceoryx2's own handling is disabled by
/// `obqac_ipc::create_node`, so the process owns these signals).
pub fn stop_flag() -> std::io::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
    }
    Ok(stop)
}

/// True once a stop was requested.
pub fn stopped(flag: &AtomicBool) -> bool {
    flag.load(Ordering::Relaxed)
}

/// Logging to stderr, level from `RUST_LOG` (default `info`).
pub fn init_logging() {
    obqac_ipc::logging::init("info");
}
