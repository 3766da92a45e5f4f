//! The `[gps]`, `[imu]` and `[fake_sensors]` sections. Every key is listed with its default and
//! range in the README; `deny_unknown_fields` turns a typo into an error naming the key.

use crate::config_keys::{FAKE_SENSORS_KEYS, GPS_KEYS, IMU_KEYS};
use std::path::PathBuf;

use obqac_core::geo::site::DatumSource;
use obqac_ipc::config::{ConfigError, ConfigFile, Validate, check_int, check_range, check_windows};
use serde::Deserialize;

use crate::geodesy::Datum;

fn check_path(key: &str, p: &std::path::Path) -> Result<(), ConfigError> {
    if p.as_os_str().is_empty() {
        Err(ConfigError::invalid(key, "\"\"", "must be a non-empty path"))
    } else {
        Ok(())
    }
}

fn check_baud(key: &str, baud: u32) -> Result<(), ConfigError> {
    check_int(key, baud as i64, 1200, 4_000_000)
}

fn check_lever_arm(key: &str, v: [f64; 3]) -> Result<(), ConfigError> {
    for (i, x) in v.iter().enumerate() {
        check_range(&format!("{key}[{i}]"), *x, -10.0, 10.0)?;
    }
    Ok(())
}

/// Reconnect back-off of a serial driver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    /// First retry delay, s.
    pub min_s: f64,
    /// Longest retry delay, s (the delay doubles up to this).
    pub max_s: f64,
}

/// `[gps]`: the RTK GNSS receiver and its quality gate.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpsConfig {
    /// Serial device path.
    pub device: PathBuf,
    /// Baud rate (the SF-3040's NMEA port rate is set with `[PORT]`; 57600 is the NavCom example).
    pub baud: u32,
    /// Where the datum comes from: these keys, or the first point of `[path] geo_file`.
    pub datum: DatumSource,
    /// Datum latitude, degrees WGS-84 (with `datum = "route_start"`: the route's first point,
    /// once read by [`GpsConfig::from_file`]).
    pub datum_lat_deg: f64,
    /// Datum longitude, degrees WGS-84.
    pub datum_lon_deg: f64,
    /// Datum ellipsoidal height, m.
    pub datum_height_m: f64,
    /// GNSS antenna position in the body frame `[forward, left, up]`, m. The driver publishes the
    /// antenna position; consumers (and the simulated receiver) use this to relate it to the body.
    pub antenna_lever_arm_m: [f64; 3],
    /// Read by the controller: a fix farther than this from the position predicted from the
    /// previous fix and the velocity holds (`gnss_jump`), m; 0: off.
    pub max_jump_m: f64,
    /// Read by the controller: a `gnss_jump` hold clears after this long of consistent fixes, s.
    pub jump_settle_s: f64,
    /// Lowest acceptable GGA quality, ranked none < GPS < DGPS/PPS/SBAS < RTK float < RTK fixed:
    /// 4 accepts only RTK fixed, 5 accepts float too, 1 accepts any real fix. 6/7/8 (dead
    /// reckoning, manual, simulation) and 0 are never accepted.
    pub min_quality: u8,
    /// Largest acceptable correction age (GGA field 13), s; a fix without an age passes unless
    /// `require_correction_age`.
    pub max_correction_age_s: f64,
    /// Reject differential fixes that do not report a correction age.
    pub require_correction_age: bool,
    /// A GST older than this (UTC, relative to the GGA) is not attached to a fix, s.
    pub gst_max_age_s: f64,
    /// Period of the driver-status sample, s.
    pub status_period_s: f64,
    /// First reopen delay after the port failed, s.
    pub reopen_min_s: f64,
    /// Longest reopen delay, s.
    pub reopen_max_s: f64,
}

impl Default for GpsConfig {
    fn default() -> Self {
        Self {
            device: "/dev/ttyUSB0".into(),
            baud: 57600,
            datum: DatumSource::Keys,
            datum_lat_deg: 0.0,
            datum_lon_deg: 0.0,
            datum_height_m: 0.0,
            antenna_lever_arm_m: [0.0; 3],
            max_jump_m: 0.3,
            jump_settle_s: 2.0,
            min_quality: 4,
            max_correction_age_s: 5.0,
            require_correction_age: false,
            gst_max_age_s: 1.5,
            status_period_s: 1.0,
            reopen_min_s: 0.1,
            reopen_max_s: 2.0,
        }
    }
}

