//! `[nmpc]`: the NMPC baseline's configuration. Default weights are the authors'
//! (`init_mpcCasadi`, reordered to the state order `(theta, x, y, z)`).

use super::{
    MAX_HORIZON, MAX_ITERATIONS_KEY, QP_MAX_ITERATIONS_KEY, SCHEME_KEY, SQP_TOLERANCE_KEY, TIME_BUDGET_KEY,
};
use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use serde::{Deserialize, Serialize};

use super::MpcParams;

/// How many QPs a step solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Real-time iteration: one QP per step about the shifted previous plan.
    #[default]
    Rti,
    /// Sequential QP to convergence (capped by `max_iterations` and `time_budget_s`).
    Sqp,
}

/// `[nmpc]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NmpcConfig {
    /// Horizon N (steps), 1..=200. `--horizon` overrides it.
    pub horizon: usize,
    /// Stage weight diagonal on `(theta, x, y, z)`, >= 0.
    pub q: [f64; 4],
    /// Terminal weight diagonal, >= 0.
    pub qf: [f64; 4],
    /// Command weight diagonal on `(omega_z, v_x, v_y, v_z)`, > 0.
    pub r: [f64; 4],
    /// "rti" (one QP per step) or "sqp" (iterate to convergence).
    pub scheme: Scheme,
    /// Full SQP: QPs per step at most.
    pub max_iterations: u32,
    /// Full SQP: stop when no planned command moves by more than this.
    pub sqp_tolerance: f64,
    /// Interior-point iterations per QP at most.
    pub qp_max_iterations: u32,
    /// Wall-clock cap of one step, s; past it the step falls back to OBQAC.
    pub time_budget_s: f64,
}

impl Default for NmpcConfig {
    fn default() -> Self {
        Self {
            horizon: 20,
            q: [5.0, 10.0, 10.0, 0.001],
            qf: [5.0, 10.0, 10.0, 0.001],
            r: [0.1; 4],
            scheme: Scheme::Rti,
            max_iterations: 10,
            sqp_tolerance: 1e-4,
            qp_max_iterations: 50,
            time_budget_s: 0.025,
        }
    }
}

impl NmpcConfig {
    /// The controller parameters (no integral action).
    pub fn params(&self) -> MpcParams {
        MpcParams {
            horizon: self.horizon,
            q: self.q,
            qf: self.qf,
            r: self.r,
            integral: None,
            scheme: self.scheme,
            max_iterations: self.max_iterations,
            sqp_tolerance: self.sqp_tolerance,
            qp_max_iterations: self.qp_max_iterations,
            time_budget_s: self.time_budget_s,
        }
    }
}

impl Validate for NmpcConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.params().validate()
    }
}

/// The declared keys of `[nmpc]`.
pub const NMPC_KEYS: Keys = Keys {
    section: "nmpc",
    keys: &[
        key(
            "horizon",
            Some("20"),
            Allowed::int(1, MAX_HORIZON as i64),
            Apply::Reload,
            "Nonlinear MPC (controller.kind = \"nmpc\")",
        ),
        key(
            "q",
            Some("[5.0, 10.0, 10.0, 0.001]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Stage weight diagonal on (theta, x, y, z)",
        ),
        key(
            "qf",
            Some("[5.0, 10.0, 10.0, 0.001]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Terminal weight diagonal",
        ),
        key(
            "r",
            Some("[0.1, 0.1, 0.1, 0.1]"),
            Allowed::positive(1e6),
            Apply::Reload,
            "Command weight diagonal on (omega_z, v_x, v_y, v_z)",
        ),
        SCHEME_KEY,
        MAX_ITERATIONS_KEY,
        SQP_TOLERANCE_KEY,
        QP_MAX_ITERATIONS_KEY,
        TIME_BUDGET_KEY,
    ],
};
