//! The 1-D training plant of the RL agent: one body axis of the robot chasing a reference point
//! that moves at a constant speed, with the paper's reward (section IV-A).
//!
//! The robot's velocity command `v` integrates the agent's acceleration (`v += a Ts`, clipped to
//! the velocity box); the error `e = p - r` (robot minus reference, as the authors' `call_RL1dim`)
//! then moves by `(v - v_r) Ts`. The reference speed `v_r` is not observed: the agent sees
//! `[e, v, e, integral of e]` and must infer it, as on the robot.

use rand::Rng;

use obqac_core::control::rl::policy::OBS;

/// Within this distance the robot has reached its target, m (the paper's 0.05 m).
pub const REACH_M: f64 = 0.05;

/// The plant and reward settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvConfig {
    /// Sampling period, s.
    pub ts: f64,
    /// Velocity box, m/s.
    pub velocity_max: f64,
    /// Acceleration of the action `1.0`, m/s^2.
    pub action_max: f64,
    /// Steps per episode (the paper's `EPISODE_STEPS`).
    pub episode_steps: u64,
    /// Initial error drawn uniformly in `[-start_error_max, start_error_max]`, m.
    pub start_error_max: f64,
    /// Reference speed drawn uniformly in `[-ref_speed_max, ref_speed_max]`, m/s.
    pub ref_speed_max: f64,
    /// Reward `exp(-kd distance)`.
    pub kd: f64,
    /// Reward `exp(-kc |action|)`.
    pub kc: f64,
}

/// One episode's plant.
#[derive(Debug, Clone)]
pub struct Env {
    cfg: EnvConfig,
    e: f64,
    v: f64,
    integral: f64,
    v_ref: f64,
    step: u64,
    reached: bool,
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Reward of the step.
    pub reward: f64,
    /// The episode is over (time limit: not a terminal state of the task).
    pub truncated: bool,
}

impl Env {
    /// A fresh episode: error and reference speed drawn from `rng`, at rest.
    pub fn new(cfg: &EnvConfig, rng: &mut impl Rng) -> Self {
        let e = rng.gen_range(-cfg.start_error_max..=cfg.start_error_max);
        let v_ref = rng.gen_range(-cfg.ref_speed_max..=cfg.ref_speed_max);
        Self { cfg: cfg.clone(), e, v: 0.0, integral: e * cfg.ts, v_ref, step: 0, reached: false }
    }

    /// The observation `[e, v, e, integral of e]` in SI units (as the controller builds it).
    pub fn observation(&self) -> [f64; OBS] {
        [self.e, self.v, self.e, self.integral]
    }

    /// Distance to the target, m.
    pub fn distance(&self) -> f64 {
        self.e.abs()
    }

    /// Applies the normalised action `a` in `[-1, 1]` and returns the paper's reward:
    /// `exp(-kd d) + exp(-kc |u|)`, minus 1 when the distance grew, plus
    /// `10 (EPISODE_STEPS - k) / EPISODE_STEPS` the first time the robot comes within 0.05 m.
    pub fn step(&mut self, a: f64) -> Transition {
        let c = &self.cfg;
        let acc = a.clamp(-1.0, 1.0) * c.action_max;
        let before = self.e.abs();
        self.v = (self.v + acc * c.ts).clamp(-c.velocity_max, c.velocity_max);
        self.e += (self.v - self.v_ref) * c.ts;
        self.integral += self.e * c.ts;
        self.step += 1;
        let d = self.e.abs();
        let mut reward = (-c.kd * d).exp() + (-c.kc * acc.abs()).exp();
        if d > before {
            reward -= 1.0;
        }
        if !self.reached && d <= REACH_M {
            self.reached = true;
            reward +=
                10.0 * (c.episode_steps - self.step.min(c.episode_steps)) as f64 / c.episode_steps as f64;
        }
        Transition { reward, truncated: self.step >= c.episode_steps }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn cfg() -> EnvConfig {
        EnvConfig {
            ts: 0.05,
            velocity_max: 1.25,
            action_max: 0.25,
            episode_steps: 500,
            start_error_max: 1.0,
            ref_speed_max: 0.0,
            kd: 5.0,
            kc: 0.001,
        }
    }

    #[test]
    fn reward_terms_as_the_paper_states() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut env = Env::new(&cfg(), &mut rng);
        env.e = 0.5;
        // Moving towards the target: no penalty.
        let t = env.step(-1.0);
        let d = env.distance();
        let expect = (-5.0 * d).exp() + (-0.001f64 * 0.25).exp();
        assert!((t.reward - expect).abs() < 1e-12, "{t:?}");
        // Away from it: minus 1.
        env.v = 0.5;
        let t = env.step(1.0);
        assert!(t.reward < 1.0, "{t:?}");
        // Arriving: the bonus once.
        env.e = 0.06;
        env.v = -0.4;
        let t = env.step(0.0);
        assert!(env.distance() <= REACH_M && t.reward > 10.0 * 497.0 / 500.0, "{t:?}");
        assert!(env.step(0.0).reward < 3.0);
    }
}
