//! `[live]`: where the live view listens and how often it sends.

use std::net::SocketAddr;

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};
use obqac_ipc::config::{ConfigError, ConfigFile, Validate};
use serde::{Deserialize, Serialize};

/// The largest `live.rate_hz` (the controller's own rate caps it further).
pub const MAX_RATE_HZ: f64 = 100.0;

/// `[live]`: the live Foxglove view (`obqac-live`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Address of the WebSocket server, `ip:port` (port 0 picks a free one).
    pub bind_addr: String,
    /// Messages per second per channel, at most the controller's rate.
    pub rate_hz: f64,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self { bind_addr: "127.0.0.1:8765".into(), rate_hz: 20.0 }
    }
}

impl LiveConfig {
    /// The bind address (validated).
    pub fn socket_addr(&self) -> Result<SocketAddr, ConfigError> {
        self.bind_addr.parse().map_err(|_| {
            ConfigError::invalid("live.bind_addr", &self.bind_addr, "must be ip:port with a port in 0..65535")
        })
    }

    /// `[live]` of `file`, validated, including against the controller's rate (sending faster than
    /// the controller publishes would only repeat its status).
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let cfg: Self = file.section("live")?;
        let controller: obqac_core::setup::ControllerConfig = file.section("controller")?;
        let controller_hz = 1.0 / controller.period_s;
        if cfg.rate_hz > controller_hz * (1.0 + 1e-9) {
            return Err(ConfigError::invalid(
                "live.rate_hz",
                cfg.rate_hz,
                format!("must be at most the controller's rate 1 / controller.period_s = {controller_hz} Hz"),
            ));
        }
        Ok(cfg)
    }
}

impl Validate for LiveConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.socket_addr()?;
        LIVE_KEYS.number("rate_hz", self.rate_hz)
    }
}

/// The declared keys of `[live]`.
pub const LIVE_KEYS: Keys = Keys {
    section: "live",
    keys: &[
        key(
            "bind_addr",
            Some("\"127.0.0.1:8765\""),
            Allowed::Rule("ip:port, port 0..65535"),
            Apply::Start,
            "obqac-live: address of the Foxglove WebSocket server; 0.0.0.0:8765 lets the operator's laptop reach it over the robot's network",
        ),
        key(
            "rate_hz",
            Some("20.0"),
            Allowed::closed(0.1, MAX_RATE_HZ),
            Apply::Start,
            "Messages per second per channel; at most the controller's rate (1 / controller.period_s)",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<LiveConfig, ConfigError> {
        LiveConfig::from_file(&ConfigFile::parse(text, "t").unwrap())
    }

    #[test]
    fn defaults_are_the_declared_ones() {
        let c = parse("").unwrap();
        assert_eq!(c, LiveConfig::default());
        assert_eq!(LIVE_KEYS.default_value("rate_hz"), Some(toml::Value::Float(20.0)));
    }

    #[test]
    fn bad_values_name_the_key_and_the_range() {
        for (text, want) in [
            ("[live]\nbind_addr = \"localhost\"\n", "live.bind_addr"),
            ("[live]\nbind_addr = \"127.0.0.1:70000\"\n", "live.bind_addr"),
            ("[live]\nrate_hz = 0.0\n", "live.rate_hz"),
            ("[live]\nrate_hz = 50.0\n", "1 / controller.period_s = 20 Hz"),
            ("[live]\nrate = 5.0\n", "rate"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        assert!(parse("[controller]\nperiod_s = 0.01\n[live]\nrate_hz = 100.0\n").is_ok());
    }
}
