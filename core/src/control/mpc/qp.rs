//! The sparse QP of one SQP iteration of the (i)NMPC, in multiple-shooting form, solved by
//! Clarabel.
//!
//! Decision variables, stage by stage: `w = (u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N)`, where
//! `x_i = (theta, x, y, z[, zeta_along, zeta_cross])` is the predicted state (with the integral
//! states of the iNMPC). Absolute values, not deviations, so the cost is the same every
//! iteration: `sum_i u_i'R u_i + sum_{i<N} e_i'Q e_i + e_N'Qf e_N + sum_i zeta_i'Qi zeta_i` with
//! `e_i = x_i - r_i`. `P` is therefore constant and diagonal; only `q` (the reference), `A` (the
//! linearisation) and `b` (the measured state, the bounds) change.
//!
//! Constraints (`A w + s = b`):
//! - equalities, the dynamics of eq. 1 linearised about `(theta_bar_i, u_bar_i)`:
//!   `x_{i+1} = A_i x_i + B_i u_i + c_i` with `B_i = Ts F(theta_bar_i)`,
//!   `A_i = I + Ts dF/dtheta u_bar_i e_theta'`, `c_i = -Ts dF/dtheta u_bar_i theta_bar_i`
//!   (exact in `u` and in `x, y, z`; only the heading enters nonlinearly). `x_0` is the measured
//!   pose and `theta_bar_0 = theta_0`, so the first step is exact.
//!   Integral rows: `zeta_{i+1} = zeta_i + Ts M(theta_r,i+1) (p_{i+1} - r_{i+1})`, `M` the rotation
//!   into the reference's body frame (along-track, cross-track), linear since `theta_r` is data.
//! - inequalities: `u_0` in the admissible set of [`Limits::admissible`] (velocity box and rate
//!   box around the applied command); for `i >= 1` the velocity box and `|u_i - u_{i-1}| <= Ts A`.
//!
//! The sparsity pattern does not depend on the data (structural zeros are kept), so the solver is
//! built once and updated in place; the same `assemble` routine produces the pattern and, every
//! iteration, the values, which keeps the two in step by construction.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::control::limits::Bounds;
use crate::model::{Control, State};

/// Number of command variables per stage.
const NU: usize = 4;
/// Number of integral states of the iNMPC.
pub(crate) const NI: usize = 2;

/// The fixed dimensions and weights of the horizon QP.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct QpShape {
    /// Horizon `N >= 1`.
    pub horizon: usize,
    /// Stage weight diagonal on `(theta, x, y, z)`.
    pub q: [f64; 4],
    /// Terminal weight diagonal.
    pub qf: [f64; 4],
    /// Command weight diagonal.
    pub r: [f64; 4],
    /// Integral weight diagonal `(along, cross)`, when the model has integral states.
    pub qi: Option<[f64; NI]>,
}

impl QpShape {
    fn nx(&self) -> usize {
        4 + if self.qi.is_some() { NI } else { 0 }
    }
    fn nb(&self) -> usize {
        NU + self.nx()
    }
    fn n_vars(&self) -> usize {
        self.horizon * self.nb()
    }
    fn n_eq(&self) -> usize {
        self.horizon * self.nx()
    }
    fn n_ineq(&self) -> usize {
        8 + 16 * (self.horizon - 1)
    }
    /// Column of `u_i`.
    fn u_col(&self, i: usize) -> usize {
        i * self.nb()
    }
    /// Column of `x_i`, `i >= 1`.
    fn x_col(&self, i: usize) -> usize {
        (i - 1) * self.nb() + NU
    }
    /// First inequality row of stage `i`.
    fn ineq_row(&self, i: usize) -> usize {
        self.n_eq() + if i == 0 { 0 } else { 8 + 16 * (i - 1) }
    }
}

/// Everything that changes between QPs.
pub(crate) struct QpData<'a> {
    /// Measured pose `x_0`.
    pub x0: &'a State,
    /// Integral states at `k` (ignored without integral states).
    pub zeta0: [f64; NI],
    /// Linearisation headings `theta_bar_0 .. theta_bar_{N-1}` (`theta_bar_0 = x0.theta`).
    pub theta_bar: &'a [f64],
    /// Linearisation commands `u_bar_0 .. u_bar_{N-1}`.
    pub u_bar: &'a [Control],
    /// References `r_1 .. r_N`, headings already continuous with `x0`.
    pub refs: &'a [State],
    /// Admissible set of `u_0`.
    pub first: Bounds,
    /// Velocity box half-widths.
    pub vmax: Control,
    /// Rate box half-widths per step (`Ts A`).
    pub du_max: Control,
    /// Sampling period.
    pub ts: f64,
}