impl GpsConfig {
    /// Reads `[gps]` of `file` with the site's datum resolved ([`obqac_core::geo::site::datum`]:
    /// the one datum of every process), so [`GpsConfig::datum`] is the stack's.
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let mut cfg: GpsConfig = file.section("gps")?;
        let datum = obqac_core::geo::site::datum(file)?;
        (cfg.datum_lat_deg, cfg.datum_lon_deg, cfg.datum_height_m) =
            (datum.lat_deg, datum.lon_deg, datum.height_m);
        Ok(cfg)
    }

    /// The local frame's origin.
    pub fn datum(&self) -> Datum {
        Datum { lat_deg: self.datum_lat_deg, lon_deg: self.datum_lon_deg, height_m: self.datum_height_m }
    }

    /// Reopen back-off.
    pub fn backoff(&self) -> Backoff {
        Backoff { min_s: self.reopen_min_s, max_s: self.reopen_max_s }
    }
}

impl Validate for GpsConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_path("gps.device", &self.device)?;
        check_baud("gps.baud", self.baud)?;
        GPS_KEYS.number("datum_lat_deg", self.datum_lat_deg)?;
        GPS_KEYS.number("datum_lon_deg", self.datum_lon_deg)?;
        GPS_KEYS.number("datum_height_m", self.datum_height_m)?;
        check_lever_arm("gps.antenna_lever_arm_m", self.antenna_lever_arm_m)?;
        GPS_KEYS.number("max_jump_m", self.max_jump_m)?;
        GPS_KEYS.number("jump_settle_s", self.jump_settle_s)?;
        if !matches!(self.min_quality, 1..=5 | 9) {
            return Err(ConfigError::invalid(
                "gps.min_quality",
                self.min_quality,
                "must be a GGA fix quality of 1, 2, 3, 4, 5 or 9",
            ));
        }
        GPS_KEYS.number("max_correction_age_s", self.max_correction_age_s)?;
        GPS_KEYS.number("gst_max_age_s", self.gst_max_age_s)?;
        GPS_KEYS.number("status_period_s", self.status_period_s)?;
        GPS_KEYS.number("reopen_min_s", self.reopen_min_s)?;
        check_range("gps.reopen_max_s", self.reopen_max_s, self.reopen_min_s, 60.0)?;
        Ok(())
    }
}

/// `[imu]`: the VectorNav VN-200.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Serial device path.
    pub device: PathBuf,
    /// Baud rate (VN-200 factory default 115200).
    pub baud: u32,
    /// Sensor mounting yaw about the body's vertical: body heading = sensor heading + offset, rad.
    pub mount_yaw_offset_rad: f64,
    /// Write the output registers at start (ASCII off, binary output 1) and check the replies.
    pub configure_device: bool,
    /// Sensor serial port the driver is connected to (1 or 2), for register 75.
    pub device_port: u8,
    /// Binary output rate divisor: rate = 800 Hz / divisor.
    pub binary_rate_divisor: u16,
    /// Common-group fields of binary output 1 (default TimeStartup, YawPitchRoll, Quaternion,
    /// AngularRate, Accel, InsStatus = 0x1139).
    pub binary_common_fields: u16,
    /// Seconds to wait for each register reply.
    pub reply_timeout_s: f64,
    /// Period of the driver-status sample, s.
    pub status_period_s: f64,
    /// First reopen delay after the port failed, s.
    pub reopen_min_s: f64,
    /// Longest reopen delay, s.
    pub reopen_max_s: f64,
    /// Accept ASCII messages without a checksum (`*XX` or no `*`), for a sensor whose checksums
    /// are switched off. A checksum that is present must always be valid.
    pub accept_ascii_without_checksum: bool,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            device: "/dev/ttyUSB1".into(),
            baud: 115200,
            mount_yaw_offset_rad: 0.0,
            configure_device: false,
            device_port: 1,
            binary_rate_divisor: 8,
            binary_common_fields: 0x1139,
            reply_timeout_s: 0.5,
            status_period_s: 1.0,
            reopen_min_s: 0.1,
            reopen_max_s: 2.0,
            accept_ascii_without_checksum: false,
        }
    }
}

impl ImuConfig {
    /// Reopen back-off.
    pub fn backoff(&self) -> Backoff {
        Backoff { min_s: self.reopen_min_s, max_s: self.reopen_max_s }
    }
}

