//! `obqac compare --start-distance D1,D2,...`: where each controller stops reaching the path. For
//! every distance the robot starts `D` metres from `P_0` at a random bearing with a random heading
//! (`[sim] start = "ring"`), the same starts for every controller.
//!
//! Success is judged on the position only (the RL agent holds its heading, so the table's
//! position-and-heading reach never holds for it): the planar error stays within
//! [`ON_PATH_M`] over the last quarter of the run.

use indicatif::ProgressBar;
use serde::Serialize;

use crate::trials::run_trials;
use obqac_core::config::ConfigFile;
use obqac_core::control::ControllerSpec;
use obqac_core::sim::run::Start;
use obqac_core::sim::{Experiment, RunResult};

/// A run ends on the path when its planar error stays within this over its last quarter, m.
pub const ON_PATH_M: f64 = 0.1;

/// Success rate of every controller at one start distance.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    /// Start distance from `P_0`, m.
    pub start_distance_m: f64,
    /// `(label, trials on the path at the end, trials)` per controller.
    pub on_path: Vec<(String, usize, usize)>,
}

/// True without a sweep (the JSON then has no `start_distance_sweep`).
pub fn no_rows(rows: &&[SweepRow]) -> bool {
    rows.is_empty()
}

/// True when `run` ends on the path.
pub fn on_path(run: &RunResult) -> bool {
    let tail = &run.log[run.log.len() * 3 / 4..];
    !tail.is_empty() && tail.iter().all(|r| r.pos_err() <= ON_PATH_M)
}

/// Checks the distances (finite, 0..=50 m) before anything runs.
pub fn check(distances: &[f64]) -> Result<(), String> {
    match distances.iter().find(|d| !(d.is_finite() && (0.0..=50.0).contains(*d))) {
        Some(d) => Err(format!("--start-distance {d}: every distance must be in [0, 50] m")),
        None => Ok(()),
    }
}

/// Runs the sweep: `exp` with its start replaced by a ring of each distance.
pub fn run(
    exp: &Experiment,
    specs: &[(String, ControllerSpec)],
    distances: &[f64],
    trials: usize,
    seed: u64,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<SweepRow>> {
    let mut rows = Vec::with_capacity(distances.len());
    for &d in distances {
        let mut over = ConfigFile::default();
        over.set("sim", "start", "ring");
        over.set("sim", "start_distance_m", d);
        let mut file = exp.file.clone();
        file.overlay(&over);
        let sim: obqac_core::sim::SimConfig = file.section("sim")?;
        let setup = exp.run_setup().with_clock(&obqac_ipc::MonoClock);
        let mut on = Vec::with_capacity(specs.len());
        for (label, spec) in specs {
            bar.set_message(format!("{label} @ {d} m"));
            let make = || spec.build(setup.limits, setup.ts).expect("built once before");
            let runs = run_trials(make, &setup, &sim, Start::Random, trials, seed, &|| bar.inc(1));
            on.push((label.clone(), runs.iter().filter(|r| on_path(r)).count(), runs.len()));
        }
        rows.push(SweepRow { start_distance_m: d, on_path: on });
    }
    Ok(rows)
}

/// The sweep as a table: one row per controller, one column per distance.
pub fn table(rows: &[SweepRow]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut head = vec!["controller".to_string()];
    head.extend(rows.iter().map(|r| format!("start {} m", r.start_distance_m)));
    let labels: Vec<&String> =
        rows.first().map(|r| r.on_path.iter().map(|c| &c.0).collect()).unwrap_or_default();
    let body = labels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let mut row = vec![(*l).clone()];
            row.extend(rows.iter().map(|r| format!("{}/{}", r.on_path[i].1, r.on_path[i].2)));
            row
        })
        .collect();
    (head, body)
}
