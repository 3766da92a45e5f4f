//! The baselines (NMPC, iNMPC, LTV LQR): convergence in the paper's scenario, hard constraints,
//! a brute-force cross-check of the QP assembly, a hand-computed Riccati case and the fallback.

use std::f64::consts::PI;

use obqac_core::config::ConfigFile;
use obqac_core::control::lqr::{Lqr, LqrConfig};
use obqac_core::control::mpc::{InmpcConfig, Mpc, NmpcConfig, Scheme};
use obqac_core::control::{Controller, ControllerSpec, Limits, ObqacGains, StepInput};
use obqac_core::model::{Control, State, step, wrap_angle};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::run::{RunResult, Start, run_once, trial_rng};
use obqac_core::sim::{Experiment, Scenario};
use obqac_core::time::FrozenClock;

/// A generous budget so that scheduler stalls on a loaded machine never trigger the fallback.
const CALM: &str = "[nmpc]\ntime_budget_s = 1.0\n[inmpc]\ntime_budget_s = 1.0\n";

fn experiment(scenario: Scenario, extra: &str) -> Experiment {
    let mut user = ConfigFile::parse(CALM, "calm.toml").unwrap();
    user.overlay(&ConfigFile::parse(extra, "test.toml").unwrap());
    Experiment::new(Some(scenario), &user).unwrap()
}

fn run(exp: &Experiment, kind: ControllerKind, horizon: Option<usize>, start: Start) -> RunResult {
    let setup = exp.run_setup();
    let spec = exp.spec(Some(kind), horizon).unwrap();
    let mut ctrl = spec.build(setup.limits, setup.ts).unwrap();
    let mut rng = trial_rng(7, 0);
    let q0 = start.pose(&exp.reference, &exp.sim, &mut rng);
    run_once(ctrl.as_mut(), &setup, q0, &mut rng)
}

/// 3 m east of `P_0`, facing 90 degrees off the path.
const START: Start = Start::Fixed { distance: 3.0, bearing: 0.0, dheading: PI / 2.0 };

/// Largest excess over the velocity box and over the rate box in a run (0 when inside).
fn worst_excess(r: &RunResult, limits: &Limits, ts: f64) -> f64 {
    let mut prev = Control::zeros();
    let mut worst = 0.0f64;
    for rec in &r.log {
        let u = Control::from(rec.u);
        for i in 0..4 {
            worst = worst.max(u[i].abs() - limits.velocity_max[i]);
            worst = worst.max((u[i] - prev[i]).abs() - limits.accel_max[i] * ts);
        }
        prev = u;
    }
    worst
}

fn assert_converged(r: &RunResult, within: usize) {
    let m = &r.metrics;
    let reach =
        m.reach_step.unwrap_or_else(|| panic!("{} never reached: final {}", r.controller, m.final_pos_err_m));
    assert!(reach < within, "{} reached at {reach}", r.controller);
    assert!(m.max_pos_err_after_reach_m < 0.05, "{}", r.controller);
    assert_eq!(m.fallbacks, 0, "{}", r.controller);
}

#[test]
fn nmpc_converges_from_a_fixed_start_within_the_limits() {
    let exp = experiment(Scenario::PaperSim, "");
    let r = run(&exp, ControllerKind::Nmpc, Some(10), START);
    assert_eq!(r.controller, "nmpc-10");
    assert_converged(&r, 600);
    assert_eq!(r.metrics.constraint_violations, 0);
    assert!(worst_excess(&r, &exp.run_setup().limits, exp.ts()) <= 1e-6);
}

#[test]
fn full_sqp_converges_too() {
    let exp = experiment(Scenario::FieldLemniscate, "[nmpc]\nscheme = \"sqp\"\n");
    let r = run(
        &exp,
        ControllerKind::Nmpc,
        Some(10),
        Start::Fixed { distance: 0.5, bearing: 1.0, dheading: 0.5 },
    );
    assert_converged(&r, 400);
    assert_eq!(r.metrics.constraint_violations, 0);
}

