//! `obqac compare`: the paper's comparison. Every controller of `--controllers` runs the same
//! random starts (same seed, one random stream per trial) in one scenario; the result is a table of
//! the paper's metrics with their spread over the trials, plus the constraint and compute figures
//! the paper's claims rest on.

mod bounds;
mod summary;
mod table;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

pub use self::bounds::{CompareBound, XiOverBound};
use self::bounds::{bounds, keep_warm_starts, set_ratios};
pub use self::summary::ControllerResult;
use self::summary::summarise;
use self::table::{Style, report, speed_report, sweep_report};
use super::controllers::{self, ControllerToken};
use super::load_config;
use super::output::emit;
use super::sweep::{Outcome, SpeedRow, StartKind, Sweep, SweepRow, series, speed_experiments};
use crate::plots::{plot_compare, plot_sweep};
use crate::trials::run_trials;
use obqac_core::control::{ControllerSpec, Limits};
use obqac_core::sim::run::Start;
use obqac_core::sim::{Experiment, RunResult, Scenario};

/// The paper's set: OBQAC, NMPC N = 1, 2, 10, 20, iNMPC N = 20, LTV LQR.
pub const DEFAULT_CONTROLLERS: &str = "obqac,nmpc-1,nmpc-2,nmpc-10,nmpc-20,inmpc-20,lqr";

/// Arguments of `obqac compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct CompareArgs {
    /// Scenario whose values lie under `--config` (default paper-sim when no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file with any of [controller], [path], [limits], [obqac], [nmpc], [inmpc], [lqr], [sim].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Monte Carlo trials per controller (the same starts for every controller).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub trials: u64,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Comma-separated controllers: obqac, obqac-braking, nmpc[-N], inmpc[-N], lqr[-N], lqr-sat[-N], rl, distilled
    /// (N = horizon; without it the config's horizon).
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_CONTROLLERS)]
    pub controllers: Vec<ControllerToken>,
    /// Print JSON (every trial's metrics and the summaries) instead of a table.
    #[arg(long, conflicts_with = "markdown")]
    pub json: bool,
    /// Print Markdown tables (for the README).
    #[arg(long)]
    pub markdown: bool,
    /// Write the comparison figures (trial 0 of every controller, and the Pareto plot) into this
    /// folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Also run every controller from these start distances (m, comma-separated; see
    /// `--start-kind`) and print the share of trials that end on the path and that stay bounded.
    #[arg(long, value_delimiter = ',', value_name = "D1,D2,...")]
    pub start_distance: Vec<f64>,
    /// How `--start-distance` draws its starts: `ring` (D metres from P_0, random bearing and
    /// heading) or `gaussian` (P_0 plus normal noise of standard deviation D on x and y, heading
    /// along the path: the authors' near starts).
    #[arg(long, value_enum, default_value_t = StartKind::Ring, requires = "start_distance")]
    pub start_kind: StartKind,
    /// Also run every controller at these reference speeds (m/s, comma-separated; the scenario's
    /// own starts) and print the share of trials that stay bounded. Each must be below the
    /// scenario's velocity box.
    #[arg(long, value_delimiter = ',', value_name = "V1,V2,...")]
    pub speeds: Vec<f64>,
    /// A run counts as bounded when its planar error stays within M metres over the last 75 % of
    /// the run (beside the reach criterion, which needs convergence).
    #[arg(long, value_name = "M", default_value_t = obqac_core::analysis::metrics::BOUNDED_WITHIN_M,
          value_parser = crate::args::bounded_within)]
    pub bounded_within: f64,
    /// Worker threads (default: one per core). `--jobs 1` gives the cleanest compute timings.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: Option<u64>,
    /// Also solve every start's whole-run bound (as `obqac bound`, warm-started from the best
    /// controller on that start): a `bound` row and an `Xi / bound` column. Slow: seconds per start.
    #[arg(long)]
    pub bound: bool,
}

/// The JSON document of `obqac compare --json`.
#[derive(Debug, Serialize)]
pub struct CompareJson<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Trials per controller.
    pub trials: u64,
    /// Seed of the starts.
    pub seed: u64,
    /// Command limits.
    pub limits: Limits,
    /// Sampling period, s.
    pub ts: f64,
    /// One entry per controller.
    pub controllers: &'a [ControllerResult],
    /// With `--bound`: the bound row.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound: Option<&'a CompareBound>,
    /// The `--start-distance` sweep (absent without it).
    #[serde(skip_serializing_if = "super::sweep::no_rows")]
    pub start_distance_sweep: &'a [super::sweep::SweepRow],
    /// The `--speeds` sweep (absent without it).
    #[serde(skip_serializing_if = "super::sweep::no_rows")]
    pub speed_sweep: &'a [super::sweep::SpeedRow],
}

/// The sweeps' results.
#[derive(Debug, Default)]
struct Sweeps {
    distances: Vec<SweepRow>,
    speeds: Vec<SpeedRow>,
}

