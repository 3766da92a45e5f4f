//! The samples the processes exchange. All are `#[repr(C)]`, `Copy`, self-contained and fixed-size so
//! that iceoryx2 can hand them over in shared memory without serialisation.
//!
//! Conventions (the one place they are written down for the wire):
//! - times `*_ns` are `CLOCK_MONOTONIC` nanoseconds of this machine (see [`crate::mono_ns`]);
//! - positions are metres in the local ENU frame of the configured datum (x east, y north, z up);
//! - headings are radians, counter-clockwise from +x (east), wrapped to (-pi, pi];
//! - body-frame vectors are forward-left-up (ROS REP-103);
//! - a pose is `(theta, x, y, z)` and a command `(omega_z, v_x, v_y, v_z)`, as in the paper's eq. 1;
//! - a missing floating-point value is `NaN`, a missing age or time is [`NEVER`].

use iceoryx2::prelude::ZeroCopySend;

/// Marker for "no such time" in `u64` nanosecond fields.
pub const NEVER: u64 = u64::MAX;

/// One GNSS epoch as published by `obqac-gps`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::GnssFix")]
pub struct GnssFix {
    /// Monotonic time at which the first byte of the epoch was received.
    pub t_rx_ns: u64,
    /// Increments by one per published epoch.
    pub seq: u64,
    /// UTC time of the fix, seconds since midnight (NaN when the receiver did not send it).
    pub utc_time_s: f64,
    /// UTC date as `yyyymmdd` from RMC, 0 when unknown.
    pub utc_date: u32,
    /// GGA fix quality (0 none, 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, ...).
    pub quality: u8,
    /// Satellites used.
    pub sats: u8,
    /// Bit flags, see `GnssFix::FLAG_*`.
    pub flags: u16,
    /// Local ENU position of the antenna about the configured datum, metres.
    pub enu: [f64; 3],
    /// Geodetic latitude, degrees (WGS84).
    pub lat_deg: f64,
    /// Geodetic longitude, degrees (WGS84).
    pub lon_deg: f64,
    /// Altitude above mean sea level, metres (GGA).
    pub alt_msl_m: f64,
    /// Geoid separation, metres (GGA); ellipsoidal height = `alt_msl_m + geoid_sep_m`.
    pub geoid_sep_m: f64,
    /// Horizontal dilution of precision.
    pub hdop: f64,
    /// 1-sigma standard deviations (east, north, up) from GST, metres (NaN when absent).
    pub sigma_enu: [f64; 3],
    /// Age of the differential corrections, seconds (NaN when absent).
    pub correction_age_s: f64,
    /// Differential reference station id (0 when absent).
    pub station_id: u32,
    /// Padding, always zero.
    pub _pad: u32,
}

impl GnssFix {
    /// The fix passed the driver's quality gate and its position may be used for control.
    pub const FLAG_POSITION_VALID: u16 = 1 << 0;
    /// `sigma_enu` holds GST values of this epoch.
    pub const FLAG_HAS_GST: u16 = 1 << 1;
    /// Speed and course from RMC/VTG were present.
    pub const FLAG_HAS_VELOCITY: u16 = 1 << 2;

    /// True when the driver's quality gate accepted this fix.
    pub fn position_valid(&self) -> bool {
        self.flags & Self::FLAG_POSITION_VALID != 0
    }
}

impl Default for GnssFix {
    fn default() -> Self {
        Self {
            t_rx_ns: 0,
            seq: 0,
            utc_time_s: f64::NAN,
            utc_date: 0,
            quality: 0,
            sats: 0,
            flags: 0,
            enu: [f64::NAN; 3],
            lat_deg: f64::NAN,
            lon_deg: f64::NAN,
            alt_msl_m: f64::NAN,
            geoid_sep_m: f64::NAN,
            hdop: f64::NAN,
            sigma_enu: [f64::NAN; 3],
            correction_age_s: f64::NAN,
            station_id: 0,
            _pad: 0,
        }
    }
}