#[test]
fn inmpc_converges_from_a_fixed_start_within_the_limits() {
    // With the NMPC's weights the integral controller reaches the path like the NMPC does.
    let tuned =
        "[inmpc]\nq = [5.0, 10.0, 10.0, 0.001]\nqf = [5.0, 10.0, 10.0, 0.001]\nr = [0.1, 0.1, 0.1, 0.1]\n";
    let exp = experiment(Scenario::PaperSim, tuned);
    let r = run(&exp, ControllerKind::Inmpc, Some(10), START);
    assert_eq!(r.controller, "inmpc-10");
    assert_converged(&r, 1500);
    assert_eq!(r.metrics.constraint_violations, 0);
    assert!(worst_excess(&r, &exp.run_setup().limits, exp.ts()) <= 1e-6);
    // With the authors' weights (R = I on the absolute command) it settles into a lag band
    // instead: it approaches but does not stay within 5 cm at 0.75 m/s.
    let exp = experiment(Scenario::PaperSim, "");
    let r = run(&exp, ControllerKind::Inmpc, Some(10), START);
    assert!(r.metrics.final_pos_err_m < 0.2, "final {}", r.metrics.final_pos_err_m);
    assert!(r.metrics.rms_pos_err_m < 1.0);
    assert_eq!(r.metrics.constraint_violations, 0);
}

#[test]
fn lqr_converges_fast_and_its_violations_are_counted() {
    let exp = experiment(Scenario::PaperSim, "");
    let r = run(&exp, ControllerKind::Lqr, None, START);
    assert_converged(&r, 100);
    let m = &r.metrics;
    assert!(m.violations.rate > 0, "the unconstrained LQR breaks the acceleration limits");
    assert!(m.max_abs_accel[1] > 10.0 * 0.25, "worst v_x acceleration {}", m.max_abs_accel[1]);
}

#[test]
fn saturated_lqr_stays_within_the_limits_and_reaches_the_path() {
    let exp = experiment(Scenario::PaperSim, "[lqr]\nsaturate = true\n");
    let r = run(&exp, ControllerKind::Lqr, None, START);
    assert_eq!(r.controller, "lqr-sat");
    assert_eq!(r.metrics.constraint_violations, 0);
    assert!(worst_excess(&r, &exp.run_setup().limits, exp.ts()) <= 1e-6);
    assert!(r.metrics.reach_step.is_some(), "final {}", r.metrics.final_pos_err_m);
}

#[test]
fn hard_constraints_hold_from_random_starts_in_every_scenario() {
    for scenario in [Scenario::PaperSim, Scenario::FieldRectangle] {
        let exp = experiment(scenario, "[lqr]\nsaturate = true\n");
        let setup = exp.run_setup();
        for (kind, n) in [(ControllerKind::Nmpc, 4), (ControllerKind::Inmpc, 4), (ControllerKind::Lqr, 20)] {
            let spec = exp.spec(Some(kind), Some(n)).unwrap();
            for trial in 0..2 {
                let mut ctrl = spec.build(setup.limits, setup.ts).unwrap();
                let (mut q, mut u_prev) = (
                    Start::Random.pose(&exp.reference, &exp.sim, &mut trial_rng(3, trial)),
                    Control::zeros(),
                );
                for k in 0..300 {
                    let out = ctrl.step(&StepInput {
                        q,
                        reference: exp.reference.window(k, ctrl.preview()),
                        u_prev,
                        clock: &FrozenClock,
                        deadline: None,
                    });
                    for i in 0..4 {
                        assert!(out.u[i].abs() <= setup.limits.velocity_max[i] + 1e-6, "{kind:?} k {k}");
                        let du = (out.u[i] - u_prev[i]).abs();
                        assert!(du <= setup.limits.accel_max[i] * setup.ts + 1e-6, "{kind:?} k {k} axis {i}");
                    }
                    q = step(&q, &out.u, setup.ts);
                    u_prev = out.u;
                }
            }
        }
    }
}

/// Cost of the one-step problem: `(x1 - r)'Qf(x1 - r) + u'R u`, `x1 = q + Ts F(theta) u`.
fn one_step_cost(q: &State, r: &State, u: &Control, qf: &[f64; 4], rw: &[f64; 4], ts: f64) -> f64 {
    let mut e = step(q, u, ts) - r;
    e[0] = wrap_angle(e[0]);
    (0..4).map(|i| qf[i] * e[i] * e[i] + rw[i] * u[i] * u[i]).sum()
}

/// Minimises a function over a box by repeated grid refinement (exact enough for a convex quadratic).
fn grid_minimum(lo: Control, hi: Control, f: impl Fn(&Control) -> f64) -> (Control, f64) {
    const M: usize = 16;
    let (mut lo, mut hi) = (lo, hi);
    let mut best = (lo, f64::INFINITY);
    for _ in 0..6 {
        let h = (hi - lo) / M as f64;
        for a in 0..=M {
            for b in 0..=M {
                for c in 0..=M {
                    for d in 0..=M {
                        let u = lo
                            + Control::new(
                                a as f64 * h[0],
                                b as f64 * h[1],
                                c as f64 * h[2],
                                d as f64 * h[3],
                            );
                        let v = f(&u);
                        if v < best.1 {
                            best = (u, v);
                        }
                    }
                }
            }
        }
        let (l0, h0) = (lo, hi);
        lo = (best.0 - h * 2.0).zip_map(&l0, f64::max);
        hi = (best.0 + h * 2.0).zip_map(&h0, f64::min);
    }
    best
}

