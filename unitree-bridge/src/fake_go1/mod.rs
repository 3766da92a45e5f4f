//! `obqac-fake-go1`: a UDP server that stands in for the Go1's sport service. It judges HighCmd by the
//! SDK's receive rule, moves a kinematic body (paper eq. 1 with a first-order velocity lag and the
//! Go1 limits), replies HighState to the client, injects faults on request, and publishes its true
//! pose as `GroundTruth` (simulation only).
//!
//! Its odometry frame is the world ENU frame: HighState `position` and `imu.rpy[2]` are the true
//! `(x, y)` and heading, without drift.

pub mod body;
pub mod config;
pub mod run;

pub use body::{Battery, Body, Target, target_from_cmd};
pub use config::{CommandLoss, FakeGo1Config, ReplyCrc};
pub use run::{FakeError, run};