/// One attitude sample as published by `obqac-imu`, already converted to ENU / FLU.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::ImuSample")]
pub struct ImuSample {
    /// Monotonic receive time.
    pub t_rx_ns: u64,
    /// Increments by one per published sample.
    pub seq: u64,
    /// Sensor time since start-up (VectorNav TimeStartup), ns; [`NEVER`] when not sent.
    pub sensor_time_ns: u64,
    /// Heading in ENU, CCW from east, wrapped, including the mounting yaw offset.
    pub heading_enu_rad: f64,
    /// Roll about the body forward axis (FLU), rad.
    pub roll_rad: f64,
    /// Pitch about the body left axis (FLU), rad; positive is nose down.
    pub pitch_rad: f64,
    /// Body angular rates in FLU, rad/s.
    pub gyro_flu: [f64; 3],
    /// Body specific force in FLU, m/s^2 (NaN when not sent).
    pub accel_flu: [f64; 3],
    /// Raw yaw, pitch, roll as the sensor reports them (NED, degrees).
    pub ypr_ned_deg: [f64; 3],
    /// INS status word with reserved bits masked (0 when not sent).
    pub ins_status: u16,
    /// INS mode (bits 0..1 of the status: 0 not tracking, 1 aligning, 2 tracking, 3 loss of GNSS).
    pub ins_mode: u8,
    /// Bit flags, see `ImuSample::FLAG_*`.
    pub flags: u8,
    /// Padding, always zero.
    pub _pad: u32,
}

impl ImuSample {
    /// Attitude fields hold values of this sample.
    pub const FLAG_HAS_ATTITUDE: u8 = 1 << 0;
    /// `gyro_flu` holds values of this sample.
    pub const FLAG_HAS_GYRO: u8 = 1 << 1;
    /// `ins_status` holds the sensor's INS status.
    pub const FLAG_HAS_INS_STATUS: u8 = 1 << 2;
    /// The sensor reported an error bit in the INS status.
    pub const FLAG_SENSOR_ERROR: u8 = 1 << 3;
}

impl Default for ImuSample {
    fn default() -> Self {
        Self {
            t_rx_ns: 0,
            seq: 0,
            sensor_time_ns: NEVER,
            heading_enu_rad: f64::NAN,
            roll_rad: f64::NAN,
            pitch_rad: f64::NAN,
            gyro_flu: [f64::NAN; 3],
            accel_flu: [f64::NAN; 3],
            ypr_ned_deg: [f64::NAN; 3],
            ins_status: 0,
            ins_mode: 0,
            flags: 0,
            _pad: 0,
        }
    }
}

/// Which CRC form the robot's HighState packets carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum CrcForm {
    /// No valid packet seen yet.
    #[default]
    Unknown = 0,
    /// The SDK's plain CRC-32.
    Plain = 1,
    /// The SDK's "encrypted" CRC form.
    Encrypted = 2,
}

