//! OBQAC as the authors coded it (see the paper's section III-C and the authors' `LAOBC.m`):
//! error feedback with gain `k` and two leaky integrators form the desired one-step displacement
//! `D2`, whose body-frame velocity `b = F(theta)^T D2 / Ts` is then projected onto the admissible
//! set by the single-step QP of eq. 7.
//!
//! With `e_k = P_k - q_k` (heading wrapped, which the authors' code does not do):
//! `U1 <- l1 U1 + Ts e`, `U2 <- l2 U2 + Ts U1`,
//! `D2 = (P_{k+1} - P_k) + (1 - k) e + K1 U1 + K2 U2`,
//! i.e. `D2 = Ts nu_ref + delta_e e + ...` with `delta_e = 1 - k`: the stability argument of
//! section III-D. `k = 0` with no integrators is the literal eq. 7 (steer to `P_{k+1}` in one
//! step), which does not converge under the paper's acceleration limits.
//!
//! With `law = Braking` the term `(P_{k+1} - P_k) + (1 - k) e` is replaced, near the path, by the
//! braking-aware correction of [`super::obqac_braking`] (times `Ts`; handed over from the
//! authors' term between `2 near_m` and `near_m`); integrators and QP are the same.

use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

use super::obqac_braking::{self, BrakingParams};
use super::qp::{ClarabelQp, QpError, QpSolver, is_diagonal};
use super::{Controller, Limits, StepInput, StepOutput};
use crate::model::{Control, State, state_error, world_to_body};

/// Which correction law OBQAC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObqacLaw {
    /// The authors' linear correction `(1 - k) e`.
    #[default]
    Authors,
    /// The braking-aware correction with an intercept ([`super::obqac_braking`]).
    Braking,
}

/// Which QP solver OBQAC uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SolverChoice {
    /// Closed form when `W` is diagonal, Clarabel otherwise.
    #[default]
    Auto,
    /// Closed form (only allowed for diagonal `W`).
    Clamp,
    /// Clarabel whatever `W` is.
    Clarabel,
}

/// Gains of the OBQAC law. Defaults are the authors' (`init_LAOBC`).
#[derive(Debug, Clone, PartialEq)]
pub struct ObqacGains {
    /// Error gain `k` (`delta_e = 1 - k`).
    pub k: f64,
    /// First integrator gain.
    pub k1: f64,
    /// Second integrator gain.
    pub k2: f64,
    /// First integrator forgetting factor.
    pub l1: f64,
    /// Second integrator forgetting factor.
    pub l2: f64,
    /// QP weight, symmetric positive definite.
    pub w: Matrix4<f64>,
    /// QP solver.
    pub solver: SolverChoice,
    /// Correction law.
    pub law: ObqacLaw,
    /// Parameters of the braking law (used when `law` is `Braking`).
    pub braking: BrakingParams,
}

impl Default for ObqacGains {
    fn default() -> Self {
        Self {
            k: 0.9802,
            k1: 0.01,
            k2: 0.01,
            l1: 0.47,
            l2: 0.53,
            w: Matrix4::identity(),
            solver: SolverChoice::Auto,
            law: ObqacLaw::Authors,
            braking: BrakingParams::default(),
        }
    }
}

impl ObqacGains {
    /// The literal eq. 7: steer to `P_{k+1}` in one step, no integrators.
    pub fn literal_eq7() -> Self {
        Self { k: 0.0, k1: 0.0, k2: 0.0, l1: 0.0, l2: 0.0, ..Self::default() }
    }
}

/// The OBQAC controller.
pub struct Obqac {
    gains: ObqacGains,
    limits: Limits,
    ts: f64,
    u1: State,
    u2: State,
    qp: QpSolver,
}

