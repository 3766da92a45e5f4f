//! `[go2]` (the bridge, and the DDS domain and interface the fake Go2 shares with it) and
//! `[fake_go2]`: every key, its default and its range. The velocity limits can never exceed
//! [`GO2_LIMITS`], whatever the file says.

use obqac_ipc::config::{check_range, check_windows};
use obqac_ipc::{ConfigError, Validate};
use serde::Deserialize;

pub use obqac_unitree::codec::limits::VelocityLimits;

use crate::config_keys::{FAKE_GO2_KEYS, GO2_KEYS};

/// The bridge's caps on the Go2's sport-mode `Move`: at or below every figure Unitree publishes
/// for the Go2 in its normal walking gait (not measured on a robot), and no faster than the Go1's
/// trot caps.
pub const GO2_LIMITS: VelocityLimits = VelocityLimits { forward: 1.5, backward: 1.0, lateral: 0.6, yaw: 2.0 };

/// `[go2]` as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Go2Config {
    /// DDS domain id (the robot uses 0).
    pub domain_id: i64,
    /// The interface facing the robot; DDS traffic stays on it.
    pub network_interface: String,
    /// `Move` requests per second while the command is fresh (zero `Move` otherwise), Hz.
    pub move_rate_hz: f64,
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
    /// No `rt/sportmodestate` for this long flags link loss, s.
    pub link_loss_timeout_s: f64,
    /// On SIGTERM/SIGINT, `StopMove` then zero `Move` this long before exiting, s.
    pub shutdown_zero_s: f64,
    /// CPU core of the loop (absent: not pinned).
    pub core: Option<i64>,
    /// `SCHED_FIFO` priority of the loop; 0 or absent keeps `SCHED_OTHER`.
    pub priority: Option<i64>,
    /// `mlockall` the process.
    pub lock_memory: bool,
}

impl Default for Go2Config {
    fn default() -> Self {
        Self {
            domain_id: 0,
            network_interface: "eth0".into(),
            move_rate_hz: 50.0,
            command_timeout_s: 0.1,
            max_forward_mps: GO2_LIMITS.forward,
            max_backward_mps: GO2_LIMITS.backward,
            max_lateral_mps: GO2_LIMITS.lateral,
            max_yaw_rate_rps: GO2_LIMITS.yaw,
            link_loss_timeout_s: 0.5,
            shutdown_zero_s: 0.1,
            core: None,
            priority: None,
            lock_memory: false,
        }
    }
}

/// A Linux interface name: 1..15 characters of letters, digits, `.`, `_`, `-`.
fn check_interface(key: &str, name: &str) -> Result<(), ConfigError> {
    let ok = (1..=15).contains(&name.len())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, name, GO2_KEYS.get("network_interface").allowed.describe()))
    }
}

impl Validate for Go2Config {
    fn validate(&self) -> Result<(), ConfigError> {
        GO2_KEYS.integer("domain_id", self.domain_id)?;
        check_interface("go2.network_interface", &self.network_interface)?;
        for k in ["move_rate_hz", "command_timeout_s", "link_loss_timeout_s", "shutdown_zero_s"] {
            GO2_KEYS.number(k, self.number(k))?;
        }
        for k in ["max_forward_mps", "max_backward_mps", "max_lateral_mps", "max_yaw_rate_rps"] {
            GO2_KEYS.number(k, self.number(k))?;
        }
        if let Some(core) = self.core {
            GO2_KEYS.integer("core", core)?;
        }
        if let Some(p) = self.priority {
            GO2_KEYS.integer("priority", p)?;
        }
        Ok(())
    }
}

impl Go2Config {
    /// The numeric key `name`, for validation.
    fn number(&self, name: &str) -> f64 {
        match name {
            "move_rate_hz" => self.move_rate_hz,
            "command_timeout_s" => self.command_timeout_s,
            "link_loss_timeout_s" => self.link_loss_timeout_s,
            "shutdown_zero_s" => self.shutdown_zero_s,
            "max_forward_mps" => self.max_forward_mps,
            "max_backward_mps" => self.max_backward_mps,
            "max_lateral_mps" => self.max_lateral_mps,
            "max_yaw_rate_rps" => self.max_yaw_rate_rps,
            _ => unreachable!("{name} is not a number of [go2]"),
        }
    }

