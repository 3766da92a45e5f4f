//! The pure core of obqac: the OBQAC path-tracking controller (Deniz & Auat Cheein) and its
//! baselines (NMPC, iNMPC, LTV LQR), the kinematic model, paths and references, the metrics and
//! the convergence analysis, the kinematic simulator, the shared robot facts (angle wrap, GNSS
//! quality rank), the geographic facts (datum, WGS-84, route and fence files) and the stack's
//! configuration loader.
//!
//! No I/O beyond reading a configuration, waypoint, route or fence file, no threads, no clock: a
//! controller gets its time from the caller ([`time::Clock`]), so every result is deterministic and
//! testable.

#![forbid(unsafe_code)]

pub mod analysis;
pub mod angle;
pub mod config;
pub mod control;
pub mod geo;
pub mod gnss;
pub mod model;
pub mod path;
pub mod setup;
pub mod sim;
pub mod time;