/// The robot's own state, as decoded by `obqac-bridge` from HighState.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::RobotState")]
pub struct RobotState {
    /// Monotonic receive time of the newest valid HighState (0 when none yet).
    pub t_rx_ns: u64,
    /// Increments by one per published sample.
    pub seq: u64,
    /// Odometry position in the robot's odometry frame (x forward at boot, y left, z up), m.
    pub odom_position: [f64; 3],
    /// Odometry velocity, m/s, as the robot reports it.
    pub odom_velocity: [f64; 3],
    /// Yaw rate, rad/s.
    pub yaw_speed: f64,
    /// IMU quaternion (w, x, y, z).
    pub imu_quaternion: [f64; 4],
    /// IMU roll, pitch, yaw, rad (the yaw is the odometry heading, CCW).
    pub imu_rpy: [f64; 3],
    /// IMU gyroscope, rad/s.
    pub imu_gyro: [f64; 3],
    /// IMU accelerometer, m/s^2.
    pub imu_accel: [f64; 3],
    /// Body height, m.
    pub body_height: f64,
    /// Foot contact forces (FR, FL, RR, RL), raw units.
    pub foot_force: [i16; 4],
    /// Battery cell voltages, mV.
    pub cell_voltage_mv: [u16; 10],
    /// Battery current, mA (negative when discharging).
    pub battery_current_ma: i32,
    /// Wireless remote stick axes (lx, rx, ry, ly), -1..1.
    pub remote_sticks: [f32; 4],
    /// Wireless remote button bits (see the bridge docs).
    pub remote_buttons: u16,
    /// Robot mode byte.
    pub mode: u8,
    /// Gait type byte.
    pub gait_type: u8,
    /// Battery state of charge, percent.
    pub battery_soc: u8,
    /// [`CrcForm`] as a byte.
    pub crc_form: u8,
    /// 1 when no valid HighState arrived within the link-loss timeout.
    pub link_lost: u8,
    /// Padding, always zero.
    pub _pad: u8,
    /// HighCmd datagrams sent.
    pub packets_sent: u64,
    /// Valid HighState datagrams received.
    pub packets_received: u64,
    /// Datagrams dropped for a bad CRC.
    pub crc_errors: u64,
    /// Datagrams dropped for a wrong head, length or level flag.
    pub malformed: u64,
    /// Datagrams dropped because they came from another address than the robot's.
    pub wrong_source_drops: u64,
    /// Age of the newest valid HighState when this sample was published, ns ([`NEVER`] if none).
    pub last_rx_age_ns: u64,
}

impl RobotState {
    /// Electrical power drawn from the battery, W: the sum of the cell voltages times the
    /// discharge current (positive while discharging). NaN when no state arrived yet or the BMS
    /// reports no cell voltage (an SDK version that leaves them zero).
    pub fn battery_power_w(&self) -> f64 {
        let volts: f64 = self.cell_voltage_mv.iter().map(|mv| f64::from(*mv)).sum::<f64>() * 1e-3;
        if self.t_rx_ns == 0 || volts <= 0.0 {
            return f64::NAN;
        }
        volts * -f64::from(self.battery_current_ma) * 1e-3
    }
}

/// What the fake Go1's simulated remote reports (simulation only: the HIL tests and the operator
/// press buttons and move sticks through it, see `obqac fake-remote`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::RemoteInput")]
pub struct RemoteInput {
    /// Increments by one per published sample.
    pub seq: u64,
    /// Stick axes (lx, rx, ry, ly), -1..1, for [`RemoteInputMode::Fields`].
    pub sticks: [f32; 4],
    /// Button bits ([`crate::remote::Buttons`]), for [`RemoteInputMode::Fields`].
    pub buttons: u16,
    /// [`RemoteInputMode`] as a byte.
    pub mode: u8,
    /// Padding, always zero.
    pub _pad: u8,
    /// The whole 40-byte block, for [`RemoteInputMode::Raw`].
    pub raw: [u8; 40],
    /// Padding, always zero.
    pub _pad2: [u8; 4],
}

impl Default for RemoteInput {
    /// The remote at rest: no button, sticks centred.
    fn default() -> Self {
        Self { seq: 0, sticks: [0.0; 4], buttons: 0, mode: 0, _pad: 0, raw: [0; 40], _pad2: [0; 4] }
    }
}

/// How the fake Go1 fills the `wirelessRemote` block from a [`RemoteInput`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum RemoteInputMode {
    /// From `buttons` and `sticks` (all zero: the remote at rest, or switched off).
    #[default]
    Fields = 0,
    /// `raw` as it is.
    Raw = 1,
    /// Fresh random bytes in every reply (a garbled block).
    Random = 2,
}

impl RemoteInputMode {
    /// From the byte (unknown bytes read as [`Self::Fields`]).
    pub fn from_u8(b: u8) -> Self {
        match b {
            1 => Self::Raw,
            2 => Self::Random,
            _ => Self::Fields,
        }
    }
}