    /// The limits applied: the configured ones, capped by [`GO2_LIMITS`].
    pub fn limits(&self) -> VelocityLimits {
        VelocityLimits {
            forward: self.max_forward_mps,
            backward: self.max_backward_mps,
            lateral: self.max_lateral_mps,
            yaw: self.max_yaw_rate_rps,
        }
        .min(GO2_LIMITS)
    }

    /// The real-time set-up asked for (the stack's one set-up; the idle governor is left alone).
    pub fn rt_request(&self) -> obqac_ipc::rt_thread::RtRequest {
        obqac_ipc::rt_thread::RtRequest {
            core: self.core.map(|c| c as usize),
            priority: self.priority.unwrap_or(0) as i32,
            lock_memory: self.lock_memory,
            cpu_latency_us: -1,
        }
    }

    /// `Move` period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.move_rate_hz).round() as u64
    }

    /// The domain id as DDS takes it (validated: 0..232).
    pub fn domain(&self) -> u16 {
        self.domain_id.clamp(0, 232) as u16
    }
}

/// What the fake Go2 does when `Move` requests stop arriving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CommandLoss {
    /// After `command_loss_timeout_s`, stand.
    #[default]
    Stop,
    /// Keep walking at the last `Move` forever: the unsafe case the bridge must handle itself.
    KeepLast,
}

/// `[fake_go2]` as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FakeGo2Config {
    /// First-order lag of the body velocity and height, s.
    pub velocity_tau_s: f64,
    /// Initial true pose `[theta, x, y, z]`, world ENU.
    pub initial_pose: [f64; 4],
    /// Standing body height, m.
    pub default_body_height_m: f64,
    /// Physics steps per second.
    pub physics_rate_hz: f64,
    /// `rt/sportmodestate` samples per second.
    pub sport_state_rate_hz: f64,
    /// `rt/lowstate` and `rt/wirelesscontroller` samples per second.
    pub low_state_rate_hz: f64,
    /// Behaviour when `Move` requests stop.
    pub on_command_loss: CommandLoss,
    /// After this long without a `Move`, `stop` applies, s.
    pub command_loss_timeout_s: f64,
    /// Battery state of charge at start, percent.
    pub initial_soc_pct: f64,
    /// Windows (s after start) in which the state of charge reads `battery_low_soc`.
    pub battery_low_windows: Vec<[f64; 2]>,
    /// The state of charge of `battery_low_windows`, percent.
    pub battery_low_soc: u8,
    /// Windows (s after start) in which the mode reads `fault_mode` and `Move` is refused.
    pub mode_windows: Vec<[f64; 2]>,
    /// The mode of `mode_windows`.
    pub fault_mode: u8,
}

impl Default for FakeGo2Config {
    fn default() -> Self {
        Self {
            velocity_tau_s: 0.1,
            initial_pose: [0.0, 0.0, 0.0, 0.32],
            default_body_height_m: 0.32,
            physics_rate_hz: 500.0,
            sport_state_rate_hz: 100.0,
            low_state_rate_hz: 20.0,
            on_command_loss: CommandLoss::Stop,
            command_loss_timeout_s: 0.5,
            initial_soc_pct: 90.0,
            battery_low_windows: Vec::new(),
            battery_low_soc: 10,
            mode_windows: Vec::new(),
            fault_mode: 7,
        }
    }
}

