//! What both driver binaries share: the byte source (serial port or replay file) and replay
//! pacing (`source.rs`), the periodic driver-status sample and the latency statistics
//! (`status.rs`), the stop flag and the systemd notifications (`service.rs`).

mod service;
mod source;
mod status;

pub use service::{ServiceManager, init_logging, stop_flag, stopped};
pub use source::{Pacer, Replay, Source};
pub use status::{Latency, StatusTracker};
