//! Receive side: which datagrams to trust, the link counters, and HighState -> `RobotState`.

use std::net::SocketAddr;

use obqac_ipc::{CrcForm, NEVER, RobotState, age_ns};

use crate::codec::{DecodeError, HighState, WireCrc};

/// What one received datagram turned out to be.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)] // by value on purpose: boxing would allocate per datagram
pub enum Rx {
    /// Not from the configured robot address: dropped unread.
    WrongSource,
    /// Wrong length or head.
    Malformed(DecodeError),
    /// CRC matches neither form.
    BadCrc,
    /// A valid HighState.
    Valid(HighState, WireCrc),
}

/// Classifies a datagram from `from`; only the robot's exact address and port are trusted.
pub fn classify(from: SocketAddr, robot: SocketAddr, bytes: &[u8]) -> Rx {
    if from != robot {
        return Rx::WrongSource;
    }
    match HighState::decode(bytes) {
        Ok(d) => Rx::Valid(d.packet, d.crc),
        Err(DecodeError::BadCrc { .. }) => Rx::BadCrc,
        Err(e) => Rx::Malformed(e),
    }
}

/// Link counters since start-up.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// HighCmd datagrams sent.
    pub sent: u64,
    /// `send_to` failures.
    pub send_errors: u64,
    /// Valid HighState received.
    pub received: u64,
    /// Dropped for a bad CRC.
    pub crc_errors: u64,
    /// Dropped for a wrong length or head.
    pub malformed: u64,
    /// Dropped for coming from another address.
    pub wrong_source: u64,
    /// Monotonic time of the newest valid HighState, 0 if none.
    pub last_rx_ns: u64,
    /// CRC form of the newest valid HighState.
    pub crc_form: Option<WireCrc>,
    /// Send-timer periods skipped because the loop was late.
    pub overruns: u64,
}

impl LinkStats {
    /// Counts one classified datagram received at `now_ns`.
    pub fn count(&mut self, rx: &Rx, now_ns: u64) {
        match rx {
            Rx::WrongSource => self.wrong_source += 1,
            Rx::Malformed(_) => self.malformed += 1,
            Rx::BadCrc => self.crc_errors += 1,
            Rx::Valid(_, form) => {
                self.received += 1;
                self.last_rx_ns = now_ns;
                self.crc_form = Some(*form);
            }
        }
    }

    /// True when no valid HighState arrived within `timeout_ns` (always true before the first).
    pub fn link_lost(&self, now_ns: u64, timeout_ns: u64) -> bool {
        link_lost(self.last_rx_ns, now_ns, timeout_ns)
    }
}

/// True when the newest valid HighState (received at `last_rx_ns`, 0 = never) is older than
/// `timeout_ns` at `now_ns` (always true before the first).
pub fn link_lost(last_rx_ns: u64, now_ns: u64, timeout_ns: u64) -> bool {
    let age = age_ns(last_rx_ns, now_ns);
    age == NEVER || age > timeout_ns
}

/// Fills a `RobotState` from the newest HighState (default fields when none yet) and the counters.
pub fn robot_state(
    s: Option<&HighState>,
    stats: &LinkStats,
    seq: u64,
    now_ns: u64,
    link_lost: bool,
) -> RobotState {
    let d = |v: f32| v as f64;
    let mut out = RobotState {
        t_rx_ns: stats.last_rx_ns,
        seq,
        crc_form: match stats.crc_form {
            None => CrcForm::Unknown,
            Some(WireCrc::Plain) => CrcForm::Plain,
            Some(WireCrc::Encrypted) => CrcForm::Encrypted,
        } as u8,
        link_lost: link_lost as u8,
        packets_sent: stats.sent,
        packets_received: stats.received,
        crc_errors: stats.crc_errors,
        malformed: stats.malformed,
        wrong_source_drops: stats.wrong_source,
        last_rx_age_ns: age_ns(stats.last_rx_ns, now_ns),
        ..RobotState::default()
    };
    if let Some(s) = s {
        let remote = s.remote();
        out.odom_position = s.position.map(d);
        out.odom_velocity = s.velocity.map(d);
        out.yaw_speed = d(s.yaw_speed);
        out.imu_quaternion = s.imu.quaternion.map(d);
        out.imu_rpy = s.imu.rpy.map(d);
        out.imu_gyro = s.imu.gyroscope.map(d);
        out.imu_accel = s.imu.accelerometer.map(d);
        out.body_height = d(s.body_height);
        out.foot_force = s.foot_force;
        out.cell_voltage_mv = s.bms.cell_vol;
        out.battery_current_ma = s.bms.current;
        out.remote_sticks = [remote.lx, remote.rx, remote.ry, remote.ly];
        out.remote_buttons = remote.buttons.0;
        out.mode = s.mode;
        out.gait_type = s.gait_type;
        out.battery_soc = s.bms.soc;
    } else {
        mark_no_state(&mut out);
    }
    out
}

