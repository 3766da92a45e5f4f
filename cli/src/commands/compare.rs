//! `obqac compare`: the paper's comparison. Every controller of `--controllers` runs the same
//! random starts (same seed, one random stream per trial) in one scenario; the result is a table of
//! the paper's metrics with their spread over the trials, plus the constraint and compute figures
//! the paper's claims rest on.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::bound::{BoundTrial, bound_of_start, warm_start_run};
use super::load_config;
use super::output::emit;
use crate::plots::plot_compare;
use crate::trials::run_trials;
use obqac_core::analysis::bound::BoundParams;
use obqac_core::analysis::metrics::{Metrics, Timing, percentile_sorted};
use obqac_core::analysis::summary::{Stat, Summary};
use obqac_core::control::{ControllerSpec, Limits, Violations};
use obqac_core::setup::ControllerKind;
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
    /// Comma-separated controllers: obqac, obqac-braking, nmpc[-N], inmpc[-N], lqr[-N], lqr-sat[-N], rl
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
    /// Also run every controller from these start distances (m, comma-separated; ring starts,
    /// random bearing and heading) and print the share of trials that end on the path.
    #[arg(long, value_delimiter = ',', value_name = "D1,D2,...")]
    pub start_distance: Vec<f64>,
    /// Worker threads (default: one per core). `--jobs 1` gives the cleanest compute timings.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: Option<u64>,
    /// Also solve every start's whole-run bound (as `obqac bound`, warm-started from the best
    /// controller on that start): a `bound` row and an `Xi / bound` column. Slow: seconds per start.
    #[arg(long)]
    pub bound: bool,
}

/// One entry of `--controllers`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerToken {
    /// As written (the row label).
    pub label: String,
    /// Controller kind.
    pub kind: ControllerKind,
    /// Horizon override.
    pub horizon: Option<usize>,
    /// LQR output clamped onto the limits.
    pub saturate: bool,
    /// OBQAC with the braking-aware law (`obqac-braking`), whatever `[obqac] law` says.
    pub braking: bool,
}

impl ControllerToken {
    /// The controller this entry names, from the experiment's configuration, with the entry's
    /// overrides applied; built once to check it (errors name the entry).
    pub fn spec(
        &self,
        exp: &Experiment,
        setup: &obqac_core::sim::run::RunSetup<'_>,
    ) -> anyhow::Result<ControllerSpec> {
        let mut spec = exp
            .spec(Some(self.kind), self.horizon)
            .with_context(|| format!("controller `{}`", self.label))?;
        if let ControllerSpec::Lqr(c) = &mut spec {
            c.saturate |= self.saturate;
        }
        if let (ControllerSpec::Obqac(g), true) = (&mut spec, self.braking) {
            g.law = obqac_core::control::ObqacLaw::Braking;
        }
        spec.build(setup.limits, setup.ts).with_context(|| format!("controller `{}`", self.label))?;
        Ok(spec)
    }
}

impl FromStr for ControllerToken {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let label = s.trim().to_ascii_lowercase();
        let (base, horizon) = match label.rsplit_once('-') {
            Some((b, n)) if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() => {
                let n: usize = n.parse().map_err(|_| format!("`{s}`: horizon `{n}` is too large"))?;
                (b, Some(n))
            }
            _ => (label.as_str(), None),
        };
        let braking = base == "obqac-braking" && horizon.is_none();
        let (kind, saturate) = match base {
            "obqac" | "obqac-braking" if horizon.is_none() => (ControllerKind::Obqac, false),
            "nmpc" => (ControllerKind::Nmpc, false),
            "inmpc" => (ControllerKind::Inmpc, false),
            "lqr" => (ControllerKind::Lqr, false),
            "lqr-sat" => (ControllerKind::Lqr, true),
            "rl" if horizon.is_none() => (ControllerKind::Rl, false),
            _ => {
                return Err(format!(
                    "unknown controller `{s}` (expected obqac, obqac-braking, nmpc[-N], inmpc[-N], lqr[-N], lqr-sat[-N] or rl)"
                ));
            }
        };
        Ok(Self { label: label.clone(), kind, horizon, saturate, braking })
    }
}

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
}

/// Runs `obqac compare`.
pub fn run(args: &CompareArgs) -> Result<(), super::CliError> {
    // Bad configuration or controller lists are the user's to fix: exit status 2.
    let usage = |e: anyhow::Error| super::CliError::Usage(format!("{e:#}"));
    let exp = experiment(args).map_err(usage)?;
    exp.check_size(args.trials).map_err(super::CliError::usage)?;
    let specs = specs(args, &exp).map_err(usage)?;
    super::sweep::check(&args.start_distance).map_err(super::CliError::Usage)?;
    compare(args, &exp, &specs).map_err(super::CliError::Runtime)
}