impl Validate for ImuConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_path("imu.device", &self.device)?;
        check_baud("imu.baud", self.baud)?;
        check_range(
            "imu.mount_yaw_offset_rad",
            self.mount_yaw_offset_rad,
            -core::f64::consts::PI,
            core::f64::consts::PI,
        )?;
        check_int("imu.device_port", self.device_port as i64, 1, 2)?;
        IMU_KEYS.integer("binary_rate_divisor", self.binary_rate_divisor as i64)?;
        // Only fields with a known size and none the decoder would have to skip blindly.
        let known = 0x7FFF;
        if self.binary_common_fields == 0 || self.binary_common_fields & !known != 0 {
            return Err(ConfigError::invalid(
                "imu.binary_common_fields",
                format!("{:#06x}", self.binary_common_fields),
                "must be a non-zero Common-group mask within 0x7fff",
            ));
        }
        IMU_KEYS.number("reply_timeout_s", self.reply_timeout_s)?;
        IMU_KEYS.number("status_period_s", self.status_period_s)?;
        IMU_KEYS.number("reopen_min_s", self.reopen_min_s)?;
        check_range("imu.reopen_max_s", self.reopen_max_s, self.reopen_min_s, 60.0)?;
        Ok(())
    }
}

/// The simulated IMU's output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ImuFormat {
    /// Binary output packets (Common group, `fake_sensors.imu_binary_fields`).
    #[default]
    Binary,
    /// `$VNYMR` ASCII.
    Vnymr,
    /// `$VNQMR` ASCII.
    Vnqmr,
    /// `$VNINS` ASCII.
    Vnins,
}

/// The scripted trajectory the simulated sensors follow when no ground truth arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Trajectory {
    /// Stand still at `start_pose`.
    #[default]
    Static,
    /// Walk straight ahead from `start_pose` at `speed_mps`.
    Line,
    /// Walk a counter-clockwise circle of `circle_radius_m` starting at `start_pose`.
    Circle,
}

/// `[fake_sensors]`: the simulated receiver and IMU on pseudo-terminals.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FakeSensorsConfig {
    /// Symlink to the GPS pseudo-terminal (the driver's `gps.device`).
    pub gps_link: PathBuf,
    /// Symlink to the IMU pseudo-terminal (the driver's `imu.device`).
    pub imu_link: PathBuf,
    /// GGA/RMC epochs per second.
    pub gps_rate_hz: f64,
    /// Send GST after each GGA.
    pub gps_send_gst: bool,
    /// IMU messages per second.
    pub imu_rate_hz: f64,
    /// IMU output format.
    pub imu_format: ImuFormat,
    /// Common-group fields of the binary packets.
    pub imu_binary_fields: u16,
    /// Follow the fake Go1's ground truth when it is published.
    pub use_ground_truth: bool,
    /// Without ground truth for this long, follow the scripted trajectory, s.
    pub ground_truth_timeout_s: f64,
    /// Scripted trajectory.
    pub trajectory: Trajectory,
    /// Start pose `[theta, x, y, z]` (ENU, rad and m).
    pub start_pose: [f64; 4],
    /// Scripted speed, m/s.
    pub speed_mps: f64,
    /// Circle radius, m.
    pub circle_radius_m: f64,
    /// GNSS position noise sigmas `[east, north, up]`, m (also reported in GST).
    pub gps_noise_m: [f64; 3],
    /// Heading noise sigma, rad.
    pub heading_noise_rad: f64,
    /// Roll and pitch noise sigma, rad.
    pub tilt_noise_rad: f64,
    /// Angular-rate noise sigma, rad/s.
    pub gyro_noise_rad_s: f64,
    /// Acceleration noise sigma, m/s^2.
    pub accel_noise_mps2: f64,
    /// Delay between the measurement and its bytes on the wire, s.
    pub gps_latency_s: f64,
    /// Delay between the measurement and its bytes on the wire, s.
    pub imu_latency_s: f64,
    /// Probability that an epoch is not sent.
    pub gps_dropout_prob: f64,
    /// Probability that a message is not sent.
    pub imu_dropout_prob: f64,
    /// Probability of a garbage burst before an epoch.
    pub gps_garbage_prob: f64,
    /// Probability of a garbage burst before a message.
    pub imu_garbage_prob: f64,
    /// Bytes per garbage burst.
    pub garbage_burst_len: usize,
    /// GGA quality when the script says nothing.
    pub gps_quality: u8,
    /// `[[t_s, quality], ...]`: from `t_s` after start on, send `quality`.
    pub gps_quality_script: Vec<[f64; 2]>,
    /// `[[t_start, t_end], ...]`: garbage instead of IMU messages in these windows.
    pub imu_garbage_script: Vec<[f64; 2]>,
    /// `[[t_start, t_end], ...]`: the GPS pty and link are gone in these windows.
    pub gps_vanish: Vec<[f64; 2]>,
    /// `[[t_start, t_end], ...]`: the IMU pty and link are gone in these windows.
    pub imu_vanish: Vec<[f64; 2]>,
    /// `[[t_start, t_end], ...]`: the GNSS position is offset by `gps_jump_m` east in these
    /// windows (a jump at each start and end).
    pub gps_jump_windows: Vec<[f64; 2]>,
    /// The offset of `gps_jump_windows`, m.
    pub gps_jump_m: f64,
    /// Reported correction age, s.
    pub correction_age_s: f64,
    /// Reported reference station id.
    pub station_id: u32,
    /// Reported satellites.
    pub sats: u8,
    /// Reported HDOP.
    pub hdop: f64,
    /// Geoid separation used to split ellipsoidal height into MSL + separation, m.
    pub geoid_sep_m: f64,
    /// INS status word sent by the IMU (0x0006: tracking, GNSS fix).
    pub ins_status: u16,
    /// Random seed of the noise and the faults.
    pub seed: u64,
}

