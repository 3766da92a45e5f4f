//! `obqac tune`: searches the braking law's parameters on the user's scenario and limits.
//!
//! The search is a documented grid refined around the best (coordinate search): starting from
//! the configured values, each round tries every parameter at its value times `1/f` and `f`
//! (steps of `round(16 (f - 1))`, 8 at first, for `intercept_steps`), skips a point already run,
//! keeps any candidate that improves the objective, and halves the step (`f <- sqrt f`) when a
//! round improves nothing. Every candidate runs the same
//! `--trials` random starts of `--seed` (in parallel over the trials); a candidate with any
//! constraint violation is rejected. Same arguments, same result (the order of evaluation and
//! the starts do not depend on the thread schedule).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;

use super::output::emit;
use super::{CliError, load_config};
use obqac_core::control::obqac_braking::BrakingParams;
use obqac_core::control::{ControllerSpec, ObqacGains, ObqacLaw};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::run::{Start, run_trial};
use obqac_core::sim::{Experiment, Scenario};

/// What `obqac tune` minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Mean Xi over the trials.
    Xi,
    /// Median reach step (a start never reached counts as K + 1); ties by mean Xi.
    Reach,
    /// Mean Xi plus mean Pi (eq. 22, both).
    #[value(name = "xi+pi")]
    #[serde(rename = "xi+pi")]
    XiPi,
}

/// The law whose parameters are searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TuneLaw {
    /// The braking-aware law (`[obqac] law = "braking"`).
    Braking,
}

/// Arguments of `obqac tune`.
#[derive(Args, Debug, Clone)]
pub struct TuneArgs {
    /// Scenario whose values lie under `--config` (default paper-sim when no config is given).
    #[arg(long, value_parser = crate::args::scenario())]
    pub scenario: Option<Scenario>,
    /// TOML file with the user's [path], [limits], [obqac], [sim] (the search starts from its
    /// [obqac] values).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The law to tune.
    #[arg(long, value_enum, default_value = "braking")]
    pub law: TuneLaw,
    /// Random starts per candidate.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub trials: u64,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// What to minimise.
    #[arg(long, value_enum, default_value = "xi")]
    pub objective: Objective,
    /// Refinement rounds at most.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=50))]
    pub rounds: u32,
    /// Print JSON instead of the snippet and the table.
    #[arg(long)]
    pub json: bool,
    /// Write the trade-off figure into this folder.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// One evaluated candidate.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    /// The searched parameters, under their `[obqac]` key names.
    #[serde(flatten)]
    pub params: BrakingParams,
    /// Mean Xi.
    #[serde(rename = "Xi")]
    pub xi: f64,
    /// Mean Pi.
    #[serde(rename = "Pi")]
    pub pi: f64,
    /// Median reach step (K + 1 for a start never reached).
    pub reach_median: f64,
    /// Trials that reached the path.
    pub reached: usize,
    /// Constraint violations, summed over trials.
    pub violations: u64,
    /// The objective's value (infinite when rejected).
    pub objective: f64,
}

/// The JSON document of `obqac tune --json`.
#[derive(Debug, Serialize)]
pub struct TuneJson<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Objective.
    pub objective: Objective,
    /// Trials per candidate.
    pub trials: u64,
    /// Seed.
    pub seed: u64,
    /// The starting point (the configured values).
    pub initial: &'a Candidate,
    /// The best candidate.
    pub best: &'a Candidate,
    /// Every candidate, in evaluation order.
    pub candidates: &'a [Candidate],
}

