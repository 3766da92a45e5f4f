//! `obqac-go2-bridge`: the only process that talks to the Go2. Each fresh
//! [`obqac_ipc::VelocityCommand`] becomes the sport service's `Move`, sent at once and re-sent
//! at `move_rate_hz`; anything else is `StopMove` and then zero `Move` ([`schedule`]). The
//! robot's state topics become [`obqac_ipc::RobotState`] ([`state`]); [`run`](mod@run) is the I/O
//! shell around both.

pub mod run;
pub mod schedule;
pub mod state;

pub use run::{RunError, RunOptions, run};
pub use schedule::{Phase, Schedule, Sends, SportCall};
pub use state::{LinkStats, Newest, robot_state};
