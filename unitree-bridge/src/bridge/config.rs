//! `[bridge]`: every key, its default and its range. Velocity limits can never exceed the Go1 trot
//! limits of comm.h v3.8.6, whatever the file says.

use crate::config_keys::BRIDGE_KEYS;
use obqac_ipc::ConfigError;
use obqac_ipc::Validate;
use obqac_ipc::config::{check_int, check_range};
use serde::Deserialize;

use crate::codec::gait;

pub use crate::codec::limits::{
    BODY_HEIGHT_DELTA_RANGE, FOOT_RAISE_DELTA_RANGE, STAIR_LIMITS, TROT_LIMITS, TROT_RUNNING_LIMITS,
    VelocityLimits,
};

/// The gait the bridge requests in mode 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Gait {
    /// gaitType 1.
    #[default]
    Trot,
    /// gaitType 2 (its own limits are higher, but the bridge still caps at the trot limits).
    TrotRunning,
    /// gaitType 3: the stair limits apply on top of the configured ones.
    ClimbStair,
    /// gaitType 4.
    TrotObstacle,
}

impl Gait {
    /// The HighCmd `gaitType` byte.
    pub fn byte(self) -> u8 {
        match self {
            Gait::Trot => gait::TROT,
            Gait::TrotRunning => gait::TROT_RUNNING,
            Gait::ClimbStair => gait::CLIMB_STAIR,
            Gait::TrotObstacle => gait::TROT_OBSTACLE,
        }
    }

    /// The robot's own limits for this gait, capped at the trot limits.
    pub fn limits(self) -> VelocityLimits {
        match self {
            Gait::ClimbStair => STAIR_LIMITS,
            _ => TROT_LIMITS,
        }
    }
}

/// What the bridge sends when it must not move the robot (hold, stale, expired, no command yet).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HoldBehaviour {
    /// Mode 2 (walk) with zero velocity and yaw rate: keeps the gait running, stops at once.
    #[default]
    ZeroVelocity,
    /// Mode 1 (force stand) with zero euler angles.
    Stand,
}

/// `[bridge]` as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Robot sport service, `host:port`.
    pub robot_addr: String,
    /// Local address the bridge binds (the robot replies to it), `host:port`; port 0 picks one.
    pub bind_addr: String,
    /// HighCmd send rate, Hz.
    pub rate_hz: f64,
    /// HighCmd `levelFlag`: 0xEE (238) for EDU units, 0x00 for non-EDU (Air/Pro/MAX).
    pub level_flag: i64,
    /// Send the SDK's "encrypted" CRC form instead of the plain CRC.
    pub encrypt_crc: bool,
    /// Gait requested in mode 2.
    pub gait: Gait,
    /// The robot's default body height, m: HighCmd `bodyHeight` = commanded height minus this.
    pub default_body_height_m: f64,
    /// HighCmd `footRaiseHeight` delta, m.
    pub foot_raise_height_m: f64,
    /// A command older than this (by its `t_computed_ns`) is stale, s.
    pub command_timeout_s: f64,
    /// Forward speed limit, m/s.
    pub max_forward_mps: f64,
    /// Backward speed limit (magnitude), m/s.
    pub max_backward_mps: f64,
    /// Lateral speed limit, m/s.
    pub max_lateral_mps: f64,
    /// Yaw rate limit, rad/s.
    pub max_yaw_rate_rps: f64,
    /// What "zero velocity" means on the wire.
    pub hold_behaviour: HoldBehaviour,
    /// No valid HighState for this long flags link loss in `RobotState`, s.
    pub link_loss_timeout_s: f64,
    /// On SIGTERM/SIGINT, keep sending zero velocity this long before exiting, s.
    pub shutdown_zero_s: f64,
    /// Interval of the rate-limited problem summary in the log, s.
    pub log_interval_s: f64,
    /// CPU core the bridge is pinned to (absent: not pinned). Same name as `controller.core`.
    pub core: Option<i64>,
    /// `SCHED_FIFO` priority of the bridge; 0 keeps `SCHED_OTHER`. Same name as
    /// `controller.priority`.
    pub priority: Option<i64>,
    /// `mlockall` the process.
    pub lock_memory: bool,
    /// CPU latency request held while the bridge runs (`/dev/cpu_dma_latency`), us; -1 leaves the
    /// idle governor alone. Same name as `controller.cpu_latency_us`.
    pub cpu_latency_us: i64,
    /// The old name of `priority` (still read; setting both is an error).
    pub rt_priority: Option<i64>,
    /// The old name of `core`, with -1 for "not pinned" (still read; setting both is an error).
    pub cpu: Option<i64>,
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            robot_addr: "192.168.123.161:8082".into(),
            bind_addr: "0.0.0.0:8090".into(),
            rate_hz: 500.0,
            level_flag: 0xEE,
            encrypt_crc: false,
            gait: Gait::Trot,
            default_body_height_m: 0.28,
            foot_raise_height_m: 0.0,
            command_timeout_s: 0.1,
            max_forward_mps: TROT_LIMITS.forward,
            max_backward_mps: TROT_LIMITS.backward,
            max_lateral_mps: TROT_LIMITS.lateral,
            max_yaw_rate_rps: TROT_LIMITS.yaw,
            hold_behaviour: HoldBehaviour::ZeroVelocity,
            link_loss_timeout_s: 0.5,
            shutdown_zero_s: 0.1,
            log_interval_s: 5.0,
            core: None,
            priority: None,
            lock_memory: false,
            cpu_latency_us: 0,
            rt_priority: None,
            cpu: None,
        }
    }
}