/// A velocity command from the controller to the bridge.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::VelocityCommand")]
pub struct VelocityCommand {
    /// Increments by one per published command.
    pub seq: u64,
    /// Monotonic time at which the command was computed.
    pub t_computed_ns: u64,
    /// The bridge never applies the command after this monotonic time.
    pub valid_until_ns: u64,
    /// `(omega_z, v_x, v_y, v_z)`: yaw rate (rad/s) and body-frame FLU velocities (m/s).
    pub u: [f64; 4],
    /// Commanded body height (absolute, m); NaN keeps the bridge's default height.
    pub body_height_m: f64,
    /// 1 when the controller asks for hold: the bridge sends zero velocity.
    pub hold: u8,
    /// The controller state ([`ControllerState`] as a byte) that produced the command.
    pub state: u8,
    /// Padding, always zero.
    pub _pad: [u8; 6],
}

impl VelocityCommand {
    /// A hold command: zero velocity, valid for `valid_for_ns` from `now_ns`.
    pub fn hold(seq: u64, now_ns: u64, valid_for_ns: u64, state: ControllerState) -> Self {
        Self {
            seq,
            t_computed_ns: now_ns,
            valid_until_ns: now_ns.saturating_add(valid_for_ns),
            u: [0.0; 4],
            body_height_m: f64::NAN,
            hold: 1,
            state: state as u8,
            _pad: [0; 6],
        }
    }

    /// True when the command may be applied at `now_ns`: not a hold, not expired, finite.
    pub fn is_applicable(&self, now_ns: u64) -> bool {
        self.hold == 0 && now_ns <= self.valid_until_ns && self.u.iter().all(|v| v.is_finite())
    }
}

/// The controller daemon's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum ControllerState {
    /// Publishes hold; waits for an operator start.
    #[default]
    Idle = 0,
    /// Tracking the path.
    Tracking = 1,
    /// Holding because of a fault or an operator pause; needs a resume.
    Hold = 2,
    /// The end of the path was reached and the robot is at rest.
    Finished = 3,
    /// A latched fault (overrun burst); needs a stop.
    Fault = 4,
}

impl ControllerState {
    /// Decodes the byte form; unknown bytes map to `Hold` (any doubt means hold).
    pub fn from_u8(b: u8) -> Self {
        match b {
            0 => Self::Idle,
            1 => Self::Tracking,
            3 => Self::Finished,
            4 => Self::Fault,
            _ => Self::Hold,
        }
    }

    /// Lower-case name for logs and status output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Idle => "idle",
            Self::Tracking => "tracking",
            Self::Hold => "hold",
            Self::Finished => "finished",
            Self::Fault => "fault",
        }
    }
}

/// Published by the controller every cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::ControllerStatus")]
pub struct ControllerStatus {
    /// Monotonic time of the cycle start.
    pub t_ns: u64,
    /// Cycle counter.
    pub cycle: u64,
    /// Pose used this cycle `(theta, x, y, z)`.
    pub pose: [f64; 4],
    /// Reference `(theta, x, y, z)` of this cycle.
    pub reference: [f64; 4],
    /// Command published this cycle.
    pub u: [f64; 4],
    /// Position error, m.
    pub pos_err_m: f64,
    /// Wrapped heading error, rad.
    pub heading_err_rad: f64,
    /// Compute time of this cycle, ns.
    pub compute_ns: u64,
    /// Wake-up lateness of this cycle, ns.
    pub lateness_ns: u64,
    /// Cycles whose compute overran the budget or started too late.
    pub overruns: u64,
    /// Cycles skipped to keep the phase.
    pub missed_cycles: u64,
    /// Age of the newest GNSS fix, IMU sample, robot state, ns ([`NEVER`] if none).
    pub input_age_ns: [u64; 3],
    /// Bit set of hold causes, see `ControllerStatus::HOLD_*`.
    pub hold_causes: u32,
    /// Completed laps.
    pub lap: u32,
    /// Index of the current reference sample.
    pub ref_index: u64,
    /// [`ControllerState`] as a byte.
    pub state: u8,
    /// Padding, always zero.
    pub _pad: [u8; 7],
    /// Electrical power the robot draws from its battery, W, from the newest fresh robot state
    /// ([`RobotState::battery_power_w`]); NaN when there is none.
    pub power_w: f64,
    /// Remote button bits of the newest fresh robot state (0 when none).
    pub remote_buttons: u16,
    /// Why the last remote takeover held ([`crate::remote::TakeoverCause`] as a byte; 0: none yet).
    pub remote_last_takeover: u8,
    /// Warning bits, see `ControllerStatus::WARN_*` (no hold).
    pub warnings: u8,
    /// Pauses from the remote's pause combination since start.
    pub remote_pauses: u32,
    /// Resumes from the remote's resume combination that were accepted.
    pub remote_resumes: u32,
    /// Holds because a stick moved beyond `remote.stick_deadband` (or the block was implausible)
    /// while tracking.
    pub remote_takeovers: u32,
    /// Resumes from the remote that were refused (inputs unhealthy, wrong state, sticks moved).
    pub remote_refused: u32,
    /// Fresh robot states whose remote block was implausible (sticks not finite or beyond 1).
    pub remote_invalid: u32,
}