/// Receives the entries of `A` in a fixed order.
trait Sink {
    fn put(&mut self, row: usize, col: usize, val: f64);
}

/// Records the pattern.
struct Pattern(Vec<(usize, usize)>);
impl Sink for Pattern {
    fn put(&mut self, row: usize, col: usize, _val: f64) {
        self.0.push((row, col));
    }
}

/// Writes values into CSC order through the permutation found when the pattern was built.
struct Values<'a> {
    perm: &'a [usize],
    nzval: &'a mut [f64],
    next: usize,
}
impl Sink for Values<'_> {
    fn put(&mut self, _row: usize, _col: usize, val: f64) {
        self.nzval[self.perm[self.next]] = val;
        self.next += 1;
    }
}

/// `d(F(theta) u)/dtheta`, the x and y components (the others are zero).
fn df_dtheta(theta: f64, u: &Control) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    (-s * u[1] - c * u[2], c * u[1] - s * u[2])
}

/// Emits every entry of `A` (pattern and values alike) in one fixed order.
fn assemble(shape: &QpShape, d: &QpData<'_>, sink: &mut impl Sink) {
    let (nx, ts) = (shape.nx(), d.ts);
    for i in 0..shape.horizon {
        let e = i * nx;
        let (uc, xn) = (shape.u_col(i), shape.x_col(i + 1));
        for j in 0..nx {
            sink.put(e + j, xn + j, 1.0);
        }
        if i >= 1 {
            let xc = shape.x_col(i);
            let (gx, gy) = df_dtheta(d.theta_bar[i], &d.u_bar[i]);
            sink.put(e, xc, -1.0);
            sink.put(e + 1, xc, -ts * gx);
            sink.put(e + 2, xc, -ts * gy);
            for j in 1..4 {
                sink.put(e + j, xc + j, -1.0);
            }
            if nx > 4 {
                sink.put(e + 4, xc + 4, -1.0);
                sink.put(e + 5, xc + 5, -1.0);
            }
        }
        let (s, c) = d.theta_bar[i].sin_cos();
        sink.put(e, uc, -ts);
        sink.put(e + 1, uc + 1, -ts * c);
        sink.put(e + 2, uc + 1, -ts * s);
        sink.put(e + 1, uc + 2, ts * s);
        sink.put(e + 2, uc + 2, -ts * c);
        sink.put(e + 3, uc + 3, -ts);
        if nx > 4 {
            let (sr, cr) = d.refs[i][0].sin_cos();
            sink.put(e + 4, xn + 1, -ts * cr);
            sink.put(e + 4, xn + 2, -ts * sr);
            sink.put(e + 5, xn + 1, ts * sr);
            sink.put(e + 5, xn + 2, -ts * cr);
        }
        assemble_bounds(shape, i, sink);
    }
}

/// The inequality rows of stage `i`: box on `u_i`, and for `i >= 1` the rate box.
fn assemble_bounds(shape: &QpShape, i: usize, sink: &mut impl Sink) {
    let (m, uc) = (shape.ineq_row(i), shape.u_col(i));
    for j in 0..NU {
        sink.put(m + j, uc + j, 1.0);
        sink.put(m + 4 + j, uc + j, -1.0);
    }
    if i >= 1 {
        let up = shape.u_col(i - 1);
        for j in 0..NU {
            sink.put(m + 8 + j, uc + j, 1.0);
            sink.put(m + 8 + j, up + j, -1.0);
            sink.put(m + 12 + j, uc + j, -1.0);
            sink.put(m + 12 + j, up + j, 1.0);
        }
    }
}

