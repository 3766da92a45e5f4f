//! The physical limit of a run (`obqac bound`): the whole-run optimal control problem, solved
//! offline with the whole reference known in advance.
//!
//! minimise `sum_{k=1..K} (d_theta_k^2 + d_s_k^2) + rho sum_k ||u_k||^2` (eq. 22's sum, `rho` a
//! tiny regularisation so the QP is strictly convex) subject to eq. 1, the velocity box and the
//! rate box, from `u_{-1} = 0`. Solved by SQP on the sparse multiple-shooting QP of the NMPC
//! ([`crate::control::mpc`]) with horizon `K`, warm-started from a controller's commands. Each
//! iterate is projected onto the constraints (so they hold exactly, not to the interior-point
//! tolerance) and accepted only if the exact cost decreases (backtracking line search); the best
//! plan by `Xi` is returned, so the result is never worse than the warm start. Headings of the
//! reference are re-aligned to the iterate before every QP, so the QP's heading error is the
//! wrapped one. The bound is a local optimum: a lower bound for causal controllers up to that.

use serde::Serialize;

use super::metrics::{self, Metrics, StepRecord};
use crate::control::Limits;
use crate::control::mpc::qp::{HorizonQp, NI, QpData, QpShape};
use crate::model::{Control, State, THETA, step, wrap_angle};
use crate::path::Reference;

/// Solver settings of the bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundParams {
    /// SQP iterations (QPs) at most.
    pub max_iterations: u32,
    /// Stop when no command moves by more than this between iterations.
    pub tolerance: f64,
    /// Command regularisation `rho`.
    pub rho: f64,
    /// Interior-point iterations per QP at most.
    pub qp_max_iterations: u32,
    /// Wall-time cap of one QP, s.
    pub qp_time_limit_s: f64,
}

impl Default for BoundParams {
    fn default() -> Self {
        Self { max_iterations: 15, tolerance: 1e-4, rho: 1e-6, qp_max_iterations: 200, qp_time_limit_s: 60.0 }
    }
}

/// How the SQP ended (serialised as its [`BoundStatus::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundStatus {
    /// The commands stopped moving (below the tolerance).
    Converged,
    /// The iteration cap was reached.
    IterationLimit,
    /// A line search found no decrease: a local optimum up to the QP's accuracy.
    NoDecrease,
    /// The QP failed (infeasible or numerical trouble) after the last accepted iterate.
    QpFailed,
}

impl BoundStatus {
    /// The name as in the JSON (`converged`, `iteration_limit`, `no_decrease`, `qp_failed`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::IterationLimit => "iteration_limit",
            Self::NoDecrease => "no_decrease",
            Self::QpFailed => "qp_failed",
        }
    }
}

impl Serialize for BoundStatus {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The outcome of one bound computation.
#[derive(Debug, Clone)]
pub struct Bound {
    /// The optimal commands `u_0 .. u_{K-1}`.
    pub commands: Vec<Control>,
    /// The run they produce (same record layout as a simulation).
    pub log: Vec<StepRecord>,
    /// Its metrics (`Xi` is the bound).
    pub metrics: Metrics,
    /// `Xi` of the warm start.
    pub warm_xi: f64,
    /// How the SQP ended.
    pub status: BoundStatus,
    /// Accepted SQP iterations.
    pub sqp_iterations: u32,
    /// Interior-point iterations, summed.
    pub qp_iterations: u32,
}

/// The bound could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// No steps, or a warm start of another length.
    #[error("the warm start has {got} commands; the run has {want} steps (at least 1)")]
    Shape {
        /// Steps of the run.
        want: usize,
        /// Commands given.
        got: usize,
    },
    /// Clarabel could not be set up.
    #[error("{0}")]
    Setup(String),
}

/// The problem data of one run.
struct Problem<'a> {
    reference: &'a Reference,
    /// Reference index of the first step (0 for a whole run).
    k0: usize,
    q0: State,
    /// The command applied before the first step.
    u0: Control,
    limits: Limits,
    ts: f64,
    k: usize,
    rho: f64,
}

impl Problem<'_> {
    /// Projects `u` onto the constraints step by step (velocity box and rate box from 0).
    fn project(&self, u: &mut [Control]) {
        let mut prev = self.u0;
        for c in u.iter_mut() {
            *c = self.limits.admissible(&prev, self.ts).clamp(c);
            prev = *c;
        }
    }

    /// Poses `q_0 .. q_K` rolled out with eq. 1.
    fn roll_out(&self, u: &[Control], poses: &mut Vec<State>) {
        poses.clear();
        poses.push(self.q0);
        let mut q = self.q0;
        for c in u {
            q = step(&q, c, self.ts);
            poses.push(q);
        }
    }

    /// Exact cost: wrapped errors against `P_1 .. P_K` plus the regularisation.
    fn cost(&self, u: &[Control]) -> f64 {
        let mut q = self.q0;
        let mut j = 0.0;
        for (k, c) in u.iter().enumerate() {
            q = step(&q, c, self.ts);
            j += crate::model::state_error(&self.reference.at(self.k0 + k + 1), &q).norm_squared()
                + self.rho * c.norm_squared();
        }
        j
    }

    /// The run of `u` as step records and its metrics.
    fn evaluate(&self, u: &[Control]) -> (Vec<StepRecord>, Metrics) {
        let mut q = self.q0;
        let log: Vec<StepRecord> = u
            .iter()
            .enumerate()
            .map(|(k, c)| {
                q = step(&q, c, self.ts);
                StepRecord {
                    k,
                    q: q.into(),
                    p: self.reference.at(self.k0 + k + 1).into(),
                    u: (*c).into(),
                    slack: [0.0; 4],
                    compute_ns: 0,
                    fallback: false,
                }
            })
            .collect();
        let m = metrics::compute(&log, &self.limits, self.ts, self.u0);
        (log, m)
    }
}