/// Runs every controller on the same starts and prints the outcome.
fn compare(args: &CompareArgs, exp: &Experiment, specs: &[ControllerSpec]) -> anyhow::Result<()> {
    let pool = thread_pool(args.jobs)?;
    let bar = progress(
        args.trials as usize * (specs.len() * (1 + args.start_distance.len()) + usize::from(args.bound)),
    );
    let mut results = Vec::with_capacity(specs.len());
    // Trial 0 of every controller, kept for the figures.
    let mut first_runs = Vec::new();
    // With --bound: per trial, the run that warm-starts its bound.
    let mut warm: Vec<Option<(String, RunResult)>> = Vec::new();
    for (token, spec) in args.controllers.iter().zip(specs) {
        bar.set_message(token.label.clone());
        let (mut trials, wall) = pool.install(|| run_controller(exp, spec, args, &bar));
        results.push(summarise(&token.label, &trials, wall));
        if args.bound {
            keep_warm_starts(&mut warm, &token.label, &trials);
        }
        if args.plot.is_some() {
            first_runs.push((token.label.clone(), trials.swap_remove(0)));
        }
    }
    let bound = if args.bound {
        bar.set_message("bound");
        let b = pool.install(|| bounds(exp, &warm, &results, &bar))?;
        set_ratios(&mut results, &b);
        Some(b)
    } else {
        None
    };
    let labelled: Vec<(String, ControllerSpec)> =
        args.controllers.iter().map(|t| t.label.clone()).zip(specs.iter().cloned()).collect();
    let sweep = pool.install(|| {
        super::sweep::run(exp, &labelled, &args.start_distance, args.trials as usize, args.seed, &bar)
    })?;
    bar.finish_and_clear();
    if let Some(dir) = &args.plot {
        plot(dir, exp, &first_runs, &results)?;
    }
    print(args, exp, &results, bound.as_ref(), &sweep)
}

/// Keeps, per trial, the better of the run kept so far and this controller's run, as
/// [`warm_start_run`] ranks them.
fn keep_warm_starts(warm: &mut Vec<Option<(String, RunResult)>>, label: &str, trials: &[RunResult]) {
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
fn bounds(
    exp: &Experiment,
    warm: &[Option<(String, RunResult)>],
    results: &[ControllerResult],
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
            let (record, _) = bound_of_start(exp, i, (label, run), xis, &params)?;
            bar.inc(1);
            Ok(record)
        })
        .collect::<anyhow::Result<_>>()?;
    let summary = Summary::of(trials.iter().map(|t| &t.bound));
    Ok(CompareBound { summary, wall_s: t0.elapsed().as_secs_f64(), trials })
}

/// Every controller's `Xi / bound`, trial by trial, and their statistics.
fn set_ratios(results: &mut [ControllerResult], bound: &CompareBound) {
    for r in results {
        let trials: Vec<f64> = r.metrics.iter().zip(&bound.trials).map(|(m, b)| m.xi / b.bound.xi).collect();
        let summary = Stat::of(trials.iter().copied());
        r.xi_over_bound = Some(XiOverBound { trials, summary });
    }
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
    if args.controllers.is_empty() {
        bail!("--controllers is empty");
    }
    let setup = exp.run_setup();
    args.controllers.iter().map(|t| t.spec(exp, &setup)).collect()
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
    let trials = run_trials(make, &setup, &exp.sim, Start::Random, n, args.seed, &|| bar.inc(1));
    (trials, t0.elapsed().as_secs_f64())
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

/// Reduces one controller's trials to its figures.
fn summarise(label: &str, trials: &[RunResult], wall_s: f64) -> ControllerResult {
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

fn print(
    args: &CompareArgs,
    exp: &Experiment,
    results: &[ControllerResult],
    bound: Option<&CompareBound>,
    sweep: &[super::sweep::SweepRow],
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
            start_distance_sweep: sweep,
        };
        serde_json::to_string_pretty(&doc)? + "\n"
    } else {
        let style = if args.markdown { Style::Markdown } else { Style::Plain };
        report(args, exp, results, bound, style) + &sweep_report(sweep, style)
    };
    emit(&text).context("writing to standard output")
}

/// Table flavour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Style {
    Plain,
    Markdown,
}

