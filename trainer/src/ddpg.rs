//! DDPG (Lillicrap et al. 2016) with the authors' networks, on candle: the actor
//! `4 -> 100 -> 100 -> 100 -> 1` (ReLU, tanh) and the critic `obs -> 100 -> relu -> 100` plus
//! `action -> 100`, added, then `100 -> relu -> 100 -> relu -> 1`. Gradients come from candle's
//! autodiff, Adam from candle-nn; initial weights (Glorot uniform) from our seeded generator, so
//! a run is reproducible from its seed.

use anyhow::{Context, Result};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::Rng;

use obqac_core::control::rl::policy::{ActorWeights, HIDDEN, OBS};

/// Learning settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DdpgConfig {
    /// Discount factor.
    pub gamma: f64,
    /// Target smoothing.
    pub tau: f64,
    /// Actor learning rate.
    pub actor_lr: f64,
    /// Critic learning rate.
    pub critic_lr: f64,
}

/// `(out, in)` shapes of the actor's weight matrices (biases are `out`).
const ACTOR: [(usize, usize); 4] = [(HIDDEN, OBS), (HIDDEN, HIDDEN), (HIDDEN, HIDDEN), (1, HIDDEN)];
/// The critic's: observation path (2), action path (1), joint path (3).
const CRITIC: [(usize, usize); 6] =
    [(HIDDEN, OBS), (HIDDEN, HIDDEN), (HIDDEN, 1), (HIDDEN, HIDDEN), (HIDDEN, HIDDEN), (1, HIDDEN)];

/// Weights and biases, alternating, in layer order.
fn init(shapes: &[(usize, usize)], rng: &mut impl Rng, dev: &Device) -> Result<Vec<Var>> {
    let mut out = Vec::new();
    for &(o, i) in shapes {
        let lim = (6.0 / (o + i) as f64).sqrt() as f32;
        let w: Vec<f32> = (0..o * i).map(|_| rng.gen_range(-lim..=lim)).collect();
        out.push(Var::from_tensor(&Tensor::from_vec(w, (o, i), dev)?)?);
        out.push(Var::from_tensor(&Tensor::zeros(o, DType::F32, dev)?)?);
    }
    Ok(out)
}

/// `x W' + b`.
fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(x.matmul(&w.t()?)?.broadcast_add(b)?)
}

/// The actor on a batch of (scaled) observations `(n, 4)`: actions in `[-1, 1]`, `(n, 1)`.
fn actor_forward(p: &[Tensor], s: &Tensor) -> Result<Tensor> {
    let h = linear(s, &p[0], &p[1])?.relu()?;
    let h = linear(&h, &p[2], &p[3])?.relu()?;
    let h = linear(&h, &p[4], &p[5])?.relu()?;
    Ok(linear(&h, &p[6], &p[7])?.tanh()?)
}

/// The critic on a batch: `Q(s, a)`, `(n, 1)`.
fn critic_forward(p: &[Tensor], s: &Tensor, a: &Tensor) -> Result<Tensor> {
    let h = linear(s, &p[0], &p[1])?.relu()?;
    let h = linear(&h, &p[2], &p[3])?;
    let z = (h + linear(a, &p[4], &p[5])?)?;
    let z = linear(&z, &p[6], &p[7])?.relu()?;
    let z = linear(&z, &p[8], &p[9])?.relu()?;
    linear(&z, &p[10], &p[11])
}

fn tensors(vars: &[Var]) -> Vec<Tensor> {
    vars.iter().map(|v| v.as_tensor().clone()).collect()
}

fn frozen(vars: &[Var]) -> Result<Vec<Tensor>> {
    vars.iter().map(|v| Ok(v.as_tensor().detach().copy()?)).collect()
}

/// A minibatch of transitions: scaled observations, actions in `[-1, 1]`, rewards, next
/// observations, each row-major.
pub struct Batch {
    /// `(n, 4)`.
    pub s: Vec<f32>,
    /// `(n, 1)`.
    pub a: Vec<f32>,
    /// `(n, 1)`.
    pub r: Vec<f32>,
    /// `(n, 4)`.
    pub s2: Vec<f32>,
}

/// The agent: actor, critic, their target copies and optimisers.
pub struct Ddpg {
    cfg: DdpgConfig,
    dev: Device,
    actor: Vec<Var>,
    critic: Vec<Var>,
    actor_target: Vec<Tensor>,
    critic_target: Vec<Tensor>,
    actor_opt: AdamW,
    critic_opt: AdamW,
}