impl ControllerStatus {
    /// No pose, or the pose is older than its freshness limit.
    pub const HOLD_POSE_STALE: u32 = 1 << 0;
    /// The GNSS fix is below the quality gate.
    pub const HOLD_GNSS_QUALITY: u32 = 1 << 1;
    /// The bridge reports link loss to the robot, or no robot state arrives.
    pub const HOLD_ROBOT_LINK: u32 = 1 << 2;
    /// A burst of deadline overruns.
    pub const HOLD_OVERRUN: u32 = 1 << 3;
    /// The operator paused.
    pub const HOLD_OPERATOR: u32 = 1 << 4;
    /// The IMU sample is stale or reports a sensor error.
    pub const HOLD_IMU: u32 = 1 << 5;
    /// This cycle overran its budget or started late.
    pub const HOLD_DEADLINE: u32 = 1 << 6;
}

impl ControllerStatus {
    /// A reload changed the path or controller while tracking.
    pub const HOLD_RELOAD: u32 = 1 << 7;
    /// The daemon is shutting down (SIGTERM/SIGINT).
    pub const HOLD_SHUTDOWN: u32 = 1 << 8;
    /// The loop itself stalled (stopped, swapped out, frozen) longer than `controller.max_stall_s`.
    pub const HOLD_STALL: u32 = 1 << 9;
    /// The operator pressed the remote's pause combination (`remote.pause`).
    pub const HOLD_REMOTE_PAUSE: u32 = 1 << 10;
    /// The operator moved a remote stick beyond `remote.stick_deadband` while tracking, or the
    /// remote block was implausible (any doubt means hold).
    pub const HOLD_REMOTE_TAKEOVER: u32 = 1 << 11;
    /// The pose came within `geofence.margin_m` of the fence from inside, or is outside it.
    pub const HOLD_GEOFENCE: u32 = 1 << 12;
    /// The position error to the reference exceeded `controller.max_path_error_m` (plus the
    /// start distance before the robot reached the path).
    pub const HOLD_OFF_PATH: u32 = 1 << 13;
    /// A GNSS fix jumped more than `gps.max_jump_m` from the position predicted from the
    /// previous fix; clears after `gps.jump_settle_s` of consistent fixes.
    pub const HOLD_GNSS_JUMP: u32 = 1 << 14;
    /// The robot's state of charge is below `controller.min_battery_soc`.
    pub const HOLD_BATTERY_LOW: u32 = 1 << 15;
    /// Roll or pitch beyond `controller.max_tilt_rad` (the robot's IMU, or the VN-200).
    pub const HOLD_TILT: u32 = 1 << 16;
    /// The robot's reported mode left the walking modes (fell, damped, lying down).
    pub const HOLD_ROBOT_MODE: u32 = 1 << 17;

