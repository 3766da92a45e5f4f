//! Unitree Go1 high-level UDP: a byte-exact codec of `HighCmd` / `HighState` (SDK v3.5-v3.8.6 layout),
//! the `obqac-bridge` process that is the only thing talking to the robot, and `obqac-fake-go1`, a
//! simulated robot that speaks the same protocol for tests and demos.
//!
//! The codec ([`codec`]) does no I/O and never panics on input bytes; the processes ([`bridge`],
//! [`fake_go1`]) own sockets, timers and iceoryx2 ports.

#![warn(missing_docs)]

pub mod bridge;
pub mod cli;
pub mod codec;
pub mod config_keys;
pub mod fake_go1;
pub mod rt;