/// Runs `obqac tune`.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    let user = load_config(args.config.as_ref())?;
    let scenario = args.scenario.or(if args.config.is_none() { Some(Scenario::PaperSim) } else { None });
    let exp = Experiment::new(scenario, &user).map_err(CliError::usage)?;
    exp.check_size(args.trials).map_err(CliError::usage)?;
    let TuneLaw::Braking = args.law;
    let spec = exp.spec(Some(ControllerKind::Obqac), None).map_err(CliError::usage)?;
    let ControllerSpec::Obqac(mut gains) = spec else {
        return Err(CliError::Usage("the obqac section did not give an OBQAC controller".into()));
    };
    gains.law = ObqacLaw::Braking;
    let (candidates, best) = search(&exp, &gains, args);
    let best_c = &candidates[best];
    if !best_c.objective.is_finite() {
        return Err(CliError::Runtime(anyhow::anyhow!(
            "every candidate violated a constraint or failed; nothing to recommend"
        )));
    }
    if let Some(dir) = &args.plot {
        let points: Vec<(f64, f64, bool)> = candidates
            .iter()
            .enumerate()
            .filter(|(_, c)| c.objective.is_finite())
            .map(|(i, c)| (c.xi, c.reach_median, i == best))
            .collect();
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("creating {}: {e}", dir.display())))?;
        for f in crate::plots::plot_tradeoff(dir, &points)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("writing figures into {}: {e}", dir.display())))?
        {
            eprintln!("wrote {}", f.display());
        }
    }
    let text = if args.json {
        let doc = TuneJson {
            scenario: &exp.scenario,
            objective: args.objective,
            trials: args.trials,
            seed: args.seed,
            initial: &candidates[0],
            best: best_c,
            candidates: &candidates,
        };
        serde_json::to_string_pretty(&doc).map_err(|e| CliError::Runtime(e.into()))? + "\n"
    } else {
        report(&exp, args, &candidates, best)
    };
    emit(&text).map_err(|e| CliError::Runtime(e.into()))
}

/// The `i`-th parameter moved one step up (`up`) or down with factor `f`, inside its declared
/// range (`None` when the move leaves it unchanged).
fn moved(p: &BrakingParams, i: usize, f: f64, up: bool) -> Option<BrakingParams> {
    let mut q = *p;
    let scale = |v: f64, hi: f64| if up { (v * f).min(hi) } else { (v / f).max(1e-3) };
    match i {
        0 => q.gain_pos = scale(p.gain_pos, 100.0),
        1 => q.gain_heading = scale(p.gain_heading, 100.0),
        2 => q.accel_fraction = scale(p.accel_fraction, 1.0),
        3 => {
            let step = ((f - 1.0) * 16.0).round().max(1.0) as usize;
            q.intercept_steps =
                if up { (p.intercept_steps + step).min(200) } else { p.intercept_steps.saturating_sub(step) };
        }
        4 => q.intercept_speed_fraction = scale(p.intercept_speed_fraction, 1.0),
        _ => q.near_m = scale(p.near_m, 1000.0),
    }
    (q != *p).then_some(q)
}

/// Coordinate search; returns every candidate (the first is the starting point) and the index of
/// the best.
fn search(exp: &Experiment, gains: &ObqacGains, args: &TuneArgs) -> (Vec<Candidate>, usize) {
    let mut all = vec![evaluate(exp, gains, &gains.braking, args)];
    let mut best = 0;
    let mut f = 1.5f64;
    for _ in 0..args.rounds {
        let mut improved = false;
        for i in 0..6 {
            for up in [true, false] {
                let Some(p) = moved(&all[best].params, i, f, up) else { continue };
                if all.iter().any(|c| c.params == p) {
                    // Moving back to a point already run (down after up): same starts, same result.
                    continue;
                }
                let c = evaluate(exp, gains, &p, args);
                all.push(c);
                if all.last().expect("pushed").objective < all[best].objective {
                    best = all.len() - 1;
                    improved = true;
                }
            }
        }
        if !improved {
            f = f.sqrt();
        }
    }
    (all, best)
}

