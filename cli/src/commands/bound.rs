//! `obqac bound`: the physical limit of a scenario. For each start (as `obqac sim` draws it), the
//! controllers of `--warm-start` run first; the whole-run optimal control problem
//! ([`obqac_core::analysis::bound`]) is then solved from the best of their command sequences, so
//! the bound is never worse than any of them.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use rayon::prelude::*;
use serde::Serialize;

use super::controllers::{self, ControllerToken};
use super::output::emit;
use super::{CliError, load_config};
use obqac_core::analysis::bound::{self, Bound, BoundParams, BoundStatus};
use obqac_core::analysis::metrics::Metrics;
use obqac_core::control::ControllerSpec;
use obqac_core::model::Control;
use obqac_core::sim::run::{RunResult, Start, run_trial};
use obqac_core::sim::{Experiment, Scenario};

/// Arguments of `obqac bound`.
#[derive(Args, Debug, Clone)]
pub struct BoundArgs {
    /// Scenario whose values lie under `--config` (default paper-sim when no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file with any of the sections `obqac sim` reads.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Deterministic start: D metres from P_0 along world bearing BEARING (rad), heading = path
    /// heading + DHEADING (rad).
    #[arg(long, value_name = "D,BEARING,DHEADING", value_parser = super::sim::parse_start)]
    pub start: Option<(f64, f64, f64)>,
    /// Random starts (as `obqac sim --trials`), one bound each.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub trials: u64,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Controllers run first; the best one's commands warm-start the solver.
    #[arg(long, value_delimiter = ',', default_value = "obqac,obqac-braking,nmpc-20")]
    pub warm_start: Vec<ControllerToken>,
    /// SQP iterations at most.
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u32).range(1..=200))]
    pub iterations: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write the bound's figures (trial 0) and the warm start's beside them into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// One start's bound.
#[derive(Debug, Serialize)]
pub struct BoundTrial {
    /// Trial index.
    pub trial: usize,
    /// Initial pose `(theta, x, y, z)`.
    pub start: [f64; 4],
    /// The bound's metrics (`Xi` is the bound).
    pub bound: Metrics,
    /// How the SQP ended.
    pub status: BoundStatus,
    /// Accepted SQP iterations.
    pub sqp_iterations: u32,
    /// Interior-point iterations, summed.
    pub qp_iterations: u32,
    /// Solve time, s.
    pub solve_s: f64,
    /// The controller that warm-started the solver.
    pub warm_start: String,
    /// Every warm-start controller's `Xi` on this start, with `Xi / bound`.
    pub controllers: Vec<ControllerXi>,
}

/// A controller's `Xi` on a start and its distance from the bound.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerXi {
    /// Row label.
    pub label: String,
    /// `Xi` of the controller.
    #[serde(rename = "Xi")]
    pub xi: f64,
    /// `Xi / bound`.
    pub ratio: f64,
}

/// Runs `obqac bound`.
pub fn run(args: &BoundArgs) -> Result<(), CliError> {
    let exp = experiment(args)?;
    let specs = controllers::specs(&exp, &args.warm_start, "--warm-start")
        .map_err(|e| CliError::Usage(format!("{e:#}")))?;
    let start = match args.start {
        Some((distance, bearing, dheading)) => Start::Fixed { distance, bearing, dheading },
        None => Start::Random,
    };
    let params = BoundParams { max_iterations: args.iterations, ..BoundParams::default() };
    let results: Vec<(BoundTrial, Bound, RunResult)> = (0..args.trials as usize)
        .into_par_iter()
        .map(|i| bound_trial(&exp, &specs, start, args.seed, i, &params))
        .collect::<anyhow::Result<_>>()?;
    if let Some(dir) = &args.plot {
        let (t, b, warm) = &results[0];
        plot(dir, &exp, b, t, warm)?;
    }
    let trials: Vec<BoundTrial> = results.into_iter().map(|(t, _, _)| t).collect();
    let text = if args.json {
        serde_json::to_string_pretty(&trials).map_err(|e| CliError::Runtime(e.into()))? + "\n"
    } else {
        table(&exp, &trials)
    };
    emit(&text).map_err(|e| CliError::Runtime(e.into()))
}

fn experiment(args: &BoundArgs) -> Result<Experiment, CliError> {
    let user = load_config(args.config.as_ref())?;
    let scenario = args.scenario.or(if args.config.is_none() { Some(Scenario::PaperSim) } else { None });
    let exp = Experiment::new(scenario, &user).map_err(CliError::usage)?;
    exp.check_size(args.trials).map_err(CliError::usage)?;
    Ok(exp)
}

