//! The drivers' samples as the non-real-time readers take them (the live view, and the recorder on
//! the daemon's main thread): subscribers to the GNSS and IMU drivers' status, the GNSS fix and
//! the bridge's robot state, polled without blocking (publishers never wait for them), the newest
//! of each kept in a [`Drivers`] for the drivers channel. Never used on the loop thread.

use iceoryx2::node::Node;
use obqac_ipc::services::{GNSS_FIX, GNSS_STATUS, IMU_STATUS, ROBOT_STATE, Svc};
use obqac_ipc::{DriverStatus, GnssFix, IpcError, RobotState, TopicSubscriber};

use super::view::Drivers;

/// The subscribers and the newest samples.
pub struct DriverWatch {
    gnss_status: TopicSubscriber<DriverStatus>,
    imu_status: TopicSubscriber<DriverStatus>,
    fix: TopicSubscriber<GnssFix>,
    robot: TopicSubscriber<RobotState>,
    drivers: Drivers,
}

impl DriverWatch {
    /// Subscribes on `node` (which the caller keeps as long as this).
    pub fn new(node: &Node<Svc>) -> Result<Self, IpcError> {
        Ok(Self {
            gnss_status: TopicSubscriber::new(node, GNSS_STATUS)?,
            imu_status: TopicSubscriber::new(node, IMU_STATUS)?,
            fix: TopicSubscriber::new(node, GNSS_FIX)?,
            robot: TopicSubscriber::new(node, ROBOT_STATE)?,
            drivers: Drivers::default(),
        })
    }

    /// Takes the newest samples (at monotonic `now_ns`); returns the GNSS fix when a new one came.
    pub fn poll(&mut self, now_ns: u64) -> Option<GnssFix> {
        let d = &mut self.drivers;
        if let Ok(Some(s)) = self.gnss_status.latest() {
            d.gnss = Some(s);
        }
        if let Ok(Some(s)) = self.imu_status.latest() {
            d.imu = Some(s);
        }
        if let Ok(Some(r)) = self.robot.latest() {
            d.robot_seen(r, now_ns);
        }
        let fix = self.fix.latest().ok().flatten();
        if fix.is_some() {
            d.fix = fix;
        }
        fix
    }

    /// The newest samples.
    pub fn drivers(&self) -> &Drivers {
        &self.drivers
    }
}
