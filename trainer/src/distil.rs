//! `obqac-train distil` (run by `obqac train distil`): distils the whole-run optimum into the
//! distilled law's network.
//!
//! 1. Teacher data: from each start the bound ([`obqac_core::analysis::bound`]) over a window of
//!    the run, warm-started from the better of the authors' law and the braking law; every step
//!    of the optimal plan gives `(features, optimal rate fractions)`. The starts are solved in
//!    parallel and cached, so a rerun with the same settings does not solve again.
//! 2. A supervised fit of the network (candle, Adam, mean squared error on the tanh outputs).
//! 3. Rounds of re-solving from the states the student visits (DAgger): the student runs from
//!    new starts, the teacher solves the rest of the window from its states (with its applied
//!    command: the rate box makes it state), the labels join the dataset, the network is refitted.
//!
//! After every fit the student runs from held-out starts (another seed) against their whole-run
//! bounds: the learning curve. Everything random comes from the seed; the run is reproducible.

use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use obqac::commands::train::TrainDistilArgs;
use obqac::commands::{CliError, load_config};
use obqac_core::analysis::bound::{self, BoundParams, MidRun};
use obqac_core::control::distilled::policy::{
    DistilTraining, DistilledPolicyFile, FORMAT, FeatureLayout, LayerWeights, Normalisation, OUTPUTS, VERSION,
};
use obqac_core::control::distilled::{DistilledPolicy, OUTPUT_GAIN, features};
use obqac_core::control::{Controller, ControllerSpec, ObqacGains, ObqacLaw};
use obqac_core::model::{Control, State};
use obqac_core::sim::run::{RunResult, RunSetup, Start, run_once, trial_rng};
use obqac_core::sim::{Experiment, Scenario};

/// Preview offsets the network reads (steps).
pub const PREVIEW: [usize; 8] = [0, 1, 2, 4, 8, 16, 32, 64];
/// The last steps of a teacher window are not labelled: the window's end distorts them.
const TAIL: usize = 80;
/// States of a student run the teacher re-solves from (steps after the start).
const VISITS: [usize; 8] = [4, 12, 24, 40, 60, 85, 115, 150];
/// First state re-solved from on an `--also` scenario, and the steps between the next ones.
const ALSO_FIRST: usize = 5;
const ALSO_STRIDE: usize = 90;
/// Minibatch size of the fit.
const BATCH: usize = 512;
/// Version of the cached data's layout (bump when the features or labels change).
const CACHE_VERSION: u32 = 1;

/// One labelled state.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Features ([`features::compute`]).
    pub x: Vec<f32>,
    /// Optimal rate fractions divided by [`OUTPUT_GAIN`], in the network's `[-1, 1]`.
    pub y: [f32; OUTPUTS],
}

/// A scenario's experiment with its name.
struct Arena {
    name: String,
    exp: Experiment,
}

/// One row of the learning curve.
#[derive(Debug, Clone)]
struct CurveRow {
    round: u64,
    epoch: u64,
    samples: usize,
    loss: f64,
    eval_mean: f64,
    eval_worst: f64,
    elapsed_s: f64,
}

/// Runs `obqac-train distil`.
pub fn run(a: &TrainDistilArgs) -> Result<(), CliError> {
    if a.eval_seed == a.seed {
        return Err(CliError::Usage("--eval-seed must differ from --seed (held-out starts)".into()));
    }
    if a.hidden.is_empty() || a.hidden.len() > 4 || a.hidden.iter().any(|&h| h == 0 || h > 256) {
        return Err(CliError::Usage(format!("--hidden {:?}: 1 to 4 widths in [1, 256]", a.hidden)));
    }
    let user = load_config(a.config.as_ref())?;
    let main = a.scenario.or(if a.config.is_none() { Some(Scenario::PaperSim) } else { None });
    let mut arenas = vec![Arena {
        name: main.map_or("custom".into(), |s| s.name().to_string()),
        exp: Experiment::new(main, &user).map_err(CliError::usage)?,
    }];
    for s in &a.also {
        let exp =
            Experiment::new(Some(*s), &obqac_core::config::ConfigFile::default()).map_err(CliError::usage)?;
        arenas.push(Arena { name: s.name().into(), exp });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.into())
        .build()
        .map_err(|e| CliError::Runtime(e.into()))?;
    pool.install(|| train(a, &arenas)).map_err(CliError::Runtime)
}