/// `host:port` with a non-empty host and a port in range (`allow_zero`: port 0 = pick one).
pub fn check_host_port(key: &str, v: &str, allow_zero: bool) -> Result<(), ConfigError> {
    let ok = v.rsplit_once(':').is_some_and(|(host, port)| {
        !host.is_empty() && port.parse::<u16>().is_ok_and(|p| allow_zero || p != 0)
    });
    if ok {
        Ok(())
    } else {
        let range = if allow_zero { "0..65535" } else { "1..65535" };
        Err(ConfigError::invalid(key, v, format!("must be host:port with a port in {range}")))
    }
}

impl Validate for BridgeConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check_host_port("bridge.robot_addr", &self.robot_addr, false)?;
        check_host_port("bridge.bind_addr", &self.bind_addr, true)?;
        BRIDGE_KEYS.number("rate_hz", self.rate_hz)?;
        BRIDGE_KEYS.integer("level_flag", self.level_flag)?;
        BRIDGE_KEYS.number("default_body_height_m", self.default_body_height_m)?;
        let (lo, hi) = FOOT_RAISE_DELTA_RANGE;
        check_range("bridge.foot_raise_height_m", self.foot_raise_height_m, lo, hi)?;
        BRIDGE_KEYS.number("command_timeout_s", self.command_timeout_s)?;
        BRIDGE_KEYS.number("max_forward_mps", self.max_forward_mps)?;
        BRIDGE_KEYS.number("max_backward_mps", self.max_backward_mps)?;
        BRIDGE_KEYS.number("max_lateral_mps", self.max_lateral_mps)?;
        BRIDGE_KEYS.number("max_yaw_rate_rps", self.max_yaw_rate_rps)?;
        BRIDGE_KEYS.number("link_loss_timeout_s", self.link_loss_timeout_s)?;
        BRIDGE_KEYS.number("shutdown_zero_s", self.shutdown_zero_s)?;
        BRIDGE_KEYS.number("log_interval_s", self.log_interval_s)?;
        if let Some(core) = self.core {
            BRIDGE_KEYS.integer("core", core)?;
        }
        if let Some(p) = self.priority {
            BRIDGE_KEYS.integer("priority", p)?;
        }
        BRIDGE_KEYS.integer("cpu_latency_us", self.cpu_latency_us)?;
        if let Some(p) = self.rt_priority {
            check_int("bridge.rt_priority", p, 0, 99)?;
            if self.priority.is_some() {
                return Err(BRIDGE_KEYS.broken("rt_priority", p));
            }
        }
        if let Some(cpu) = self.cpu {
            check_int("bridge.cpu", cpu, -1, 1023)?;
            if self.core.is_some() {
                return Err(BRIDGE_KEYS.broken("cpu", cpu));
            }
        }
        Ok(())
    }
}