/// Losses of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// Mean squared TD error of the critic.
    pub critic: f64,
    /// `-mean Q(s, actor(s))`.
    pub actor: f64,
}

fn adam(vars: &[Var], lr: f64) -> Result<AdamW> {
    let p = ParamsAdamW { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 };
    Ok(AdamW::new(vars.to_vec(), p)?)
}

impl Ddpg {
    /// Fresh networks drawn from `rng`.
    pub fn new(cfg: DdpgConfig, rng: &mut impl Rng) -> Result<Self> {
        let dev = Device::Cpu;
        let actor = init(&ACTOR, rng, &dev)?;
        let critic = init(&CRITIC, rng, &dev)?;
        Ok(Self {
            actor_target: frozen(&actor)?,
            critic_target: frozen(&critic)?,
            actor_opt: adam(&actor, cfg.actor_lr)?,
            critic_opt: adam(&critic, cfg.critic_lr)?,
            actor,
            critic,
            cfg,
            dev,
        })
    }

    /// One DDPG update on `batch` of `n` transitions (time-limit ends are not terminal: every
    /// target bootstraps).
    pub fn update(&mut self, batch: &Batch) -> Result<Losses> {
        let n = batch.r.len();
        let t = |v: &Vec<f32>, cols: usize| Tensor::from_vec(v.clone(), (n, cols), &self.dev);
        let (s, a, r, s2) = (t(&batch.s, OBS)?, t(&batch.a, 1)?, t(&batch.r, 1)?, t(&batch.s2, OBS)?);
        let a2 = actor_forward(&self.actor_target, &s2)?;
        let q2 = critic_forward(&self.critic_target, &s2, &a2)?;
        let y = (r + q2.affine(self.cfg.gamma, 0.0)?)?.detach();
        let q = critic_forward(&tensors(&self.critic), &s, &a)?;
        let critic_loss = (q - y)?.sqr()?.mean_all()?;
        self.critic_opt.backward_step(&critic_loss)?;
        let q_pi = critic_forward(&tensors(&self.critic), &s, &actor_forward(&tensors(&self.actor), &s)?)?;
        let actor_loss = q_pi.mean_all()?.neg()?;
        self.actor_opt.backward_step(&actor_loss)?;
        soft_update(&mut self.actor_target, &self.actor, self.cfg.tau)?;
        soft_update(&mut self.critic_target, &self.critic, self.cfg.tau)?;
        Ok(Losses {
            critic: f64::from(critic_loss.to_scalar::<f32>()?),
            actor: f64::from(actor_loss.to_scalar::<f32>()?),
        })
    }

    /// The actor's weights, as the policy file stores them.
    pub fn actor_weights(&self) -> Result<ActorWeights> {
        let v = |i: usize| -> Result<Vec<f32>> {
            self.actor[i].as_tensor().flatten_all()?.to_vec1::<f32>().context("reading the actor's weights")
        };
        Ok(ActorWeights {
            hidden: [HIDDEN; 3],
            w1: v(0)?,
            b1: v(1)?,
            w2: v(2)?,
            b2: v(3)?,
            w3: v(4)?,
            b3: v(5)?,
            w4: v(6)?,
            b4: v(7)?,
        })
    }
}

/// `target <- tau source + (1 - tau) target`.
fn soft_update(target: &mut [Tensor], source: &[Var], tau: f64) -> Result<()> {
    for (t, s) in target.iter_mut().zip(source) {
        *t = (s.as_tensor().detach().affine(tau, 0.0)? + t.affine(1.0 - tau, 0.0)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The actor of candle and the core's allocation-free actor agree on the same weights.
    #[test]
    fn core_actor_matches_the_network() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let cfg = DdpgConfig { gamma: 0.99, tau: 1e-3, actor_lr: 1e-4, critic_lr: 1e-3 };
        let agent = Ddpg::new(cfg, &mut rng).unwrap();
        let scaling = obqac_core::control::rl::policy::Scaling {
            observation: [1.0; 4],
            action_max_mps2: 1.0,
            error_to: Default::default(),
        };
        let core = obqac_core::control::rl::policy::Actor::new(&agent.actor_weights().unwrap(), &scaling);
        let obs = [0.3f32, -0.2, 0.3, 0.05];
        let s = Tensor::from_vec(obs.to_vec(), (1, OBS), &Device::Cpu).unwrap();
        let net = actor_forward(&tensors(&agent.actor), &s)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let ours = core.act(obs.map(f64::from));
        assert!((f64::from(net[0]) - ours).abs() < 1e-5, "{net:?} vs {ours}");
    }
}