/// The teacher's solver settings.
fn params(a: &TrainDistilArgs) -> BoundParams {
    BoundParams { max_iterations: a.iterations, ..BoundParams::default() }
}

/// The whole pipeline.
fn train(a: &TrainDistilArgs, arenas: &[Arena]) -> Result<()> {
    let t0 = Instant::now();
    let cache = a.cache.clone().unwrap_or_else(|| a.out.with_extension("data"));
    std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let mut data = Vec::new();
    for (n, arena) in arenas.iter().enumerate() {
        let starts = if n == 0 { a.starts } else { a.starts_also };
        let key =
            format!("v{CACHE_VERSION} teacher {} seed {} starts {starts} {}", arena.name, a.seed, knobs(a));
        let file = cache.join(format!("teacher-{}.bin", arena.name));
        let got = cached(&file, &key, || {
            let bar = progress(starts, &format!("teacher {}", arena.name));
            let out: Vec<Vec<Sample>> = (0..starts)
                .into_par_iter()
                .map(|i| {
                    let r = teacher_start(a, &arena.exp, i);
                    bar.inc(1);
                    r
                })
                .collect::<Result<_>>()?;
            bar.finish_and_clear();
            Ok(out.into_iter().flatten().collect())
        })?;
        data.extend(got);
    }
    eprintln!("teacher data: {} labelled states ({:.0} s)", data.len(), t0.elapsed().as_secs_f64());
    let eval = held_out(a, &arenas[0], &cache)?;
    let norm = normalisation(&data);
    let mut net = Net::new(&a.hidden, &mut rng)?;
    let mut curve = Vec::new();
    let mut policy = None;
    for round in 0..=a.rounds {
        if round > 0 {
            let student = policy.as_ref().context("a fitted student")?;
            let key = format!(
                "v{CACHE_VERSION} round {round} seed {} {} data {}",
                a.seed,
                round_knobs(a),
                data.len()
            );
            for (n, arena) in arenas.iter().enumerate() {
                let file = cache.join(format!("round-{round}-{}.bin", arena.name));
                let got = cached(&file, &key, || dagger_round(a, arena, n == 0, student, round))?;
                eprintln!(
                    "round {round}: {} states re-solved from the student's runs on {}",
                    got.len(),
                    arena.name
                );
                data.extend(got);
            }
        }
        let losses = net.fit(&data, &norm, a.epochs, &mut rng)?;
        let file = net.policy_file(a, &norm, &data, &curve, t0, arenas)?;
        let p = DistilledPolicy::new(file, "student").context("the fitted network")?;
        let (mean, worst) = evaluate(&arenas[0].exp, &p, a.eval_seed, &eval);
        eprintln!(
            "round {round}: {} states, loss {:.5}, held-out Xi / bound mean {mean:.4}, worst {worst:.4} ({:.0} s)",
            data.len(),
            losses.last().copied().unwrap_or(f64::NAN),
            t0.elapsed().as_secs_f64()
        );
        let n = losses.len();
        for (e, loss) in losses.into_iter().enumerate() {
            let last = e + 1 == n;
            curve.push(CurveRow {
                round,
                epoch: e as u64 + 1,
                samples: data.len(),
                loss,
                eval_mean: if last { mean } else { f64::NAN },
                eval_worst: if last { worst } else { f64::NAN },
                elapsed_s: t0.elapsed().as_secs_f64(),
            });
        }
        policy = Some(p);
        // A checkpoint after every round: a long run that is stopped keeps its last fit.
        let file = net.policy_file(a, &norm, &data, &curve, t0, arenas)?;
        write_outputs(a, &file, &curve)?;
    }
    eprintln!(
        "trained in {:.0} s on {} states; wrote {} and {}",
        t0.elapsed().as_secs_f64(),
        data.len(),
        a.out.display(),
        a.out.with_extension("curve.csv").display()
    );
    Ok(())
}

/// The settings the teacher's labels depend on (the cache key).
fn knobs(a: &TrainDistilArgs) -> String {
    format!(
        "window {} iterations {} preview {PREVIEW:?} tail {TAIL} config {:?}",
        a.window, a.iterations, a.config
    )
}

/// The settings a round's data depends on besides the teacher's: the student, hence the fit.
fn round_knobs(a: &TrainDistilArgs) -> String {
    format!(
        "{} visits {VISITS:?} also {ALSO_FIRST}+{ALSO_STRIDE} round_starts {} hidden {:?} epochs {}",
        knobs(a),
        a.round_starts,
        a.hidden,
        a.epochs
    )
}