impl BridgeConfig {
    /// The real-time set-up asked for (the stack's one set-up, same keys as `[controller]`).
    pub fn rt_request(&self) -> obqac_ipc::rt_thread::RtRequest {
        let core = self.core.or(self.cpu.filter(|c| *c >= 0)).map(|c| c as usize);
        let priority = self.priority.or(self.rt_priority).unwrap_or(0) as i32;
        obqac_ipc::rt_thread::RtRequest {
            core,
            priority,
            lock_memory: self.lock_memory,
            cpu_latency_us: self.cpu_latency_us as i32,
        }
    }

    /// The limits actually applied: the configured ones, capped by the gait's own.
    pub fn limits(&self) -> VelocityLimits {
        VelocityLimits {
            forward: self.max_forward_mps,
            backward: self.max_backward_mps,
            lateral: self.max_lateral_mps,
            yaw: self.max_yaw_rate_rps,
        }
        .min(self.gait.limits())
    }

    /// Send period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::ConfigFile;

    fn parse(text: &str) -> Result<BridgeConfig, ConfigError> {
        ConfigFile::parse(text, "t.toml").unwrap().section::<BridgeConfig>("bridge")
    }

    #[test]
    fn defaults_are_valid_and_match_the_go1_protocol() {
        let c = parse("").unwrap();
        assert_eq!(c, BridgeConfig::default());
        assert_eq!(c.robot_addr, "192.168.123.161:8082");
        assert_eq!(c.bind_addr, "0.0.0.0:8090");
        assert_eq!((c.rate_hz, c.level_flag, c.encrypt_crc, c.command_timeout_s), (500.0, 0xEE, false, 0.1));
        assert_eq!(c.period_ns(), 2_000_000);
    }

    #[test]
    fn hex_level_flag_and_enums_parse() {
        let c = parse("[bridge]\nlevel_flag = 0x00\ngait = \"climb_stair\"\nhold_behaviour = \"stand\"\n")
            .unwrap();
        assert_eq!(c.level_flag, 0);
        assert_eq!(c.gait, Gait::ClimbStair);
        assert_eq!(c.hold_behaviour, HoldBehaviour::Stand);
        assert_eq!(c.limits(), STAIR_LIMITS);
    }

    #[test]
    fn limits_above_the_trot_limits_are_rejected_with_the_key() {
        let e = parse("[bridge]\nmax_forward_mps = 1.6\n").unwrap_err().to_string();
        assert_eq!(e, "bridge.max_forward_mps = 1.6: must be a finite number in [0, 1.5]");
        assert!(parse("[bridge]\nmax_yaw_rate_rps = 4.5\n").is_err());
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("rate_hz = 5000.0", "bridge.rate_hz"),
            ("level_flag = 256", "bridge.level_flag"),
            ("robot_addr = \"192.168.123.161\"", "bridge.robot_addr"),
            ("robot_addr = \"h:0\"", "bridge.robot_addr"),
            ("bind_addr = \":8090\"", "bridge.bind_addr"),
            ("command_timeout_s = 0.0", "bridge.command_timeout_s"),
            ("shutdown_zero_s = 0.01", "bridge.shutdown_zero_s"),
        ] {
            let e = parse(&format!("[bridge]\n{text}\n")).unwrap_err().to_string();
            assert!(e.starts_with(key), "{text}: {e}");
        }
        let e = parse("[bridge]\nhold_behavior = \"stand\"\n").unwrap_err().to_string();
        assert!(e.contains("hold_behavior"), "{e}");
        assert!(parse("[bridge]\ngait = \"gallop\"\n").is_err());
    }

    #[test]
    fn port_zero_is_allowed_for_bind_only() {
        assert!(parse("[bridge]\nbind_addr = \"127.0.0.1:0\"\n").is_ok());
        assert!(parse("[bridge]\nrobot_addr = \"127.0.0.1:0\"\n").is_err());
    }
}
