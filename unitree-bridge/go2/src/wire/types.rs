//! The Go2's DDS types, field for field as `unitree_sdk2`'s IDL has them (every struct `@final`,
//! keyless): serde structs whose derived field order is the CDR order. Wire type names are the
//! `TYPE_*` constants; a peer matches us by these names alone (rustdds sends no XTypes type
//! information).

use serde::{Deserialize, Serialize};

/// `unitree_api::msg::dds_::Request_`: a call to a robot service.
pub const TYPE_REQUEST: &str = "unitree_api::msg::dds_::Request_";
/// `unitree_api::msg::dds_::Response_`: a service's answer.
pub const TYPE_RESPONSE: &str = "unitree_api::msg::dds_::Response_";
/// `unitree_go::msg::dds_::SportModeState_`: the sport service's state.
pub const TYPE_SPORT_MODE_STATE: &str = "unitree_go::msg::dds_::SportModeState_";
/// `unitree_go::msg::dds_::LowState_`: motors, IMU and battery.
pub const TYPE_LOW_STATE: &str = "unitree_go::msg::dds_::LowState_";
/// `unitree_go::msg::dds_::WirelessController_`: the remote's sticks and keys.
pub const TYPE_WIRELESS_CONTROLLER: &str = "unitree_go::msg::dds_::WirelessController_";

/// `RequestIdentity_`: who a request is (a response carries it back).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestIdentity {
    /// Request id: Unitree's client uses monotonic nanoseconds.
    pub id: i64,
    /// The service API called.
    pub api_id: i64,
}

/// `RequestLease_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestLease {
    /// Lease id, 0 without a lease.
    pub id: i64,
}

/// `RequestPolicy_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestPolicy {
    /// Priority, 0 by default.
    pub priority: i32,
    /// True: the service sends no response.
    pub noreply: bool,
}

/// `RequestHeader_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestHeader {
    /// Who the request is.
    pub identity: RequestIdentity,
    /// The lease.
    pub lease: RequestLease,
    /// Priority and whether a response is wanted.
    pub policy: RequestPolicy,
}

/// `Request_`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Request {
    /// Identity, lease and policy.
    pub header: RequestHeader,
    /// The API's parameter, JSON.
    pub parameter: String,
    /// Binary payload (unused by the sport API).
    pub binary: Vec<u8>,
}

/// `ResponseStatus_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResponseStatus {
    /// 0 for success, else the service's error code.
    pub code: i32,
}

/// `ResponseHeader_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResponseHeader {
    /// The identity of the request answered.
    pub identity: RequestIdentity,
    /// Its outcome.
    pub status: ResponseStatus,
}

/// `Response_`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Response {
    /// The request answered and its outcome.
    pub header: ResponseHeader,
    /// Result data, JSON.
    pub data: String,
    /// Binary result.
    pub binary: Vec<u8>,
}

/// `TimeSpec_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TimeSpec {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

/// `IMUState_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ImuState {
    /// Orientation (w, x, y, z).
    pub quaternion: [f32; 4],
    /// Angular rate, rad/s.
    pub gyroscope: [f32; 3],
    /// Specific force, m/s^2.
    pub accelerometer: [f32; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f32; 3],
    /// Temperature, deg C.
    pub temperature: u8,
}

/// `PathPoint_`: one point of the sport service's planned path.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    /// Time from now, s.
    pub t_from_start: f32,
    /// Position x, m.
    pub x: f32,
    /// Position y, m.
    pub y: f32,
    /// Heading, rad.
    pub yaw: f32,
    /// Velocity x, m/s.
    pub vx: f32,
    /// Velocity y, m/s.
    pub vy: f32,
    /// Yaw rate, rad/s.
    pub vyaw: f32,
}

/// `SportModeState_` (512 bytes of XCDR1 body).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SportModeState {
    /// The robot's time stamp.
    pub stamp: TimeSpec,
    /// Error code, 0 when none.
    pub error_code: u32,
    /// The IMU.
    pub imu_state: ImuState,
    /// Sport mode (see [`crate::sport::mode`]).
    pub mode: u8,
    /// Progress of a motion in progress.
    pub progress: f32,
    /// Gait.
    pub gait_type: u8,
    /// Foot raise height, m.
    pub foot_raise_height: f32,
    /// Odometry position, m.
    pub position: [f32; 3],
    /// Body height, m.
    pub body_height: f32,
    /// Odometry velocity, m/s.
    pub velocity: [f32; 3],
    /// Yaw rate, rad/s.
    pub yaw_speed: f32,
    /// Obstacle ranges, m.
    pub range_obstacle: [f32; 4],
    /// Foot contact forces, raw units.
    pub foot_force: [i16; 4],
    /// Foot positions in the body frame, m.
    pub foot_position_body: [f32; 12],
    /// Foot velocities in the body frame, m/s.
    pub foot_speed_body: [f32; 12],
    /// Planned path.
    pub path_point: [PathPoint; 10],
}

