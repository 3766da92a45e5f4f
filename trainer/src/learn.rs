//! The training loop: episodes, exploration, replay, evaluations and the stopping rule. Every
//! random number (initial weights, episodes, exploration noise, minibatches) comes from one
//! ChaCha8 stream per purpose seeded from `--seed`.

use anyhow::{Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::ddpg::{Batch, Ddpg, DdpgConfig, Losses};
use crate::env::{Env, EnvConfig, REACH_M};
pub use obqac::train::EpisodeRecord;
use obqac_core::control::rl::policy::{self, Actor, ErrorTo, OBS, PolicyFile, Scaling, TrainingSettings};

/// Everything a run depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// The plant and reward.
    pub env: EnvConfig,
    /// The learner.
    pub ddpg: DdpgConfig,
    /// Seed of every random stream.
    pub seed: u64,
    /// Most episodes.
    pub episodes: u64,
    /// Minibatch size.
    pub minibatch: usize,
    /// Replay buffer length.
    pub buffer: usize,
    /// One update every this many steps.
    pub learn_every: u64,
    /// Ornstein-Uhlenbeck mean attraction (per second).
    pub ou_theta: f64,
    /// Ornstein-Uhlenbeck standard deviation (per sqrt second), in action units.
    pub ou_sigma: f64,
    /// Greedy evaluation every this many episodes (and at the end).
    pub eval_every: u64,
    /// Episodes per evaluation (the same starts every time).
    pub eval_episodes: u64,
    /// Stop once this many consecutive evaluations reach [`TrainConfig::stop_success`].
    pub stop_after: u64,
    /// Evaluation success rate that counts as converged.
    pub stop_success: f64,
}

/// A finished run.
pub struct Outcome {
    /// The policy file.
    pub policy: PolicyFile,
    /// One record per episode.
    pub curve: Vec<EpisodeRecord>,
}

/// A bounded replay buffer of `(s, a, r, s2)` rows, overwriting the oldest.
struct Replay {
    rows: Vec<[f32; 2 * OBS + 2]>,
    cap: usize,
    next: usize,
}

impl Replay {
    fn push(&mut self, row: [f32; 2 * OBS + 2]) {
        if self.rows.len() < self.cap {
            self.rows.push(row);
        } else {
            self.rows[self.next] = row;
        }
        self.next = (self.next + 1) % self.cap;
    }

    fn sample(&self, n: usize, rng: &mut impl Rng) -> Batch {
        let mut b =
            Batch { s: Vec::with_capacity(n * OBS), a: vec![], r: vec![], s2: Vec::with_capacity(n * OBS) };
        for _ in 0..n {
            let row = &self.rows[rng.gen_range(0..self.rows.len())];
            b.s.extend_from_slice(&row[..OBS]);
            b.a.push(row[OBS]);
            b.r.push(row[OBS + 1]);
            b.s2.extend_from_slice(&row[OBS + 2..]);
        }
        b
    }
}

/// Independent random streams derived from one seed.
fn stream(seed: u64, purpose: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(purpose);
    r
}

impl TrainConfig {
    /// Network input = observation times this.
    pub fn scaling(&self) -> Scaling {
        // Normal starts: three standard deviations stand for the uniform law's bound.
        let spread =
            if self.env.start_sigma > 0.0 { 3.0 * self.env.start_sigma } else { self.env.start_error_max };
        let e = 1.0 / spread.max(1e-3);
        let error_to = if self.env.error_to_next { ErrorTo::Next } else { ErrorTo::Current };
        Scaling {
            observation: [e, 1.0 / self.env.velocity_max, e, 1.0],
            action_max_mps2: self.env.action_max,
            error_to,
        }
    }

    fn settings(&self, episodes: u64, stopped: String, final_success_rate: f64) -> TrainingSettings {
        TrainingSettings {
            algorithm: "ddpg".into(),
            seed: self.seed,
            episodes,
            episode_steps: self.env.episode_steps,
            ts: self.env.ts,
            velocity_max_mps: self.env.velocity_max,
            start_error_max_m: self.env.start_error_max,
            start_sigma_m: self.env.start_sigma,
            curvature_max_per_m: self.env.curvature_max,
            ref_speed_max_mps: self.env.ref_speed_max,
            kd: self.env.kd,
            kc: self.env.kc,
            gamma: self.ddpg.gamma,
            tau: self.ddpg.tau,
            minibatch: self.minibatch as u64,
            buffer: self.buffer as u64,
            actor_lr: self.ddpg.actor_lr,
            critic_lr: self.ddpg.critic_lr,
            ou_theta: self.ou_theta,
            ou_sigma: self.ou_sigma,
            learn_every_steps: self.learn_every,
            stopped,
            final_success_rate,
        }
    }
}

/// Success rate and mean return of greedy episodes from fixed starts.
fn evaluate(cfg: &TrainConfig, actor: &Actor) -> (f64, f64) {
    let mut rng = stream(cfg.seed, 4);
    let (mut ok, mut ret) = (0u64, 0.0);
    for _ in 0..cfg.eval_episodes {
        let mut env = Env::new(&cfg.env, &mut rng);
        loop {
            let a = actor.act(env.observation()) / cfg.env.action_max;
            let t = env.step(a);
            ret += t.reward;
            if t.truncated {
                break;
            }
        }
        ok += u64::from(env.distance() <= REACH_M);
    }
    let n = cfg.eval_episodes.max(1) as f64;
    (ok as f64 / n, ret / n)
}