/// The bound of trial `i`, warm-started from the best of `specs` on that start.
fn bound_trial(
    exp: &Experiment,
    specs: &[(String, ControllerSpec)],
    start: Start,
    seed: u64,
    i: usize,
    params: &BoundParams,
) -> anyhow::Result<(BoundTrial, Bound, RunResult)> {
    let setup = exp.run_setup();
    let runs: Vec<(String, RunResult)> = specs
        .iter()
        .map(|(label, spec)| {
            let make = || spec.build(setup.limits, setup.ts).expect("built once in specs()");
            (label.clone(), run_trial(&make, &setup, &exp.sim, start, seed, i))
        })
        .collect();
    let best = warm_start_run(runs.iter().map(|(l, r)| (l.as_str(), r))).context("no controller run")?;
    let xis = runs.iter().map(|(l, r)| (l.as_str(), r.metrics.xi));
    let (trial, b) = bound_of_start(exp, i, best, xis, params)?;
    let warm = best.1.clone();
    Ok((trial, b, warm))
}

/// The run that warm-starts the bound: the lowest `Xi` among the runs without a constraint
/// violation (an infeasible run, projected onto the limits, may be far worse than it looks), or
/// the lowest overall when every run violates; `None` without runs.
pub fn warm_start_run<'a>(
    runs: impl IntoIterator<Item = (&'a str, &'a RunResult)>,
) -> Option<(&'a str, &'a RunResult)> {
    let key = |r: &RunResult| (r.metrics.constraint_violations > 0, r.metrics.xi);
    runs.into_iter().min_by(|a, b| {
        let (ka, kb) = (key(a.1), key(b.1));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    })
}

/// The bound of start `trial`, warm-started from `warm` (label, run; see [`warm_start_run`]),
/// with every controller's `Xi` on that start (`xis`) set against it. The one place where
/// `obqac bound` and `obqac compare --bound` solve a bound.
pub fn bound_of_start<'a>(
    exp: &Experiment,
    trial: usize,
    warm: (&str, &RunResult),
    xis: impl IntoIterator<Item = (&'a str, f64)>,
    params: &BoundParams,
) -> anyhow::Result<(BoundTrial, Bound)> {
    let setup = exp.run_setup();
    let (label, run) = warm;
    let commands: Vec<Control> = run.log.iter().map(|r| Control::from(r.u)).collect();
    let t0 = Instant::now();
    let b = bound::solve(setup.reference, run.start, setup.limits, setup.ts, &commands, params)
        .with_context(|| format!("the bound of start {trial}"))?;
    let solve_s = t0.elapsed().as_secs_f64();
    let controllers = xis
        .into_iter()
        .map(|(l, xi)| ControllerXi { label: l.to_string(), xi, ratio: xi / b.metrics.xi })
        .collect();
    let record = BoundTrial {
        trial,
        start: run.start.into(),
        bound: b.metrics.clone(),
        status: b.status,
        sqp_iterations: b.sqp_iterations,
        qp_iterations: b.qp_iterations,
        solve_s,
        warm_start: label.to_string(),
        controllers,
    };
    Ok((record, b))
}

fn table(exp: &Experiment, trials: &[BoundTrial]) -> String {
    let mut out = format!(
        "scenario {}: the whole-run optimal control bound (eq. 1, limits, u_-1 = 0)\n\n",
        exp.scenario
    );
    out += &format!(
        "{:<6} {:>10} {:>9} {:>11} {:>14} {:>5} {:>8}  {}\n",
        "trial", "Xi", "Pi", "reach step", "status", "SQP", "time [s]", "Xi / bound (warm start *)"
    );
    for t in trials {
        let reach = t.bound.reach_step.map_or("-".into(), |s| s.to_string());
        let ratios: Vec<String> = t
            .controllers
            .iter()
            .map(|c| {
                let star = if c.label == t.warm_start { "*" } else { "" };
                format!("{}{star} {:.3}", c.label, c.ratio)
            })
            .collect();
        out += &format!(
            "{:<6} {:>10.6} {:>9.6} {:>11} {:>14} {:>5} {:>8.2}  {}\n",
            t.trial,
            t.bound.xi,
            t.bound.pi,
            reach,
            t.status.name().to_string(),
            t.sqp_iterations,
            t.solve_s,
            ratios.join(", ")
        );
    }
    out
}

fn plot(
    dir: &std::path::Path,
    exp: &Experiment,
    b: &Bound,
    t: &BoundTrial,
    warm: &RunResult,
) -> Result<(), CliError> {
    use crate::plots::{plot_compare, plot_run};
    let fail = |e: crate::plots::PlotError| {
        CliError::Runtime(anyhow::anyhow!("writing figures into {}: {e}", dir.display()))
    };
    let setup = exp.run_setup();
    let bound_run = RunResult {
        controller: "bound".into(),
        start: warm.start,
        log: b.log.clone(),
        metrics: b.metrics.clone(),
    };
    let mut files = Vec::new();
    for (name, run) in [("bound", &bound_run), (t.warm_start.as_str(), warm)] {
        let sub = dir.join(name);
        std::fs::create_dir_all(&sub)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("creating {}: {e}", sub.display())))?;
        files.extend(plot_run(&sub, run, setup.reference, &setup.limits, setup.ts).map_err(fail)?);
    }
    let runs = [("bound".to_string(), &bound_run), (t.warm_start.clone(), warm)];
    files.extend(plot_compare(dir, &runs, &setup.limits, setup.ts, &[]).map_err(fail)?);
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}