/// A warm start for the teacher: the better (by `Xi`) of the authors' law and the braking law.
fn warm_run(exp: &Experiment, start: Start, seed: u64, i: u64) -> RunResult {
    let setup = exp.run_setup();
    let runs = [ObqacLaw::Authors, ObqacLaw::Braking].map(|law| {
        let gains = ObqacGains { law, ..exp_gains(exp) };
        let make =
            || ControllerSpec::Obqac(gains.clone()).build(setup.limits, setup.ts).expect("valid gains");
        obqac_core::sim::run::run_trial(&make, &setup, &exp.sim, start, seed, i as usize)
    });
    let [a, b] = runs;
    if b.metrics.xi < a.metrics.xi { b } else { a }
}

/// The experiment's `[obqac]` gains.
fn exp_gains(exp: &Experiment) -> ObqacGains {
    match ControllerSpec::from_config(obqac_core::setup::ControllerKind::Obqac, &exp.file, None) {
        Ok(ControllerSpec::Obqac(g)) => g,
        _ => ObqacGains::default(),
    }
}

/// Teacher labels of start `i` of the training seed.
fn teacher_start(a: &TrainDistilArgs, exp: &Experiment, i: u64) -> Result<Vec<Sample>> {
    let warm = warm_run(exp, Start::Random, a.seed, i);
    let commands: Vec<Control> = warm.log.iter().map(|r| Control::from(r.u)).collect();
    let start = MidRun { step: 0, q: warm.start, u_prev: Control::zeros() };
    label(a, exp, &start, &commands)
}

/// Solves the window from `start`, warm-started from `warm` (commands from `start.step` on), and
/// labels every step of the optimal plan but the tail.
fn label(a: &TrainDistilArgs, exp: &Experiment, start: &MidRun, warm: &[Control]) -> Result<Vec<Sample>> {
    let setup = exp.run_setup();
    let left = exp.reference.last_index.saturating_sub(start.step);
    let w = (a.window as usize).min(left).min(warm.len());
    if w == 0 {
        return Ok(Vec::new());
    }
    let b = bound::solve_from(setup.reference, start, setup.limits, setup.ts, &warm[..w], &params(a))
        .with_context(|| format!("the teacher's solve from step {}", start.step))?;
    let keep = if w == left { w } else { w.saturating_sub(TAIL).max(1) };
    let (mut q, mut u_prev) = (start.q, start.u_prev);
    let mut f = vec![0.0; features::count(PREVIEW.len())];
    let mut out = Vec::with_capacity(keep);
    for (k, u) in b.commands.iter().take(keep).enumerate() {
        let window = setup.reference.window(start.step + k, PREVIEW[PREVIEW.len() - 1]);
        if features::compute(&q, window, &u_prev, &setup.limits, setup.ts, &PREVIEW, &mut f) {
            out.push(Sample { x: f.iter().map(|&v| v as f32).collect(), y: target(u, &u_prev, &setup) });
        }
        q = obqac_core::model::step(&q, u, setup.ts);
        u_prev = *u;
    }
    Ok(out)
}

/// The network's target for the optimal command `u` after `u_prev`.
fn target(u: &Control, u_prev: &Control, setup: &RunSetup<'_>) -> [f32; OUTPUTS] {
    std::array::from_fn(|i| {
        let du = setup.limits.accel_max[i] * setup.ts;
        (((u[i] - u_prev[i]) / du) / OUTPUT_GAIN).clamp(-1.0, 1.0) as f32
    })
}

