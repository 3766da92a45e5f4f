//! The predictive baselines of the paper: NMPC and NMPC with integral action (iNMPC), solved by
//! sequential quadratic programming with Clarabel on the sparse multiple-shooting QP ([`qp`]).
//!
//! Per control step k, with horizon N:
//! - the references `r_i = P_{k+i}`, `i = 1..N`, get their headings shifted by a multiple of 2 pi so
//!   that `r_1.theta - q_k.theta` is the wrapped heading error; since both the reference and the
//!   prediction are continuous, every predicted heading error is then the wrapped one;
//! - the linearisation point is the previous plan shifted by one step (last command repeated),
//!   rolled out from the measured pose with eq. 1, so the linearisation is always consistent with
//!   the measurement (at start and after a reset: the applied command held over the horizon);
//! - RTI (`scheme = "rti"`, the default) solves one QP and applies its first command. Full SQP
//!   (`"sqp"`) relinearises about the current plan (rolled out again) until the commands change by
//!   less than `sqp_tolerance` or `max_iterations` QPs were solved. The Hessian is the exact cost
//!   Hessian (the cost is quadratic; constraint curvature is dropped: Gauss-Newton), and after the
//!   first QP each step is globalised by a backtracking line search on the exact cost of the
//!   rolled-out plan (full steps alone cycle in the transient, when the heading is far off).
//! - the safe fallback is OBQAC, stepped every cycle so that its integrators are current when it is
//!   needed: if the first QP fails (infeasible, numerical trouble, iteration cap) or the step runs
//!   past `time_budget_s`, OBQAC's command is applied and the step is flagged `fallback`. A later
//!   SQP iteration that fails or runs out of time just ends the iteration with the last good QP.
//!
//! The first command is finally clamped onto its admissible set (a move of the order of the
//! interior-point tolerance), so the hard constraints hold exactly.

pub mod inmpc;
pub mod nmpc;
pub(crate) mod qp;

use std::time::Duration;

use crate::config::ConfigError;
use crate::config::schema::{Allowed, Apply, Key, Keys, key};

use super::{Controller, Limits, Obqac, ObqacGains, StepInput, StepOutput};
use crate::model::{Control, State, THETA, step, wrap_angle};
use crate::time::Clock;
pub use inmpc::InmpcConfig;
pub use nmpc::{NmpcConfig, Scheme};
use qp::{HorizonQp, NI, QpData, QpShape};

// The solver keys `[nmpc]` and `[inmpc]` share, declared once.
pub(crate) const SCHEME_KEY: Key = key(
    "scheme",
    Some("\"rti\""),
    Allowed::OneOf(&["rti", "sqp"]),
    Apply::Reload,
    "\"rti\" (one QP per step) or \"sqp\" (sequential QP to convergence)",
);
pub(crate) const MAX_ITERATIONS_KEY: Key =
    key("max_iterations", Some("10"), Allowed::int(1, 100), Apply::Reload, "Full SQP: QPs per step at most");
pub(crate) const SQP_TOLERANCE_KEY: Key = key(
    "sqp_tolerance",
    Some("0.0001"),
    Allowed::positive(1.0),
    Apply::Reload,
    "Full SQP: stop when no planned command moves by more than this",
);
pub(crate) const QP_MAX_ITERATIONS_KEY: Key = key(
    "qp_max_iterations",
    Some("50"),
    Allowed::int(1, 1000),
    Apply::Reload,
    "Interior-point iterations per QP at most",
);
pub(crate) const TIME_BUDGET_KEY: Key = key(
    "time_budget_s",
    Some("0.025"),
    Allowed::positive(10.0),
    Apply::Reload,
    "Wall-clock cap of one step, s",
);

/// Longest horizon accepted (the simulator keeps this many look-ahead references).
pub const MAX_HORIZON: usize = 200;

/// Integral action of the iNMPC.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegralParams {
    /// Weight diagonal of the integral states `(along-track, cross-track)`.
    pub qi: [f64; NI],
    /// Clamp on each integral state (anti-windup), m s; `None` = no clamp (as the authors).
    pub max: Option<f64>,
}