#[test]
fn nmpc_with_one_step_equals_the_brute_force_solution() {
    let limits = Limits { velocity_max: [1.0, 1.0, 0.6, 0.5], accel_max: [4.0, 4.0, 4.0, 4.0] };
    let ts = 0.05;
    // Unequal x/y weights and a skew heading couple v_x and v_y.
    let (qf, rw) = ([2.0, 10.0, 3.0, 1.0], [0.1, 0.3, 0.2, 0.5]);
    let q = State::new(0.7, 1.0, 2.0, 0.29);
    let u_prev = Control::new(0.3, 0.9, -0.5, 0.0);
    let p1 = State::new(0.72 + 2.0 * PI, 1.06, 2.02, 0.30); // heading continuous but 2 pi away: must be wrapped
    for scheme in [Scheme::Rti, Scheme::Sqp] {
        let cfg = NmpcConfig {
            horizon: 1,
            q: [0.0; 4],
            qf,
            r: rw,
            scheme,
            time_budget_s: 1.0,
            ..Default::default()
        };
        let mut mpc = Mpc::new(cfg.params(), ObqacGains::default(), limits, ts).unwrap();
        let out =
            mpc.step(&StepInput { q, reference: &[q, p1], u_prev, clock: &FrozenClock, deadline: None });
        assert!(!out.fallback);
        let b = limits.admissible(&u_prev, ts);
        let cost = |u: &Control| one_step_cost(&q, &p1, u, &qf, &rw, ts);
        let (u_grid, c_grid) = grid_minimum(b.lo, b.hi, cost);
        let c_mpc = cost(&out.u);
        assert!(c_mpc <= c_grid + 1e-9, "{scheme:?}: mpc {c_mpc} grid {c_grid}");
        assert!((out.u - u_grid).amax() < 1e-4, "{scheme:?}: mpc {:?} grid {:?}", out.u, u_grid);
        // The case exercises both active bounds and free axes.
        let at_bound =
            (0..4).filter(|&i| (out.u[i] - b.lo[i]).abs() < 1e-7 || (out.u[i] - b.hi[i]).abs() < 1e-7);
        assert!((1..4).contains(&at_bound.count()), "u {:?} bounds {b:?}", out.u);
    }
}

#[test]
fn lqr_gains_match_a_two_step_riccati_recursion_by_hand() {
    let ts = 0.1;
    let (q, qf, r) = ([1.0, 2.0, 3.0, 0.5], [4.0, 1.0, 2.0, 3.0], [0.5, 0.2, 1.0, 2.0]);
    let cfg = LqrConfig { horizon: 2, q, qf, r, saturate: false };
    let lqr = Lqr::new(cfg, Limits::default(), ts).unwrap();
    // A resting reference heading east: A = I, B = Ts I, so every axis is a scalar recursion:
    // P2 = qf, K1 = Ts P2 / (r + Ts^2 P2), P1 = q + P2 - Ts P2 K1, K0 = Ts P1 / (r + Ts^2 P1).
    let p = State::new(0.0, 1.0, 2.0, 0.29);
    let k0 = lqr.first_gain(&[p, p, p]).unwrap();
    for i in 0..4 {
        let k1 = ts * qf[i] / (r[i] + ts * ts * qf[i]);
        let p1 = q[i] + qf[i] - ts * qf[i] * k1;
        let expect = ts * p1 / (r[i] + ts * ts * p1);
        assert!((k0[(i, i)] - expect).abs() < 1e-12, "axis {i}: {} vs {expect}", k0[(i, i)]);
        for j in 0..4 {
            if j != i {
                assert!(k0[(i, j)].abs() < 1e-12);
            }
        }
    }
    // Facing north with equal x/y weights the position gain rotates into the body frame.
    let iso = LqrConfig {
        horizon: 2,
        q: [1.0, 2.0, 2.0, 1.0],
        qf: [1.0, 2.0, 2.0, 1.0],
        r: [0.5; 4],
        saturate: false,
    };
    let lqr = Lqr::new(iso, Limits::default(), ts).unwrap();
    let pn = State::new(PI / 2.0, 0.0, 0.0, 0.29);
    let k = lqr.first_gain(&[pn, pn, pn]).unwrap();
    let k1 = ts * 2.0 / (0.5 + ts * ts * 2.0);
    let p1 = 2.0 + 2.0 - ts * 2.0 * k1;
    let g = ts * p1 / (0.5 + ts * ts * p1);
    // v_x (forward = north) responds to the y error, v_y (left = west) to minus the x error.
    assert!((k[(1, 2)] - g).abs() < 1e-12 && (k[(2, 1)] + g).abs() < 1e-12, "{k}");
    assert!(k[(1, 1)].abs() < 1e-12 && k[(2, 2)].abs() < 1e-12);
    // Through the controller: error of 0.1 m east -> the command pushes west (left), by g * 0.1.
    let mut ctrl = Lqr::new(LqrConfig { horizon: 2, ..LqrConfig::default() }, Limits::default(), ts).unwrap();
    let out = ctrl.step(&StepInput {
        q: pn,
        reference: &[pn, pn, pn],
        u_prev: Control::zeros(),
        clock: &FrozenClock,
        deadline: None,
    });
    assert!(out.u.amax() < 1e-12);
    let mut lqr = Lqr::new(
        LqrConfig {
            horizon: 2,
            q: [1.0, 2.0, 2.0, 1.0],
            qf: [1.0, 2.0, 2.0, 1.0],
            r: [0.5; 4],
            saturate: false,
        },
        Limits::default(),
        ts,
    )
    .unwrap();
    let q_off = State::new(PI / 2.0, 0.1, 0.0, 0.29);
    let out = lqr.step(&StepInput {
        q: q_off,
        reference: &[pn, pn, pn],
        u_prev: Control::zeros(),
        clock: &FrozenClock,
        deadline: None,
    });
    assert!((out.u[2] - g * 0.1).abs() < 1e-12 && out.u[1].abs() < 1e-12, "{:?}", out.u);
}

