//! The paper's metrics (eq. 22) and the plain figures a user wants next to them.

use serde::Serialize;

use crate::control::{Limits, Violations};
use crate::model::{Control, State, planar_distance, state_error};

/// Position error below which (and heading error below [`REACH_HEADING_RAD`]) the robot counts as
/// on the path.
pub const REACH_POS_M: f64 = 0.05;
/// Heading error threshold of the reach step.
pub const REACH_HEADING_RAD: f64 = 0.05;
/// Tolerance of the constraint-violation count.
pub const VIOLATION_TOL: f64 = 1e-9;
/// Default bound of the bounded-error criterion, m: the planar error must stay within it over the
/// tail of the run. The reach criterion asks for convergence; this one asks only that the error
/// stays low, which is what the paper claims of its RL agent ("low but does not converge to zero").
pub const BOUNDED_WITHIN_M: f64 = 0.5;
/// Share of the run the bounded-error criterion and the tail error look at: its last 75 %.
pub const TAIL_SHARE: f64 = 0.75;

/// One control step as logged: the command of step k and the pose it led to, against `P_{k+1}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepRecord {
    /// Step index k.
    pub k: usize,
    /// True pose after the step, `q_{k+1}`.
    pub q: [f64; 4],
    /// Reference the step aimed at, `P_{k+1}`.
    pub p: [f64; 4],
    /// Applied command `u_k`.
    pub u: [f64; 4],
    /// Controller slack (its wish minus its command).
    pub slack: [f64; 4],
    /// Compute time of the step, ns.
    pub compute_ns: u64,
    /// The controller used its fallback.
    pub fallback: bool,
}

impl StepRecord {
    /// Planar position error, m.
    pub fn pos_err(&self) -> f64 {
        planar_distance(&State::from(self.p), &State::from(self.q))
    }

    /// Wrapped heading error, rad.
    pub fn heading_err(&self) -> f64 {
        state_error(&State::from(self.p), &State::from(self.q))[0]
    }

    /// `d_theta^2 + d_s^2` of eq. 12 (with z).
    pub fn eq12_sq(&self) -> f64 {
        let e = state_error(&State::from(self.p), &State::from(self.q));
        e.norm_squared()
    }
}

/// Compute-time percentiles, ns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Maximum.
    pub max: u64,
}

/// The figures of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Steps `K`.
    #[serde(rename = "K")]
    pub k: usize,
    /// Control effort, eq. 22: `(1/K) sqrt(sum ||u||^2)`.
    #[serde(rename = "Pi")]
    pub pi: f64,
    /// Deviation, eq. 22: `(1/K) sqrt(sum d_theta^2 + d_s^2)`.
    #[serde(rename = "Xi")]
    pub xi: f64,
    /// Real-time factor, eq. 22: mean compute time / Ts.
    pub psi: f64,
    /// RMS planar position error, m.
    pub rms_pos_err_m: f64,
    /// RMS wrapped heading error, rad.
    pub rms_heading_err_rad: f64,
    /// Maximum planar position error after the reach step (over the whole run when never reached), m.
    pub max_pos_err_after_reach_m: f64,
    /// Planar position error at the last step, m.
    pub final_pos_err_m: f64,
    /// First step after which position error < 0.05 m and heading error < 0.05 rad to the end.
    pub reach_step: Option<usize>,
    /// Median planar position error over the last 75 % of the run ([`tail`]), m.
    pub tail_pos_err_m: f64,
    /// Largest planar position error over the last 75 % of the run, m.
    pub tail_max_pos_err_m: f64,
    /// The planar error stays within `bounded_within_m` over the last 75 % of the run.
    pub bounded: bool,
    /// The bound `bounded` was judged against, m ([`BOUNDED_WITHIN_M`] unless chosen).
    pub bounded_within_m: f64,
    /// Compute time per step.
    pub step_time_ns: Timing,
    /// Largest |u| per axis.
    pub max_abs_u: [f64; 4],
    /// Largest |u_k - u_{k-1}| / Ts per axis.
    pub max_abs_accel: [f64; 4],
    /// Axis-steps outside the velocity box plus axis-steps outside the rate box (tol 1e-9).
    pub constraint_violations: u64,
    /// The two kinds separately.
    pub violations: Violations,
    /// Steps where the controller fell back to its safe command.
    pub fallbacks: u64,
}