/// Everything an (i)NMPC needs, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcParams {
    /// Horizon N.
    pub horizon: usize,
    /// Stage weight diagonal on `(theta, x, y, z)`.
    pub q: [f64; 4],
    /// Terminal weight diagonal.
    pub qf: [f64; 4],
    /// Command weight diagonal.
    pub r: [f64; 4],
    /// Integral action (iNMPC) or none (NMPC).
    pub integral: Option<IntegralParams>,
    /// RTI or full SQP.
    pub scheme: Scheme,
    /// QPs per step at most in full SQP.
    pub max_iterations: u32,
    /// Full SQP stops when no command moves by more than this.
    pub sqp_tolerance: f64,
    /// Interior-point iterations per QP at most.
    pub qp_max_iterations: u32,
    /// Wall-clock cap of one step, s.
    pub time_budget_s: f64,
}

impl MpcParams {
    /// The declarations of the section these parameters come from.
    pub fn keys(&self) -> &'static Keys {
        if self.integral.is_some() { &inmpc::INMPC_KEYS } else { &nmpc::NMPC_KEYS }
    }

    /// Checks every value against the declarations of its section (`[nmpc]` or `[inmpc]`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let keys = self.keys();
        keys.integer("horizon", self.horizon as i64)?;
        keys.numbers("q", &self.q, None).map_err(|e| psd(e, "q", "positive semi-definite"))?;
        keys.numbers("qf", &self.qf, None).map_err(|e| psd(e, "qf", "positive semi-definite"))?;
        keys.numbers("r", &self.r, None).map_err(|e| psd(e, "r", "positive definite"))?;
        if let Some(int) = &self.integral {
            keys.numbers("qi", &int.qi, None)?;
            if let Some(m) = int.max {
                keys.number("integral_max", m)?;
            }
        }
        keys.integer("max_iterations", self.max_iterations as i64)?;
        keys.number("sqp_tolerance", self.sqp_tolerance)?;
        keys.integer("qp_max_iterations", self.qp_max_iterations as i64)?;
        keys.number("time_budget_s", self.time_budget_s)
    }
}

/// Adds what the weight diagonal must be to a range error.
fn psd(e: ConfigError, what: &str, kind: &str) -> ConfigError {
    match e {
        ConfigError::Invalid { key, value, allowed } => ConfigError::Invalid {
            key,
            value,
            allowed: format!("{allowed} (the diagonal of {what} must be {kind})"),
        },
        other => other,
    }
}

/// The NMPC / iNMPC controller.
pub struct Mpc {
    p: MpcParams,
    limits: Limits,
    ts: f64,
    qp: HorizonQp,
    fallback: Obqac,
    /// Commands of the last plan, `u_0 .. u_{N-1}`.
    plan: Vec<Control>,
    has_plan: bool,
    u_bar: Vec<Control>,
    /// The last QP's commands, and a line-search candidate (buffers, allocated once).
    trial: Vec<Control>,
    candidate: Vec<Control>,
    theta_bar: Vec<f64>,
    refs: Vec<State>,
    zeta: [f64; NI],
}

/// A predictive controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpcError {
    /// A parameter is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The solver or the fallback could not be set up.
    #[error("{0}")]
    Setup(String),
}