/// One DAgger round: the student runs from new starts of the training seed; the teacher
/// re-solves from the states it visits.
///
/// On the main scenario the student starts far from the path, and the states re-solved from are
/// those of its approach ([`VISITS`]); on the `--also` scenarios (starts near the path) they are
/// spread over the whole lap, every [`ALSO_STRIDE`] steps, a third as many starts.
fn dagger_round(
    a: &TrainDistilArgs,
    arena: &Arena,
    main: bool,
    student: &DistilledPolicy,
    round: u64,
) -> Result<Vec<Sample>> {
    let exp = &arena.exp;
    let (base, n) =
        if main { (a.starts, a.round_starts) } else { (a.starts_also, a.round_starts.div_ceil(3)) };
    let first = base + (round - 1) * n;
    let visits: Vec<usize> = if main {
        VISITS.to_vec()
    } else {
        (ALSO_FIRST..exp.reference.last_index).step_by(ALSO_STRIDE).collect()
    };
    let bar = progress(n, &format!("round {round} {}", arena.name));
    let out: Vec<Vec<Sample>> = (first..first + n)
        .into_par_iter()
        .map(|i| {
            let run = student_run(exp, student, a.seed, i);
            let commands: Vec<Control> = run.log.iter().map(|r| Control::from(r.u)).collect();
            let mut got = Vec::new();
            for &k in &visits {
                if k >= run.log.len() {
                    break;
                }
                let q = State::from(run.log[k - 1].q);
                let u_prev = Control::from(run.log[k - 1].u);
                got.extend(label(a, exp, &MidRun { step: k, q, u_prev }, &commands[k..])?);
            }
            bar.inc(1);
            Ok(got)
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    Ok(out.into_iter().flatten().collect())
}

/// The student's run from start `i` of `seed` (as `obqac sim` draws it).
fn student_run(exp: &Experiment, p: &DistilledPolicy, seed: u64, i: u64) -> RunResult {
    let setup = exp.run_setup();
    let mut rng = trial_rng(seed, i);
    let q0 = Start::Random.pose(setup.reference, &exp.sim, &mut rng);
    let mut c: Box<dyn Controller> =
        ControllerSpec::Distilled(p.clone()).build(setup.limits, setup.ts).expect("a checked policy");
    run_once(c.as_mut(), &setup, q0, &mut rng)
}

/// Held-out starts and their whole-run bounds (solved once, cached).
fn held_out(a: &TrainDistilArgs, arena: &Arena, cache: &Path) -> Result<Vec<f64>> {
    let key =
        format!("v{CACHE_VERSION} held-out {} seed {} starts {}", arena.name, a.eval_seed, a.eval_starts);
    let file = cache.join("held-out.txt");
    if let Ok(text) = std::fs::read_to_string(&file) {
        let mut lines = text.lines();
        if lines.next() == Some(key.as_str()) {
            let v: Result<Vec<f64>, _> = lines.map(str::parse).collect();
            if let Ok(v) = v {
                return Ok(v);
            }
        }
    }
    let exp = &arena.exp;
    let bar = progress(a.eval_starts, "held-out bounds");
    let bounds: Vec<f64> = (0..a.eval_starts)
        .into_par_iter()
        .map(|i| {
            let warm = warm_run(exp, Start::Random, a.eval_seed, i);
            let setup = exp.run_setup();
            let commands: Vec<Control> = warm.log.iter().map(|r| Control::from(r.u)).collect();
            let b = bound::solve(
                setup.reference,
                warm.start,
                setup.limits,
                setup.ts,
                &commands,
                &BoundParams::default(),
            )
            .context("a held-out bound")?;
            bar.inc(1);
            Ok(b.metrics.xi)
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let text: String =
        std::iter::once(key).chain(bounds.iter().map(|b| format!("{b:?}"))).collect::<Vec<_>>().join("\n");
    std::fs::write(&file, text + "\n").with_context(|| format!("writing {}", file.display()))?;
    Ok(bounds)
}

/// Mean and worst `Xi / bound` of the student on the held-out starts of `seed`.
fn evaluate(exp: &Experiment, p: &DistilledPolicy, seed: u64, bounds: &[f64]) -> (f64, f64) {
    let ratios: Vec<f64> = bounds
        .par_iter()
        .enumerate()
        .map(|(i, b)| student_run(exp, p, seed, i as u64).metrics.xi / b)
        .collect();
    if ratios.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    (mean, ratios.iter().copied().fold(0.0, f64::max))
}

/// Per-feature mean and inverse standard deviation of the data.
fn normalisation(data: &[Sample]) -> Normalisation {
    let n = data.first().map_or(0, |s| s.x.len());
    let m = data.len().max(1) as f64;
    let mut mean = vec![0.0f64; n];
    let mut var = vec![0.0f64; n];
    for s in data {
        for (acc, &x) in mean.iter_mut().zip(&s.x) {
            *acc += f64::from(x) / m;
        }
    }
    for s in data {
        for ((acc, &x), mu) in var.iter_mut().zip(&s.x).zip(&mean) {
            *acc += (f64::from(x) - mu).powi(2) / m;
        }
    }
    Normalisation {
        mean: mean.iter().map(|&v| v as f32).collect(),
        scale: var.iter().map(|&v| (1.0 / v.sqrt().max(1e-3)) as f32).collect(),
    }
}

/// The network being fitted (candle variables: weight, bias per layer).
struct Net {
    vars: Vec<Var>,
    hidden: Vec<usize>,
    opt: Option<AdamW>,
}

impl Net {
    /// Glorot-uniform weights from `rng`, zero biases.
    fn new(hidden: &[usize], rng: &mut ChaCha8Rng) -> Result<Self> {
        let mut dims = vec![features::count(PREVIEW.len())];
        dims.extend(hidden);
        dims.push(OUTPUTS);
        let dev = Device::Cpu;
        let mut vars = Vec::new();
        for d in dims.windows(2) {
            let (i, o) = (d[0], d[1]);
            let lim = (6.0 / (o + i) as f64).sqrt() as f32;
            let w: Vec<f32> = (0..o * i).map(|_| rng.gen_range(-lim..=lim)).collect();
            vars.push(Var::from_tensor(&Tensor::from_vec(w, (o, i), &dev)?)?);
            vars.push(Var::from_tensor(&Tensor::zeros(o, DType::F32, &dev)?)?);
        }
        Ok(Self { vars, hidden: hidden.to_vec(), opt: None })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let n = self.vars.len() / 2;
        let mut h = x.clone();
        for l in 0..n {
            let (w, b) = (self.vars[2 * l].as_tensor(), self.vars[2 * l + 1].as_tensor());
            h = h.matmul(&w.t()?)?.broadcast_add(b)?;
            h = if l + 1 < n { h.relu()? } else { h.tanh()? };
        }
        Ok(h)
    }

    /// `epochs` passes over `data` in seeded random order; the mean loss of each epoch. The
    /// learning rate falls from 2e-3 to 1e-4 (cosine) within every fit; Adam's moments carry
    /// over between rounds.
    fn fit(
        &mut self,
        data: &[Sample],
        norm: &Normalisation,
        epochs: u64,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f64>> {
        if data.is_empty() {
            bail!("no teacher data");
        }
        let dev = Device::Cpu;
        let nf = norm.mean.len();
        let xs: Vec<f32> = data
            .iter()
            .flat_map(|s| s.x.iter().enumerate().map(|(i, &x)| (x - norm.mean[i]) * norm.scale[i]))
            .collect();
        let ys: Vec<f32> = data.iter().flat_map(|s| s.y).collect();
        let xs = Tensor::from_vec(xs, (data.len(), nf), &dev)?;
        let ys = Tensor::from_vec(ys, (data.len(), OUTPUTS), &dev)?;
        let p = ParamsAdamW { lr: 2e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 };
        let opt = match self.opt.take() {
            Some(o) => o,
            None => AdamW::new(self.vars.clone(), p)?,
        };
        let mut opt = opt;
        let mut order: Vec<u32> = (0..data.len() as u32).collect();
        let mut losses = Vec::new();
        for e in 0..epochs {
            let lr =
                1e-4 + 0.5 * (2e-3 - 1e-4) * (1.0 + (std::f64::consts::PI * e as f64 / epochs as f64).cos());
            opt.set_learning_rate(lr);
            order.shuffle(rng);
            let (mut sum, mut batches) = (0.0, 0);
            for chunk in order.chunks(BATCH) {
                let idx = Tensor::from_slice(chunk, chunk.len(), &dev)?;
                let (x, y) = (xs.index_select(&idx, 0)?, ys.index_select(&idx, 0)?);
                let loss = (self.forward(&x)? - y)?.sqr()?.mean_all()?;
                opt.backward_step(&loss)?;
                sum += f64::from(loss.to_scalar::<f32>()?);
                batches += 1;
            }
            losses.push(sum / f64::from(batches));
        }
        self.opt = Some(opt);
        Ok(losses)
    }

    /// The policy file of the current weights.
    fn policy_file(
        &self,
        a: &TrainDistilArgs,
        norm: &Normalisation,
        data: &[Sample],
        curve: &[CurveRow],
        t0: Instant,
        arenas: &[Arena],
    ) -> Result<DistilledPolicyFile> {
        let mut layer = Vec::new();
        for pair in self.vars.chunks(2) {
            let w = pair[0].as_tensor().flatten_all()?.to_vec1::<f32>()?;
            let b = pair[1].as_tensor().to_vec1::<f32>()?;
            layer.push(LayerWeights { w, b });
        }
        let last = curve.iter().rev().find(|r| r.eval_mean.is_finite());
        Ok(DistilledPolicyFile {
            format: FORMAT.into(),
            version: VERSION,
            features: FeatureLayout { preview: PREVIEW.to_vec() },
            normalisation: norm.clone(),
            training: DistilTraining {
                scenario: arenas[0].name.clone(),
                also: arenas[1..].iter().map(|r| r.name.clone()).collect(),
                seed: a.seed,
                starts: a.starts,
                rounds: a.rounds,
                window_steps: a.window,
                dataset_states: data.len() as u64,
                epochs: a.epochs,
                training_s: t0.elapsed().as_secs_f64(),
                eval_seed: a.eval_seed,
                eval_mean_ratio: last.map_or(0.0, |r| r.eval_mean),
                eval_worst_ratio: last.map_or(0.0, |r| r.eval_worst),
            },
            hidden: self.hidden.clone(),
            layer,
        })
    }
}

/// The policy file and the learning curve (CSV) beside it.
fn write_outputs(a: &TrainDistilArgs, file: &DistilledPolicyFile, curve: &[CurveRow]) -> Result<()> {
    let tmp = a.out.with_extension("toml.tmp");
    std::fs::write(&tmp, file.to_text()).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let path = a.out.with_extension("curve.csv");
    let mut w =
        BufWriter::new(std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?);
    writeln!(w, "round,epoch,dataset_states,loss,eval_mean_ratio,eval_worst_ratio,elapsed_s")?;
    for r in curve {
        writeln!(
            w,
            "{},{},{},{:.6e},{},{},{:.1}",
            r.round,
            r.epoch,
            r.samples,
            r.loss,
            opt(r.eval_mean),
            opt(r.eval_worst),
            r.elapsed_s
        )?;
    }
    w.flush().with_context(|| format!("writing {}", path.display()))
}

/// A number, or empty for NaN.
fn opt(v: f64) -> String {
    if v.is_finite() { format!("{v:.5}") } else { String::new() }
}

/// The samples cached in `file` under `key`, or `make()`'s, then cached.
fn cached(file: &Path, key: &str, make: impl FnOnce() -> Result<Vec<Sample>>) -> Result<Vec<Sample>> {
    if let Some(v) = read_cache(file, key) {
        eprintln!("read {} (cached teacher data)", file.display());
        return Ok(v);
    }
    let v = make()?;
    write_cache(file, key, &v).with_context(|| format!("writing {}", file.display()))?;
    Ok(v)
}

/// Layout: the key line, `n nf`, then per sample `nf + 3` little-endian `f32`.
fn write_cache(file: &Path, key: &str, v: &[Sample]) -> std::io::Result<()> {
    let tmp: PathBuf = file.with_extension("tmp");
    let mut w = BufWriter::new(std::fs::File::create(&tmp)?);
    let nf = v.first().map_or(0, |s| s.x.len());
    writeln!(w, "{key}")?;
    writeln!(w, "{} {nf}", v.len())?;
    for s in v {
        for x in s.x.iter().chain(&s.y) {
            w.write_all(&x.to_le_bytes())?;
        }
    }
    w.flush()?;
    drop(w);
    std::fs::rename(tmp, file)
}

fn read_cache(file: &Path, key: &str) -> Option<Vec<Sample>> {
    let mut r = BufReader::new(std::fs::File::open(file).ok()?);
    let mut line = String::new();
    r.read_line(&mut line).ok()?;
    if line.trim_end() != key {
        return None;
    }
    line.clear();
    r.read_line(&mut line).ok()?;
    let mut it = line.split_whitespace().map(str::parse::<usize>);
    let (n, nf) = (it.next()?.ok()?, it.next()?.ok()?);
    let mut buf = vec![0u8; n.checked_mul((nf + OUTPUTS) * 4)?];
    r.read_exact(&mut buf).ok()?;
    let vals: Vec<f32> = buf.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    Some(
        vals.chunks_exact(nf + OUTPUTS)
            .map(|row| Sample { x: row[..nf].to_vec(), y: [row[nf], row[nf + 1], row[nf + 2]] })
            .collect(),
    )
}

fn progress(n: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(n);
    let style = ProgressStyle::with_template(&format!(
        "[{{bar:40}}] {{pos}}/{{len}} {what}, {{elapsed}} elapsed, {{eta}} left"
    ))
    .expect("static template");
    bar.set_style(style);
    bar
}
