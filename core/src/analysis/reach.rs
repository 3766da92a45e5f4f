//! The convergence-time analysis of the paper's section III-E (eqs. 13-19): how many steps a robot
//! starting at rest, `d_s0` behind a reference moving at `v_r`, facing away from it, needs to turn
//! round (`N_U`), reach the reference speed (`N_Vr`), reach its top speed (`N_VM`) and close the
//! remaining gap at top speed (`N_t`). `N_reach = N_U + N_Vr + N_VM + N_t` (eq. 19).
//!
//! The formulas are kept as printed, including two slips of the paper that are not about units,
//! so that both unit systems evaluate the same algebra:
//! - eq. 14 solves `n(n+1)/2 = pi / (Ts^2 A_theta)` as `sqrt(1 + 8 pi / (Ts^2 A_theta)) / 2 - 1`;
//!   the exact root ends in `- 1/2`, half a step more, which is immaterial for an upper bound;
//! - eqs. 16-17 subtract the robot's own displacement `Ts (V_r + i Ts A)` from the gap without adding
//!   the reference's, so `N_t` can be negative (the paper says so).
//!
//! Only the linear axes that close a planar gap count: `A` and `V_M` are taken over x and y. The
//! z channel holds the body height, whose reference is constant, so it cannot help catch up; the
//! paper defines both over x, y, z, but its printed numbers also need x, y only (see [`Units`]).

use std::f64::consts::PI;
use std::fmt;

use crate::setup::LimitsConfig;

/// Which units the formulas are evaluated in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    /// Accelerations in rad/s^2 and m/s^2, as eqs. 13-19 are written; counts not rounded.
    #[default]
    Consistent,
    /// The paper's slip: per-step increments `Ts * A` (rad/s, m/s) are used where eqs. 14-18 ask
    /// for the accelerations `A_theta` and `A`, i.e. every acceleration is multiplied by `Ts` once
    /// more (the authors' code stores its limits that way: `dUconstraints = Ts .* [...]`). The three
    /// phase counts are then rounded up to whole steps before eqs. 18-19, which is the only rounding
    /// that gives the printed `N_VM = 1152` (the raw value is 1151.47).
    ///
    /// For the paper's inputs this reproduces `N_U = 178`, `N_Vr = 849` and `N_VM = 1152` exactly,
    /// but eq. 18 then gives `N_t = -531.6` and `N_reach = 1647.4`, not the printed -542 and 1637.
    /// No single consistent reading closes that gap of 10.4 steps: rounding the counts up, down,
    /// to nearest or not at all, sums over `1..N` or `0..N-1` or as integrals, a continued index in
    /// the second sum, `A` or `V_M` over x, y, z in any one term, `e_0 = sqrt(d_s0^2 + pi^2)` for
    /// `d_s0`, and one missing or extra `Ts` in any one term all stay between -564 and -519 or far
    /// off. Only an unrelated `V_M = sqrt(3)` m/s in the denominator of eq. 18 alone hits -542, which
    /// is a coincidence, not a reading. The printed `N_reach = 1637` is `178 + 849 + 1152 - 542`.
    /// The test `no_reading_in_the_searched_family_gives_the_printed_n_t` checks 36,864 of these
    /// readings.
    Paper,
}

/// The inputs of eqs. 13-19.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachInputs {
    /// Sampling period `Ts`, s.
    pub ts: f64,
    /// Angular acceleration limit `A_theta`, rad/s^2.
    pub a_theta: f64,
    /// Linear acceleration `A` (planar norm of the per-axis limits), m/s^2.
    pub a_lin: f64,
    /// Top speed `V_M` (planar norm of the per-axis velocity limits), m/s.
    pub v_max: f64,
    /// Reference speed `V_r`, m/s.
    pub v_r: f64,
    /// Initial distance `d_s0`, m.
    pub d_s0: f64,
    /// Angle turned before moving, rad (the paper's worst case, pi).
    pub turn: f64,
}

