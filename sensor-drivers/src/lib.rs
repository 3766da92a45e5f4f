//! obqac sensor drivers: the RTK GNSS receiver (NMEA 0183) and the VectorNav VN-200 (binary and
//! ASCII), converted at the driver boundary to the stack's ENU/FLU conventions and published over
//! iceoryx2; plus replay of recorded byte streams and simulated sensors on pseudo-terminals.
//!
//! The parsers are pure functions over byte slices and never panic, and so are the reopen back-off
//! ([`backoff`]) and the VN-200 set-up ([`vectornav::setup`]): time and input are passed in. The
//! I/O is in one driver loop ([`driver`]), shared by `obqac-gps` and `obqac-imu` through the
//! [`driver::Device`] trait; the binaries parse their command line and configuration, build their
//! device part and call [`driver::drive`].

#![warn(missing_docs)]

pub mod backoff;
pub mod cli;
pub mod config;
pub mod config_keys;
pub mod driver;
pub mod fake;
pub mod frames;
pub mod framing;
pub mod geodesy;
pub mod gps;
pub mod imu;
pub mod json;
pub mod nmea;
pub mod plausibility;
pub mod pty;
pub mod ratelog;
pub mod serial;
pub mod vectornav;
