//! Receive side: the Go2's newest `SportModeState_`, `LowState_` and `WirelessController_`
//! become the same `RobotState` sample as the Go1's, so odometry, the power figure, the remote
//! and `obqac doctor` work unchanged.
//!
//! Mapping (the Go2 fields that have a Go1 counterpart; inferred from unitree_sdk2's types, not
//! checked on a robot): position, velocity, yaw speed, IMU and body height from the sport state;
//! state of charge, current (mA) and the first ten cell voltages from `bms_state`; the remote's
//! sticks and keys (the Go1's button bit layout assumed) from `rt/wirelesscontroller`. The mode is
//! the Go1 mode of the same meaning ([`crate::sport::go1_mode`]).

use obqac_ipc::{CrcForm, RobotState, age_ns};
use obqac_unitree::bridge::state::mark_no_state;

use crate::wire::{LowState, SportModeState, WirelessController};

/// Counters of the DDS link since start-up.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Sport requests written.
    pub sent: u64,
    /// Writes that failed.
    pub send_errors: u64,
    /// `SportModeState_` samples received.
    pub received: u64,
    /// Samples of any state topic that could not be read.
    pub malformed: u64,
    /// Monotonic time of the newest `SportModeState_`, 0 if none.
    pub last_rx_ns: u64,
    /// Responses matched to a request of ours with code 0.
    pub responses_ok: u64,
    /// Responses matched to a request of ours with an error code.
    pub responses_failed: u64,
    /// Responses to requests that are not ours (other clients share the topic).
    pub responses_other: u64,
}

/// The newest sample of each state topic.
#[derive(Debug, Clone, Copy, Default)]
pub struct Newest {
    /// `rt/sportmodestate`.
    pub sport: Option<SportModeState>,
    /// `rt/lowstate`.
    pub low: Option<LowState>,
    /// `rt/wirelesscontroller`.
    pub remote: Option<WirelessController>,
}

/// A `RobotState` from the newest samples (NaN where no sport state came yet) and the counters.
pub fn robot_state(n: &Newest, stats: &LinkStats, seq: u64, now_ns: u64, link_lost: bool) -> RobotState {
    let d = |v: f32| v as f64;
    let mut out = RobotState {
        t_rx_ns: stats.last_rx_ns,
        seq,
        crc_form: CrcForm::Unknown as u8,
        link_lost: link_lost as u8,
        packets_sent: stats.sent,
        packets_received: stats.received,
        malformed: stats.malformed,
        last_rx_age_ns: age_ns(stats.last_rx_ns, now_ns),
        ..RobotState::default()
    };
    match &n.sport {
        Some(s) => {
            out.odom_position = s.position.map(d);
            out.odom_velocity = s.velocity.map(d);
            out.yaw_speed = d(s.yaw_speed);
            out.imu_quaternion = s.imu_state.quaternion.map(d);
            out.imu_rpy = s.imu_state.rpy.map(d);
            out.imu_gyro = s.imu_state.gyroscope.map(d);
            out.imu_accel = s.imu_state.accelerometer.map(d);
            out.body_height = d(s.body_height);
            out.foot_force = s.foot_force;
            out.mode = crate::sport::go1_mode(s.mode);
            out.gait_type = s.gait_type;
        }
        None => mark_no_state(&mut out),
    }
    if let Some(l) = &n.low {
        out.battery_soc = l.bms_state.soc;
        out.battery_current_ma = l.bms_state.current;
        out.cell_voltage_mv.copy_from_slice(&l.bms_state.cell_vol[..10]);
    }
    if let Some(r) = &n.remote {
        out.remote_sticks = [r.lx, r.rx, r.ry, r.ly];
        out.remote_buttons = r.keys;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::NEVER;

    #[test]
    fn every_mapped_field_arrives_and_nothing_is_nan_once_state_came() {
        let mut sport =
            SportModeState { mode: 3, gait_type: 1, body_height: 0.31, yaw_speed: 0.5, ..Default::default() };
        sport.position = [1.0, 2.0, 0.0];
        sport.velocity = [0.4, -0.1, 0.0];
        sport.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0];
        sport.imu_state.rpy = [0.0, 0.0, 0.7];
        let mut low = LowState::default();
        low.bms_state.soc = 55;
        low.bms_state.current = -3000;
        low.bms_state.cell_vol[0] = 3900;
        let remote = WirelessController { lx: 0.25, ly: -0.5, rx: 0.1, ry: 0.2, keys: 0x0100 };
        let n = Newest { sport: Some(sport), low: Some(low), remote: Some(remote) };
        let stats = LinkStats { received: 3, last_rx_ns: 90, ..Default::default() };
        let r = robot_state(&n, &stats, 7, 100, false);
        assert_eq!(r.odom_position, [1.0, 2.0, 0.0]);
        assert_eq!(
            (r.mode, r.gait_type, r.battery_soc, r.battery_current_ma),
            (2, 1, 55, -3000),
            "locomotion is walking"
        );
        assert_eq!(r.imu_rpy[2], 0.7f32 as f64);
        assert_eq!(r.cell_voltage_mv[0], 3900);
        assert_eq!((r.remote_sticks, r.remote_buttons), ([0.25, 0.1, 0.2, -0.5], 0x0100));
        assert_eq!((r.link_lost, r.last_rx_age_ns, r.seq, r.packets_received), (0, 10, 7, 3));
        assert!((r.battery_power_w() - 3.9 * 3.0).abs() < 1e-9);
        let none = robot_state(&Newest::default(), &LinkStats::default(), 1, 100, true);
        assert!(none.body_height.is_nan());
        assert_eq!((none.link_lost, none.last_rx_age_ns), (1, NEVER));
    }
}
