//! The driver of `obqac-gps` and `obqac-imu`: one loop ([`drive`], [`DriverLoop`] in `run.rs`)
//! parameterised by the device-specific part ([`Device`] in `device.rs`: [`GpsDevice`],
//! [`ImuDevice`]), and what the loop is built from: the byte source (serial port or replay file)
//! and replay pacing (`source.rs`), the periodic driver-status sample and the latency statistics
//! (`status.rs`), the stop flag and the systemd notifications (`service.rs`).

mod device;
mod gps_device;
mod imu_device;
mod run;
mod service;
mod source;
mod status;

pub use device::{Device, Identity, IpcPorts, Publish, PublishError};
pub use gps_device::GpsDevice;
pub use imu_device::ImuDevice;
pub use run::{DriverLoop, LoopEnd, LoopOptions, PortSettings, PublishFailures, drive};
pub use service::{ServiceManager, init_logging, stop_flag, stopped};
pub use source::{Pacer, Replay, Source};
pub use status::{Latency, StatusTracker};