impl Obqac {
    /// Builds the controller; fails when `W` is not SPD or the clamp was asked for a non-diagonal `W`.
    pub fn new(gains: ObqacGains, limits: Limits, ts: f64) -> Result<Self, QpError> {
        super::qp::check_spd(&gains.w)?;
        let diagonal = is_diagonal(&gains.w);
        let qp = match gains.solver {
            SolverChoice::Clamp if !diagonal => {
                return Err(QpError::NotPositiveDefinite("the clamp solver needs a diagonal W"));
            }
            SolverChoice::Clamp => QpSolver::Clamp,
            SolverChoice::Auto if diagonal => QpSolver::Clamp,
            _ => QpSolver::Clarabel(Box::new(ClarabelQp::new(gains.w)?)),
        };
        Ok(Self { gains, limits, ts, u1: State::zeros(), u2: State::zeros(), qp })
    }

    /// The QP solver in use.
    pub fn solver_name(&self) -> &'static str {
        self.qp.name()
    }

    /// The unconstrained body-frame command `b` of this step (advances the integrators).
    /// `reference` holds `P_k, P_{k+1}, ...` (at least two points).
    fn desired_command(&mut self, q: &State, u_prev: &Control, reference: &[State]) -> Control {
        let g = &self.gains;
        let (p_k, p_next) = (&reference[0], &reference[1]);
        let e = state_error(p_k, q);
        self.u1 = self.u1 * g.l1 + e * self.ts;
        self.u2 = self.u2 * g.l2 + self.u1 * self.ts;
        let authors = state_error(p_next, p_k) + e * (1.0 - g.k);
        let correction = match g.law {
            ObqacLaw::Authors => authors,
            ObqacLaw::Braking => {
                let w = obqac_braking::near_weight(e.fixed_rows::<3>(1).norm(), g.braking.near_m);
                if w > 0.0 {
                    let brake =
                        obqac_braking::desired_rate(q, u_prev, reference, &g.braking, &self.limits, self.ts)
                            * self.ts;
                    authors + (brake - authors) * w
                } else {
                    authors
                }
            }
        };
        let d2 = correction + self.u1 * g.k1 + self.u2 * g.k2;
        world_to_body(q[0], &d2) / self.ts
    }
}

impl Controller for Obqac {
    fn name(&self) -> String {
        match self.gains.law {
            ObqacLaw::Authors => "obqac".into(),
            ObqacLaw::Braking => "obqac-braking".into(),
        }
    }

    fn preview(&self) -> usize {
        match self.gains.law {
            ObqacLaw::Authors => 1,
            ObqacLaw::Braking => self.gains.braking.intercept_steps.max(1),
        }
    }

    fn reset(&mut self) {
        self.u1 = State::zeros();
        self.u2 = State::zeros();
    }

    fn step(&mut self, input: &StepInput<'_>) -> StepOutput {
        let single;
        let reference = match input.reference {
            [_, _, ..] => input.reference,
            [a] => {
                single = [*a, *a];
                &single[..]
            }
            [] => {
                // No reference: brake within the rate limits.
                let bounds = self.limits.admissible(&input.u_prev, self.ts);
                return StepOutput { u: bounds.clamp(&Control::zeros()), ..hold_output() };
            }
        };
        let b = self.desired_command(&input.q, &input.u_prev, reference);
        if b.iter().any(|v| !v.is_finite()) {
            // Non-finite input (a NaN pose): brake within the rate limits, never propagate NaN.
            self.reset();
            let bounds = self.limits.admissible(&input.u_prev, self.ts);
            return StepOutput { u: bounds.clamp(&Control::zeros()), fallback: true, ..hold_output() };
        }
        let bounds = self.limits.admissible(&input.u_prev, self.ts);
        let sol = self.qp.solve(&b, &bounds);
        StepOutput { u: sol.u, slack: sol.u - b, iterations: sol.iterations, fallback: !sol.solved }
    }
}

fn hold_output() -> StepOutput {
    StepOutput { u: Control::zeros(), slack: Control::zeros(), iterations: 0, fallback: true }
}