/// Computes the bound of the run from `q0` along `reference` (`K = warm.len()` steps), starting
/// the SQP from the commands `warm` (a controller's run).
pub fn solve(
    reference: &Reference,
    q0: State,
    limits: Limits,
    ts: f64,
    warm: &[Control],
    params: &BoundParams,
) -> Result<Bound, BoundError> {
    let start = MidRun { step: 0, q: q0, u_prev: Control::zeros() };
    solve_from(reference, &start, limits, ts, warm, params)
}

/// Where a bound starts inside a run: the optimum of the rest of the run from a state a
/// controller reached (the distilled law's trainer labels the states its student visits). The
/// applied command is state because the rate box is relative to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MidRun {
    /// The step `k` the robot is at: the first command is `u_k`, measured against `P_{k+1}`.
    pub step: usize,
    /// The pose `q_k`.
    pub q: State,
    /// The command applied at step `k - 1` (zeros at the start of a run).
    pub u_prev: Control,
}

/// [`solve`] from a state inside the run: `warm.len()` steps from `start.step`, the first
/// command within the rate box around `start.u_prev`. The metrics count those steps only.
pub fn solve_from(
    reference: &Reference,
    start: &MidRun,
    limits: Limits,
    ts: f64,
    warm: &[Control],
    params: &BoundParams,
) -> Result<Bound, BoundError> {
    let k = warm.len();
    if k == 0 {
        return Err(BoundError::Shape { want: reference.last_index.saturating_sub(start.step), got: 0 });
    }
    let (q0, k0, u0) = (start.q, start.step, start.u_prev);
    let pb = Problem { reference, k0, q0, u0, limits, ts, k, rho: params.rho };
    let shape = QpShape { horizon: k, q: [1.0; 4], qf: [1.0; 4], r: [params.rho; 4], qi: None };
    let mut qp = HorizonQp::new(shape, params.qp_max_iterations, params.qp_time_limit_s)
        .map_err(|e| BoundError::Setup(e.to_string()))?;

    let mut plan = warm.to_vec();
    pb.project(&mut plan);
    let (_, warm_metrics) = pb.evaluate(&plan);
    let mut cost = pb.cost(&plan);
    let (mut best, mut best_xi) = (plan.clone(), warm_metrics.xi);
    let (mut poses, mut theta_bar, mut refs) = (Vec::new(), vec![0.0; k], vec![State::zeros(); k]);
    let mut trial = vec![Control::zeros(); k];
    let mut candidate = vec![Control::zeros(); k];
    let origin = State::new(q0[THETA], 0.0, 0.0, 0.0);
    let shift = State::new(0.0, q0[1], q0[2], q0[3]);
    let (vmax, du_max) = (Control::from(limits.velocity_max), Control::from(limits.accel_max) * ts);
    let (mut status, mut sqp_iterations, mut qp_iterations) = (BoundStatus::IterationLimit, 0, 0);
    for _ in 0..params.max_iterations {
        pb.roll_out(&plan, &mut poses);
        for (i, (th_bar, r_out)) in theta_bar.iter_mut().zip(refs.iter_mut()).enumerate() {
            *th_bar = poses[i][THETA];
            // The reference heading nearest the iterate's, so the QP's error is the wrapped one.
            let mut r = reference.at(k0 + i + 1) - shift;
            let th = poses[i + 1][THETA];
            r[THETA] = th + wrap_angle(r[THETA] - th);
            *r_out = r;
        }
        if !qp.set_reference(&refs) {
            status = BoundStatus::QpFailed;
            break;
        }
        let data = QpData {
            x0: &origin,
            zeta0: [0.0; NI],
            theta_bar: &theta_bar,
            u_bar: &plan,
            refs: &refs,
            first: limits.admissible(&u0, ts),
            vmax,
            du_max,
            ts,
        };
        let out = qp.solve(&data, params.qp_time_limit_s);
        qp_iterations += out.iterations;
        if !out.solved {
            status = BoundStatus::QpFailed;
            break;
        }
        for (i, t) in trial.iter_mut().enumerate() {
            *t = qp.u(i);
        }
        // Backtracking on the exact cost of the projected candidate.
        let mut accepted = None;
        let mut alpha = 1.0;
        for _ in 0..10 {
            for ((c, p), t) in candidate.iter_mut().zip(&plan).zip(&trial) {
                *c = p + (t - p) * alpha;
            }
            pb.project(&mut candidate);
            let c = pb.cost(&candidate);
            if c < cost {
                accepted = Some(c);
                break;
            }
            alpha *= 0.5;
        }
        let Some(c) = accepted else {
            status = BoundStatus::NoDecrease;
            break;
        };
        let moved = candidate.iter().zip(&plan).map(|(a, b)| (a - b).amax()).fold(0.0, f64::max);
        plan.copy_from_slice(&candidate);
        cost = c;
        sqp_iterations += 1;
        let (_, m) = pb.evaluate(&plan);
        if m.xi < best_xi {
            best_xi = m.xi;
            best.copy_from_slice(&plan);
        }
        if moved < params.tolerance {
            status = BoundStatus::Converged;
            break;
        }
    }
    let (log, metrics) = pb.evaluate(&best);
    debug_assert_eq!(pb.k, best.len());
    Ok(Bound {
        commands: best,
        log,
        metrics,
        warm_xi: warm_metrics.xi,
        status,
        sqp_iterations,
        qp_iterations,
    })
}