    /// Status warning: the state of charge is below `controller.warn_battery_soc`.
    pub const WARN_BATTERY: u8 = 1 << 0;
    /// Status warning: the battery check is off (no robot state, or a state of charge of 0 or 255).
    pub const WARN_BATTERY_UNKNOWN: u8 = 1 << 1;

    /// Names of the hold-cause bits, in bit order (for status output and logs).
    pub const HOLD_CAUSE_NAMES: [(u32, &'static str); 18] = [
        (Self::HOLD_POSE_STALE, "pose_stale"),
        (Self::HOLD_GNSS_QUALITY, "gnss_quality"),
        (Self::HOLD_ROBOT_LINK, "robot_link"),
        (Self::HOLD_OVERRUN, "overrun_burst"),
        (Self::HOLD_OPERATOR, "operator"),
        (Self::HOLD_IMU, "imu"),
        (Self::HOLD_DEADLINE, "deadline"),
        (Self::HOLD_RELOAD, "reload"),
        (Self::HOLD_SHUTDOWN, "shutdown"),
        (Self::HOLD_STALL, "stall"),
        (Self::HOLD_REMOTE_PAUSE, "remote_pause"),
        (Self::HOLD_REMOTE_TAKEOVER, "remote_takeover"),
        (Self::HOLD_GEOFENCE, "geofence"),
        (Self::HOLD_OFF_PATH, "off_path"),
        (Self::HOLD_GNSS_JUMP, "gnss_jump"),
        (Self::HOLD_BATTERY_LOW, "battery_low"),
        (Self::HOLD_TILT, "tilt"),
        (Self::HOLD_ROBOT_MODE, "robot_mode"),
    ];

    /// Names of the warning bits, in bit order.
    pub const WARNING_NAMES: [(u8, &'static str); 2] =
        [(Self::WARN_BATTERY, "battery_low_warn"), (Self::WARN_BATTERY_UNKNOWN, "battery_unknown")];

    /// The names of the set hold-cause bits of `causes`, in bit order.
    pub fn hold_cause_names(causes: u32) -> Vec<&'static str> {
        Self::HOLD_CAUSE_NAMES.iter().filter(|(bit, _)| causes & bit != 0).map(|(_, n)| *n).collect()
    }

    /// The names of the set warning bits of `warnings`, in bit order.
    pub fn warning_names(warnings: u8) -> Vec<&'static str> {
        Self::WARNING_NAMES.iter().filter(|(bit, _)| warnings & bit != 0).map(|(_, n)| *n).collect()
    }
}

/// The stack's one GNSS quality rank (defined with the other robot facts in the core).
pub use obqac_core::gnss::quality_rank as gnss_quality_rank;

/// An operator command to `obqac-controller` (request of the `controller/ctl` service).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum CtlCommand {
    /// Report the status; changes nothing.
    #[default]
    Status = 0,
    /// Start tracking from idle.
    Start = 1,
    /// Stop: back to idle (hold) from any state; clears a latched fault.
    Stop = 2,
    /// Pause tracking: hold until a resume.
    Pause = 3,
    /// Resume tracking after a hold (needs healthy inputs for `controller.healthy_before_resume_s`).
    Resume = 4,
    /// Re-read the configuration file (like SIGHUP).
    Reload = 5,
}

impl CtlCommand {
    /// Decodes the byte form (unknown bytes are `None`).
    pub fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            0 => Self::Status,
            1 => Self::Start,
            2 => Self::Stop,
            3 => Self::Pause,
            4 => Self::Resume,
            5 => Self::Reload,
            _ => return None,
        })
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Status => "status",
            Self::Start => "start",
            Self::Stop => "stop",
            Self::Pause => "pause",
            Self::Resume => "resume",
            Self::Reload => "reload",
        }
    }
}

/// Request of the `controller/ctl` request-response service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::CtlRequest")]
pub struct CtlRequest {
    /// Chosen by the client, echoed in the reply.
    pub seq: u64,
    /// [`CtlCommand`] as a byte.
    pub command: u8,
    /// Padding, always zero.
    pub _pad: [u8; 7],
}