/// The tables and the compute ratios as text.
fn report(
    args: &CompareArgs,
    exp: &Experiment,
    results: &[ControllerResult],
    bound: Option<&CompareBound>,
    style: Style,
) -> String {
    let l = exp.run_setup().limits;
    let mut out = format!(
        "scenario {}, {} trials per controller, seed {}, Ts = {} s; mean ± std over trials unless noted\n\n",
        exp.scenario,
        args.trials,
        args.seed,
        exp.ts()
    );
    let mut head = vec![
        "controller",
        "Xi",
        "Pi",
        "psi",
        "RMS pos. err [m]",
        "max err after reach [m]",
        "final err [m]",
        "reached",
        "reach step, median [p5, p95]",
        "violations / trial",
        "step p50 [us]",
        "step p99 [us]",
        "fallbacks",
    ];
    let mut rows: Vec<Vec<String>> = results.iter().map(main_row).collect();
    if let Some(b) = bound {
        head.push("Xi / bound, mean / median / max");
        for (row, r) in rows.iter_mut().zip(results) {
            row.push(r.xi_over_bound.as_ref().and_then(|x| x.summary).map_or("-".into(), ratio_cell));
        }
        rows.push(bound_row(&b.summary));
    }
    out += &render(&head, &rows, style);
    if let Some(b) = bound {
        out += &bound_note(b);
    }
    out += "\n";
    let head = [
        "controller",
        "velocity viol.",
        "rate viol.",
        "trials with viol.",
        "max |u| (w, vx, vy, vz)",
        "max |accel| (w, vx, vy, vz)",
    ];
    let rows: Vec<Vec<String>> = results.iter().map(limits_row).collect();
    out += &render(&head, &rows, style);
    out += &format!(
        "\nlimits: |u| <= ({}), |accel| <= ({}); violations counted per axis and step (tol 1e-9)\n",
        fmt4(&l.velocity_max, 3),
        fmt4(&l.accel_max, 3)
    );
    out += &ratios(results);
    out
}

/// The `--start-distance` table (empty without the sweep).
fn sweep_report(sweep: &[super::sweep::SweepRow], style: Style) -> String {
    if sweep.is_empty() {
        return String::new();
    }
    let (head, rows) = super::sweep::table(sweep);
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    format!(
        "\ntrials on the path at the end (planar error <= {} m over the last quarter of the run), by start distance:\n{}",
        super::sweep::ON_PATH_M,
        render(&head, &rows, style)
    )
}

fn main_row(r: &ControllerResult) -> Vec<String> {
    let s = &r.summary;
    let mut row = tracking_cells(&r.label, s);
    row.insert(3, s.psi.map_or("-".into(), |st| format!("{:.2e}", st.mean)));
    row.extend([micros(r.step_time_ns.p50), micros(r.step_time_ns.p99), r.fallbacks.to_string()]);
    row
}

/// The cells of the main table a run's metrics give (no compute figures): label, Xi, Pi, the
/// errors, reached, reach step, violations.
fn tracking_cells(label: &str, s: &Summary) -> Vec<String> {
    let pm =
        |st: &Option<Stat>, p: usize| st.map_or("-".into(), |st| format!("{:.p$} ± {:.p$}", st.mean, st.std));
    let reach =
        s.reach_step.map_or("-".into(), |st| format!("{:.0} [{:.0}, {:.0}]", st.median, st.p5, st.p95));
    vec![
        label.to_string(),
        pm(&s.xi, 5),
        pm(&s.pi, 5),
        pm(&s.rms_pos_err_m, 3),
        pm(&s.max_pos_err_after_reach_m, 3),
        pm(&s.final_pos_err_m, 3),
        format!("{}/{}", s.reached, s.trials),
        reach,
        s.constraint_violations.map_or("-".into(), |st| format!("{:.1}", st.mean)),
    ]
}

/// The bound's row: computed offline, so no compute figures.
fn bound_row(s: &Summary) -> Vec<String> {
    let mut row = tracking_cells("bound", s);
    row.insert(3, "-".into());
    row.extend(["-", "-", "-", "1"].map(String::from));
    row
}

fn ratio_cell(st: Stat) -> String {
    format!("{:.3} / {:.3} / {:.3}", st.mean, st.median, st.max)
}

