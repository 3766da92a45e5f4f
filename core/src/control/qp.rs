//! The single-step QP of eq. 7: `min (b - u)' W (b - u)` subject to `lo <= u <= hi`, where the
//! bounds are the velocity box intersected with the rate box ([`Bounds`]).
//!
//! Two solvers behind one interface:
//! - [`QpSolver::Clamp`], the exact closed form for a diagonal `W`: the cost is a sum of
//!   independent terms `w_i (b_i - u_i)^2` and the constraints are per-axis intervals, so the
//!   problem separates into four 1-D problems whose minimiser is the projection of `b_i` onto
//!   `[lo_i, hi_i]`, whatever the (positive) diagonal weights are.
//! - [`QpSolver::Clarabel`] for any symmetric positive-definite `W`, where the axes couple and
//!   the clamp is no longer optimal. The solver object is built once; each step only updates
//!   the linear term and the bounds. Its interior-point answer is then polished by a few exact
//!   active-set steps (4x4 solves) checked against the KKT conditions, which makes it agree with
//!   the clamp to round-off for diagonal `W`; if the polish fails its check the interior-point
//!   answer stays.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Matrix4;

use super::limits::Bounds;
use crate::model::Control;

/// Outcome of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSolution {
    /// The optimal command.
    pub u: Control,
    /// Solver iterations (0 for the closed form).
    pub iterations: u32,
    /// False when the iterative solver failed and the clamp was used instead.
    pub solved: bool,
}

/// Error building a solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// `W` is not symmetric positive definite.
    #[error("obqac.w must be symmetric positive definite ({0})")]
    NotPositiveDefinite(&'static str),
    /// Clarabel refused the problem data.
    #[error("clarabel set-up failed: {0}")]
    Setup(String),
}

/// Checks that `w` is symmetric (to 1e-12 relative) and positive definite.
pub fn check_spd(w: &Matrix4<f64>) -> Result<(), QpError> {
    if w.iter().any(|v| !v.is_finite()) {
        return Err(QpError::NotPositiveDefinite("non-finite entry"));
    }
    if (w - w.transpose()).norm() > 1e-12 * w.norm().max(1.0) {
        return Err(QpError::NotPositiveDefinite("not symmetric"));
    }
    match w.cholesky() {
        Some(_) => Ok(()),
        None => Err(QpError::NotPositiveDefinite("not positive definite")),
    }
}

/// True when `w` has no off-diagonal entries, so the clamp is exact.
pub fn is_diagonal(w: &Matrix4<f64>) -> bool {
    (0..4).all(|i| (0..4).all(|j| i == j || w[(i, j)] == 0.0))
}

/// Value of the cost `(b - u)' W (b - u)`.
pub fn cost(w: &Matrix4<f64>, b: &Control, u: &Control) -> f64 {
    let d = b - u;
    d.dot(&(w * d))
}

/// A solver of the box-constrained single-step QP.
pub enum QpSolver {
    /// Closed form; exact for diagonal `W`.
    Clamp,
    /// Interior point (Clarabel) plus active-set polish; any SPD `W`.
    Clarabel(Box<ClarabelQp>),
}

impl QpSolver {
    /// Solves for the command nearest to `b` in the `W` norm within `bounds`.
    pub fn solve(&mut self, b: &Control, bounds: &Bounds) -> QpSolution {
        match self {
            QpSolver::Clamp => QpSolution { u: bounds.clamp(b), iterations: 0, solved: true },
            QpSolver::Clarabel(s) => s.solve(b, bounds),
        }
    }

    /// Short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            QpSolver::Clamp => "clamp",
            QpSolver::Clarabel(_) => "clarabel",
        }
    }
}

/// Clarabel on `min 1/2 u'(2W)u + (-2Wb)'u  s.t.  [I; -I] u + s = [hi; -lo], s >= 0`.
pub struct ClarabelQp {
    w: Matrix4<f64>,
    solver: DefaultSolver<f64>,
    // Vec, not arrays: Clarabel's update API takes `Vec` (sized); allocated once here.
    q: Vec<f64>,
    rhs: Vec<f64>,
}