impl Default for FakeSensorsConfig {
    fn default() -> Self {
        Self {
            gps_link: "/tmp/obqac-gps".into(),
            imu_link: "/tmp/obqac-imu".into(),
            gps_rate_hz: 10.0,
            gps_send_gst: true,
            imu_rate_hz: 100.0,
            imu_format: ImuFormat::Binary,
            imu_binary_fields: 0x1139,
            use_ground_truth: true,
            ground_truth_timeout_s: 0.5,
            trajectory: Trajectory::Static,
            start_pose: [0.0; 4],
            speed_mps: 0.5,
            circle_radius_m: 5.0,
            gps_noise_m: [0.01, 0.01, 0.02],
            heading_noise_rad: 0.002,
            tilt_noise_rad: 0.001,
            gyro_noise_rad_s: 0.002,
            accel_noise_mps2: 0.02,
            gps_latency_s: 0.0,
            imu_latency_s: 0.0,
            gps_dropout_prob: 0.0,
            imu_dropout_prob: 0.0,
            gps_garbage_prob: 0.0,
            imu_garbage_prob: 0.0,
            garbage_burst_len: 32,
            gps_quality: 4,
            gps_quality_script: Vec::new(),
            imu_garbage_script: Vec::new(),
            gps_vanish: Vec::new(),
            imu_vanish: Vec::new(),
            gps_jump_windows: Vec::new(),
            gps_jump_m: 1.0,
            correction_age_s: 1.0,
            station_id: 1,
            sats: 18,
            hdop: 0.7,
            geoid_sep_m: 0.0,
            ins_status: 0x0006,
            seed: 1,
        }
    }
}