/// How the bounds' SQP ended and what they cost.
fn bound_note(b: &CompareBound) -> String {
    let mut statuses: Vec<(&str, usize)> = Vec::new();
    for t in &b.trials {
        let name = t.status.name();
        match statuses.iter_mut().find(|(n, _)| *n == name) {
            Some((_, c)) => *c += 1,
            None => statuses.push((name, 1)),
        }
    }
    let list: Vec<String> = statuses.iter().map(|(n, c)| format!("{c} {n}")).collect();
    let solve = Stat::of(b.trials.iter().map(|t| t.solve_s));
    format!(
        "\nbound: the whole-run optimum of each start (eq. 1, the limits, u_-1 = 0; ideal plant), \
         warm-started from the best controller without violations; SQP {}; solve time per start \
         median {:.1} s, max {:.1} s; {:.1} s wall in all\n",
        list.join(", "),
        solve.map_or(f64::NAN, |s| s.median),
        solve.map_or(f64::NAN, |s| s.max),
        b.wall_s
    )
}

fn limits_row(r: &ControllerResult) -> Vec<String> {
    vec![
        r.label.clone(),
        r.violations.velocity.to_string(),
        r.violations.rate.to_string(),
        format!("{}/{}", r.trials_with_violations, r.summary.trials),
        fmt4(&r.max_abs_u, 3),
        fmt4(&r.max_abs_accel, 3),
    ]
}

/// Compute-time ratios of every controller to OBQAC (median step time and mean, i.e. psi).
fn ratios(results: &[ControllerResult]) -> String {
    let Some(base) = results.iter().find(|r| r.label == "obqac") else { return String::new() };
    let base_mean = base.summary.psi.map_or(f64::NAN, |s| s.mean);
    let mut out = String::from("\ncompute time relative to obqac (median step time; mean step time):\n");
    for r in results.iter().filter(|r| r.label != "obqac") {
        let p50 = r.step_time_ns.p50 as f64 / (base.step_time_ns.p50.max(1)) as f64;
        let mean = r.summary.psi.map_or(f64::NAN, |s| s.mean) / base_mean;
        out += &format!("  {:<10} {:>9.0}x ; {:>9.0}x\n", r.label, p50, mean);
    }
    out
}

/// Nanoseconds as microseconds, with three decimals below 10 us.
fn micros(ns: u64) -> String {
    let us = ns as f64 / 1e3;
    if us < 10.0 { format!("{us:.3}") } else { format!("{us:.1}") }
}

fn fmt4(v: &[f64; 4], p: usize) -> String {
    format!("{:.p$}, {:.p$}, {:.p$}, {:.p$}", v[0], v[1], v[2], v[3])
}

/// A table as aligned text or as Markdown.
fn render(head: &[&str], rows: &[Vec<String>], style: Style) -> String {
    match style {
        Style::Markdown => {
            // A `|` inside a cell (as in "max |u|") would split it.
            let row = |cells: Vec<&str>| {
                let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
                format!("| {} |\n", cells.join(" | "))
            };
            let mut out = row(head.to_vec()) + &format!("|{}\n", "---|".repeat(head.len()));
            for r in rows {
                out += &row(r.iter().map(String::as_str).collect());
            }
            out
        }
        Style::Plain => {
            let widths: Vec<usize> = (0..head.len())
                .map(|c| rows.iter().map(|r| r[c].chars().count()).chain([head[c].len()]).max().unwrap_or(0))
                .collect();
            let line = |cells: Vec<&str>| {
                let cols: Vec<String> = cells.iter().zip(&widths).map(|(c, w)| format!("{c:<w$}")).collect();
                cols.join("  ").trim_end().to_string() + "\n"
            };
            let mut out = line(head.to_vec());
            for r in rows {
                out += &line(r.iter().map(String::as_str).collect());
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_parse_kind_horizon_and_saturation() {
        let t: ControllerToken = "nmpc-20".parse().unwrap();
        assert_eq!((t.kind, t.horizon, t.saturate), (ControllerKind::Nmpc, Some(20), false));
        let t: ControllerToken = "LQR-sat".parse().unwrap();
        assert_eq!(
            (t.kind, t.horizon, t.saturate, t.label.as_str()),
            (ControllerKind::Lqr, None, true, "lqr-sat")
        );
        let t: ControllerToken = "lqr-sat-5".parse().unwrap();
        assert_eq!((t.horizon, t.saturate), (Some(5), true));
        let t: ControllerToken = "inmpc".parse().unwrap();
        assert_eq!((t.kind, t.horizon), (ControllerKind::Inmpc, None));
        assert!("obqac-3".parse::<ControllerToken>().is_err());
        assert!("mpc-3".parse::<ControllerToken>().unwrap_err().contains("unknown controller `mpc-3`"));
    }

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