/// The outcome of an operator command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum CtlOutcome {
    /// Done (or, for `reload`, handed to the daemon's reload thread).
    #[default]
    Accepted = 0,
    /// The command is not allowed in the current state.
    WrongState = 1,
    /// The inputs are unhealthy (see the hold causes and input ages).
    InputsUnhealthy = 2,
    /// The inputs have not been healthy for `controller.healthy_before_resume_s` yet.
    NotHealthyLongEnough = 3,
    /// The request's command byte is unknown.
    UnknownCommand = 4,
    /// The daemon is shutting down.
    ShuttingDown = 5,
    /// A safety-net fault still stands (geofence, battery, tilt, robot mode, GNSS jump): see the
    /// hold causes.
    SafetyFault = 6,
}

impl CtlOutcome {
    /// Decodes the byte form.
    pub fn from_u8(b: u8) -> Self {
        match b {
            0 => Self::Accepted,
            1 => Self::WrongState,
            2 => Self::InputsUnhealthy,
            3 => Self::NotHealthyLongEnough,
            5 => Self::ShuttingDown,
            6 => Self::SafetyFault,
            _ => Self::UnknownCommand,
        }
    }

    /// A sentence for the operator.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Accepted => "accepted",
            Self::WrongState => "rejected: not allowed in the current state",
            Self::InputsUnhealthy => "rejected: inputs are unhealthy (see hold causes and input ages)",
            Self::NotHealthyLongEnough => {
                "rejected: inputs have not been healthy for controller.healthy_before_resume_s yet"
            }
            Self::UnknownCommand => "rejected: unknown command",
            Self::ShuttingDown => "rejected: the daemon is shutting down",
            Self::SafetyFault => "rejected: a safety fault still stands (see hold causes)",
        }
    }
}

/// Reply of the `controller/ctl` service: the outcome plus a snapshot of the daemon.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::CtlReply")]
pub struct CtlReply {
    /// The request's `seq`.
    pub seq: u64,
    /// The status of the last completed cycle.
    pub status: ControllerStatus,
    /// Configuration generation in use (1 = the file read at start-up, +1 per applied reload).
    pub config_generation: u64,
    /// Reload requests the daemon has processed (applied or rejected).
    pub reloads_processed: u64,
    /// Reload requests rejected because the new file was invalid.
    pub reload_failures: u64,
    /// Telemetry records dropped because the recorder thread fell behind.
    pub telemetry_drops: u64,
    /// Wake-up lateness since start: 99th percentile and maximum, ns.
    pub lateness_p99_ns: u64,
    /// Maximum wake-up lateness since start, ns.
    pub lateness_max_ns: u64,
    /// Compute time since start: 99th percentile, ns.
    pub compute_p99_ns: u64,
    /// Maximum compute time since start, ns.
    pub compute_max_ns: u64,
    /// How long the inputs have been continuously healthy, ns (0 when unhealthy now).
    pub healthy_for_ns: u64,
    /// Process id of the daemon.
    pub pid: u32,
    /// [`CtlOutcome`] as a byte.
    pub outcome: u8,
    /// The request's command byte.
    pub command: u8,
    /// [`RecorderState`] as a byte.
    pub recorder: u8,
    /// Padding, always zero.
    pub _pad: u8,
    /// The OS error (`errno`) that stopped the recorder, 0 when none or not an OS error.
    pub recorder_errno: i32,
    /// Padding, always zero.
    pub _pad2: u32,
    /// The generation the newest valid reload will run as (equal to `config_generation` once the
    /// loop took it; a reload that arrives before the loop took the previous one replaces it).
    pub accepted_generation: u64,
    /// FNV-1a 64 digest of the bytes of the file the running generation was read from.
    pub config_digest: u64,
    /// Path of that file, UTF-8, zero-padded (cut at 128 bytes).
    pub config_origin: [[u8; 32]; 4],
    /// The daemon's CPU latency request ([`crate::rt_thread::CpuLatencyState`] as a byte).
    pub cpu_latency: u8,
    /// Padding, always zero.
    pub _pad3: [u8; 3],
    /// The OS error (`errno`) that kept the CPU latency request from being held, 0 when none.
    pub cpu_latency_errno: i32,
    /// The bound asked for, us (-1: off).
    pub cpu_latency_us: i32,
    /// Padding, always zero.
    pub _pad4: u32,
    /// Safety-net trips since the controller started, one per cause in the order of
    /// `ControllerStatus::HOLD_CAUSE_NAMES[12..]` (geofence, off_path, gnss_jump, battery_low,
    /// tilt, robot_mode).
    pub safety_trips: [u32; 6],
}

