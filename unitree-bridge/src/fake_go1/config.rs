//! `[fake_go1]`: the simulated robot's settings, including its fault injection.

use crate::config_keys::FAKE_GO1_KEYS;
use obqac_ipc::config::{check_int, check_range, check_windows};
use obqac_ipc::{ConfigError, Validate};
use serde::Deserialize;

use crate::bridge::config::check_host_port;
use crate::codec::WireCrc;

/// CRC form of the HighState replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ReplyCrc {
    /// Plain CRC (what a default SDK client accepts with a levelFlag other than 0xEE).
    Plain,
    /// Encrypted CRC (what a default SDK client accepts with levelFlag 0xEE).
    #[default]
    Encrypted,
}

impl ReplyCrc {
    /// As the codec's enum.
    pub fn wire(self) -> WireCrc {
        match self {
            ReplyCrc::Plain => WireCrc::Plain,
            ReplyCrc::Encrypted => WireCrc::Encrypted,
        }
    }
}

/// What the fake robot does when valid commands stop arriving.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CommandLoss {
    /// After `command_loss_timeout_s`, fall back to mode 0 with zero velocity.
    #[default]
    Stop,
    /// Keep executing the last command forever: the unsafe case the bridge's watchdog must handle.
    KeepLast,
}

/// `[fake_go1]` as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FakeGo1Config {
    /// Address to serve on, `host:port` (port 0 picks one).
    pub bind_addr: String,
    /// `levelFlag` of the HighState replies.
    pub reply_level_flag: i64,
    /// CRC form of the HighState replies.
    pub reply_crc: ReplyCrc,
    /// SDK `developer` switch: with levelFlag 0xEE, also accept plain-CRC commands (EDU-like).
    pub developer: bool,
    /// First-order lag of the body velocity and height, s (0 = none).
    pub velocity_tau_s: f64,
    /// Initial true pose `[theta, x, y, z]`, world ENU (z = body height, m).
    pub initial_pose: [f64; 4],
    /// Standing body height that `bodyHeight = 0` means, m.
    pub default_body_height_m: f64,
    /// Physics steps per second (GroundTruth is published every step).
    pub physics_rate_hz: f64,
    /// HighState replies per second once a client is connected.
    pub state_rate_hz: f64,
    /// Probability that a datagram (either direction) is lost.
    pub loss_rate: f64,
    /// Probability that a HighState reply is corrupted after its CRC was computed.
    pub corrupt_crc_rate: f64,
    /// Delay of every HighState reply, s.
    pub reply_delay_s: f64,
    /// Behaviour when commands stop.
    pub on_command_loss: CommandLoss,
    /// After this long without a valid command, `stop` applies, s.
    pub command_loss_timeout_s: f64,
    /// Battery state of charge at start, percent.
    pub initial_soc_pct: f64,
    /// Discharge on top of the battery model's, percent per second (a battery that runs down
    /// within a test).
    pub battery_drain_pct_per_s: f64,
    /// Time after start at which the battery is swapped for one at `initial_soc_pct`, s (0: never).
    pub battery_swap_at_s: f64,
    /// Seed of the fault-injection random numbers.
    pub seed: i64,
    /// `[[t_start, t_end], ...]` s after start: the state of charge reads `battery_low_soc`.
    pub battery_low_windows: Vec<[f64; 2]>,
    /// The state of charge of `battery_low_windows`, percent (0..255 as the byte carries it).
    pub battery_low_soc: u8,
    /// `[[t_start, t_end], ...]` s after start: the IMU pitch reads `tilt_rad`.
    pub tilt_windows: Vec<[f64; 2]>,
    /// The pitch of `tilt_windows`, rad.
    pub tilt_rad: f64,
    /// `[[t_start, t_end], ...]` s after start: the reported mode is `fault_mode`.
    pub mode_windows: Vec<[f64; 2]>,
    /// The mode of `mode_windows` (7: damping, 5: stand down).
    pub fault_mode: u8,
}

pub use obqac_ipc::config::in_windows;

