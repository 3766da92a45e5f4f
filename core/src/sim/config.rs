//! `[sim]`: how the simulator starts the robot and how imperfect its plant is.

use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use serde::{Deserialize, Serialize};

use super::plant::PlantOptions;

/// How random starts are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StartMode {
    /// `sim.start_distance_m` from `P_0` at a uniformly random bearing, heading uniform in [-pi, pi]
    /// (the paper's simulated experiment).
    #[default]
    Ring,
    /// `P_0` plus Gaussian noise of `sim.start_sigma_m` on x and y, heading of the path
    /// (the field experiments, the authors' `gen_x0`).
    Gaussian,
}

/// `[sim]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// How random starts are drawn.
    pub start: StartMode,
    /// Start distance from `P_0` for `start = "ring"`, m.
    pub start_distance_m: f64,
    /// Start standard deviation for `start = "gaussian"`, m.
    pub start_sigma_m: f64,
    /// Standard deviation of the measured x and y, m.
    pub noise_pos_sigma_m: f64,
    /// Standard deviation of the measured heading, rad.
    pub noise_heading_sigma_rad: f64,
    /// First-order actuator lag, s (0 = none).
    pub actuator_tau_s: f64,
    /// Pure command delay, steps.
    pub delay_steps: u32,
    /// With `path.end = "stop"`: longest time after the end of the path to come to rest, s.
    pub settle_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            start: StartMode::Gaussian,
            start_distance_m: 3.0,
            start_sigma_m: 0.15,
            noise_pos_sigma_m: 0.0,
            noise_heading_sigma_rad: 0.0,
            actuator_tau_s: 0.0,
            delay_steps: 0,
            settle_s: 30.0,
        }
    }
}

impl Validate for SimConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        SIM_KEYS.number("start_distance_m", self.start_distance_m)?;
        SIM_KEYS.number("start_sigma_m", self.start_sigma_m)?;
        SIM_KEYS.number("noise_pos_sigma_m", self.noise_pos_sigma_m)?;
        SIM_KEYS.number("noise_heading_sigma_rad", self.noise_heading_sigma_rad)?;
        SIM_KEYS.number("actuator_tau_s", self.actuator_tau_s)?;
        SIM_KEYS.integer("delay_steps", self.delay_steps as i64)?;
        SIM_KEYS.number("settle_s", self.settle_s)
    }
}

impl SimConfig {
    /// The plant options this section describes.
    pub fn plant(&self) -> PlantOptions {
        PlantOptions {
            noise_pos_sigma_m: self.noise_pos_sigma_m,
            noise_heading_sigma_rad: self.noise_heading_sigma_rad,
            actuator_tau_s: self.actuator_tau_s,
            delay_steps: self.delay_steps as usize,
        }
    }
}

/// The declared keys of `[sim]`.
pub const SIM_KEYS: Keys = Keys {
    section: "sim",
    keys: &[
        key(
            "start",
            Some("\"gaussian\""),
            Allowed::OneOf(&["gaussian", "ring"]),
            Apply::Start,
            "The simulator (obqac sim / compare / demo); not used by the installed processes",
        ),
        key(
            "start_distance_m",
            Some("3.0"),
            Allowed::closed(0.0, 1000.0),
            Apply::Start,
            "Start distance from P_0 for start = \"ring\", m",
        ),
        key(
            "start_sigma_m",
            Some("0.15"),
            Allowed::closed(0.0, 100.0),
            Apply::Start,
            "Start standard deviation for start = \"gaussian\", m",
        ),
        key(
            "noise_pos_sigma_m",
            Some("0.0"),
            Allowed::closed(0.0, 10.0),
            Apply::Start,
            "Standard deviation of the measured x and y, m",
        ),
        key(
            "noise_heading_sigma_rad",
            Some("0.0"),
            Allowed::closed(0.0, 3.2),
            Apply::Start,
            "Standard deviation of the measured heading, rad",
        ),
        key(
            "actuator_tau_s",
            Some("0.0"),
            Allowed::closed(0.0, 10.0),
            Apply::Start,
            "First-order actuator lag, s",
        ),
        key("delay_steps", Some("0"), Allowed::int(0, 100), Apply::Start, "Pure command delay, steps"),
        key(
            "settle_s",
            Some("30.0"),
            Allowed::closed(0.0, 3600.0),
            Apply::Start,
            "With path.end = \"stop\": longest time after the end of the path to come to rest, s",
        ),
    ],
};