impl CtlReply {
    /// Stores `origin` in [`Self::config_origin`] (cut at 128 bytes, on a character boundary).
    pub fn set_origin(&mut self, origin: &str) {
        self.config_origin = origin_bytes(origin);
    }

    /// The path in [`Self::config_origin`].
    pub fn origin(&self) -> String {
        let bytes: Vec<u8> = self.config_origin.iter().flatten().copied().take_while(|b| *b != 0).collect();
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

/// `origin` as the zero-padded bytes of [`CtlReply::config_origin`].
pub fn origin_bytes(origin: &str) -> [[u8; 32]; 4] {
    let mut end = origin.len().min(128);
    while !origin.is_char_boundary(end) {
        end -= 1;
    }
    let mut out = [[0u8; 32]; 4];
    for (i, b) in origin.as_bytes()[..end].iter().enumerate() {
        out[i / 32][i % 32] = *b;
    }
    out
}

/// What the daemon's recorder is doing (in [`CtlReply::recorder`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum RecorderState {
    /// `recorder.enabled = false`.
    #[default]
    Disabled = 0,
    /// Recording.
    Recording = 1,
    /// Could not start, or stopped after an error (see `recorder_errno`).
    Stopped = 2,
}

impl RecorderState {
    /// From the wire byte (unknown values read as stopped: any doubt is reported).
    pub fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::Disabled,
            1 => Self::Recording,
            _ => Self::Stopped,
        }
    }

    /// Name for status output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Disabled => "disabled",
            Self::Recording => "recording",
            Self::Stopped => "stopped",
        }
    }
}

/// Ground-truth pose of the simulated robot (fake Go1 only), for simulated sensors and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::GroundTruth")]
pub struct GroundTruth {
    /// Monotonic simulation time.
    pub t_ns: u64,
    /// Increments by one per published sample.
    pub seq: u64,
    /// True pose `(theta, x, y, z)` in the world ENU frame.
    pub q: [f64; 4],
    /// True body velocity `(omega_z, v_x, v_y, v_z)` after the actuator lag.
    pub u_true: [f64; 4],
    /// Robot mode byte the fake robot is in.
    pub mode: u8,
    /// Padding, always zero.
    pub _pad: [u8; 7],
}

/// Which driver a [`DriverStatus`] describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum DriverKind {
    /// Unknown.
    #[default]
    Unknown = 0,
    /// `obqac-gps`.
    Gnss = 1,
    /// `obqac-imu`.
    Imu = 2,
}

/// Health of a serial driver, published about once a second and on every change of port state.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("obqac::DriverStatus")]
pub struct DriverStatus {
    /// Monotonic publish time.
    pub t_ns: u64,
    /// Increments by one per published sample.
    pub seq: u64,
    /// Bytes per second received over the last interval.
    pub bytes_per_s: f64,
    /// Frames (sentences or packets) decoded.
    pub frames_ok: u64,
    /// Frames rejected (checksum, syntax, unsupported layout).
    pub frames_bad: u64,
    /// Age of the newest valid sample, ns ([`NEVER`] if none).
    pub last_valid_age_ns: u64,
    /// Times the port was (re)opened.
    pub reopen_count: u64,
    /// [`DriverKind`] as a byte.
    pub kind: u8,
    /// 1 when the serial port is open.
    pub port_open: u8,
    /// Padding, always zero.
    pub _pad: [u8; 6],
}