/// Sets the motion fields of `out` to NaN: no state from the robot yet (a consumer must not read
/// zeros as a pose).
pub fn mark_no_state(out: &mut RobotState) {
    out.odom_position = [f64::NAN; 3];
    out.odom_velocity = [f64::NAN; 3];
    out.yaw_speed = f64::NAN;
    out.imu_quaternion = [f64::NAN; 4];
    out.imu_rpy = [f64::NAN; 3];
    out.imu_gyro = [f64::NAN; 3];
    out.imu_accel = [f64::NAN; 3];
    out.body_height = f64::NAN;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> SocketAddr {
        "127.0.0.1:8082".parse().unwrap()
    }

    #[test]
    fn only_the_robot_address_and_port_are_trusted() {
        let good = HighState { mode: 2, ..HighState::default() }.encode(WireCrc::Encrypted);
        assert!(matches!(classify(robot(), robot(), &good), Rx::Valid(_, WireCrc::Encrypted)));
        assert_eq!(classify("127.0.0.1:8083".parse().unwrap(), robot(), &good), Rx::WrongSource);
        assert_eq!(classify("127.0.0.2:8082".parse().unwrap(), robot(), &good), Rx::WrongSource);
        let mut bad = good;
        bad[900] ^= 1;
        assert_eq!(classify(robot(), robot(), &bad), Rx::BadCrc);
        assert!(matches!(classify(robot(), robot(), &good[..129]), Rx::Malformed(_)));
    }

    #[test]
    fn counters_and_link_loss() {
        let mut st = LinkStats::default();
        assert!(st.link_lost(10, 5), "lost before the first packet");
        st.count(&Rx::BadCrc, 1);
        st.count(&Rx::WrongSource, 1);
        st.count(&Rx::Valid(HighState::default(), WireCrc::Plain), 100);
        assert_eq!((st.crc_errors, st.wrong_source, st.received, st.last_rx_ns), (1, 1, 1, 100));
        assert!(!st.link_lost(104, 5));
        assert!(st.link_lost(106, 5));
    }

    #[test]
    fn robot_state_carries_every_mapped_field() {
        let mut s =
            HighState { mode: 2, gait_type: 1, body_height: 0.27, yaw_speed: 0.5, ..HighState::default() };
        s.position = [1.0, 2.0, 3.0];
        s.velocity = [0.4, -0.1, 0.0];
        s.imu.quaternion = [1.0, 0.0, 0.0, 0.0];
        s.imu.rpy = [0.0, 0.0, 0.7];
        s.bms.soc = 55;
        s.bms.current = -3000;
        s.bms.cell_vol[6] = 3900;
        s.foot_force = [1, 2, 3, 4];
        let mut remote = s.remote();
        remote.lx = 0.25;
        remote.ly = -0.5;
        remote.buttons.0 = 0x0100;
        s.wireless_remote = remote.to_bytes();
        let stats = LinkStats {
            received: 3,
            last_rx_ns: 90,
            crc_form: Some(WireCrc::Encrypted),
            ..Default::default()
        };
        let r = robot_state(Some(&s), &stats, 7, 100, false);
        assert_eq!(r.odom_position, [1.0, 2.0, 3.0]);
        assert_eq!(r.odom_velocity[0], 0.4f32 as f64);
        assert_eq!((r.mode, r.gait_type, r.battery_soc, r.battery_current_ma), (2, 1, 55, -3000));
        assert_eq!(r.imu_rpy[2], 0.7f32 as f64);
        assert_eq!(r.cell_voltage_mv[6], 3900);
        assert_eq!(r.foot_force, [1, 2, 3, 4]);
        assert_eq!((r.remote_sticks[0], r.remote_sticks[3], r.remote_buttons), (0.25, -0.5, 0x0100));
        assert_eq!((r.crc_form, r.link_lost, r.last_rx_age_ns, r.seq), (CrcForm::Encrypted as u8, 0, 10, 7));
        let none = robot_state(None, &LinkStats::default(), 1, 100, true);
        assert!(none.body_height.is_nan());
        assert_eq!((none.link_lost, none.last_rx_age_ns), (1, NEVER));
    }
}