impl Validate for FakeSensorsConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let k = |s: &str| format!("fake_sensors.{s}");
        check_path(&k("gps_link"), &self.gps_link)?;
        check_path(&k("imu_link"), &self.imu_link)?;
        FAKE_SENSORS_KEYS.number("gps_rate_hz", self.gps_rate_hz)?;
        FAKE_SENSORS_KEYS.number("imu_rate_hz", self.imu_rate_hz)?;
        if self.imu_binary_fields == 0 || self.imu_binary_fields & !0x7FFF != 0 {
            return Err(ConfigError::invalid(
                k("imu_binary_fields"),
                self.imu_binary_fields,
                "non-zero, within 0x7fff",
            ));
        }
        FAKE_SENSORS_KEYS.number("ground_truth_timeout_s", self.ground_truth_timeout_s)?;
        for (i, v) in self.start_pose.iter().enumerate() {
            check_range(&format!("{}[{i}]", k("start_pose")), *v, -1e6, 1e6)?;
        }
        FAKE_SENSORS_KEYS.number("speed_mps", self.speed_mps)?;
        FAKE_SENSORS_KEYS.number("circle_radius_m", self.circle_radius_m)?;
        for (i, v) in self.gps_noise_m.iter().enumerate() {
            check_range(&format!("{}[{i}]", k("gps_noise_m")), *v, 0.0, 100.0)?;
        }
        FAKE_SENSORS_KEYS.number("heading_noise_rad", self.heading_noise_rad)?;
        FAKE_SENSORS_KEYS.number("tilt_noise_rad", self.tilt_noise_rad)?;
        FAKE_SENSORS_KEYS.number("gyro_noise_rad_s", self.gyro_noise_rad_s)?;
        FAKE_SENSORS_KEYS.number("accel_noise_mps2", self.accel_noise_mps2)?;
        FAKE_SENSORS_KEYS.number("gps_latency_s", self.gps_latency_s)?;
        FAKE_SENSORS_KEYS.number("imu_latency_s", self.imu_latency_s)?;
        for (name, p) in [
            ("gps_dropout_prob", self.gps_dropout_prob),
            ("imu_dropout_prob", self.imu_dropout_prob),
            ("gps_garbage_prob", self.gps_garbage_prob),
            ("imu_garbage_prob", self.imu_garbage_prob),
        ] {
            check_range(&k(name), p, 0.0, 1.0)?;
        }
        FAKE_SENSORS_KEYS.integer("garbage_burst_len", self.garbage_burst_len as i64)?;
        FAKE_SENSORS_KEYS.integer("gps_quality", self.gps_quality as i64)?;
        for (i, [t, q]) in self.gps_quality_script.iter().enumerate() {
            check_range(&format!("{}[{i}][0]", k("gps_quality_script")), *t, 0.0, 1e6)?;
            if !(q.fract() == 0.0 && (0.0..=9.0).contains(q)) {
                return Err(ConfigError::invalid(
                    format!("{}[{i}][1]", k("gps_quality_script")),
                    q,
                    "must be an integer GGA quality 0..9",
                ));
            }
        }
        check_windows(&k("imu_garbage_script"), &self.imu_garbage_script)?;
        check_windows(&k("gps_vanish"), &self.gps_vanish)?;
        check_windows(&k("imu_vanish"), &self.imu_vanish)?;
        check_windows(&k("gps_jump_windows"), &self.gps_jump_windows)?;
        FAKE_SENSORS_KEYS.number("gps_jump_m", self.gps_jump_m)?;
        FAKE_SENSORS_KEYS.number("correction_age_s", self.correction_age_s)?;
        FAKE_SENSORS_KEYS.integer("station_id", self.station_id as i64)?;
        FAKE_SENSORS_KEYS.integer("sats", self.sats as i64)?;
        FAKE_SENSORS_KEYS.number("hdop", self.hdop)?;
        FAKE_SENSORS_KEYS.number("geoid_sep_m", self.geoid_sep_m)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::ConfigFile;

    #[test]
    fn defaults_are_valid() {
        GpsConfig::default().validate().unwrap();
        ImuConfig::default().validate().unwrap();
        FakeSensorsConfig::default().validate().unwrap();
    }

    #[test]
    fn sections_parse_with_scripts_and_reject_typos() {
        let f = ConfigFile::parse(
            "[gps]\nmin_quality = 5\nantenna_lever_arm_m = [0.2, 0, 0.3]\n\
             [imu]\nbinary_common_fields = 0x1139\n\
             [fake_sensors]\ntrajectory = \"circle\"\ngps_quality_script = [[0, 4], [1.5, 5], [3, 0]]\nimu_vanish = [[1, 2]]\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!(f.section::<GpsConfig>("gps").unwrap().min_quality, 5);
        let fake = f.section::<FakeSensorsConfig>("fake_sensors").unwrap();
        assert_eq!(fake.trajectory, Trajectory::Circle);
        assert_eq!(fake.gps_quality_script[1], [1.5, 5.0]);
        let bad = ConfigFile::parse("[gps]\nbaudrate = 9600\n", "t.toml").unwrap();
        assert!(bad.section::<GpsConfig>("gps").unwrap_err().to_string().contains("baudrate"));
        let bad = ConfigFile::parse("[gps]\nmin_quality = 6\n", "t.toml").unwrap();
        assert!(bad.section::<GpsConfig>("gps").unwrap_err().to_string().starts_with("gps.min_quality"));
        let bad = ConfigFile::parse("[fake_sensors]\nimu_vanish = [[2, 1]]\n", "t.toml").unwrap();
        assert!(bad.section::<FakeSensorsConfig>("fake_sensors").is_err());
    }

    #[test]
    fn ascii_without_checksum_is_an_explicit_bool() {
        assert!(!ImuConfig::default().accept_ascii_without_checksum);
        let f = ConfigFile::parse("[imu]\naccept_ascii_without_checksum = true\n", "t.toml").unwrap();
        assert!(f.section::<ImuConfig>("imu").unwrap().accept_ascii_without_checksum);
        let bad = ConfigFile::parse("[imu]\naccept_ascii_without_checksum = \"yes\"\n", "t.toml").unwrap();
        let e = bad.section::<ImuConfig>("imu").unwrap_err().to_string();
        assert!(e.contains("accept_ascii_without_checksum"), "{e}");
    }
}
