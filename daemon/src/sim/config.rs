//! `[sim]`: how the simulator starts the robot and how imperfect its plant is.

use obqac_ipc::config::{ConfigError, Validate, check_int, check_range};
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
        check_range("sim.start_distance_m", self.start_distance_m, 0.0, 1000.0)?;
        check_range("sim.start_sigma_m", self.start_sigma_m, 0.0, 100.0)?;
        check_range("sim.noise_pos_sigma_m", self.noise_pos_sigma_m, 0.0, 10.0)?;
        check_range("sim.noise_heading_sigma_rad", self.noise_heading_sigma_rad, 0.0, 3.2)?;
        check_range("sim.actuator_tau_s", self.actuator_tau_s, 0.0, 10.0)?;
        check_int("sim.delay_steps", self.delay_steps as i64, 0, 100)?;
        check_range("sim.settle_s", self.settle_s, 0.0, 3600.0)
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
