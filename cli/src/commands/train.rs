//! `obqac train rl`: trains the paper's RL baseline and writes its policy file, the learning
//! curve as CSV and as a figure. The training itself (and its network library, candle) lives in
//! its own binary, `obqac-train`, next to this one: the tool, the demo and the daemon never
//! compile or link it. `obqac train ...` runs `obqac-train ...` with the same arguments, building
//! it first when run from a source tree.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::CliError;
use crate::stack::find_binary;
use obqac_core::sim::Scenario;

/// `obqac train ...`.
#[derive(Subcommand, Debug, Clone)]
pub enum TrainCommand {
    /// Train the paper's RL baseline (a 1-D DDPG agent used for the body x and y axes).
    Rl(TrainRlArgs),
    /// Distil the whole-run optimum (`obqac bound`) into a small network: the distilled law.
    Distil(TrainDistilArgs),
}

/// Arguments of `obqac train distil` (docs/distilled.md).
#[derive(Args, Debug, Clone)]
pub struct TrainDistilArgs {
    /// Scenario of the teacher's starts (default paper-sim when no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file with any of the sections `obqac sim` reads, laid over the scenario.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// More scenarios whose starts are added to the teacher's (each with its own limits and
    /// speed), comma-separated; `--starts-also` of them each.
    #[arg(long, value_delimiter = ',', value_parser = crate::args::scenario())]
    pub also: Vec<Scenario>,
    /// Starts of the first dataset (one teacher solve each).
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub starts: u64,
    /// Starts of each `--also` scenario.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub starts_also: u64,
    /// Rounds of re-solving from the states the student visits, each followed by a refit.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(0..=100))]
    pub rounds: u64,
    /// New starts per round (the student runs from each; the teacher re-solves from its states).
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub round_starts: u64,
    /// Steps of each teacher solve (a window of the run; the approach and some tracking).
    #[arg(long, default_value_t = 360, value_parser = clap::value_parser!(u64).range(20..=100_000))]
    pub window: u64,
    /// SQP iterations of each teacher solve at most.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=200))]
    pub iterations: u32,
    /// Fit epochs per round.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub epochs: u64,
    /// Hidden layer widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub hidden: Vec<usize>,
    /// Seed of the training starts and of every random number of the fit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the held-out starts of the learning curve (must differ from --seed).
    #[arg(long, default_value_t = 1001)]
    pub eval_seed: u64,
    /// Held-out starts of the learning curve (one whole-run bound each, solved once).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(0..=10_000))]
    pub eval_starts: u64,
    /// Policy file to write.
    #[arg(long, default_value = "distilled-policy.toml")]
    pub out: PathBuf,
    /// Folder of the cached teacher data (default: the policy file's name with `.data`); a
    /// rerun with the same settings reads it instead of solving again.
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Threads of the teacher's solves and of the network library.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub threads: u16,
}

/// `obqac train rl --error-to`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ErrorTo {
    /// `q_k - P_k`.
    Current,
    /// `q_k - P_{k+1}`.
    Next,
}

