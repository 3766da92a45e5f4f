//! `obqac-live`: the live Foxglove view of a running stack. A separate, non-real-time process: it
//! only subscribes over iceoryx2 (the controller's status, the GNSS fix, the drivers' status and
//! the robot state), so it can neither slow nor block the control loop, and serves the channels of
//! [`obqac_daemon::view`] over the Foxglove WebSocket protocol (subprotocol `foxglove.sdk.v1`).

pub mod config;
#[cfg(feature = "server")]
pub mod server;

pub use config::{LIVE_KEYS, LiveConfig};