/// Runs `obqac compare`.
pub fn run(args: &CompareArgs) -> Result<(), super::CliError> {
    // Bad configuration or controller lists are the user's to fix: exit status 2.
    let usage = |e: anyhow::Error| super::CliError::Usage(format!("{e:#}"));
    let exp = experiment(args).map_err(usage)?;
    exp.check_size(args.trials).map_err(super::CliError::usage)?;
    let specs = specs(args, &exp).map_err(usage)?;
    super::sweep::check(&args.start_distance).map_err(super::CliError::Usage)?;
    let speed_exps = speed_experiments(&exp, &args.speeds).map_err(super::CliError::Usage)?;
    compare(args, &exp, &specs, &speed_exps).map_err(super::CliError::Runtime)
}

/// Runs every controller on the same starts and prints the outcome.
fn compare(
    args: &CompareArgs,
    exp: &Experiment,
    specs: &[ControllerSpec],
    speed_exps: &[Experiment],
) -> anyhow::Result<()> {
    let pool = thread_pool(args.jobs)?;
    let points = 1 + args.start_distance.len() + args.speeds.len();
    let bar = progress(args.trials as usize * (specs.len() * points + usize::from(args.bound)));
    let mut results = Vec::with_capacity(specs.len());
    // Trial 0 of every controller, kept for the figures.
    let mut first_runs = Vec::new();
    // With --bound: per trial, the run that warm-starts its bound.
    let mut warm: Vec<Option<(String, RunResult)>> = Vec::new();
    let labelled: Vec<(String, ControllerSpec)> =
        args.controllers.iter().map(|t| t.label.clone()).zip(specs.iter().cloned()).collect();
    for (label, spec) in &labelled {
        bar.set_message(label.clone());
        let (mut trials, wall) = pool.install(|| run_controller(exp, spec, args, &bar));
        results.push(summarise(label, &trials, wall));
        if args.bound {
            keep_warm_starts(&mut warm, label, &trials);
        }
        if args.plot.is_some() {
            first_runs.push((label.clone(), trials.swap_remove(0)));
        }
    }
    let bound = if args.bound {
        bar.set_message("bound");
        let b = pool.install(|| bounds(exp, &warm, &results, args.bounded_within, &bar))?;
        set_ratios(&mut results, &b);
        Some(b)
    } else {
        None
    };
    let sweep = Sweep {
        tokens: &args.controllers,
        trials: args.trials as usize,
        seed: args.seed,
        bounded_within_m: args.bounded_within,
        bar: &bar,
    };
    let sweeps = pool.install(|| -> anyhow::Result<Sweeps> {
        Ok(Sweeps {
            distances: sweep.start_distances(exp, args.start_kind, &args.start_distance)?,
            speeds: sweep.speeds(speed_exps)?,
        })
    })?;
    bar.finish_and_clear();
    if let Some(dir) = &args.plot {
        plot(dir, exp, &first_runs, &results)?;
        plot_sweeps(dir, args, &sweeps)?;
    }
    print(args, exp, &results, bound.as_ref(), &sweeps)
}

/// The sweeps' figures (`sweep_start_distance`, `sweep_speed`; PNG and SVG), when they ran.
fn plot_sweeps(dir: &std::path::Path, args: &CompareArgs, sweeps: &Sweeps) -> anyhow::Result<()> {
    let within = args.bounded_within;
    let mut files = Vec::new();
    if !sweeps.distances.is_empty() {
        let points: Vec<(f64, &Outcome)> =
            sweeps.distances.iter().map(|r| (r.start_distance_m, &r.outcome)).collect();
        let x_desc = match args.start_kind {
            StartKind::Ring => "start distance from P_0 (m), ring starts",
            StartKind::Gaussian => "start standard deviation σ (m), Gaussian starts",
        };
        files.extend(plot_sweep(dir, "sweep_start_distance", x_desc, within, &series(&points))?);
    }
    if !sweeps.speeds.is_empty() {
        let points: Vec<(f64, &Outcome)> = sweeps.speeds.iter().map(|r| (r.speed_mps, &r.outcome)).collect();
        files.extend(plot_sweep(dir, "sweep_speed", "reference speed (m/s)", within, &series(&points))?);
    }
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

/// The comparison figures: metrics over k and the OBQAC/LQR profiles of trial 0, and the Pareto
/// plot of mean Xi against the median step time.
fn plot(
    dir: &std::path::Path,
    exp: &Experiment,
    first_runs: &[(String, RunResult)],
    results: &[ControllerResult],
) -> anyhow::Result<()> {
    let runs: Vec<(String, &RunResult)> = first_runs.iter().map(|(l, r)| (l.clone(), r)).collect();
    let pareto: Vec<(String, f64, f64)> = results
        .iter()
        .filter_map(|r| Some((r.label.clone(), r.summary.xi?.mean, r.step_time_ns.p50 as f64)))
        .collect();
    let files = plot_compare(dir, &runs, &exp.run_setup().limits, exp.ts(), &pareto)
        .with_context(|| format!("writing the figures into {}", dir.display()))?;
    for f in files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

fn experiment(args: &CompareArgs) -> anyhow::Result<Experiment> {
    let user = load_config(args.config.as_ref()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let scenario = args.scenario.or(if args.config.is_none() { Some(Scenario::PaperSim) } else { None });
    Ok(Experiment::new(scenario, &user)?)
}

/// Every controller's spec, each built once so that set-up problems show before any run.
fn specs(args: &CompareArgs, exp: &Experiment) -> anyhow::Result<Vec<ControllerSpec>> {
    let labelled = controllers::specs(exp, &args.controllers, "--controllers")?;
    Ok(labelled.into_iter().map(|(_, spec)| spec).collect())
}

fn thread_pool(jobs: Option<u64>) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        b = b.num_threads(j as usize);
    }
    b.build().context("starting the worker threads")
}

/// Runs every trial of one controller; returns the results and the wall time.
fn run_controller(
    exp: &Experiment,
    spec: &ControllerSpec,
    args: &CompareArgs,
    bar: &ProgressBar,
) -> (Vec<RunResult>, f64) {
    let setup = exp.run_setup().with_clock(&obqac_ipc::MonoClock);
    let (limits, ts) = (setup.limits, setup.ts);
    let make = || spec.build(limits, ts).expect("built once in specs()");
    let t0 = Instant::now();
    let n = args.trials as usize;
    let mut trials = run_trials(make, &setup, &exp.sim, Start::Random, n, args.seed, &|| bar.inc(1));
    let wall = t0.elapsed().as_secs_f64();
    for t in &mut trials {
        t.metrics.judge_bounded(args.bounded_within);
    }
    (trials, wall)
}

fn progress(n: usize) -> ProgressBar {
    if n < 10 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n as u64);
    let style =
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, {eta} left")
            .expect("static template");
    bar.set_style(style);
    bar
}

