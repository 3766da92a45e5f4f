//! `obqac compare --bound`: every start's whole-run bound, warm-started from the best controller
//! on that start, and each controller's `Xi / bound`.

use std::time::Instant;

use anyhow::Context;
use indicatif::ProgressBar;
use serde::Serialize;

use super::summary::ControllerResult;
use crate::commands::bound::{BoundTrial, bound_of_start, warm_start_run};
use obqac_core::analysis::bound::BoundParams;
use obqac_core::analysis::summary::{Stat, Summary};
use obqac_core::sim::{Experiment, RunResult};

/// A controller's distance from the bound, start by start (`obqac compare --bound`).
#[derive(Debug, Serialize)]
pub struct XiOverBound {
    /// `Xi / bound` per trial, in trial order.
    pub trials: Vec<f64>,
    /// Their mean, median, max, ...
    pub summary: Option<Stat>,
}

/// The `bound` row of `obqac compare --bound`.
#[derive(Debug, Serialize)]
pub struct CompareBound {
    /// The bound's metrics over the starts (its `Xi` is the bound).
    pub summary: Summary,
    /// Wall time of all the bounds, s.
    pub wall_s: f64,
    /// Every start's bound, as `obqac bound --json` prints it.
    pub trials: Vec<BoundTrial>,
}

/// Keeps, per trial, the better of the run kept so far and this controller's run, as
/// [`warm_start_run`] ranks them.
pub(super) fn keep_warm_starts(
    warm: &mut Vec<Option<(String, RunResult)>>,
    label: &str,
    trials: &[RunResult],
) {
    warm.resize_with(trials.len(), || None);
    for (kept, run) in warm.iter_mut().zip(trials) {
        let better = match kept {
            None => true,
            Some((l, r)) => {
                warm_start_run([(l.as_str(), &*r), (label, run)]).is_some_and(|(b, _)| b == label)
            }
        };
        if better {
            *kept = Some((label.to_string(), run.clone()));
        }
    }
}

/// Every start's bound, in parallel over the starts, from the runs [`keep_warm_starts`] kept.
pub(super) fn bounds(
    exp: &Experiment,
    warm: &[Option<(String, RunResult)>],
    results: &[ControllerResult],
    bounded_within_m: f64,
    bar: &ProgressBar,
) -> anyhow::Result<CompareBound> {
    use rayon::prelude::*;
    let t0 = Instant::now();
    let params = BoundParams::default();
    let trials: Vec<BoundTrial> = warm
        .par_iter()
        .enumerate()
        .map(|(i, w)| {
            let (label, run) = w.as_ref().context("no controller run to warm-start the bound")?;
            let xis = results.iter().map(|r| (r.label.as_str(), r.metrics[i].xi));
            let (mut record, _) = bound_of_start(exp, i, (label, run), xis, &params)?;
            record.bound.judge_bounded(bounded_within_m);
            bar.inc(1);
            Ok(record)
        })
        .collect::<anyhow::Result<_>>()?;
    let summary = Summary::of(trials.iter().map(|t| &t.bound));
    Ok(CompareBound { summary, wall_s: t0.elapsed().as_secs_f64(), trials })
}

/// Every controller's `Xi / bound`, trial by trial, and their statistics.
pub(super) fn set_ratios(results: &mut [ControllerResult], bound: &CompareBound) {
    for r in results {
        let trials: Vec<f64> = r.metrics.iter().zip(&bound.trials).map(|(m, b)| m.xi / b.bound.xi).collect();
        let summary = Stat::of(trials.iter().copied());
        r.xi_over_bound = Some(XiOverBound { trials, summary });
    }
}
