//! The sweeps of `obqac compare`: where each controller stops tracking the path.
//!
//! - `--start-distance D1,D2,...`: for every `D` the robot starts either `D` metres from `P_0` at a
//!   random bearing with a random heading (`--start-kind ring`, `[sim] start = "ring"`), or at `P_0`
//!   plus Gaussian noise of standard deviation `D` on x and y, heading along the path
//!   (`--start-kind gaussian`, the authors' near starts).
//! - `--speeds V1,V2,...`: the reference speed `path.speed_mps`, with the scenario's own starts.
//!
//! Every point runs the same starts for every controller and counts two outcomes: on the path at
//! the end (the planar error stays within [`ON_PATH_M`] over the last quarter of the run; position
//! only, since the RL agent holds its heading) and bounded (the planar error stays within
//! `--bounded-within` over the last 75 %, [`obqac_core::analysis::metrics::TAIL_SHARE`]), with the
//! median tail error.

use anyhow::Context;
use indicatif::ProgressBar;
use serde::Serialize;

use super::controllers::{self, ControllerToken};
use crate::plots::{SweepPoint, SweepSeries};
use crate::trials::run_trials;
use obqac_core::analysis::summary::Stat;
use obqac_core::config::ConfigFile;
use obqac_core::control::ControllerSpec;
use obqac_core::sim::run::Start;
use obqac_core::sim::{Experiment, RunResult, SimConfig};

/// A run ends on the path when its planar error stays within this over its last quarter, m.
pub const ON_PATH_M: f64 = 0.1;
/// Largest start distance (or standard deviation) of `--start-distance`, m.
pub const MAX_START_DISTANCE_M: f64 = 50.0;

/// How the starts of a `--start-distance` sweep are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StartKind {
    /// `D` metres from `P_0`, random bearing, random heading (the paper's simulated experiment).
    #[default]
    Ring,
    /// `P_0` plus Gaussian noise of standard deviation `D` on x and y, heading along the path (the
    /// authors' field starts).
    Gaussian,
}

impl StartKind {
    /// The `[sim]` values of this start at distance (or standard deviation) `d`.
    fn overlay(self, d: f64) -> ConfigFile {
        let mut over = ConfigFile::default();
        match self {
            StartKind::Ring => {
                over.set("sim", "start", "ring");
                over.set("sim", "start_distance_m", d);
            }
            StartKind::Gaussian => {
                over.set("sim", "start", "gaussian");
                over.set("sim", "start_sigma_m", d);
            }
        }
        over
    }

    /// Column title of one distance.
    fn column(self, d: f64) -> String {
        match self {
            StartKind::Ring => format!("start {d} m"),
            StartKind::Gaussian => format!("sigma {d} m"),
        }
    }
}

/// `(label, trials that met the criterion, trials)` per controller.
pub type Counts = Vec<(String, usize, usize)>;

/// What every controller did at one point of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// Trials on the path at the end ([`ON_PATH_M`] over the last quarter).
    pub on_path: Counts,
    /// Trials whose planar error stayed within `bounded_within_m` over the last 75 %.
    pub bounded: Counts,
    /// `(label, median over the trials of the tail error)` per controller, m.
    pub tail_pos_err_m: Vec<(String, Option<f64>)>,
}

/// One distance of the `--start-distance` sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    /// Start distance from `P_0` (ring) or standard deviation (gaussian), m.
    pub start_distance_m: f64,
    /// How the starts were drawn.
    pub start: StartKind,
    /// The bound of `bounded`, m.
    pub bounded_within_m: f64,
    /// The counts.
    #[serde(flatten)]
    pub outcome: Outcome,
}

/// One speed of the `--speeds` sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedRow {
    /// Reference speed, m/s.
    pub speed_mps: f64,
    /// The bound of `bounded`, m.
    pub bounded_within_m: f64,
    /// The counts.
    #[serde(flatten)]
    pub outcome: Outcome,
}

/// True without a sweep (the JSON then has no `start_distance_sweep` / `speed_sweep`).
pub fn no_rows<T>(rows: &&[T]) -> bool {
    rows.is_empty()
}

/// True when `run` ends on the path.
pub fn on_path(run: &RunResult) -> bool {
    let tail = &run.log[run.log.len() * 3 / 4..];
    !tail.is_empty() && tail.iter().all(|r| r.pos_err() <= ON_PATH_M)
}

/// Checks the distances (finite, 0..=50 m) before anything runs.
pub fn check(distances: &[f64]) -> Result<(), String> {
    match distances.iter().find(|d| !(d.is_finite() && (0.0..=MAX_START_DISTANCE_M).contains(*d))) {
        Some(d) => {
            Err(format!("--start-distance {d}: every distance must be in [0, {MAX_START_DISTANCE_M}] m"))
        }
        None => Ok(()),
    }
}

/// The experiment of every `--speeds` value: `exp` with `path.speed_mps` replaced, validated as
/// any configuration is (a speed at or above the velocity box is refused with the configuration's
/// own message).
pub fn speed_experiments(exp: &Experiment, speeds: &[f64]) -> Result<Vec<Experiment>, String> {
    speeds
        .iter()
        .map(|&v| {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("--speeds {v}: every speed must be a positive number of m/s"));
            }
            let mut over = ConfigFile::default();
            over.set("path", "speed_mps", v);
            let mut file = exp.file.clone();
            file.overlay(&over);
            let mut e = Experiment::new(None, &file).map_err(|e| format!("--speeds {v}: {e}"))?;
            e.scenario.clone_from(&exp.scenario);
            Ok(e)
        })
        .collect()
}