#[test]
fn lqr_feed_forward_keeps_the_robot_on_a_moving_reference() {
    let ts = 0.05;
    let mut lqr = Lqr::new(LqrConfig::default(), Limits::default(), ts).unwrap();
    // A straight line north-east at 0.4 m/s, turning slowly.
    let refs: Vec<State> = (0..=20)
        .map(|i| {
            let th = 0.8 + 0.01 * i as f64;
            State::new(th, 0.02 * i as f64 * th.cos(), 0.02 * i as f64 * th.sin(), 0.29)
        })
        .collect();
    let out = lqr.step(&StepInput {
        q: refs[0],
        reference: &refs,
        u_prev: Control::zeros(),
        clock: &FrozenClock,
        deadline: None,
    });
    assert!((out.u - lqr.feed_forward(&refs[0], &refs[1])).amax() < 1e-12);
}

#[test]
fn an_impossible_time_budget_falls_back_to_obqac_and_is_counted() {
    let exp =
        experiment(Scenario::FieldCircle, "[nmpc]\ntime_budget_s = 1e-9\n[inmpc]\ntime_budget_s = 1e-9\n");
    for kind in [ControllerKind::Nmpc, ControllerKind::Inmpc] {
        let r = run(&exp, kind, Some(5), Start::Fixed { distance: 0.3, bearing: 0.0, dheading: 0.0 });
        assert_eq!(r.metrics.fallbacks as usize, r.metrics.k, "{kind:?}");
        assert_eq!(r.metrics.constraint_violations, 0);
        // Every command is OBQAC's: the run equals an OBQAC run.
        let o = run(
            &exp,
            ControllerKind::Obqac,
            None,
            Start::Fixed { distance: 0.3, bearing: 0.0, dheading: 0.0 },
        );
        assert_eq!(o.log.len(), r.log.len());
        for (a, b) in o.log.iter().zip(&r.log) {
            assert_eq!(a.u, b.u);
        }
    }
}