/// Arguments of `obqac train rl`. The defaults are the authors' settings where they are known
/// (README, "The RL baseline").
#[derive(Args, Debug, Clone)]
pub struct TrainRlArgs {
    /// Scenario whose period, limits and path speed the agent trains for (default paper-sim when
    /// no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file: [controller] period_s, [limits] (the x axis: velocity and acceleration box),
    /// [path] speed_mps (the largest reference speed).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Most episodes (the paper: at most 5000).
    #[arg(long, default_value_t = 5000, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub episodes: u64,
    /// Seed of every random number of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Policy file to write.
    #[arg(long, default_value = "rl-policy.toml")]
    pub out: PathBuf,
    /// Learning curve CSV (default: the policy file with `.curve.csv`).
    #[arg(long)]
    pub curve: Option<PathBuf>,
    /// Folder for the learning-curve figure (PNG and SVG; default: the policy file's folder).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Steps per episode (the paper's EPISODE_STEPS).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(10..=100_000))]
    pub episode_steps: u64,
    /// One minibatch update every this many steps.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub learn_every: u64,
    /// Initial error drawn in [-E, E], m.
    #[arg(long, default_value_t = 1.0)]
    pub start_error: f64,
    /// Initial error drawn from a normal law of this standard deviation instead of --start-error,
    /// m (the authors' starts near the path: 0.15); 0: off.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub start_sigma: f64,
    /// Acceleration of the action 1, m/s^2, at most the [limits] x rate (default: that rate; the
    /// authors' agent: 0.15).
    #[arg(long, value_name = "A")]
    pub action_max: Option<f64>,
    /// The error the agent observes: to the reference now (`current`, P_k) or after the step
    /// (`next`, P_{k+1}, the authors'); recorded in the policy file, the controller follows it.
    #[arg(long, value_enum, default_value_t = ErrorTo::Current)]
    pub error_to: ErrorTo,
    /// Train on references that turn as a non-turning body sees a curve: per episode a curvature
    /// drawn in [0, K] 1/m and a random phase; 0: straight references only.
    #[arg(long, value_name = "K", default_value_t = 0.0)]
    pub curvature_max: f64,
    /// Greedy evaluation every this many episodes.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub eval_every: u64,
    /// Stop after this many consecutive evaluations with success >= 0.95.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub stop_after: u64,
    /// Actor learning rate (Adam).
    #[arg(long, default_value_t = 1e-4)]
    pub actor_lr: f64,
    /// Critic learning rate (Adam).
    #[arg(long, default_value_t = 1e-3)]
    pub critic_lr: f64,
    /// Threads of the network library's matrix products. The networks are small (64 x 100):
    /// with 2 threads a run took 1.5 x the wall time of 1 and 2900 x the context switches, for
    /// the same result bit for bit. `RAYON_NUM_THREADS` in the environment wins over this.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub threads: u16,
}

/// The trainer's binary.
pub const TRAINER: &str = "obqac-train";

/// Runs `obqac train ...`: `obqac-train` with the arguments after `train` (clap has checked them
/// already), its exit status passed on.
pub fn run(_cmd: &TrainCommand) -> Result<(), CliError> {
    let exe = trainer()?;
    let status = std::process::Command::new(&exe)
        .args(std::env::args_os().skip(2))
        .status()
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("running {}: {e}", exe.display())))?;
    match status.code() {
        Some(0) => Ok(()),
        Some(2) => Err(CliError::Usage(format!("{TRAINER} refused its input ({status})"))),
        _ => Err(CliError::Runtime(anyhow::anyhow!("{TRAINER} failed ({status})"))),
    }
}

/// `obqac-train` next to this executable; from a source tree (`cargo run`) it is built first with
/// this build's profile.
fn trainer() -> Result<PathBuf, CliError> {
    let source = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml"));
    if std::env::var_os("CARGO").is_some() || (find_binary(TRAINER).is_none() && source.is_file()) {
        let release =
            std::env::current_exe().ok().is_some_and(|p| p.components().any(|c| c.as_os_str() == "release"));
        let mut cmd = crate::stack::cargo_command();
        cmd.args(["build", "--quiet", "-p", TRAINER, "--bin", TRAINER])
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
        if release {
            cmd.arg("--release");
        }
        let status =
            cmd.status().map_err(|e| CliError::Runtime(anyhow::anyhow!("running cargo build: {e}")))?;
        if !status.success() {
            return Err(CliError::Runtime(anyhow::anyhow!("cargo build -p {TRAINER} failed ({status})")));
        }
    }
    find_binary(TRAINER).ok_or_else(|| {
        CliError::Runtime(anyhow::anyhow!(
            "cannot find {TRAINER} next to this executable: build it (cargo build --release -p {TRAINER}) \
             or install it beside obqac (systemd/install.sh does)"
        ))
    })
}
