//! Monte Carlo trials in parallel: [`obqac_core::sim::run_trial`] on every core, in trial order,
//! with the same results as the core's sequential [`obqac_core::sim::run_trials`].

use obqac_core::control::Controller;
use obqac_core::sim::SimConfig;
use obqac_core::sim::run::{RunSetup, Start, Trials, run_trial};
use rayon::prelude::*;

/// Runs `n` trials in parallel; `make` builds a fresh controller per trial. `on_done` is called
/// after each trial (for a progress bar).
pub fn run_trials<F>(
    make: F,
    setup: &RunSetup<'_>,
    sim: &SimConfig,
    start: Start,
    n: usize,
    seed: u64,
    on_done: &(dyn Fn() + Sync),
) -> Trials
where
    F: Fn() -> Box<dyn Controller> + Sync,
{
    (0..n)
        .into_par_iter()
        .map(|i| {
            let r = run_trial(&make, setup, sim, start, seed, i);
            on_done();
            r
        })
        .collect()
}
