//! `obqac-train rl` (run by `obqac train rl`): trains the paper's RL baseline and writes its
//! policy file, the learning curve as CSV and as a figure.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use crate::ddpg::DdpgConfig;
use crate::env::EnvConfig;
use crate::learn::{EpisodeRecord, Observer, TrainConfig, train};
use obqac::commands::train::{TrainCommand, TrainRlArgs};
use obqac::commands::{CliError, load_config};
use obqac::train::{CSV_HEADER, csv_line};
use obqac_core::control::rl::policy::PolicyFile;
use obqac_core::sim::{Experiment, Scenario};

/// Sets the thread count of candle's CPU matrix products (it reads `RAYON_NUM_THREADS` at every
/// product), unless the environment already sets it.
///
/// Call it from `main` before any thread exists: changing the environment is only sound while
/// the process is single-threaded.
pub fn set_threads(cmd: &TrainCommand) {
    let threads = match cmd {
        TrainCommand::Rl(a) => a.threads,
        TrainCommand::Distil(a) => a.threads,
    };
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: called from `main` before any other thread is spawned (the documented
        // precondition), so no thread reads or writes the environment concurrently.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", threads.to_string()) };
    }
}

/// Runs `obqac-train ...`.
pub fn run(cmd: &TrainCommand) -> Result<(), CliError> {
    match cmd {
        TrainCommand::Rl(a) => run_rl(a),
        TrainCommand::Distil(a) => crate::distil::run(a),
    }
}

fn check(name: &str, v: f64, lo: f64, hi: f64) -> Result<f64, CliError> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(v)
    } else {
        Err(CliError::Usage(format!("--{name} = {v}: must be a finite number in ({lo}, {hi}]")))
    }
}

/// `v` in `[0, hi]`, 0 meaning the option is off.
fn check_off(name: &str, v: f64, hi: f64) -> Result<f64, CliError> {
    if v == 0.0 { Ok(0.0) } else { check(name, v, 0.0, hi) }
}

/// The run's settings from the scenario, the configuration and the flags.
pub fn config(a: &TrainRlArgs) -> Result<TrainConfig, CliError> {
    let user = load_config(a.config.as_ref())?;
    let scenario = a.scenario.or(if a.config.is_none() { Some(Scenario::PaperSim) } else { None });
    let exp = Experiment::new(scenario, &user).map_err(CliError::usage)?;
    let limits = exp.control.limits.limits();
    let env = EnvConfig {
        ts: exp.ts(),
        velocity_max: limits.velocity_max[1],
        action_max: match a.action_max {
            Some(v) => check("action-max", v, 0.0, limits.accel_max[1])?,
            None => limits.accel_max[1],
        },
        episode_steps: a.episode_steps,
        start_error_max: check("start-error", a.start_error, 0.0, 100.0)?,
        start_sigma: check_off("start-sigma", a.start_sigma, 100.0)?,
        ref_speed_max: exp.control.path.speed_mps,
        curvature_max: check_off("curvature-max", a.curvature_max, 100.0)?,
        error_to_next: a.error_to == obqac::commands::train::ErrorTo::Next,
        kd: 5.0,
        kc: 0.001,
    };
    Ok(TrainConfig {
        env,
        ddpg: DdpgConfig {
            gamma: 0.99,
            tau: 1e-3,
            actor_lr: check("actor-lr", a.actor_lr, 0.0, 1.0)?,
            critic_lr: check("critic-lr", a.critic_lr, 0.0, 1.0)?,
        },
        seed: a.seed,
        episodes: a.episodes,
        minibatch: 64,
        buffer: 1_000_000,
        learn_every: a.learn_every,
        ou_theta: 0.15,
        ou_sigma: 0.3,
        eval_every: a.eval_every,
        eval_episodes: 20,
        stop_after: a.stop_after,
        stop_success: 0.95,
    })
}

/// Writes the curve as it grows, and the policy and the figure at every checkpoint.
struct Files<'a> {
    args: &'a TrainRlArgs,
    csv: std::io::BufWriter<std::fs::File>,
    curve_path: PathBuf,
    plot_dir: PathBuf,
    bar: ProgressBar,
    write_err: Option<std::io::Error>,
}

impl Observer for Files<'_> {
    fn episode(&mut self, r: &EpisodeRecord) {
        self.bar.inc(1);
        if let Some((s, ret)) = r.eval {
            self.bar.set_message(format!("eval success {:.0} %, return {ret:.0}", 100.0 * s));
        }
        if let Err(e) = writeln!(self.csv, "{}", csv_line(r)) {
            self.write_err.get_or_insert(e);
        }
    }

    fn checkpoint(&mut self, policy: &PolicyFile, curve: &[EpisodeRecord]) -> anyhow::Result<()> {
        if let Some(e) = self.write_err.take() {
            return Err(anyhow::Error::new(e).context(format!("writing {}", self.curve_path.display())));
        }
        self.csv.flush().with_context(|| format!("writing {}", self.curve_path.display()))?;
        let out = &self.args.out;
        let tmp = out.with_extension("toml.tmp");
        std::fs::write(&tmp, policy.to_text()).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, out).with_context(|| format!("writing {}", out.display()))?;
        obqac::plots::plot_learning_curve(&self.plot_dir, curve)
            .with_context(|| format!("writing the learning curve into {}", self.plot_dir.display()))?;
        Ok(())
    }
}

fn run_rl(a: &TrainRlArgs) -> Result<(), CliError> {
    let cfg = config(a)?;
    let curve_path = a.curve.clone().unwrap_or_else(|| a.out.with_extension("curve.csv"));
    let plot_dir =
        a.plot.clone().unwrap_or_else(|| a.out.parent().map(Path::to_path_buf).unwrap_or_default());
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&curve_path).with_context(|| format!("creating {}", curve_path.display()))?,
    );
    writeln!(csv, "{CSV_HEADER}").with_context(|| format!("writing {}", curve_path.display()))?;
    let mut files =
        Files { args: a, csv, curve_path, plot_dir, bar: progress(cfg.episodes), write_err: None };
    let t0 = Instant::now();
    let out = train(&cfg, &mut files)?;
    files.bar.finish_and_clear();
    let t = &out.policy.training;
    eprintln!(
        "trained {} episodes in {:.0} s ({}); last evaluation: {:.0} % of {} episodes within 0.05 m",
        t.episodes,
        t0.elapsed().as_secs_f64(),
        t.stopped,
        100.0 * t.final_success_rate,
        cfg.eval_episodes
    );
    eprintln!(
        "wrote {}, {} and the learning curve in {}",
        a.out.display(),
        files.curve_path.display(),
        files.plot_dir.display()
    );
    Ok(())
}

fn progress(n: u64) -> ProgressBar {
    let bar = ProgressBar::new(n);
    let style =
        ProgressStyle::with_template("[{bar:40}] {pos}/{len} episodes, {elapsed} elapsed, {eta} left  {msg}")
            .expect("static template");
    bar.set_style(style);
    bar
}