impl Default for FakeGo1Config {
    fn default() -> Self {
        Self {
            bind_addr: "0.0.0.0:8082".into(),
            reply_level_flag: 0xEE,
            reply_crc: ReplyCrc::Encrypted,
            developer: true,
            velocity_tau_s: 0.1,
            initial_pose: [0.0, 0.0, 0.0, 0.28],
            default_body_height_m: 0.28,
            physics_rate_hz: 500.0,
            state_rate_hz: 500.0,
            loss_rate: 0.0,
            corrupt_crc_rate: 0.0,
            reply_delay_s: 0.0,
            on_command_loss: CommandLoss::Stop,
            command_loss_timeout_s: 0.5,
            initial_soc_pct: 90.0,
            battery_drain_pct_per_s: 0.0,
            battery_swap_at_s: 0.0,
            seed: 1,
            battery_low_windows: Vec::new(),
            battery_low_soc: 10,
            tilt_windows: Vec::new(),
            tilt_rad: 0.8,
            mode_windows: Vec::new(),
            fault_mode: 7,
        }
    }
}

impl Validate for FakeGo1Config {
    fn validate(&self) -> Result<(), ConfigError> {
        check_host_port("fake_go1.bind_addr", &self.bind_addr, true)?;
        FAKE_GO1_KEYS.integer("reply_level_flag", self.reply_level_flag)?;
        FAKE_GO1_KEYS.number("velocity_tau_s", self.velocity_tau_s)?;
        for (i, v) in self.initial_pose.iter().enumerate() {
            check_range(&format!("fake_go1.initial_pose[{i}]"), *v, -1e6, 1e6)?;
        }
        check_range("fake_go1.initial_pose[3]", self.initial_pose[3], 0.05, 0.5)?;
        FAKE_GO1_KEYS.number("default_body_height_m", self.default_body_height_m)?;
        FAKE_GO1_KEYS.number("physics_rate_hz", self.physics_rate_hz)?;
        check_range("fake_go1.state_rate_hz", self.state_rate_hz, 1.0, self.physics_rate_hz)?;
        FAKE_GO1_KEYS.number("loss_rate", self.loss_rate)?;
        FAKE_GO1_KEYS.number("corrupt_crc_rate", self.corrupt_crc_rate)?;
        FAKE_GO1_KEYS.number("reply_delay_s", self.reply_delay_s)?;
        FAKE_GO1_KEYS.number("command_loss_timeout_s", self.command_loss_timeout_s)?;
        FAKE_GO1_KEYS.number("initial_soc_pct", self.initial_soc_pct)?;
        FAKE_GO1_KEYS.number("battery_drain_pct_per_s", self.battery_drain_pct_per_s)?;
        FAKE_GO1_KEYS.number("battery_swap_at_s", self.battery_swap_at_s)?;
        check_int("fake_go1.seed", self.seed, 0, i64::MAX)?;
        check_windows("fake_go1.battery_low_windows", &self.battery_low_windows)?;
        FAKE_GO1_KEYS.integer("battery_low_soc", self.battery_low_soc as i64)?;
        check_windows("fake_go1.tilt_windows", &self.tilt_windows)?;
        FAKE_GO1_KEYS.number("tilt_rad", self.tilt_rad)?;
        check_windows("fake_go1.mode_windows", &self.mode_windows)?;
        FAKE_GO1_KEYS.integer("fault_mode", self.fault_mode as i64)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::ConfigFile;

    fn parse(text: &str) -> Result<FakeGo1Config, ConfigError> {
        ConfigFile::parse(text, "t.toml").unwrap().section::<FakeGo1Config>("fake_go1")
    }

    #[test]
    fn defaults_are_valid() {
        assert_eq!(parse("").unwrap(), FakeGo1Config::default());
    }

    #[test]
    fn keys_parse_and_bad_values_name_their_key() {
        let c = parse(
            "[fake_go1]\non_command_loss = \"keep_last\"\nreply_crc = \"plain\"\nreply_level_flag = 0x00\n\
             initial_pose = [1.0, 2.0, 3.0, 0.3]\n",
        )
        .unwrap();
        assert_eq!(
            (c.on_command_loss, c.reply_crc, c.reply_level_flag),
            (CommandLoss::KeepLast, ReplyCrc::Plain, 0)
        );
        assert_eq!(c.initial_pose, [1.0, 2.0, 3.0, 0.3]);
        for (text, key) in [
            ("physics_rate_hz = 100.0", "fake_go1.physics_rate_hz"),
            ("loss_rate = 1.5", "fake_go1.loss_rate"),
            ("state_rate_hz = 600.0", "fake_go1.state_rate_hz"),
            ("initial_pose = [0.0, 0.0, 0.0, 2.0]", "fake_go1.initial_pose[3]"),
        ] {
            let e = parse(&format!("[fake_go1]\n{text}\n")).unwrap_err().to_string();
            assert!(e.starts_with(key), "{text}: {e}");
        }
        assert!(parse("[fake_go1]\non_command_loss = \"drift\"\n").is_err());
    }
}