/// The right-hand side `b`.
fn fill_b(shape: &QpShape, d: &QpData<'_>, b: &mut [f64]) {
    let (nx, ts) = (shape.nx(), d.ts);
    for i in 0..shape.horizon {
        let e = i * nx;
        if i == 0 {
            b[e..e + 4].copy_from_slice(d.x0.as_slice());
        } else {
            let (gx, gy) = df_dtheta(d.theta_bar[i], &d.u_bar[i]);
            let th = d.theta_bar[i];
            b[e..e + 4].copy_from_slice(&[0.0, -ts * gx * th, -ts * gy * th, 0.0]);
        }
        if nx > 4 {
            let r = &d.refs[i];
            let (sr, cr) = r[0].sin_cos();
            let z0 = if i == 0 { d.zeta0 } else { [0.0; NI] };
            b[e + 4] = z0[0] - ts * (cr * r[1] + sr * r[2]);
            b[e + 5] = z0[1] - ts * (-sr * r[1] + cr * r[2]);
        }
        let m = shape.ineq_row(i);
        let (lo, hi) = if i == 0 { (d.first.lo, d.first.hi) } else { (-d.vmax, d.vmax) };
        for j in 0..NU {
            b[m + j] = hi[j];
            b[m + 4 + j] = -lo[j];
            if i >= 1 {
                b[m + 8 + j] = d.du_max[j];
                b[m + 12 + j] = d.du_max[j];
            }
        }
    }
}

/// The linear cost term: `-2 W r_i` on the pose part of every `x_i`.
fn fill_q(shape: &QpShape, refs: &[State], q: &mut [f64]) {
    q.fill(0.0);
    for i in 1..=shape.horizon {
        let w = if i == shape.horizon { &shape.qf } else { &shape.q };
        let c = shape.x_col(i);
        for j in 0..4 {
            q[c + j] = -2.0 * w[j] * refs[i - 1][j];
        }
    }
}

/// The constant Hessian `2 blockdiag(R, Q|Qf, Qi)`, upper triangle (diagonal) in CSC.
fn hessian(shape: &QpShape) -> CscMatrix<f64> {
    let n = shape.n_vars();
    let mut diag = Vec::with_capacity(n);
    for i in 1..=shape.horizon {
        diag.extend(shape.r);
        diag.extend(if i == shape.horizon { shape.qf } else { shape.q });
        if let Some(qi) = shape.qi {
            diag.extend(qi);
        }
    }
    let nzval = diag.iter().map(|w| 2.0 * w).collect();
    CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), nzval)
}

/// Sorts a pattern into CSC; returns the matrix skeleton and the insertion-to-CSC permutation.
fn csc_pattern(rows: usize, cols: usize, pattern: &[(usize, usize)]) -> (CscMatrix<f64>, Vec<usize>) {
    let mut order: Vec<usize> = (0..pattern.len()).collect();
    order.sort_by_key(|&k| (pattern[k].1, pattern[k].0));
    let mut perm = vec![0; pattern.len()];
    let mut colptr = vec![0; cols + 1];
    let mut rowval = Vec::with_capacity(pattern.len());
    for (pos, &k) in order.iter().enumerate() {
        perm[k] = pos;
        rowval.push(pattern[k].0);
        colptr[pattern[k].1 + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(rows, cols, colptr, rowval, vec![0.0; pattern.len()]), perm)
}

/// Outcome of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct QpOutcome {
    /// Interior-point iterations.
    pub iterations: u32,
    /// True when Clarabel reported a (possibly reduced-accuracy) solution with finite values.
    pub solved: bool,
}

/// The horizon QP and its Clarabel solver, built once.
pub(crate) struct HorizonQp {
    shape: QpShape,
    solver: DefaultSolver<f64>,
    settings: DefaultSettings<f64>,
    perm: Vec<usize>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
}

/// Clarabel could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("clarabel set-up failed: {0}")]
pub struct SetupError(pub String);

impl HorizonQp {
    /// Builds the pattern and the solver with placeholder data of the right shape.
    pub(crate) fn new(shape: QpShape, qp_max_iter: u32, time_limit_s: f64) -> Result<Self, SetupError> {
        let n = shape.horizon;
        let (x0, theta_bar, u_bar) = (State::zeros(), vec![0.0; n], vec![Control::zeros(); n]);
        let refs = vec![State::zeros(); n];
        let unit = Control::repeat(1.0);
        let data = QpData {
            x0: &x0,
            zeta0: [0.0; NI],
            theta_bar: &theta_bar,
            u_bar: &u_bar,
            refs: &refs,
            first: Bounds { lo: -unit, hi: unit },
            vmax: unit,
            du_max: unit,
            ts: 0.05,
        };
        let mut pattern = Pattern(Vec::new());
        assemble(&shape, &data, &mut pattern);
        let m = shape.n_eq() + shape.n_ineq();
        let (mut a, perm) = csc_pattern(m, shape.n_vars(), &pattern.0);
        assemble(&shape, &data, &mut Values { perm: &perm, nzval: &mut a.nzval, next: 0 });
        let mut b = vec![0.0; m];
        fill_b(&shape, &data, &mut b);
        let q = vec![0.0; shape.n_vars()];
        let cones =
            [SupportedConeT::ZeroConeT(shape.n_eq()), SupportedConeT::NonnegativeConeT(shape.n_ineq())];
        let settings = settings(qp_max_iter, time_limit_s)?;
        let solver = DefaultSolver::new(&hessian(&shape), &q, &a, &b, &cones, settings.clone())
            .map_err(|e| SetupError(e.to_string()))?;
        let nzval = a.nzval.clone();
        Ok(Self { shape, solver, settings, perm, nzval, b, q })
    }

