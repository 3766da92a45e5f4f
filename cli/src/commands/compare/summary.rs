//! One controller's trials reduced to the figures `obqac compare` reports and prints as JSON.

use serde::Serialize;

use super::bounds::XiOverBound;
use obqac_core::analysis::metrics::{Metrics, Timing, percentile_sorted};
use obqac_core::analysis::summary::Summary;
use obqac_core::control::Violations;
use obqac_core::sim::RunResult;

/// One controller's results over all trials.
#[derive(Debug, Serialize)]
pub struct ControllerResult {
    /// Row label (as given on the command line).
    pub label: String,
    /// The controller's own name.
    pub controller: String,
    /// Statistics of every metric over the trials.
    pub summary: Summary,
    /// Compute time per step over all steps of all trials.
    pub step_time_ns: Timing,
    /// Axis-steps outside the velocity box and the rate box, summed over trials.
    pub violations: Violations,
    /// Trials with at least one violation.
    pub trials_with_violations: usize,
    /// Largest |u| per axis over all trials.
    pub max_abs_u: [f64; 4],
    /// Largest |du|/Ts per axis over all trials.
    pub max_abs_accel: [f64; 4],
    /// Fallback steps, summed over trials.
    pub fallbacks: u64,
    /// Wall time of this controller's trials, s.
    pub wall_s: f64,
    /// Every trial's metrics, in trial order.
    pub metrics: Vec<Metrics>,
    /// With `--bound`: each trial's `Xi` over that start's bound, and their statistics.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xi_over_bound: Option<XiOverBound>,
}

/// Reduces one controller's trials to its figures.
pub(super) fn summarise(label: &str, trials: &[RunResult], wall_s: f64) -> ControllerResult {
    let metrics: Vec<Metrics> = trials.iter().map(|t| t.metrics.clone()).collect();
    let mut times: Vec<u64> = trials.iter().flat_map(|t| t.log.iter().map(|r| r.compute_ns)).collect();
    times.sort_unstable();
    let (mut violations, mut max_u, mut max_a) = (Violations::default(), [0.0f64; 4], [0.0f64; 4]);
    for m in &metrics {
        violations += m.violations;
        for i in 0..4 {
            max_u[i] = max_u[i].max(m.max_abs_u[i]);
            max_a[i] = max_a[i].max(m.max_abs_accel[i]);
        }
    }
    ControllerResult {
        label: label.to_string(),
        controller: trials.first().map_or_else(String::new, |t| t.controller.clone()),
        summary: Summary::of(metrics.iter()),
        step_time_ns: Timing {
            p50: percentile_sorted(&times, 50.0),
            p99: percentile_sorted(&times, 99.0),
            max: times.last().copied().unwrap_or(0),
        },
        violations,
        trials_with_violations: metrics.iter().filter(|m| m.constraint_violations > 0).count(),
        max_abs_u: max_u,
        max_abs_accel: max_a,
        fallbacks: metrics.iter().map(|m| m.fallbacks).sum(),
        wall_s,
        metrics,
        xi_over_bound: None,
    }
}