/// Percentile by nearest rank of an already sorted slice.
pub fn percentile_sorted(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Computes every metric of a run from its log. `u_start` is the command before the first step.
pub fn compute(log: &[StepRecord], limits: &Limits, ts: f64, u_start: Control) -> Metrics {
    let k = log.len();
    let kf = k.max(1) as f64;
    let sum_u2: f64 = log.iter().map(|r| Control::from(r.u).norm_squared()).sum();
    let sum_e2: f64 = log.iter().map(StepRecord::eq12_sq).sum();
    let mean_compute = log.iter().map(|r| r.compute_ns as f64).sum::<f64>() / kf * 1e-9;
    let rms = |f: &dyn Fn(&StepRecord) -> f64| (log.iter().map(|r| f(r).powi(2)).sum::<f64>() / kf).sqrt();

    let reach_step = reach_step(log);
    let after = reach_step.map_or(0, |s| s.saturating_sub(1));
    let max_after = log[after.min(k)..].iter().map(StepRecord::pos_err).fold(0.0, f64::max);

    let mut times: Vec<u64> = log.iter().map(|r| r.compute_ns).collect();
    times.sort_unstable();
    let mut tail_err: Vec<f64> = tail(log).iter().map(StepRecord::pos_err).collect();
    tail_err.sort_by(f64::total_cmp);
    let tail_max = tail_err.last().copied().unwrap_or(f64::NAN);

    let (mut max_u, mut max_a, mut violations) = ([0.0f64; 4], [0.0f64; 4], Violations::default());
    let mut prev = u_start;
    for r in log {
        let u = Control::from(r.u);
        for i in 0..4 {
            max_u[i] = max_u[i].max(u[i].abs());
            max_a[i] = max_a[i].max((u[i] - prev[i]).abs() / ts);
        }
        violations += limits.violations(&u, &prev, ts, VIOLATION_TOL);
        prev = u;
    }

    Metrics {
        k,
        pi: sum_u2.sqrt() / kf,
        xi: sum_e2.sqrt() / kf,
        psi: mean_compute / ts,
        rms_pos_err_m: rms(&StepRecord::pos_err),
        rms_heading_err_rad: rms(&StepRecord::heading_err),
        max_pos_err_after_reach_m: max_after,
        final_pos_err_m: log.last().map_or(f64::NAN, StepRecord::pos_err),
        reach_step,
        tail_pos_err_m: median_sorted(&tail_err),
        tail_max_pos_err_m: tail_max,
        bounded: is_bounded(tail_max, BOUNDED_WITHIN_M),
        bounded_within_m: BOUNDED_WITHIN_M,
        step_time_ns: Timing {
            p50: percentile_sorted(&times, 50.0),
            p99: percentile_sorted(&times, 99.0),
            max: times.last().copied().unwrap_or(0),
        },
        max_abs_u: max_u,
        max_abs_accel: max_a,
        constraint_violations: violations.velocity + violations.rate,
        violations,
        fallbacks: log.iter().filter(|r| r.fallback).count() as u64,
    }
}

impl Metrics {
    /// Judges the bounded-error criterion against `within_m` instead of the default bound.
    pub fn judge_bounded(&mut self, within_m: f64) {
        self.bounded = is_bounded(self.tail_max_pos_err_m, within_m);
        self.bounded_within_m = within_m;
    }
}

/// True when a run's largest tail error is within `within_m` (false for an empty run).
fn is_bounded(tail_max: f64, within_m: f64) -> bool {
    tail_max <= within_m
}

/// The last [`TAIL_SHARE`] of a run's steps: what remains once the approach from the start is over.
pub fn tail(log: &[StepRecord]) -> &[StepRecord] {
    let skip = ((1.0 - TAIL_SHARE) * log.len() as f64).floor() as usize;
    &log[skip.min(log.len())..]
}

/// Median by nearest rank (as [`percentile_sorted`]) of an already sorted slice; NaN when empty.
fn median_sorted(sorted: &[f64]) -> f64 {
    if sorted.is_empty() { f64::NAN } else { sorted[sorted.len().div_ceil(2) - 1] }
}

/// 1-based step count after which the errors stay below the thresholds, or `None`.
pub fn reach_step(log: &[StepRecord]) -> Option<usize> {
    let on_path = |r: &StepRecord| r.pos_err() < REACH_POS_M && r.heading_err().abs() < REACH_HEADING_RAD;
    let last_off = log.iter().rposition(|r| !on_path(r));
    match last_off {
        None if log.is_empty() => None,
        None => Some(1),
        Some(i) if i + 1 == log.len() => None,
        Some(i) => Some(i + 2),
    }
}

/// Running values of Pi, Xi and psi after each step (the curves of the paper's Figs. 2-4).
pub fn running(log: &[StepRecord], ts: f64) -> Vec<[f64; 3]> {
    let (mut su, mut se, mut st) = (0.0, 0.0, 0.0);
    log.iter()
        .enumerate()
        .map(|(i, r)| {
            let n = (i + 1) as f64;
            su += Control::from(r.u).norm_squared();
            se += r.eq12_sq();
            st += r.compute_ns as f64 * 1e-9;
            [su.sqrt() / n, se.sqrt() / n, st / n / ts]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(k: usize, q: [f64; 4], p: [f64; 4], u: [f64; 4], ns: u64) -> StepRecord {
        StepRecord { k, q, p, u, slack: [0.0; 4], compute_ns: ns, fallback: false }
    }

    #[test]
    fn eq22_on_a_hand_computed_case() {
        // Two steps: errors (0.1 rad, 0.3 m, 0.4 m, 0) then zero; commands (0,1,0,0) and (0,1,1,0)... but
        // the rate limit allows only 0.5 per step, so the second step violates it once.
        let log = [
            rec(0, [0.0, 0.0, 0.0, 0.0], [0.1, 0.3, 0.4, 0.0], [0.0, 0.5, 0.0, 0.0], 1000),
            rec(1, [0.0, 1.0, 1.0, 0.0], [0.0, 1.0, 1.0, 0.0], [0.0, 0.5, 1.0, 0.0], 3000),
        ];
        let limits = Limits { velocity_max: [1.0; 4], accel_max: [5.0; 4] };
        let m = compute(&log, &limits, 0.1, Control::zeros());
        assert_eq!(m.k, 2);
        // Pi = sqrt(0.25 + 0.25 + 1) / 2
        assert!((m.pi - 1.5f64.sqrt() / 2.0).abs() < 1e-12);
        // Xi = sqrt(0.01 + 0.09 + 0.16) / 2
        assert!((m.xi - 0.26f64.sqrt() / 2.0).abs() < 1e-12);
        // psi = 2000 ns / 0.1 s
        assert!((m.psi - 2e-5).abs() < 1e-15);
        assert!((m.rms_pos_err_m - (0.25f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!(m.reach_step, Some(2));
        assert_eq!(m.final_pos_err_m, 0.0);
        assert_eq!(m.violations, Violations { velocity: 0, rate: 1 });
        assert_eq!(m.constraint_violations, 1);
        assert_eq!(m.max_abs_u, [0.0, 0.5, 1.0, 0.0]);
        assert!((m.max_abs_accel[1] - 5.0).abs() < 1e-12 && (m.max_abs_accel[2] - 10.0).abs() < 1e-12);
        assert_eq!(m.step_time_ns, Timing { p50: 1000, p99: 3000, max: 3000 });
    }

    #[test]
    fn reach_step_requires_staying_on_the_path() {
        let on = rec(0, [0.0; 4], [0.0; 4], [0.0; 4], 0);
        let off = rec(0, [0.0; 4], [0.0, 1.0, 0.0, 0.0], [0.0; 4], 0);
        let head = rec(0, [0.0; 4], [0.06, 0.0, 0.0, 0.0], [0.0; 4], 0);
        assert_eq!(reach_step(&[off, on, on]), Some(2));
        assert_eq!(reach_step(&[on, off, on]), Some(3));
        assert_eq!(reach_step(&[on, on, off]), None);
        assert_eq!(reach_step(&[on, head, on]), Some(3));
        assert_eq!(reach_step(&[on]), Some(1));
        assert_eq!(reach_step(&[]), None);
    }

    #[test]
    fn the_bounded_criterion_looks_at_the_last_three_quarters() {
        // Eight steps: the first two far off (the approach), then errors 0.1 .. 0.6 m.
        let at = |k: usize, err: f64| rec(k, [0.0, err, 0.0, 0.0], [0.0; 4], [0.0; 4], 0);
        let mut log = vec![at(0, 3.0), at(1, 2.0)];
        log.extend((0..6).map(|i| at(i + 2, 0.1 * (i + 1) as f64)));
        let limits = Limits { velocity_max: [1.0; 4], accel_max: [5.0; 4] };
        let mut m = compute(&log, &limits, 0.1, Control::zeros());
        assert_eq!(tail(&log).len(), 6);
        assert!(
            (m.tail_max_pos_err_m - 0.6).abs() < 1e-12 && (m.tail_pos_err_m - 0.3).abs() < 1e-12,
            "{m:?}"
        );
        assert!(!m.bounded && m.bounded_within_m == BOUNDED_WITHIN_M, "0.6 m is beyond 0.5 m");
        m.judge_bounded(0.61);
        assert!(m.bounded && m.bounded_within_m == 0.61);
        // A third step off in the tail breaks it, whatever the rest does.
        log[3] = at(3, 5.0);
        assert!(!compute(&log, &limits, 0.1, Control::zeros()).bounded);
        let empty = compute(&[], &limits, 0.1, Control::zeros());
        assert!(!empty.bounded && empty.tail_pos_err_m.is_nan());
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(percentile_sorted(&v, 50.0), 50);
        assert_eq!(percentile_sorted(&v, 99.0), 99);
        assert_eq!(percentile_sorted(&[7], 99.0), 7);
    }

    #[test]
    fn running_metrics_end_at_the_totals() {
        let log = [
            rec(0, [0.0; 4], [0.0, 0.3, 0.4, 0.0], [0.0, 1.0, 0.0, 0.0], 100),
            rec(1, [0.0; 4], [0.0; 4], [0.0; 4], 300),
        ];
        let r = running(&log, 0.1);
        let m =
            compute(&log, &Limits { velocity_max: [9.0; 4], accel_max: [99.0; 4] }, 0.1, Control::zeros());
        assert!(
            (r[1][0] - m.pi).abs() < 1e-12
                && (r[1][1] - m.xi).abs() < 1e-12
                && (r[1][2] - m.psi).abs() < 1e-15
        );
    }
}