/// What one sweep needs besides its points.
pub struct Sweep<'a> {
    /// The controllers as given (their specs are rebuilt for every experiment of the sweep).
    pub tokens: &'a [ControllerToken],
    /// Trials per point and controller.
    pub trials: usize,
    /// Seed of the starts.
    pub seed: u64,
    /// Bound of the bounded-error criterion, m.
    pub bounded_within_m: f64,
    /// Progress.
    pub bar: &'a ProgressBar,
}

impl Sweep<'_> {
    /// The `--start-distance` sweep: `exp` with its start replaced by `kind` at each distance.
    pub fn start_distances(
        &self,
        exp: &Experiment,
        kind: StartKind,
        distances: &[f64],
    ) -> anyhow::Result<Vec<SweepRow>> {
        if distances.is_empty() {
            return Ok(Vec::new());
        }
        let specs = controllers::specs(exp, self.tokens, "--controllers")?;
        distances
            .iter()
            .map(|&d| {
                let mut file = exp.file.clone();
                file.overlay(&kind.overlay(d));
                let sim: SimConfig = file.section("sim")?;
                let outcome = self.point(exp, &sim, &specs, &kind.column(d));
                Ok(SweepRow {
                    start_distance_m: d,
                    start: kind,
                    bounded_within_m: self.bounded_within_m,
                    outcome,
                })
            })
            .collect()
    }

    /// The `--speeds` sweep over the experiments of [`speed_experiments`].
    pub fn speeds(&self, exps: &[Experiment]) -> anyhow::Result<Vec<SpeedRow>> {
        exps.iter()
            .map(|e| {
                let specs = controllers::specs(e, self.tokens, "--controllers")
                    .with_context(|| format!("at --speeds {}", e.control.path.speed_mps))?;
                let v = e.control.path.speed_mps;
                let outcome = self.point(e, &e.sim, &specs, &format!("{v} m/s"));
                Ok(SpeedRow { speed_mps: v, bounded_within_m: self.bounded_within_m, outcome })
            })
            .collect()
    }

    /// Every controller on the same `trials` starts of `sim` in `exp`.
    fn point(
        &self,
        exp: &Experiment,
        sim: &SimConfig,
        specs: &[(String, ControllerSpec)],
        tag: &str,
    ) -> Outcome {
        let setup = exp.run_setup().with_clock(&obqac_ipc::MonoClock);
        let mut out = Outcome { on_path: Vec::new(), bounded: Vec::new(), tail_pos_err_m: Vec::new() };
        for (label, spec) in specs {
            self.bar.set_message(format!("{label} @ {tag}"));
            let make = || spec.build(setup.limits, setup.ts).expect("built once before");
            let mut runs =
                run_trials(make, &setup, sim, Start::Random, self.trials, self.seed, &|| self.bar.inc(1));
            for r in &mut runs {
                r.metrics.judge_bounded(self.bounded_within_m);
            }
            let n = runs.len();
            out.on_path.push((label.clone(), runs.iter().filter(|r| on_path(r)).count(), n));
            out.bounded.push((label.clone(), runs.iter().filter(|r| r.metrics.bounded).count(), n));
            let tail = Stat::of(runs.iter().map(|r| r.metrics.tail_pos_err_m)).map(|s| s.median);
            out.tail_pos_err_m.push((label.clone(), tail));
        }
        out
    }
}

/// The `--start-distance` sweep's on-path counts as a table: one row per controller, one column
/// per distance.
pub fn table(rows: &[SweepRow]) -> (Vec<String>, Vec<Vec<String>>) {
    let columns = rows.iter().map(|r| r.start.column(r.start_distance_m)).collect();
    let outcomes: Vec<&Outcome> = rows.iter().map(|r| &r.outcome).collect();
    grid(columns, &outcomes, |o, i| format!("{}/{}", o.on_path[i].1, o.on_path[i].2))
}

/// A sweep's bounded counts and median tail errors as a table, `columns` naming its points.
pub fn bounded_table(columns: Vec<String>, outcomes: &[&Outcome]) -> (Vec<String>, Vec<Vec<String>>) {
    grid(columns, outcomes, |o, i| {
        let tail = o.tail_pos_err_m[i].1.map_or("-".into(), |t| format!("{t:.3} m"));
        format!("{}/{} ({tail})", o.bounded[i].1, o.bounded[i].2)
    })
}

/// One row per controller, one column per point, each cell from `cell(outcome, controller)`.
fn grid(
    columns: Vec<String>,
    outcomes: &[&Outcome],
    cell: impl Fn(&Outcome, usize) -> String,
) -> (Vec<String>, Vec<Vec<String>>) {
    let mut head = vec!["controller".to_string()];
    head.extend(columns);
    let labels: Vec<&String> =
        outcomes.first().map(|o| o.on_path.iter().map(|c| &c.0).collect()).unwrap_or_default();
    let body = labels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let mut row = vec![(*l).clone()];
            row.extend(outcomes.iter().map(|o| cell(o, i)));
            row
        })
        .collect();
    (head, body)
}

/// A sweep's series for its figure: per controller, its bounded share and median tail error at
/// every point.
pub fn series(points: &[(f64, &Outcome)]) -> Vec<SweepSeries> {
    let labels: Vec<String> =
        points.first().map(|(_, o)| o.bounded.iter().map(|c| c.0.clone()).collect()).unwrap_or_default();
    labels
        .into_iter()
        .enumerate()
        .map(|(i, label)| {
            let points = points
                .iter()
                .map(|(x, o)| {
                    let (_, b, n) = &o.bounded[i];
                    SweepPoint {
                        x: *x,
                        bounded_share: *b as f64 / (*n).max(1) as f64,
                        tail_pos_err_m: o.tail_pos_err_m[i].1.unwrap_or(f64::NAN),
                    }
                })
                .collect();
            SweepSeries { label, points }
        })
        .collect()
}