    /// Sets the reference of the cost (once per control step).
    pub(crate) fn set_reference(&mut self, refs: &[State]) -> bool {
        fill_q(&self.shape, refs, &mut self.q);
        self.solver.update_q(&self.q).is_ok()
    }

    /// Updates the linearisation and bounds, then solves within `time_limit_s`.
    pub(crate) fn solve(&mut self, data: &QpData<'_>, time_limit_s: f64) -> QpOutcome {
        let failed = QpOutcome { iterations: 0, solved: false };
        assemble(&self.shape, data, &mut Values { perm: &self.perm, nzval: &mut self.nzval, next: 0 });
        fill_b(&self.shape, data, &mut self.b);
        if self.solver.update_A(&self.nzval).is_err() || self.solver.update_b(&self.b).is_err() {
            return failed;
        }
        if (time_limit_s - self.settings.time_limit).abs() > 1e-12 {
            self.settings.time_limit = time_limit_s.max(0.0);
            if self.solver.update_settings(self.settings.clone()).is_err() {
                return failed;
            }
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        let ok = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved)
            && sol.x.len() == self.shape.n_vars()
            && sol.x.iter().all(|v| v.is_finite());
        QpOutcome { iterations: sol.iterations, solved: ok }
    }

    /// The command `u_i` of the last solution.
    pub(crate) fn u(&self, i: usize) -> Control {
        let c = self.shape.u_col(i);
        Control::from_column_slice(&self.solver.solution.x[c..c + NU])
    }
}

/// Clarabel's settings. Iterative refinement is off: on this QP it changes no iterate measurably
/// (the termination test is on the true residuals either way) but cost 40 % of the time
/// (N = 20 RTI: 630 us per step with it, 360 us without, in the same closed loop).
fn settings(max_iter: u32, time_limit_s: f64) -> Result<DefaultSettings<f64>, SetupError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .iterative_refinement_enable(false)
        .presolve_enable(false)
        .max_iter(max_iter)
        .time_limit(time_limit_s)
        .tol_gap_abs(1e-8)
        .tol_gap_rel(1e-8)
        .tol_feas(1e-8)
        .build()
        .map_err(|e| SetupError(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(n: usize, integral: bool) -> QpShape {
        QpShape { horizon: n, q: [1.0; 4], qf: [2.0; 4], r: [0.1; 4], qi: integral.then_some([1.0; NI]) }
    }

    #[test]
    fn pattern_has_no_duplicates_and_fits_the_dimensions() {
        for integral in [false, true] {
            let s = shape(3, integral);
            let n = s.horizon;
            let (x0, tb, ub, refs) =
                (State::zeros(), vec![0.0; n], vec![Control::zeros(); n], vec![State::zeros(); n]);
            let unit = Control::repeat(1.0);
            let d = QpData {
                x0: &x0,
                zeta0: [0.0; NI],
                theta_bar: &tb,
                u_bar: &ub,
                refs: &refs,
                first: Bounds { lo: -unit, hi: unit },
                vmax: unit,
                du_max: unit,
                ts: 0.1,
            };
            let mut p = Pattern(Vec::new());
            assemble(&s, &d, &mut p);
            let mut sorted = p.0.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), p.0.len());
            let m = s.n_eq() + s.n_ineq();
            assert!(p.0.iter().all(|&(r, c)| r < m && c < s.n_vars()));
            // every row is used
            let rows: std::collections::BTreeSet<_> = p.0.iter().map(|e| e.0).collect();
            assert_eq!(rows.len(), m);
        }
    }
}