fn print(
    args: &CompareArgs,
    exp: &Experiment,
    results: &[ControllerResult],
    bound: Option<&CompareBound>,
    sweeps: &Sweeps,
) -> anyhow::Result<()> {
    let text = if args.json {
        let doc = CompareJson {
            scenario: &exp.scenario,
            trials: args.trials,
            seed: args.seed,
            limits: exp.run_setup().limits,
            ts: exp.ts(),
            controllers: results,
            bound,
            start_distance_sweep: &sweeps.distances,
            speed_sweep: &sweeps.speeds,
        };
        serde_json::to_string_pretty(&doc)? + "\n"
    } else {
        let style = if args.markdown { Style::Markdown } else { Style::Plain };
        report(args, exp, results, bound, style)
            + &sweep_report(&sweeps.distances, style)
            + &speed_report(&sweeps.speeds, style)
    };
    emit(&text).context("writing to standard output")
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_core::control::Violations;

    #[test]
    fn the_default_set_parses() {
        let v: Result<Vec<ControllerToken>, _> = DEFAULT_CONTROLLERS.split(',').map(str::parse).collect();
        assert_eq!(v.unwrap().len(), 7);
    }

    #[test]
    fn a_small_comparison_runs_and_renders() {
        let args = CompareArgs {
            scenario: Some(Scenario::FieldCircle),
            config: None,
            trials: 2,
            seed: 3,
            controllers: vec![
                "obqac".parse().unwrap(),
                "nmpc-2".parse().unwrap(),
                "lqr-sat-3".parse().unwrap(),
            ],
            json: false,
            markdown: true,
            plot: None,
            start_distance: vec![],
            start_kind: StartKind::Ring,
            speeds: vec![],
            bounded_within: 0.5,
            jobs: Some(1),
            bound: false,
        };
        let exp = experiment(&args).unwrap();
        let specs = specs(&args, &exp).unwrap();
        let bar = ProgressBar::hidden();
        let mut starts = Vec::new();
        let results: Vec<ControllerResult> = args
            .controllers
            .iter()
            .zip(&specs)
            .map(|(t, s)| {
                let (trials, wall) = run_controller(&exp, s, &args, &bar);
                starts.push(trials.iter().map(|r| r.start).collect::<Vec<_>>());
                summarise(&t.label, &trials, wall)
            })
            .collect();
        // Same starts for every controller, different between trials.
        assert!(starts.iter().all(|s| *s == starts[0]) && starts[0][0] != starts[0][1]);
        assert_eq!(results[0].metrics.len(), 2);
        assert_eq!(results[2].controller, "lqr-sat");
        assert_eq!(results[2].violations, Violations::default());
        let md = report(&args, &exp, &results, None, Style::Markdown);
        assert!(md.contains("| controller | Xi |") && md.contains("| nmpc-2 |"), "{md}");
        assert!(md.contains("| max \\|u\\| (w, vx, vy, vz) |"), "{md}");
        assert!(md.contains("compute time relative to obqac"));
        let plain = report(&args, &exp, &results, None, Style::Plain);
        assert!(plain.lines().any(|l| l.starts_with("lqr-sat-3")), "{plain}");
    }
}