/// `MotorState_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MotorState {
    /// Motor mode.
    pub mode: u8,
    /// Angle, rad.
    pub q: f32,
    /// Angular velocity, rad/s.
    pub dq: f32,
    /// Angular acceleration, rad/s^2.
    pub ddq: f32,
    /// Estimated torque, N m.
    pub tau_est: f32,
    /// Raw angle.
    pub q_raw: f32,
    /// Raw angular velocity.
    pub dq_raw: f32,
    /// Raw angular acceleration.
    pub ddq_raw: f32,
    /// Temperature, deg C.
    pub temperature: u8,
    /// Lost frames.
    pub lost: u32,
    /// Reserved.
    pub reserve: [u32; 2],
}

/// `BmsState_`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BmsState {
    /// Version, high byte.
    pub version_high: u8,
    /// Version, low byte.
    pub version_low: u8,
    /// BMS status.
    pub status: u8,
    /// State of charge, percent.
    pub soc: u8,
    /// Current, mA (negative while discharging).
    pub current: i32,
    /// Charge cycles.
    pub cycle: u16,
    /// Battery temperatures, deg C.
    pub bq_ntc: [u8; 2],
    /// BMS chip temperatures, deg C.
    pub mcu_ntc: [u8; 2],
    /// Cell voltages, mV.
    pub cell_vol: [u16; 15],
}

/// `LowState_`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LowState {
    /// Frame head.
    pub head: [u8; 2],
    /// Level flag.
    pub level_flag: u8,
    /// Reserved.
    pub frame_reserve: u8,
    /// Serial number.
    pub sn: [u32; 2],
    /// Version.
    pub version: [u32; 2],
    /// Bandwidth.
    pub bandwidth: u16,
    /// The IMU.
    pub imu_state: ImuState,
    /// The motors.
    pub motor_state: [MotorState; 20],
    /// The battery.
    pub bms_state: BmsState,
    /// Foot forces, raw.
    pub foot_force: [i16; 4],
    /// Estimated foot forces, raw.
    pub foot_force_est: [i16; 4],
    /// Tick, ms.
    pub tick: u32,
    /// The remote's raw block.
    #[serde(with = "super::array")]
    pub wireless_remote: [u8; 40],
    /// Bit flags.
    pub bit_flag: u8,
    /// ADC reel.
    pub adc_reel: f32,
    /// Temperature 1, deg C.
    pub temperature_ntc1: u8,
    /// Temperature 2, deg C.
    pub temperature_ntc2: u8,
    /// Battery voltage, V.
    pub power_v: f32,
    /// Battery current, A.
    pub power_a: f32,
    /// Fan frequencies.
    pub fan_frequency: [u16; 4],
    /// Reserved.
    pub reserve: u32,
    /// CRC.
    pub crc: u32,
}

impl Default for LowState {
    fn default() -> Self {
        Self {
            head: [0; 2],
            level_flag: 0,
            frame_reserve: 0,
            sn: [0; 2],
            version: [0; 2],
            bandwidth: 0,
            imu_state: ImuState::default(),
            motor_state: [MotorState::default(); 20],
            bms_state: BmsState::default(),
            foot_force: [0; 4],
            foot_force_est: [0; 4],
            tick: 0,
            wireless_remote: [0; 40],
            bit_flag: 0,
            adc_reel: 0.0,
            temperature_ntc1: 0,
            temperature_ntc2: 0,
            power_v: 0.0,
            power_a: 0.0,
            fan_frequency: [0; 4],
            reserve: 0,
            crc: 0,
        }
    }
}

/// `WirelessController_`: the remote on `rt/wirelesscontroller`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WirelessController {
    /// Left stick x, -1..1.
    pub lx: f32,
    /// Left stick y, -1..1.
    pub ly: f32,
    /// Right stick x, -1..1.
    pub rx: f32,
    /// Right stick y, -1..1.
    pub ry: f32,
    /// Key bits.
    pub keys: u16,
}