impl ReachInputs {
    /// The inputs for the given limits, period, reference speed and start distance, with the
    /// paper's worst-case turn of pi.
    pub fn from_limits(limits: &LimitsConfig, ts: f64, v_r: f64, d_s0: f64) -> Self {
        let planar = |v: &[f64; 4]| v[1].hypot(v[2]);
        Self {
            ts,
            a_theta: limits.accel_max[0],
            a_lin: planar(&limits.accel_max),
            v_max: planar(&limits.velocity_max),
            v_r,
            d_s0,
            turn: PI,
        }
    }

    /// The paper's simulated experiment (section IV-A).
    pub fn paper() -> Self {
        let limits = LimitsConfig {
            velocity_max: [5.0 * PI / 4.0, 1.25, 1.25, 1.25],
            accel_max: [PI / 2.0, 0.25, 0.25, 0.25],
        };
        Self::from_limits(&limits, 0.05, 0.75, 3.0)
    }
}

/// The step counts of eqs. 14-19.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReachReport {
    /// Units used.
    pub units: Units,
    /// The inputs.
    pub inputs: ReachInputs,
    /// Steps to turn (eq. 14).
    pub n_u: f64,
    /// Steps to reach the reference speed.
    pub n_vr: f64,
    /// Steps from the reference speed to the top speed.
    pub n_vm: f64,
    /// Steps at top speed to close the gap (eq. 18); negative when the gap closes earlier.
    pub n_t: f64,
    /// Total (eq. 19).
    pub n_reach: f64,
}

impl ReachReport {
    /// `N_reach * Ts`, s.
    pub fn t_reach_s(&self) -> f64 {
        self.n_reach * self.inputs.ts
    }
}

/// Evaluates eqs. 14-19. If the robot is not faster than the reference (`V_M <= V_r`) or a limit
/// is not positive, the gap never closes and the affected counts are infinite.
pub fn reach(inputs: &ReachInputs, units: Units) -> ReachReport {
    let ReachInputs { ts, a_theta, a_lin, v_max, v_r, d_s0, turn } = *inputs;
    // What the formulas use as "acceleration".
    let (a_theta, a) = match units {
        Units::Consistent => (a_theta, a_lin),
        Units::Paper => (a_theta * ts, a_lin * ts),
    };
    let whole = |n: f64| if units == Units::Paper { n.ceil() } else { n };
    // Eq. 14 as printed (generalised from pi to `turn`).
    let n_u = whole(((1.0 + 8.0 * turn / (ts * ts * a_theta)).sqrt() / 2.0 - 1.0).max(0.0));
    let n_vr = whole(v_r / (ts * a));
    let n_vm = if v_max > v_r { whole((v_max - v_r) / (ts * a)) } else { f64::INFINITY };
    // sum_{i=1}^{n} (v0 + sign * i Ts A) = n v0 + sign Ts A n(n+1)/2 (closed form, also for real n).
    let sum = |n: f64, sign: f64| n * v_r + sign * ts * a * n * (n + 1.0) / 2.0;
    // Eq. 18.
    let n_t = if n_vm.is_finite() {
        (d_s0 + n_u * ts * v_r + ts * sum(n_vr, -1.0) - ts * sum(n_vm, 1.0)) / (ts * v_max)
    } else {
        f64::INFINITY
    };
    let n_reach = n_u + n_vr + n_vm + n_t;
    let nan_to_inf = |x: f64| if x.is_nan() { f64::INFINITY } else { x };
    ReachReport {
        units,
        inputs: *inputs,
        n_u: nan_to_inf(n_u),
        n_vr: nan_to_inf(n_vr),
        n_vm: nan_to_inf(n_vm),
        n_t: nan_to_inf(n_t),
        n_reach: nan_to_inf(n_reach),
    }
}

