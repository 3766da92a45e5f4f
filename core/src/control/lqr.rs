//! LTV LQR baseline: eq. 1 linearised about the reference, finite-horizon Riccati recursion over
//! the preview, recomputed every step.
//!
//! Along the preview `r_0 = P_k, ..., r_N = P_{k+N}` the feed-forward command is
//! `u_ref,i = F(theta_r,i)^T (r_{i+1} - r_i) / Ts` (heading difference wrapped), the command that
//! keeps a robot on the reference exactly. With `e_i = q_i - r_i` (heading wrapped) and
//! `du_i = u_i - u_ref,i`, the error dynamics linearised about the reference are
//! `e_{i+1} = A_i e_i + B_i du_i`, `B_i = Ts F(theta_r,i)`, `A_i = I + Ts dF/dtheta u_ref,i e_theta'`.
//! The cost `sum_{i=1}^{N-1} e_i'Q e_i + sum_{i=0}^{N-1} du_i'R du_i + e_N'Qf e_N` gives the backward
//! recursion `P_N = Qf`, `K_i = (R + B_i'P B_i)^-1 B_i'P A_i`, `P <- Q + A_i'P (A_i - B_i K_i)`, and
//! the command `u = u_ref,0 - K_0 e_0`.
//!
//! Unconstrained, as in the paper: the command may leave the velocity box and break the
//! acceleration limits (the metrics count it). `saturate = true` clamps it onto the admissible
//! set of [`Limits::admissible`] instead.

use super::mpc::MAX_HORIZON;
use crate::config::schema::{Allowed, Apply, Keys, key};
use crate::config::{ConfigError, Validate};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

use super::{Controller, Limits, StepInput, StepOutput};
use crate::model::{Control, State, THETA, f_matrix, state_error, world_to_body};

/// `[lqr]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrConfig {
    /// Preview horizon N (steps), 1..=200. `--horizon` overrides it.
    pub horizon: usize,
    /// Stage weight diagonal on `(theta, x, y, z)` errors, >= 0.
    pub q: [f64; 4],
    /// Terminal weight diagonal, >= 0.
    pub qf: [f64; 4],
    /// Weight diagonal on the command's deviation from the feed-forward, > 0.
    pub r: [f64; 4],
    /// Clamp the command onto the velocity box and the rate box.
    pub saturate: bool,
}

impl Default for LqrConfig {
    /// The NMPC's weights (the paper does not give the LQR's).
    fn default() -> Self {
        Self {
            horizon: 20,
            q: [5.0, 10.0, 10.0, 0.001],
            qf: [5.0, 10.0, 10.0, 0.001],
            r: [0.1; 4],
            saturate: false,
        }
    }
}

impl Validate for LqrConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        LQR_KEYS.integer("horizon", self.horizon as i64)?;
        LQR_KEYS.numbers("q", &self.q, None)?;
        LQR_KEYS.numbers("qf", &self.qf, None)?;
        LQR_KEYS.numbers("r", &self.r, None)
    }
}

/// The LTV LQR controller.
pub struct Lqr {
    cfg: LqrConfig,
    limits: Limits,
    ts: f64,
    q: Matrix4<f64>,
    qf: Matrix4<f64>,
    r: Matrix4<f64>,
}

impl Lqr {
    /// Builds the controller; fails on invalid weights.
    pub fn new(cfg: LqrConfig, limits: Limits, ts: f64) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let diag = |d: [f64; 4]| Matrix4::from_diagonal(&d.into());
        Ok(Self { q: diag(cfg.q), qf: diag(cfg.qf), r: diag(cfg.r), cfg, limits, ts })
    }

    /// Feed-forward command from `a` to `b`: `F(theta_a)^T (b - a) / Ts`, heading difference wrapped.
    pub fn feed_forward(&self, a: &State, b: &State) -> Control {
        world_to_body(a[THETA], &state_error(b, a)) / self.ts
    }

    /// The linearised `(A_i, B_i)` about `r_i` with feed-forward `u_ref`.
    fn linearise(&self, r: &State, u_ref: &Control) -> (Matrix4<f64>, Matrix4<f64>) {
        let (s, c) = r[THETA].sin_cos();
        let mut a = Matrix4::identity();
        a[(1, 0)] = self.ts * (-s * u_ref[1] - c * u_ref[2]);
        a[(2, 0)] = self.ts * (c * u_ref[1] - s * u_ref[2]);
        (a, f_matrix(r[THETA]) * self.ts)
    }

    /// The first gain `K_0` of the backward recursion over `reference = r_0..r_N` (the last point
    /// repeats if fewer are given); `None` if a step of the recursion is singular.
    pub fn first_gain(&self, reference: &[State]) -> Option<Matrix4<f64>> {
        let n = self.cfg.horizon;
        let last = reference.len().checked_sub(1)?;
        let at = |i: usize| reference[i.min(last)];
        let mut p = self.qf;
        let mut gain = None;
        for i in (0..n).rev() {
            let (ri, rn) = (at(i), at(i + 1));
            let (a, b) = self.linearise(&ri, &self.feed_forward(&ri, &rn));
            let pb = p * b;
            let s = self.r + b.transpose() * pb;
            let k = s.cholesky()?.solve(&(pb.transpose() * a));
            if i == 0 {
                gain = Some(k);
                break;
            }
            let next = self.q + a.transpose() * p * (a - b * k);
            p = (next + next.transpose()) * 0.5;
        }
        gain
    }

    /// The unconstrained LQR command, or `None` for non-finite input.
    fn command(&self, q: &State, reference: &[State]) -> Option<Control> {
        let r0 = *reference.first()?;
        let r1 = reference[1.min(reference.len() - 1)];
        let k = self.first_gain(reference)?;
        let e = -state_error(&r0, q);
        let u = self.feed_forward(&r0, &r1) - k * e;
        u.iter().all(|v| v.is_finite()).then_some(u)
    }
}

impl Controller for Lqr {
    fn name(&self) -> String {
        if self.cfg.saturate { "lqr-sat".into() } else { "lqr".into() }
    }

    fn preview(&self) -> usize {
        self.cfg.horizon
    }

    fn reset(&mut self) {}

    fn step(&mut self, input: &StepInput<'_>) -> StepOutput {
        let bounds = self.limits.admissible(&input.u_prev, self.ts);
        let Some(u) = self.command(&input.q, input.reference) else {
            // Non-finite input or a singular recursion: brake within the rate limits.
            let u = bounds.clamp(&Control::zeros());
            return StepOutput { u, slack: Control::zeros(), iterations: 0, fallback: true };
        };
        let applied = if self.cfg.saturate { bounds.clamp(&u) } else { u };
        StepOutput { u: applied, slack: u - applied, iterations: 0, fallback: false }
    }
}

/// The declared keys of `[lqr]`.
pub const LQR_KEYS: Keys = Keys {
    section: "lqr",
    keys: &[
        key(
            "horizon",
            Some("20"),
            Allowed::int(1, MAX_HORIZON as i64),
            Apply::Reload,
            "LTV LQR (controller.kind = \"lqr\"); the defaults are the NMPC's weights",
        ),
        key(
            "q",
            Some("[5.0, 10.0, 10.0, 0.001]"),
            Allowed::closed(0.0, 1e6),
            Apply::Reload,
            "Stage weight diagonal on (theta, x, y, z) errors",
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
            "Weight diagonal on the command's deviation from the feed-forward",
        ),
        key(
            "saturate",
            Some("false"),
            Allowed::Bool,
            Apply::Reload,
            "Clamp the command onto the velocity box and the rate box",
        ),
    ],
};
