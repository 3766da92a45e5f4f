//! Property tests of the single-step QP: the clamp is the exact answer for a diagonal `W`, and
//! Clarabel (with its active-set polish) must agree with it; for a coupled `W` Clarabel must stay
//! feasible and never lose to the clamp in cost.

use nalgebra::{Matrix4, Vector4};
use obqac_core::control::qp::{ClarabelQp, QpSolver, cost};
use obqac_core::control::{Bounds, Limits};
use obqac_core::model::Control;
use proptest::prelude::*;

const CASES: u32 = 10_000;

fn vec4(range: std::ops::Range<f64>) -> impl Strategy<Value = Control> {
    prop::array::uniform4(range).prop_map(Vector4::from)
}

/// One interval per axis: random, a single point, or wide; `lo <= hi` always.
fn interval() -> impl Strategy<Value = (f64, f64)> {
    prop_oneof![
        4 => (-5.0..5.0f64, -5.0..5.0f64).prop_map(|(a, b)| (a.min(b), a.max(b))),
        1 => (-5.0..5.0f64).prop_map(|a| (a, a)),
        1 => (-5.0..5.0f64, 0.0..1e-7f64).prop_map(|(a, w)| (a, a + w)),
        1 => (-100.0..0.0f64, 0.0..100.0f64),
    ]
}

fn random_bounds() -> impl Strategy<Value = Bounds> {
    prop::array::uniform4(interval())
        .prop_map(|iv| Bounds { lo: Vector4::from_fn(|i, _| iv[i].0), hi: Vector4::from_fn(|i, _| iv[i].1) })
}

/// Bounds as the controller builds them: random limits, period and previous command (sometimes
/// outside the velocity box, which pins the axis).
fn admissible_bounds() -> impl Strategy<Value = Bounds> {
    (prop::array::uniform4(0.05..3.0f64), prop::array::uniform4(0.05..5.0f64), 0.005..0.2f64, vec4(-4.0..4.0))
        .prop_map(|(velocity_max, accel_max, ts, u_prev)| {
            Limits { velocity_max, accel_max }.admissible(&u_prev, ts)
        })
}

fn any_bounds() -> impl Strategy<Value = Bounds> {
    prop_oneof![random_bounds(), admissible_bounds()]
}

/// `b`: anywhere, or exactly on a bound of the chosen axis set (the degenerate active-set case).
fn b_and_bounds() -> impl Strategy<Value = (Control, Bounds)> {
    (any_bounds(), vec4(-20.0..20.0), prop::array::uniform4(0u8..4)).prop_map(|(bounds, b, pick)| {
        let b = Vector4::from_fn(|i, _| match pick[i] {
            0 => bounds.lo[i],
            1 => bounds.hi[i],
            _ => b[i],
        });
        (b, bounds)
    })
}

fn diagonal_w() -> impl Strategy<Value = Matrix4<f64>> {
    prop::array::uniform4(prop_oneof![0.01..100.0f64, 1e-3..1e3f64])
        .prop_map(|d| Matrix4::from_diagonal(&Vector4::from(d)))
}

/// `L L^T + eps I` with a random lower-triangular `L`: symmetric positive definite, coupled.
fn spd_w() -> impl Strategy<Value = Matrix4<f64>> {
    (prop::array::uniform16(-2.0..2.0f64), 1e-3..1.0f64).prop_map(|(l, eps)| {
        let l = Matrix4::from_fn(|i, j| if j <= i { l[4 * i + j] } else { 0.0 });
        let w = l * l.transpose() + Matrix4::identity() * eps;
        (w + w.transpose()) * 0.5
    })
}

fn clarabel(w: Matrix4<f64>) -> QpSolver {
    QpSolver::Clarabel(Box::new(ClarabelQp::new(w).expect("SPD by construction")))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn clarabel_agrees_with_the_clamp_for_diagonal_w(w in diagonal_w(), (b, bounds) in b_and_bounds()) {
        let exact = QpSolver::Clamp.solve(&b, &bounds);
        let sol = clarabel(w).solve(&b, &bounds);
        prop_assert!(sol.solved, "Clarabel failed: w {w} b {b} bounds {bounds:?}");
        let err = (sol.u - exact.u).amax();
        prop_assert!(err <= 1e-6, "|clarabel - clamp| = {err:e}: w {w} b {b} bounds {bounds:?} u {} clamp {}",
            sol.u, exact.u);
    }

    #[test]
    fn clarabel_is_feasible_and_never_worse_than_the_clamp_for_coupled_w(
        w in spd_w(), (b, bounds) in b_and_bounds()
    ) {
        let clamp = QpSolver::Clamp.solve(&b, &bounds).u;
        let sol = clarabel(w).solve(&b, &bounds);
        prop_assert!(bounds.contains(&sol.u, 1e-9), "infeasible {}: bounds {bounds:?}", sol.u);
        let (c_cl, c_clamp) = (cost(&w, &b, &sol.u), cost(&w, &b, &clamp));
        prop_assert!(c_cl <= c_clamp * (1.0 + 1e-9) + 1e-15,
            "clarabel cost {c_cl:e} > clamp cost {c_clamp:e} (solved {}): w {w} b {b} bounds {bounds:?}",
            sol.solved);
    }
}

#[test]
fn one_solver_object_serves_many_problems() {
    // The controller keeps one Clarabel object and only updates its data: answers must not depend
    // on what was solved before.
    let w = Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, 3.0, 4.0));
    let mut s = clarabel(w);
    let limits = Limits { velocity_max: [1.0; 4], accel_max: [2.0; 4] };
    let mut u_prev = Control::zeros();
    for k in 0..500 {
        let t = k as f64 * 0.1;
        let b = Control::new(3.0 * t.sin(), 2.0 * (0.7 * t).cos(), -t.sin(), 0.1);
        let bounds = limits.admissible(&u_prev, 0.05);
        let u = s.solve(&b, &bounds).u;
        assert!((u - bounds.clamp(&b)).amax() <= 1e-6, "step {k}");
        u_prev = u;
    }
}
