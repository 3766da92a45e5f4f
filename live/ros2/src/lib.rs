//! `obqac-ros2`: the stack's ROS 2 face. A separate, non-real-time process like `obqac-live`: it
//! subscribes to the stack over iceoryx2 (publishers never wait for it) and talks to the operator's
//! side through `obqac ctl`'s request-response service, so it can neither slow nor block the
//! control loop. On the ROS 2 side it is a DDS participant (ros2-client on rustdds, no ROS
//! install) publishing the conventional messages in REP-103/REP-105 frames (`map` = the stack's
//! ENU world, `base_link` = the body).

pub mod config;
pub mod convert;
pub mod msgs;
#[cfg(feature = "dds")]
pub mod node;
#[cfg(feature = "dds")]
pub mod route;

pub use config::{ROS2_KEYS, Ros2Config};
