//! `[inmpc]`: NMPC with integral action (the paper's reference [24]).
//!
//! Two integral states are added to the prediction model, the time integrals of the position
//! error expressed in the reference's body frame:
//! `zeta_along += Ts ( cos(theta_r) ex + sin(theta_r) ey)` and
//! `zeta_cross += Ts (-sin(theta_r) ex + cos(theta_r) ey)`, with `(ex, ey) = p - p_ref`.
//! They are accumulated on the measured pose against `P_k` before each solve, predicted against
//! `P_{k+i}` over the horizon, and weighted by `qi` in the cost.
//!
//! The authors' `nlmpcIntCasadi.m` integrates one scalar, `cos(theta_r) ex - sin(theta_r) ey`,
//! against a single reference held over the horizon. That expression is neither the along-track
//! (`cos ex + sin ey`) nor the cross-track (`-sin ex + cos ey`) error: on a path heading north,
//! for instance, it integrates `-ey`, the along-track error with the wrong sign, and ignores the
//! cross-track error entirely; heading east it integrates the along-track error. Here both
//! components are integrated with the correct rotation, and the reference moves over the horizon.

use super::{
    MAX_HORIZON, MAX_ITERATIONS_KEY, QP_MAX_ITERATIONS_KEY, SCHEME_KEY, SQP_TOLERANCE_KEY, TIME_BUDGET_KEY,
};
use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use serde::{Deserialize, Serialize};

use super::qp::NI;
use super::{IntegralParams, MpcParams, Scheme};
use crate::model::State;

/// `(along, cross)` position error of `q` relative to the reference pose `r`, in `r`'s frame.
pub fn track_errors(q: &State, r: &State) -> [f64; NI] {
    let (ex, ey) = (q[1] - r[1], q[2] - r[2]);
    let (s, c) = r[0].sin_cos();
    [c * ex + s * ey, -s * ex + c * ey]
}

/// `[inmpc]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InmpcConfig {
    /// Horizon N (steps), 1..=200. `--horizon` overrides it.
    pub horizon: usize,
    /// Stage weight diagonal on `(theta, x, y, z)`, >= 0.
    pub q: [f64; 4],
    /// Terminal weight diagonal, >= 0.
    pub qf: [f64; 4],
    /// Command weight diagonal, > 0.
    pub r: [f64; 4],
    /// Weight diagonal of the integral states `(along, cross)`, >= 0.
    pub qi: [f64; NI],
    /// Anti-windup clamp on each integral state, m s (absent: no clamp, as the authors).
    pub integral_max: Option<f64>,
    /// "rti" or "sqp".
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

impl Default for InmpcConfig {
    /// The authors' `init_mpcIntCasadi` weights, reordered to `(theta, x, y, z)`, unit integral weight.
    fn default() -> Self {
        Self {
            horizon: 20,
            q: [1.0, 2.0, 2.0, 0.001],
            qf: [1.0, 2.0, 2.0, 0.001],
            r: [1.0; 4],
            qi: [1.0; NI],
            integral_max: None,
            scheme: Scheme::Rti,
            max_iterations: 10,
            sqp_tolerance: 1e-4,
            qp_max_iterations: 50,
            time_budget_s: 0.025,
        }
    }
}

impl InmpcConfig {
    /// The controller parameters.
    pub fn params(&self) -> MpcParams {
        MpcParams {
            horizon: self.horizon,
            q: self.q,
            qf: self.qf,
            r: self.r,
            integral: Some(IntegralParams { qi: self.qi, max: self.integral_max }),
            scheme: self.scheme,
            max_iterations: self.max_iterations,
            sqp_tolerance: self.sqp_tolerance,
            qp_max_iterations: self.qp_max_iterations,
            time_budget_s: self.time_budget_s,
        }
    }
}

impl Validate for InmpcConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.params().validate()
    }
}

/// The declared keys of `[inmpc]`.
pub const INMPC_KEYS: Keys = Keys {
    section: "inmpc",
    keys: &[
        key(
            "horizon",
            Some("20"),
            Allowed::int(1, MAX_HORIZON as i64),
            Apply::Reload,
            "Nonlinear MPC with integral action (controller.kind = \"inmpc\"); the defaults are the authors' weights, reordered to (theta, x, y, z), with unit integral weight",
        ),
        key(
            "q",
            Some("[1.0, 2.0, 2.0, 0.001]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Stage weight diagonal on (theta, x, y, z)",
        ),
        key(
            "qf",
            Some("[1.0, 2.0, 2.0, 0.001]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Terminal weight diagonal",
        ),
        key(
            "r",
            Some("[1.0, 1.0, 1.0, 1.0]"),
            Allowed::positive(1e6),
            Apply::Reload,
            "Command weight diagonal",
        ),
        key(
            "qi",
            Some("[1.0, 1.0]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Weight diagonal of the integral states (along, cross)",
        ),
        key(
            "integral_max",
            None,
            Allowed::positive(1e6),
            Apply::Reload,
            "Anti-windup clamp on each integral state, m s (absent: no clamp, as the authors)",
        ),
        SCHEME_KEY,
        MAX_ITERATIONS_KEY,
        SQP_TOLERANCE_KEY,
        QP_MAX_ITERATIONS_KEY,
        TIME_BUDGET_KEY,
    ],
};

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn track_errors_rotate_into_the_reference_frame() {
        // Reference heading north at the origin; robot 1 m north (ahead) and 0.5 m west (left).
        let r = State::new(FRAC_PI_2, 0.0, 0.0, 0.0);
        let q = State::new(0.0, -0.5, 1.0, 0.0);
        let [along, cross] = track_errors(&q, &r);
        assert!((along - 1.0).abs() < 1e-12 && (cross - 0.5).abs() < 1e-12);
    }
}