impl ClarabelQp {
    /// Builds the solver once for weight `w` (checked SPD).
    pub fn new(w: Matrix4<f64>) -> Result<Self, QpError> {
        check_spd(&w)?;
        // Upper triangle of P = 2W in CSC, every entry kept (structural zeros stay explicit so the
        // pattern never changes).
        let (mut colptr, mut rowval, mut nzval) = (vec![0], vec![], vec![]);
        for j in 0..4 {
            for i in 0..=j {
                rowval.push(i);
                nzval.push(2.0 * w[(i, j)]);
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(4, 4, colptr, rowval, nzval);
        let (mut acol, mut arow, mut aval) = (vec![0], vec![], vec![]);
        for j in 0..4 {
            arow.extend([j, j + 4]);
            aval.extend([1.0, -1.0]);
            acol.push(arow.len());
        }
        let a = CscMatrix::new(8, 4, acol, arow, aval);
        let cones = [SupportedConeT::NonnegativeConeT(8)];
        let rhs = vec![1.0; 8];
        let solver = DefaultSolver::new(&p, &[0.0; 4], &a, &rhs, &cones, Self::settings())
            .map_err(|e| QpError::Setup(e.to_string()))?;
        Ok(Self { w, solver, q: vec![0.0; 4], rhs })
    }

    fn settings() -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(60)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .expect("static Clarabel settings are valid")
    }

    fn solve(&mut self, b: &Control, bounds: &Bounds) -> QpSolution {
        let wb = self.w * b;
        for i in 0..4 {
            self.q[i] = -2.0 * wb[i];
            self.rhs[i] = bounds.hi[i];
            self.rhs[i + 4] = -bounds.lo[i];
        }
        let updated = self.solver.update_q(&self.q).is_ok() && self.solver.update_b(&self.rhs).is_ok();
        if !updated {
            return QpSolution { u: bounds.clamp(b), iterations: 0, solved: false };
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let converged = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved);
        let iterations = sol.iterations;
        let finite = sol.x.len() == 4 && sol.x.iter().all(|v| v.is_finite());
        // The polish certifies optimality by the KKT conditions, so its answer is trusted even when
        // Clarabel stopped early (it can on nearly degenerate bounds, e.g. an interval of 1e-8).
        let start = if finite {
            bounds.clamp(&Control::new(sol.x[0], sol.x[1], sol.x[2], sol.x[3]))
        } else {
            bounds.clamp(b)
        };
        if let Some(u) = polish(&self.w, b, bounds, &start) {
            return QpSolution { u, iterations, solved: true };
        }
        if converged && finite {
            return QpSolution { u: start, iterations, solved: true };
        }
        QpSolution { u: bounds.clamp(b), iterations, solved: false }
    }
}

/// Exact solve of the QP starting from the active set that `u0` suggests, refined by a few primal
/// active-set iterations (fix a free axis that leaves its interval, release a fixed one whose
/// multiplier has the wrong sign). `None` unless the result satisfies the KKT conditions.
///
/// Why a loop and not one solve: the interior-point answer is only accurate to about
/// `sqrt(tolerance / w)`, so on a degenerate problem (`b` on a bound, zero multiplier) or with a
/// small `W` it can sit 1e-5 inside a bound it should touch, or just off one it should leave. An
/// axis with `lo == hi` is always fixed and its multiplier may have either sign.
fn polish(w: &Matrix4<f64>, b: &Control, bounds: &Bounds, u0: &Control) -> Option<Control> {
    const ACTIVE_TOL: f64 = 1e-6;
    const MAX_ITER: usize = 12;
    // -1 at lower bound, +1 at upper, 0 free
    let mut fixed = [0i8; 4];
    for i in 0..4 {
        let (at_lo, at_hi) =
            ((u0[i] - bounds.lo[i]).abs() < ACTIVE_TOL, (bounds.hi[i] - u0[i]).abs() < ACTIVE_TOL);
        fixed[i] = match (at_lo, at_hi) {
            (true, true) if bounds.lo[i] == bounds.hi[i] => 1,
            // Interval narrower than the tolerance: start on the side the cost pulls towards.
            (true, true) => {
                if b[i] >= u0[i] {
                    1
                } else {
                    -1
                }
            }
            (false, true) => 1,
            (true, false) => -1,
            (false, false) => 0,
        };
    }
    let wb = w * b;
    for _ in 0..MAX_ITER {
        let (mut m, mut rhs) = (*w, wb);
        for i in 0..4 {
            if fixed[i] != 0 {
                m.row_mut(i).fill(0.0);
                m[(i, i)] = 1.0;
                rhs[i] = if fixed[i] > 0 { bounds.hi[i] } else { bounds.lo[i] };
            }
        }
        let u = m.lu().solve(&rhs)?;
        if u.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let grad = w * (u - b); // half the cost gradient
        // The worst violation: of an interval by a free axis, or of a multiplier sign by a fixed one.
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..4 {
            let scale = 1e-9 * (1.0 + grad[i].abs().max(wb[i].abs()));
            let excess = match fixed[i] {
                0 => (bounds.lo[i] - 1e-12 - u[i]).max(u[i] - bounds.hi[i] - 1e-12),
                _ if bounds.lo[i] == bounds.hi[i] => 0.0,
                1 => grad[i] - scale,
                _ => -grad[i] - scale,
            };
            if excess > 0.0 && worst.is_none_or(|(_, e)| excess > e) {
                worst = Some((i, excess));
            }
        }
        match worst {
            None => return Some(bounds.clamp(&u)),
            Some((i, _)) if fixed[i] != 0 => fixed[i] = 0,
            Some((i, _)) => fixed[i] = if u[i] > bounds.hi[i] { 1 } else { -1 },
        }
    }
    None
}
