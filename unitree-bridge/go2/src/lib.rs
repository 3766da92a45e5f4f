//! The Unitree Go2 behind the same stack as the Go1: the Go2 EDU speaks `unitree_sdk2` over DDS
//! (CycloneDDS on the robot), so this crate holds the DDS wire types ([`wire`], XCDR1 as the
//! robot writes it), the sport service's requests ([`sport`]), the `[go2]` and `[fake_go2]`
//! configuration ([`config`]), and, with the `dds` feature (rustdds), the `obqac-go2-bridge`
//! process ([`bridge`]) and `obqac-fake-go2` ([`fake_go2`]).
//!
//! Only the bridge knows the robot: the controller, the drivers and the tools see the same
//! `RobotState` and `VelocityCommand` as with the Go1.

#![warn(missing_docs)]

pub mod config;
pub mod config_keys;
pub mod sport;
pub mod wire;

#[cfg(feature = "dds")]
pub mod bridge;
#[cfg(feature = "dds")]
pub mod dds;
#[cfg(feature = "dds")]
pub mod fake_go2;
#[cfg(feature = "dds")]
pub mod probe;