#[test]
fn non_finite_input_falls_back_without_panicking() {
    let limits = Limits::default();
    let p = State::new(0.0, 0.0, 0.0, 0.29);
    let mut ctrls: Vec<Box<dyn Controller>> = vec![
        Box::new(
            Mpc::new(
                NmpcConfig { horizon: 3, ..Default::default() }.params(),
                ObqacGains::default(),
                limits,
                0.05,
            )
            .unwrap(),
        ),
        Box::new(
            Mpc::new(
                InmpcConfig { horizon: 3, ..Default::default() }.params(),
                ObqacGains::default(),
                limits,
                0.05,
            )
            .unwrap(),
        ),
        Box::new(Lqr::new(LqrConfig { horizon: 3, ..Default::default() }, limits, 0.05).unwrap()),
    ];
    for c in &mut ctrls {
        let nan = State::new(f64::NAN, 0.0, 0.0, 0.0);
        for (q, refs) in [(nan, vec![p; 4]), (p, vec![nan; 4]), (p, vec![p]), (p, vec![])] {
            let out = c.step(&StepInput {
                q,
                reference: &refs,
                u_prev: Control::new(0.1, 0.2, 0.0, 0.0),
                clock: &FrozenClock,
                deadline: None,
            });
            assert!(out.u.iter().all(|v| v.is_finite()), "{}", c.name());
            if refs.len() > 1 {
                assert!(out.fallback, "{}", c.name());
            }
        }
        // And it still works afterwards.
        c.reset();
        let out = c.step(&StepInput {
            q: p,
            reference: &[p; 4],
            u_prev: Control::zeros(),
            clock: &FrozenClock,
            deadline: None,
        });
        assert!(!out.fallback && out.u.amax() < 1e-6, "{} {:?}", c.name(), out.u);
    }
}

#[test]
fn inmpc_integrates_the_along_and_cross_track_errors() {
    let ts = 0.05;
    let cfg = InmpcConfig { horizon: 2, time_budget_s: 1.0, ..Default::default() };
    let mut m = Mpc::new(cfg.params(), ObqacGains::default(), Limits::default(), ts).unwrap();
    // Reference heading north; the robot is 0.2 m ahead (north) and 0.1 m to the right (east).
    let p = State::new(PI / 2.0, 0.0, 0.0, 0.29);
    let q = State::new(PI / 2.0, 0.1, 0.2, 0.29);
    m.step(&StepInput {
        q,
        reference: &[p, p, p],
        u_prev: Control::zeros(),
        clock: &FrozenClock,
        deadline: None,
    });
    let [along, cross] = m.integral_state();
    assert!((along - ts * 0.2).abs() < 1e-12 && (cross - ts * -0.1).abs() < 1e-12, "{along} {cross}");
    m.reset();
    assert_eq!(m.integral_state(), [0.0, 0.0]);
}

#[test]
fn specs_from_the_factory_name_their_horizon() {
    let exp = experiment(Scenario::PaperSim, "");
    let names: Vec<String> =
        [(ControllerKind::Nmpc, Some(2)), (ControllerKind::Inmpc, None), (ControllerKind::Lqr, Some(7))]
            .iter()
            .map(|&(k, h)| {
                let spec: ControllerSpec = exp.spec(Some(k), h).unwrap();
                let c = spec.build(exp.run_setup().limits, exp.ts()).unwrap();
                assert_eq!(c.preview(), h.unwrap_or(20));
                c.name()
            })
            .collect();
    assert_eq!(names, ["nmpc-2", "inmpc-20", "lqr"]);
}

/// The NMPC's wall-time cap is measured on the caller's clock, never the system's: with a clock
/// that does not move it never falls back for time; with one that moves 30 ms per reading (past
/// the 25 ms cap after the first QP) it always does; a deadline already passed falls back before
/// any QP. Deterministic, whatever the machine's load.
#[test]
fn the_nmpc_time_cap_is_measured_on_the_callers_clock() {
    use obqac_core::time::ManualClock;
    use std::time::Duration;
    let limits = Limits::default();
    let ts = 0.05;
    let cfg = NmpcConfig { horizon: 5, time_budget_s: 0.025, ..Default::default() };
    let q = State::new(0.0, 0.0, 0.0, 0.29);
    let refs: Vec<State> = (0..6).map(|i| State::new(0.0, 0.02 * i as f64, 0.0, 0.29)).collect();
    let run = |clock: &dyn obqac_core::time::Clock, deadline: Option<Duration>| {
        let mut mpc = Mpc::new(cfg.params(), ObqacGains::default(), limits, ts).unwrap();
        mpc.step(&StepInput { q, reference: &refs, u_prev: Control::zeros(), clock, deadline })
    };
    assert!(!run(&FrozenClock, None).fallback, "a clock that does not move never runs out of time");
    let slow = ManualClock::stepping(Duration::from_millis(30));
    assert!(run(&slow, None).fallback, "30 ms per clock reading is past the 25 ms cap");
    let at_rest = ManualClock::new();
    at_rest.advance(Duration::from_secs(1));
    let out = run(&at_rest, Some(Duration::from_millis(500)));
    assert!(out.fallback && out.iterations == 0, "a passed deadline runs no QP: {out:?}");
    assert!(!run(&at_rest, Some(Duration::from_secs(2))).fallback, "a deadline ahead leaves the cap");
}
