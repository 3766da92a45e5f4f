//! `obqac sim`: closed-loop simulation of one controller in one scenario.

use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use super::output::{RunJson, TrialsJson, emit, run_table, summary_table, write_csv};
use super::{CliError, load_config};
use crate::trials::run_trials;
use obqac_core::analysis::summary::Summary;
use obqac_core::setup::ControllerKind;
use obqac_core::sim::run::Start;
use obqac_core::sim::{Experiment, Scenario};

/// Arguments of `obqac sim`.
#[derive(Args, Debug, Clone)]
pub struct SimArgs {
    /// Scenario whose values lie under `--config` (default paper-sim when no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file with any of [controller], [path], [limits], [obqac], [nmpc], [inmpc], [lqr], [sim].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Controller (default: [controller] kind).
    #[arg(long, value_parser = crate::args::controller_kind())]
    pub controller: Option<ControllerKind>,
    /// Horizon of the predictive controllers.
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Deterministic start: D metres from P_0 along world bearing BEARING (rad), heading = path
    /// heading + DHEADING (rad).
    #[arg(long, value_name = "D,BEARING,DHEADING", value_parser = parse_start)]
    pub start: Option<(f64, f64, f64)>,
    /// Monte Carlo trials over random starts.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub trials: u64,
    /// Seed of the random starts and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Laps (sets path.end = "loop").
    #[arg(long)]
    pub laps: Option<u32>,
    /// Reference speed, m/s.
    #[arg(long)]
    pub speed: Option<f64>,
    /// Pose noise sigma on x and y, m.
    #[arg(long)]
    pub noise_pos: Option<f64>,
    /// Pose noise sigma on the heading, rad.
    #[arg(long)]
    pub noise_heading: Option<f64>,
    /// First-order actuator lag, s.
    #[arg(long)]
    pub tau: Option<f64>,
    /// Command delay, steps.
    #[arg(long)]
    pub delay: Option<u32>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write the per-step log of the (first) run as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write PNG and SVG figures into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// A run counts as bounded when its planar error stays within M metres over the last 75 % of
    /// the run (beside the reach criterion, which needs convergence).
    #[arg(long, value_name = "M", default_value_t = obqac_core::analysis::metrics::BOUNDED_WITHIN_M,
          value_parser = crate::args::bounded_within)]
    pub bounded_within: f64,
}

pub(crate) fn parse_start(s: &str) -> Result<(f64, f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|_| format!("`{p}` is not a number")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [d, b, h] if v.iter().all(|x| x.is_finite()) && *d >= 0.0 => Ok((*d, *b, *h)),
        [_, _, _] => Err("D must be >= 0 and all values finite".into()),
        _ => Err(format!("expected D,BEARING,DHEADING (3 numbers), got {} values", v.len())),
    }
}

impl SimArgs {
    /// The experiment these arguments describe (scenario, file, then flags).
    pub fn experiment(&self) -> Result<Experiment, CliError> {
        let mut user = load_config(self.config.as_ref())?;
        if let Some(l) = self.laps {
            user.set("path", "laps", l as i64);
            user.set("path", "end", "loop");
        }
        let floats = [
            ("path", "speed_mps", self.speed),
            ("sim", "noise_pos_sigma_m", self.noise_pos),
            ("sim", "noise_heading_sigma_rad", self.noise_heading),
            ("sim", "actuator_tau_s", self.tau),
        ];
        for (section, key, v) in floats {
            if let Some(v) = v {
                user.set(section, key, v);
            }
        }
        if let Some(d) = self.delay {
            user.set("sim", "delay_steps", d as i64);
        }
        let scenario = self.scenario.or(if self.config.is_none() { Some(Scenario::PaperSim) } else { None });
        Experiment::new(scenario, &user).map_err(CliError::usage)
    }
}

/// Runs `obqac sim`.
pub fn run(args: &SimArgs) -> Result<(), CliError> {
    let exp = args.experiment()?;
    exp.check_size(args.trials).map_err(CliError::usage)?;
    let spec = exp.spec(args.controller, args.horizon).map_err(CliError::usage)?;
    let setup = exp.run_setup().with_clock(&obqac_ipc::MonoClock);
    let (limits, ts) = (setup.limits, setup.ts);
    // Build once up front so a solver set-up problem is reported before any run.
    spec.build(limits, ts).map_err(CliError::usage)?;
    let start = match args.start {
        Some((distance, bearing, dheading)) => Start::Fixed { distance, bearing, dheading },
        None => Start::Random,
    };
    let n = args.trials as usize;
    let bar = progress(n);
    let make = || spec.build(limits, ts).expect("built once above");
    let mut trials = run_trials(make, &setup, &exp.sim, start, n, args.seed, &|| bar.inc(1));
    bar.finish_and_clear();
    for t in &mut trials {
        t.metrics.judge_bounded(args.bounded_within);
    }

    if let Some(path) = &args.csv {
        write_csv(path, &trials[0].log)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing {}: {e}", path.display())))?;
    }
    if let Some(dir) = &args.plot {
        plot(dir, &trials, &exp)?;
    }
    print(args, &exp.scenario, &trials)
}

fn progress(n: usize) -> ProgressBar {
    if n < 10 {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} trials, {eta} left")
            .expect("static template"),
    );
    bar.set_message("simulating");
    bar
}

fn print(args: &SimArgs, scenario: &str, trials: &[obqac_core::sim::RunResult]) -> Result<(), CliError> {
    let json_err = |e: serde_json::Error| CliError::Runtime(e.into());
    let text = if trials.len() == 1 {
        if args.json {
            serde_json::to_string_pretty(&RunJson::new(&trials[0], scenario, 0)).map_err(json_err)? + "\n"
        } else {
            run_table(&trials[0], scenario)
        }
    } else {
        let summary = Summary::of(trials.iter().map(|t| &t.metrics));
        if args.json {
            let doc = TrialsJson {
                trials: trials.iter().enumerate().map(|(i, t)| RunJson::new(t, scenario, i)).collect(),
                summary,
            };
            serde_json::to_string_pretty(&doc).map_err(json_err)? + "\n"
        } else {
            summary_table(&summary, &trials[0].controller, scenario)
        }
    };
    emit(&text).map_err(|e| CliError::Runtime(e.into()))
}

fn plot(
    dir: &std::path::Path,
    trials: &[obqac_core::sim::RunResult],
    exp: &Experiment,
) -> Result<(), CliError> {
    use crate::plots::{plot_run, plot_trials};
    let fail = |e: crate::plots::PlotError| {
        CliError::Runtime(anyhow::anyhow!("writing figures into {}: {e}", dir.display()))
    };
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("creating {}: {e}", dir.display())))?;
    let setup = exp.run_setup();
    let mut files = plot_run(dir, &trials[0], &exp.reference, &setup.limits, setup.ts).map_err(fail)?;
    if trials.len() > 1 {
        files.extend(plot_trials(dir, trials).map_err(fail)?);
    }
    tracing::info!(count = files.len(), dir = %dir.display(), "figures written");
    Ok(())
}
