//! Statistics over Monte Carlo trials.

use serde::Serialize;

use super::metrics::{BOUNDED_WITHIN_M, Metrics};

/// Mean, spread and percentiles of one figure over trials.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
    /// Median.
    pub median: f64,
    /// 5th percentile (nearest rank).
    pub p5: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub n: usize,
}

impl Stat {
    /// Statistics of `values`, ignoring non-finite ones; `None` when none is finite.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var =
            if n > 1 { v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64 } else { 0.0 };
        let rank = |p: f64| v[(((p / 100.0) * n as f64).ceil() as usize).clamp(1, n) - 1];
        Some(Self {
            mean,
            std: var.sqrt(),
            median: rank(50.0),
            p5: rank(5.0),
            p95: rank(95.0),
            min: v[0],
            max: v[n - 1],
            n,
        })
    }
}

/// The figures of [`Metrics`] summarised over trials (JSON `summary`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Trials.
    pub trials: usize,
    /// Trials that reached the path.
    pub reached: usize,
    /// Trials whose planar error stayed within `bounded_within_m` over the last 75 % of the run.
    pub bounded: usize,
    /// The bound of `bounded`, m.
    pub bounded_within_m: f64,
    /// Control effort.
    #[serde(rename = "Pi")]
    pub pi: Option<Stat>,
    /// Deviation.
    #[serde(rename = "Xi")]
    pub xi: Option<Stat>,
    /// Real-time factor.
    pub psi: Option<Stat>,
    /// RMS position error.
    pub rms_pos_err_m: Option<Stat>,
    /// Maximum position error after the reach step.
    pub max_pos_err_after_reach_m: Option<Stat>,
    /// Final position error.
    pub final_pos_err_m: Option<Stat>,
    /// Reach step over the trials that reached.
    pub reach_step: Option<Stat>,
    /// Tail error (median planar error over the last 75 % of each run).
    pub tail_pos_err_m: Option<Stat>,
    /// Largest planar error over the last 75 % of each run.
    pub tail_max_pos_err_m: Option<Stat>,
    /// Median step time per trial.
    pub step_time_p50_ns: Option<Stat>,
    /// 99th-percentile step time per trial.
    pub step_time_p99_ns: Option<Stat>,
    /// Maximum step time per trial.
    pub step_time_max_ns: Option<Stat>,
    /// Constraint violations per trial.
    pub constraint_violations: Option<Stat>,
    /// Fallbacks per trial.
    pub fallbacks: Option<Stat>,
}

impl Summary {
    /// Summarises the metrics of several trials.
    pub fn of<'a>(metrics: impl IntoIterator<Item = &'a Metrics> + Clone) -> Self {
        let m: Vec<&Metrics> = metrics.into_iter().collect();
        let stat = |f: &dyn Fn(&Metrics) -> f64| Stat::of(m.iter().map(|x| f(x)));
        Self {
            trials: m.len(),
            reached: m.iter().filter(|x| x.reach_step.is_some()).count(),
            bounded: m.iter().filter(|x| x.bounded).count(),
            bounded_within_m: m.first().map_or(BOUNDED_WITHIN_M, |x| x.bounded_within_m),
            pi: stat(&|x| x.pi),
            xi: stat(&|x| x.xi),
            psi: stat(&|x| x.psi),
            rms_pos_err_m: stat(&|x| x.rms_pos_err_m),
            max_pos_err_after_reach_m: stat(&|x| x.max_pos_err_after_reach_m),
            final_pos_err_m: stat(&|x| x.final_pos_err_m),
            reach_step: stat(&|x| x.reach_step.map_or(f64::NAN, |s| s as f64)),
            tail_pos_err_m: stat(&|x| x.tail_pos_err_m),
            tail_max_pos_err_m: stat(&|x| x.tail_max_pos_err_m),
            step_time_p50_ns: stat(&|x| x.step_time_ns.p50 as f64),
            step_time_p99_ns: stat(&|x| x.step_time_ns.p99 as f64),
            step_time_max_ns: stat(&|x| x.step_time_ns.max as f64),
            constraint_violations: stat(&|x| x.constraint_violations as f64),
            fallbacks: stat(&|x| x.fallbacks as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_of_a_small_set() {
        let s = Stat::of([3.0, 1.0, 2.0, f64::NAN]).unwrap();
        assert_eq!((s.n, s.mean, s.median, s.min, s.max, s.p95), (3, 2.0, 2.0, 1.0, 3.0, 3.0));
        assert!((s.std - 1.0).abs() < 1e-12);
        assert!(Stat::of([f64::NAN]).is_none());
    }
}