impl Mpc {
    /// Builds the controller (solver set up once) with OBQAC of `fallback` gains as its safe fallback.
    pub fn new(p: MpcParams, fallback: ObqacGains, limits: Limits, ts: f64) -> Result<Self, MpcError> {
        p.validate()?;
        let shape =
            QpShape { horizon: p.horizon, q: p.q, qf: p.qf, r: p.r, qi: p.integral.as_ref().map(|i| i.qi) };
        let qp = HorizonQp::new(shape, p.qp_max_iterations, p.time_budget_s)
            .map_err(|e| MpcError::Setup(e.to_string()))?;
        let fallback = Obqac::new(fallback, limits, ts).map_err(|e| MpcError::Setup(e.to_string()))?;
        let n = p.horizon;
        Ok(Self {
            p,
            limits,
            ts,
            qp,
            fallback,
            plan: vec![Control::zeros(); n],
            has_plan: false,
            u_bar: vec![Control::zeros(); n],
            trial: vec![Control::zeros(); n],
            candidate: vec![Control::zeros(); n],
            theta_bar: vec![0.0; n],
            refs: vec![State::zeros(); n],
            zeta: [0.0; NI],
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &MpcParams {
        &self.p
    }

    /// The integral states after the last step (zeros for the NMPC).
    pub fn integral_state(&self) -> [f64; NI] {
        self.zeta
    }

    /// The plan of the last successful step, `u_0 .. u_{N-1}`.
    pub fn plan(&self) -> &[Control] {
        &self.plan
    }

    /// References `r_1..r_N` relative to `q`'s position, with headings aligned to `q`'s; false if
    /// the input is not finite.
    ///
    /// Eq. 1 is invariant under translation, so the QP is posed with the robot at the origin: that
    /// keeps the constant part of the cost small, so Clarabel's relative gap tolerance is a tight
    /// tolerance on the commands wherever the path lies.
    fn load_references(&mut self, q: &State, reference: &[State]) -> bool {
        let last = reference.len() - 1;
        let r1 = reference[1.min(last)];
        let offset = q[THETA] + wrap_angle(r1[THETA] - q[THETA]) - r1[THETA];
        let shift = State::new(-offset, q[1], q[2], q[3]);
        for i in 0..self.p.horizon {
            self.refs[i] = reference[(i + 1).min(last)] - shift;
        }
        self.refs.iter().all(|r| r.iter().all(|v| v.is_finite()))
    }

    /// Shifts the last plan into the linearisation commands and rolls the headings out from `q`.
    fn warm_start(&mut self, q: &State, u_prev: &Control) {
        let n = self.p.horizon;
        for i in 0..n {
            self.u_bar[i] = if self.has_plan { self.plan[(i + 1).min(n - 1)] } else { *u_prev };
        }
        self.roll_out(q[THETA]);
    }

    fn roll_out(&mut self, theta0: f64) {
        let mut th = theta0;
        for i in 0..self.p.horizon {
            self.theta_bar[i] = th;
            th += self.ts * self.u_bar[i][0];
        }
    }

    /// Solves the step's QP(s) into `plan`; returns whether a plan was found and the total
    /// interior-point iterations.
    fn optimise(
        &mut self,
        q: &State,
        u_prev: &Control,
        clock: &dyn Clock,
        window: (Duration, Duration),
    ) -> (bool, u32) {
        let (start, end) = window;
        let max_qps = match self.p.scheme {
            Scheme::Rti => 1,
            Scheme::Sqp => self.p.max_iterations,
        };
        let first = self.limits.admissible(u_prev, self.ts);
        let vmax = Control::from(self.limits.velocity_max);
        let du_max = Control::from(self.limits.accel_max) * self.ts;
        let (mut found, mut iterations, mut cost) = (false, 0, f64::INFINITY);
        for it in 0..max_qps {
            // The first QP gets the whole window (an unchanged limit keeps Clarabel's settings as
            // they are); later ones what is left of it.
            let from = if it == 0 { start } else { clock.now() };
            let limit = end.saturating_sub(from).as_secs_f64();
            if limit <= 0.0 {
                break;
            }
            let data = QpData {
                x0: q,
                zeta0: self.zeta,
                theta_bar: &self.theta_bar,
                u_bar: &self.u_bar,
                refs: &self.refs,
                first,
                vmax,
                du_max,
                ts: self.ts,
            };
            let out = self.qp.solve(&data, limit);
            iterations += out.iterations;
            if !out.solved || clock.now() > end {
                break;
            }
            for i in 0..self.p.horizon {
                self.trial[i] = self.qp.u(i);
            }
            let step = if found {
                match self.line_search(q, cost) {
                    Some((step, c)) => {
                        cost = c;
                        step
                    }
                    None => break,
                }
            } else {
                // The first QP is taken whole: that is the RTI iterate.
                let step =
                    self.trial.iter().zip(&self.u_bar).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
                self.plan.copy_from_slice(&self.trial);
                found = true;
                cost = if max_qps > 1 { self.plan_cost(q, &self.plan) } else { 0.0 };
                step
            };
            if it + 1 == max_qps || step < self.p.sqp_tolerance {
                break;
            }
            self.u_bar.copy_from_slice(&self.plan);
            self.roll_out(q[THETA]);
        }
        (found, iterations)
    }

    /// Backtracking along `trial - plan` until the exact cost decreases (full SQP globalisation:
    /// the QP step is a Gauss-Newton descent direction, and every point between two feasible
    /// plans is feasible since the constraints on the commands are linear). Moves `plan`;
    /// returns the largest command change and the new cost, or `None` when no decrease is found.
    fn line_search(&mut self, q: &State, cost: f64) -> Option<(f64, f64)> {
        let mut alpha = 1.0;
        for _ in 0..8 {
            for i in 0..self.p.horizon {
                self.candidate[i] = self.plan[i] + (self.trial[i] - self.plan[i]) * alpha;
            }
            let c = self.plan_cost(q, &self.candidate);
            if c < cost {
                let step =
                    self.candidate.iter().zip(&self.plan).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
                self.plan.copy_from_slice(&self.candidate);
                return Some((step, c));
            }
            alpha *= 0.5;
        }
        None
    }

    /// The exact (nonlinear) cost of a plan rolled out from `q` with eq. 1.
    fn plan_cost(&self, q: &State, u: &[Control]) -> f64 {
        let n = self.p.horizon;
        let (mut x, mut zeta, mut j) = (*q, self.zeta, 0.0);
        for (i, (u, r)) in u.iter().zip(&self.refs).enumerate() {
            x = step(&x, u, self.ts);
            let w = if i + 1 == n { &self.p.qf } else { &self.p.q };
            let e = x - r;
            j += (0..4).map(|a| w[a] * e[a] * e[a] + self.p.r[a] * u[a] * u[a]).sum::<f64>();
            if let Some(int) = &self.p.integral {
                let t = inmpc::track_errors(&x, r);
                for a in 0..NI {
                    zeta[a] += self.ts * t[a];
                    j += int.qi[a] * zeta[a] * zeta[a];
                }
            }
        }
        j
    }

    /// Advances the integral states with the measured error against `P_k`.
    fn integrate(&mut self, q: &State, p_k: &State) {
        let Some(int) = &self.p.integral else { return };
        let e = inmpc::track_errors(q, p_k);
        for (z, e) in self.zeta.iter_mut().zip(e) {
            let next = *z + self.ts * e;
            *z = match int.max {
                Some(m) => next.clamp(-m, m),
                None => next,
            };
        }
    }
}

fn finite(v: &State) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Controller for Mpc {
    fn name(&self) -> String {
        let kind = if self.p.integral.is_some() { "inmpc" } else { "nmpc" };
        format!("{kind}-{}", self.p.horizon)
    }

    fn preview(&self) -> usize {
        self.p.horizon
    }

    fn reset(&mut self) {
        self.has_plan = false;
        self.zeta = [0.0; NI];
        self.fallback.reset();
    }

    fn step(&mut self, input: &StepInput<'_>) -> StepOutput {
        let clock = input.clock;
        let start = clock.now();
        let cap = start + Duration::from_secs_f64(self.p.time_budget_s);
        let end = input.deadline.map_or(cap, |d| d.min(cap));
        let fb = self.fallback.step(input);
        let fallback = StepOutput { fallback: true, slack: Control::zeros(), ..fb };
        let q = input.q;
        if input.reference.is_empty() || !finite(&q) || !finite(&input.u_prev) {
            return fallback;
        }
        if !self.load_references(&q, input.reference) || !finite(&input.reference[0]) {
            return fallback;
        }
        if !self.qp.set_reference(&self.refs) {
            return fallback;
        }
        self.integrate(&q, &input.reference[0]);
        let origin = State::new(q[THETA], 0.0, 0.0, 0.0);
        self.warm_start(&origin, &input.u_prev);
        let (found, iterations) = self.optimise(&origin, &input.u_prev, clock, (start, end));
        if !found {
            // Keep the shifted plan as the next warm start.
            self.plan.copy_from_slice(&self.u_bar);
            self.has_plan = true;
            return StepOutput { iterations, ..fallback };
        }
        self.has_plan = true;
        let u = self.limits.admissible(&input.u_prev, self.ts).clamp(&self.plan[0]);
        StepOutput { u, slack: Control::zeros(), iterations, fallback: false }
    }
}