impl fmt::Display for ReachReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let i = &self.inputs;
        let units = match self.units {
            Units::Consistent => "consistent units",
            Units::Paper => "paper units (accelerations multiplied by Ts once more, counts rounded up)",
        };
        writeln!(f, "Convergence time, eqs. 13-19, {units}")?;
        writeln!(
            f,
            "  Ts = {} s, A_theta = {:.4} rad/s^2, A = {:.4} m/s^2, V_M = {:.4} m/s, V_r = {} m/s, d_s0 = {} m",
            i.ts, i.a_theta, i.a_lin, i.v_max, i.v_r, i.d_s0
        )?;
        writeln!(f, "  {:<8} {:>10} {:>10}", "count", "steps", "seconds")?;
        let rows = [
            ("N_U", self.n_u),
            ("N_Vr", self.n_vr),
            ("N_VM", self.n_vm),
            ("N_t", self.n_t),
            ("N_reach", self.n_reach),
        ];
        for (name, n) in rows {
            writeln!(f, "  {name:<8} {n:>10.1} {:>10.2}", n * i.ts)?;
        }
        if self.units == Units::Paper {
            writeln!(
                f,
                "  printed in the paper: N_U = 178, N_Vr = 849, N_VM = 1152, N_t = -542, N_reach = 1637;"
            )?;
            writeln!(
                f,
                "  its N_t = -542 follows from no consistent reading of eq. 18 (see analysis::reach::Units)"
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() < tol
    }

    #[test]
    fn consistent_units_on_the_paper_inputs() {
        // Ts = 0.05, A_theta = pi/2, A = 0.25 sqrt2 = 0.353553, V_M = 1.25 sqrt2 = 1.767767,
        // V_r = 0.75, d_s0 = 3; Ts A = 0.0176777.
        let r = reach(&ReachInputs::paper(), Units::Consistent);
        // N_U = sqrt(1 + 8 pi / (0.0025 pi/2)) / 2 - 1 = sqrt(6401) / 2 - 1 = 39.0031
        assert!(close(r.n_u, 39.0031, 1e-3), "{}", r.n_u);
        // N_Vr = 0.75 / 0.0176777 = 42.4264
        assert!(close(r.n_vr, 42.4264, 1e-3), "{}", r.n_vr);
        // N_VM = (1.767767 - 0.75) / 0.0176777 = 57.5736
        assert!(close(r.n_vm, 57.5736, 1e-3), "{}", r.n_vm);
        // sums: 42.4264*0.75 - 0.0176777*42.4264*43.4264/2 = 31.8198 - 16.2850 = 15.5348;
        //       57.5736*0.75 + 0.0176777*57.5736*58.5736/2 = 43.1802 + 29.8071 = 72.9873;
        // N_t = (3 + 39.0031*0.0375 + 0.05*15.5348 - 0.05*72.9873) / (0.05*1.767767)
        //     = (3 + 1.46262 + 0.77674 - 3.64937) / 0.0883883 = 1.58999 / 0.0883883 = 17.9887
        assert!(close(r.n_t, 17.9887, 1e-3), "{}", r.n_t);
        // N_reach = 39.0031 + 42.4264 + 57.5736 + 17.9887 = 156.992 steps = 7.85 s
        assert!(close(r.n_reach, 156.992, 2e-3), "{}", r.n_reach);
        assert!(close(r.t_reach_s(), 7.8496, 1e-3));
    }

    #[test]
    fn paper_units_reproduce_the_printed_phase_counts() {
        let r = reach(&ReachInputs::paper(), Units::Paper);
        // Ts^3 A_theta = 1.9635e-4: sqrt(1 + 128000)/2 - 1 = 177.886 -> 178;
        // Ts^2 A = 8.83883e-4: 0.75 / 8.83883e-4 = 848.528 -> 849; 1.017767 / 8.83883e-4 = 1151.47 -> 1152.
        assert_eq!((r.n_u, r.n_vr, r.n_vm), (178.0, 849.0, 1152.0));
        // Eq. 18 with those: sums 849*0.75 - 8.83883e-4*849*850/2 = 636.75 - 318.93 = 317.82 and
        // 1152*0.75 + 8.83883e-4*1152*1153/2 = 864 + 586.99 = 1450.99;
        // N_t = (3 + 6.675 + 15.891 - 72.550) / 0.0883883 = -531.57, not the paper's -542.
        assert!(close(r.n_t, -531.57, 0.02), "{}", r.n_t);
        assert!(close(r.n_reach, 2179.0 + r.n_t, 1e-9));
        // The printed N_reach = 1637 is the printed counts' sum: 178 + 849 + 1152 - 542.
        assert_eq!(178 + 849 + 1152 - 542, 1637);
    }

    /// The claim of [`Units::Paper`], checked: over a family of readings of eqs. 14-18 with the
    /// slip (the rounding of each count and of each sum's bound chosen independently, three closed
    /// forms of each sum, `d_s0` or `e_0`, `V_M` over x, y or x, y, z in the denominator), no
    /// reading comes within one step of the printed `N_t = -542`.
    #[test]
    fn no_reading_in_the_searched_family_gives_the_printed_n_t() {
        let (ts, pi) = (0.05, PI);
        let a = 0.25 * 2f64.sqrt() * ts; // the slip
        let raw = [
            (1.0 + 8.0 * pi / (ts * ts * pi / 2.0 * ts)).sqrt() / 2.0 - 1.0,
            0.75 / (ts * a),
            (1.25 * 2f64.sqrt() - 0.75) / (ts * a),
        ];
        let rounding: [fn(f64) -> f64; 4] = [|x| x, f64::ceil, f64::floor, f64::round];
        let forms: [fn(f64) -> f64; 3] = [|n| n * (n + 1.0) / 2.0, |n| n * (n - 1.0) / 2.0, |n| n * n / 2.0];
        let mut nearest = f64::INFINITY;
        // one rounding for N_U, and one each for the linear and the quadratic part of both sums
        for code in 0..4usize.pow(5) {
            let r = |i: usize| rounding[(code >> (2 * i)) & 3];
            for (f1, f2) in forms.iter().flat_map(|&f| forms.iter().map(move |&g| (f, g))) {
                for d0 in [3.0, (9.0 + pi * pi).sqrt()] {
                    for vm in [1.25 * 2f64.sqrt(), 1.25 * 3f64.sqrt()] {
                        let num = d0
                            + r(0)(raw[0]) * ts * 0.75
                            + ts * (r(1)(raw[1]) * 0.75 - ts * a * f1(r(2)(raw[1])))
                            - ts * (r(3)(raw[2]) * 0.75 + ts * a * f2(r(4)(raw[2])));
                        nearest = nearest.min((num / (ts * vm) + 542.0).abs());
                    }
                }
            }
        }
        assert!(nearest > 1.0, "a reading gives N_t within {nearest} of -542");
    }

    #[test]
    fn counts_shrink_with_stronger_limits_and_never_close_a_gap_when_too_slow() {
        let base = ReachInputs::paper();
        let stronger = ReachInputs { a_lin: 2.0 * base.a_lin, a_theta: 2.0 * base.a_theta, ..base };
        let (a, b) = (reach(&base, Units::Consistent), reach(&stronger, Units::Consistent));
        assert!(b.n_u < a.n_u && b.n_vr < a.n_vr && b.n_vm < a.n_vm);
        let slow = ReachInputs { v_max: 0.5, ..base };
        let r = reach(&slow, Units::Consistent);
        assert!(r.n_reach.is_infinite() && r.n_t.is_infinite());
    }

    #[test]
    fn from_limits_uses_planar_norms_and_display_prints_every_count() {
        let r = reach(&ReachInputs::paper(), Units::Paper);
        assert!(close(r.inputs.a_lin, 0.25 * 2f64.sqrt(), 1e-12));
        assert!(close(r.inputs.v_max, 1.25 * 2f64.sqrt(), 1e-12));
        let s = r.to_string();
        for needle in
            ["N_U", "N_Vr", "N_VM", "N_t", "N_reach", "178.0", "849.0", "1152.0", "paper units", "-542"]
        {
            assert!(s.contains(needle), "{needle} missing in\n{s}");
        }
    }
}