fn scaled(obs: [f64; OBS], s: &Scaling) -> [f32; OBS] {
    std::array::from_fn(|i| (obs[i] * s.observation[i]) as f32)
}

/// What a run reports while it runs.
pub trait Observer {
    /// Every episode's record as it is made (progress bar, CSV).
    fn episode(&mut self, rec: &EpisodeRecord);
    /// After every evaluation: the policy as `--episodes` = this episode would have written it
    /// (the evaluations draw from their own stream, so they do not change the run), and the curve
    /// so far.
    fn checkpoint(&mut self, policy: &PolicyFile, curve: &[EpisodeRecord]) -> Result<()>;
}

/// Trains.
pub fn train(cfg: &TrainConfig, observer: &mut dyn Observer) -> Result<Outcome> {
    if cfg.episodes == 0
        || cfg.eval_every == 0
        || cfg.learn_every == 0
        || cfg.minibatch == 0
        || cfg.buffer == 0
    {
        bail!("episodes, eval_every, learn_every, minibatch and buffer must all be at least 1");
    }
    let scaling = cfg.scaling();
    let (mut init_rng, mut env_rng, mut noise_rng, mut batch_rng) =
        (stream(cfg.seed, 0), stream(cfg.seed, 1), stream(cfg.seed, 2), stream(cfg.seed, 3));
    let mut agent = Ddpg::new(cfg.ddpg.clone(), &mut init_rng)?;
    let mut actor = Actor::new(&agent.actor_weights()?, &scaling);
    let steps_total = cfg.episodes.saturating_mul(cfg.env.episode_steps) as usize;
    let mut replay = Replay { rows: Vec::new(), cap: cfg.buffer.min(steps_total).max(1), next: 0 };
    let (dt, mut curve, mut converged, mut stopped) = (cfg.env.ts, Vec::new(), 0u64, None);
    let mut last_eval = 0.0;
    let mut step_count = 0u64;
    for episode in 1..=cfg.episodes {
        let mut env = Env::new(&cfg.env, &mut env_rng);
        let (mut noise, mut ret, mut losses) = (0.0f64, 0.0, Vec::<Losses>::new());
        loop {
            let obs = env.observation();
            let n: f64 = StandardNormal.sample(&mut noise_rng);
            noise += -cfg.ou_theta * noise * dt + cfg.ou_sigma * dt.sqrt() * n;
            let a = (actor.act(obs) / cfg.env.action_max + noise).clamp(-1.0, 1.0);
            let t = env.step(a);
            ret += t.reward;
            let (s, s2) = (scaled(obs, &scaling), scaled(env.observation(), &scaling));
            let mut row = [0.0f32; 2 * OBS + 2];
            row[..OBS].copy_from_slice(&s);
            row[OBS] = a as f32;
            row[OBS + 1] = t.reward as f32;
            row[OBS + 2..].copy_from_slice(&s2);
            replay.push(row);
            step_count += 1;
            if replay.rows.len() >= cfg.minibatch && step_count.is_multiple_of(cfg.learn_every) {
                losses.push(agent.update(&replay.sample(cfg.minibatch, &mut batch_rng))?);
                actor = Actor::new(&agent.actor_weights()?, &scaling);
            }
            if t.truncated {
                break;
            }
        }
        if !ret.is_finite() || losses.iter().any(|l| !l.critic.is_finite()) {
            bail!("training diverged at episode {episode} (non-finite return or loss)");
        }
        let mean = |f: fn(&Losses) -> f64| {
            if losses.is_empty() { f64::NAN } else { losses.iter().map(f).sum::<f64>() / losses.len() as f64 }
        };
        let last = episode == cfg.episodes;
        let eval = (episode.is_multiple_of(cfg.eval_every) || last).then(|| evaluate(cfg, &actor));
        if let Some((rate, _)) = eval {
            last_eval = rate;
            converged = if rate >= cfg.stop_success { converged + 1 } else { 0 };
        }
        let rec = EpisodeRecord {
            episode,
            ret,
            success: env.distance() <= REACH_M,
            critic_loss: mean(|l| l.critic),
            actor_loss: mean(|l| l.actor),
            eval,
        };
        observer.episode(&rec);
        curve.push(rec);
        if converged >= cfg.stop_after {
            stopped = Some(format!(
                "converged: {} consecutive evaluations ({} greedy episodes every {} episodes) with success >= {}",
                cfg.stop_after, cfg.eval_episodes, cfg.eval_every, cfg.stop_success
            ));
        }
        if eval.is_some() {
            let why = stopped.clone().unwrap_or_else(|| format!("episode limit {episode} reached"));
            let policy = policy_file(cfg, &agent, episode, why, last_eval)?;
            observer.checkpoint(&policy, &curve)?;
            if stopped.is_some() || last {
                return Ok(Outcome { policy, curve });
            }
        }
    }
    unreachable!("the last episode is evaluated and returns")
}

fn policy_file(
    cfg: &TrainConfig,
    agent: &Ddpg,
    episodes: u64,
    stopped: String,
    rate: f64,
) -> Result<PolicyFile> {
    Ok(PolicyFile {
        format: policy::FORMAT.into(),
        version: policy::VERSION,
        scaling: cfg.scaling(),
        training: cfg.settings(episodes, stopped, rate),
        actor: agent.actor_weights()?,
    })
}
