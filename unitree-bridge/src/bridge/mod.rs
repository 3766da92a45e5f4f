//! `obqac-bridge`: the only process that talks to the robot. It turns the newest fresh
//! [`obqac_ipc::VelocityCommand`] into HighCmd datagrams on an absolute send grid (and at once when a
//! command arrives), falls back to zero velocity whenever the command is missing, stale, expired or a
//! hold, and publishes the robot's HighState as [`obqac_ipc::RobotState`].
//!
//! Layout of the loop: [`schedule`] decides (pure: time in, plan out), [`run`](mod@run) is the I/O shell that
//! reads the clock, the socket and iceoryx2 and carries the plan out, [`health`] is what the loop
//! reports in atomics, and [`monitor`] is the non-real-time thread that turns that into log lines.

pub mod command;
pub mod config;
pub mod health;
pub mod measure;
pub mod monitor;
pub mod run;
pub mod schedule;
pub mod state;

pub use command::{CmdBuilder, Decision, ZeroReason, decide};
pub use config::{BridgeConfig, Gait, HoldBehaviour};
pub use health::{Health, LoopFault};
pub use run::{RunError, RunOptions, run};
pub use schedule::{Outgoing, Phase, Plan, Schedule, Tick};
pub use state::{LinkStats, Rx, classify};