impl Validate for FakeGo2Config {
    fn validate(&self) -> Result<(), ConfigError> {
        FAKE_GO2_KEYS.number("velocity_tau_s", self.velocity_tau_s)?;
        for (i, v) in self.initial_pose.iter().enumerate() {
            check_range(&format!("fake_go2.initial_pose[{i}]"), *v, -1e6, 1e6)?;
        }
        check_range("fake_go2.initial_pose[3]", self.initial_pose[3], 0.05, 0.5)?;
        FAKE_GO2_KEYS.number("default_body_height_m", self.default_body_height_m)?;
        FAKE_GO2_KEYS.number("physics_rate_hz", self.physics_rate_hz)?;
        check_range("fake_go2.sport_state_rate_hz", self.sport_state_rate_hz, 1.0, self.physics_rate_hz)?;
        check_range("fake_go2.low_state_rate_hz", self.low_state_rate_hz, 1.0, self.physics_rate_hz)?;
        FAKE_GO2_KEYS.number("command_loss_timeout_s", self.command_loss_timeout_s)?;
        FAKE_GO2_KEYS.number("initial_soc_pct", self.initial_soc_pct)?;
        check_windows("fake_go2.battery_low_windows", &self.battery_low_windows)?;
        FAKE_GO2_KEYS.integer("battery_low_soc", self.battery_low_soc as i64)?;
        check_windows("fake_go2.mode_windows", &self.mode_windows)?;
        FAKE_GO2_KEYS.integer("fault_mode", self.fault_mode as i64)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::ConfigFile;

    fn go2(text: &str) -> Result<Go2Config, ConfigError> {
        ConfigFile::parse(text, "t.toml").unwrap().section::<Go2Config>("go2")
    }

    fn fake(text: &str) -> Result<FakeGo2Config, ConfigError> {
        ConfigFile::parse(text, "t.toml").unwrap().section::<FakeGo2Config>("fake_go2")
    }

    #[test]
    fn defaults_are_valid_and_as_the_robot_has_them() {
        let c = go2("").unwrap();
        assert_eq!(c, Go2Config::default());
        assert_eq!(
            (c.domain(), c.move_rate_hz, c.command_timeout_s, c.period_ns()),
            (0, 50.0, 0.1, 20_000_000)
        );
        assert_eq!(c.limits(), GO2_LIMITS);
        assert_eq!(fake("").unwrap(), FakeGo2Config::default());
    }

    #[test]
    fn limits_above_the_caps_are_rejected_with_the_key_and_range() {
        let e = go2("[go2]\nmax_forward_mps = 1.6\n").unwrap_err().to_string();
        assert_eq!(e, "go2.max_forward_mps = 1.6: must be a finite number in [0, 1.5]");
        assert!(go2("[go2]\nmax_yaw_rate_rps = 2.5\n").is_err());
        assert!(go2("[go2]\nmax_lateral_mps = -0.1\n").is_err());
    }

    #[test]
    fn bad_values_and_unknown_keys_name_their_key() {
        for (text, key) in [
            ("domain_id = 233", "go2.domain_id"),
            ("domain_id = -1", "go2.domain_id"),
            ("network_interface = \"\"", "go2.network_interface"),
            ("network_interface = \"a-very-long-name0\"", "go2.network_interface"),
            ("network_interface = \"eth0; rm\"", "go2.network_interface"),
            ("move_rate_hz = 5.0", "go2.move_rate_hz"),
            ("command_timeout_s = 0.0", "go2.command_timeout_s"),
            ("command_timeout_s = nan", "go2.command_timeout_s"),
            ("shutdown_zero_s = 0.01", "go2.shutdown_zero_s"),
            ("core = 5000", "go2.core"),
            ("priority = 100", "go2.priority"),
        ] {
            let e = go2(&format!("[go2]\n{text}\n")).unwrap_err().to_string();
            assert!(e.starts_with(key), "{text}: {e}");
        }
        let e = go2("[go2]\nmove_rate = 50.0\n").unwrap_err().to_string();
        assert!(e.contains("move_rate"), "{e}");
        for (text, key) in [
            ("sport_state_rate_hz = 600.0", "fake_go2.sport_state_rate_hz"),
            ("initial_pose = [0.0, 0.0, 0.0, 2.0]", "fake_go2.initial_pose[3]"),
            ("battery_low_windows = [[2.0, 1.0]]", "fake_go2.battery_low_windows[0][1]"),
        ] {
            let e = fake(&format!("[fake_go2]\n{text}\n")).unwrap_err().to_string();
            assert!(e.starts_with(key), "{text}: {e}");
        }
        assert!(fake("[fake_go2]\non_command_loss = \"drift\"\n").is_err());
    }
}
