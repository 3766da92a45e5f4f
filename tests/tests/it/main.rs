//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod common;
mod demo_signals;
mod distilled;
mod doctor;
mod faults;
mod field_routes;
mod go2;
mod layout;
mod live_view;
mod remote;
mod ros2;
mod safety_net;
mod soak;
mod tracking;