/// Runs the trials of one candidate.
fn evaluate(exp: &Experiment, gains: &ObqacGains, p: &BrakingParams, args: &TuneArgs) -> Candidate {
    let setup = exp.run_setup();
    let g = ObqacGains { braking: *p, ..gains.clone() };
    let spec = ControllerSpec::Obqac(g);
    let make = || spec.build(setup.limits, setup.ts).expect("OBQAC with a diagonal or SPD W builds");
    let runs: Vec<_> = (0..args.trials as usize)
        .into_par_iter()
        .map(|i| run_trial(&make, &setup, &exp.sim, Start::Random, args.seed, i).metrics)
        .collect();
    let n = runs.len() as f64;
    let xi = runs.iter().map(|m| m.xi).sum::<f64>() / n;
    let pi = runs.iter().map(|m| m.pi).sum::<f64>() / n;
    let mut reach: Vec<f64> =
        runs.iter().map(|m| m.reach_step.map_or(m.k as f64 + 1.0, |s| s as f64)).collect();
    reach.sort_by(f64::total_cmp);
    let reach_median = reach[reach.len() / 2];
    let violations: u64 = runs.iter().map(|m| m.constraint_violations).sum();
    let objective = if violations > 0 || !xi.is_finite() {
        f64::INFINITY
    } else {
        match args.objective {
            Objective::Xi => xi,
            // Steps dominate; Xi (well below 1) breaks ties.
            Objective::Reach => reach_median + xi,
            Objective::XiPi => xi + pi,
        }
    };
    Candidate {
        params: *p,
        xi,
        pi,
        reach_median,
        reached: runs.iter().filter(|m| m.reach_step.is_some()).count(),
        violations,
        objective,
    }
}

/// The TOML snippet and the trade-off table.
fn report(exp: &Experiment, args: &TuneArgs, all: &[Candidate], best: usize) -> String {
    let b = &all[best].params;
    let mut out = format!(
        "scenario {}, objective {:?}, {} trials per candidate, seed {}, {} candidates\n\n",
        exp.scenario,
        args.objective,
        args.trials,
        args.seed,
        all.len()
    );
    out += "# best parameters found (obqac tune); paste into the configuration file\n[obqac]\nlaw = \"braking\"\n";
    out += &format!("brake_gain_pos = {}\n", short(b.gain_pos));
    out += &format!("brake_gain_heading = {}\n", short(b.gain_heading));
    out += &format!("brake_accel_fraction = {}\n", short(b.accel_fraction));
    out += &format!("intercept_steps = {}\n", b.intercept_steps);
    out += &format!("intercept_speed_fraction = {}\n", short(b.intercept_speed_fraction));
    out += &format!("brake_near_m = {}\n\n", short(b.near_m));
    out += "trade-off found (the Pareto front of mean Xi, mean Pi and median reach step over the candidates; * best, = start):\n";
    out += &format!(
        "{:<3} {:>10} {:>10} {:>8} {:>8} {:>9} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}\n",
        "", "Xi", "Pi", "reach", "reached", "viol.", "p_pos", "p_head", "a_frac", "steps", "v_frac", "near"
    );
    for (i, c) in all.iter().enumerate().filter(|(i, c)| *i == best || *i == 0 || on_front(c, all)) {
        let mark = if i == best {
            "*"
        } else if i == 0 {
            "="
        } else {
            ""
        };
        out += &format!(
            "{:<3} {:>10.6} {:>10.6} {:>8.0} {:>8} {:>9} {:>6} {:>6} {:>6} {:>5} {:>6} {:>6}\n",
            mark,
            c.xi,
            c.pi,
            c.reach_median,
            format!("{}/{}", c.reached, args.trials),
            c.violations,
            short(c.params.gain_pos),
            short(c.params.gain_heading),
            short(c.params.accel_fraction),
            c.params.intercept_steps,
            short(c.params.intercept_speed_fraction),
            short(c.params.near_m)
        );
    }
    out
}

/// True when no other feasible candidate is at least as good in Xi, Pi and reach and better in one.
fn on_front(c: &Candidate, all: &[Candidate]) -> bool {
    if !c.objective.is_finite() {
        return false;
    }
    let le = |a: &Candidate| a.xi <= c.xi && a.pi <= c.pi && a.reach_median <= c.reach_median;
    let lt = |a: &Candidate| a.xi < c.xi || a.pi < c.pi || a.reach_median < c.reach_median;
    !all.iter().any(|a| a.objective.is_finite() && le(a) && lt(a))
}

/// A value with at most four significant decimals, for the snippet.
fn short(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0');
    if s.ends_with('.') { format!("{s}0") } else { s.to_string() }
}
