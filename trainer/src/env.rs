//! The 1-D training plant of the RL agent: one body axis of the robot chasing a reference point
//! that moves at a constant speed, with the paper's reward (section IV-A).
//!
//! The robot's velocity command `v` integrates the agent's acceleration (`v += a Ts`, clipped to
//! the velocity box); the error `e = p - r` (robot minus reference, as the authors' `call_RL1dim`)
//! then moves by `(v - v_r) Ts`. The reference speed `v_r` is not observed: the agent sees
//! `[e, v, e, integral of e]` and must infer it, as on the robot.

use rand::Rng;
use rand_distr::{Distribution, Normal};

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
    /// Initial error drawn uniformly in `[-start_error_max, start_error_max]`, m (unless
    /// `start_sigma` is positive).
    pub start_error_max: f64,
    /// When positive: initial error drawn from a normal law of this standard deviation instead, m.
    pub start_sigma: f64,
    /// Reference speed drawn uniformly in `[-ref_speed_max, ref_speed_max]`, m/s.
    pub ref_speed_max: f64,
    /// When positive: the reference velocity turns as a non-turning body sees a curve of a
    /// curvature drawn in `[0, curvature_max]` (1/m), from a random phase.
    pub curvature_max: f64,
    /// Observe the error to where the reference will be after the step (`P_{k+1}`), not where
    /// it is (`P_k`).
    pub error_to_next: bool,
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
    /// Integral of the observed error, m s.
    integral: f64,
    v_ref: f64,
    /// Angular rate and phase of the reference velocity's turn (0 and 0: a straight reference).
    turn_rate: f64,
    phase: f64,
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
    /// The options left at 0 draw nothing, so a run without them is the run before they existed.
    pub fn new(cfg: &EnvConfig, rng: &mut impl Rng) -> Self {
        let e = if cfg.start_sigma > 0.0 {
            Normal::new(0.0, cfg.start_sigma).expect("validated sigma").sample(rng)
        } else {
            rng.gen_range(-cfg.start_error_max..=cfg.start_error_max)
        };
        let v_ref = rng.gen_range(-cfg.ref_speed_max..=cfg.ref_speed_max);
        let (turn_rate, phase) = if cfg.curvature_max > 0.0 {
            let kappa = rng.gen_range(0.0..=cfg.curvature_max);
            (v_ref.abs() * kappa, rng.gen_range(-std::f64::consts::PI..=std::f64::consts::PI))
        } else {
            (0.0, 0.0)
        };
        let mut env = Self {
            cfg: cfg.clone(),
            e,
            v: 0.0,
            integral: 0.0,
            v_ref,
            turn_rate,
            phase,
            step: 0,
            reached: false,
        };
        env.integral = env.observed_error() * cfg.ts;
        env
    }

    /// Reference velocity during the coming step, m/s.
    fn ref_velocity(&self) -> f64 {
        if self.turn_rate == 0.0 && self.phase == 0.0 {
            self.v_ref
        } else {
            self.v_ref * (self.turn_rate * self.step as f64 * self.cfg.ts + self.phase).cos()
        }
    }

    /// The error the agent sees: to the reference now, or after the coming step.
    fn observed_error(&self) -> f64 {
        if self.cfg.error_to_next { self.e - self.ref_velocity() * self.cfg.ts } else { self.e }
    }

    /// The observation `[e, v, e, integral of e]` in SI units (as the controller builds it).
    pub fn observation(&self) -> [f64; OBS] {
        let e = self.observed_error();
        [e, self.v, e, self.integral]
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
        self.e += (self.v - self.ref_velocity()) * c.ts;
        self.step += 1;
        self.integral += self.observed_error() * c.ts;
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
            start_sigma: 0.0,
            ref_speed_max: 0.0,
            curvature_max: 0.0,
            error_to_next: false,
            kd: 5.0,
            kc: 0.001,
        }
    }

    #[test]
    fn options_left_off_draw_nothing_more() {
        let (mut a, mut b) =
            (rand_chacha::ChaCha8Rng::seed_from_u64(3), rand_chacha::ChaCha8Rng::seed_from_u64(3));
        let env = Env::new(&cfg(), &mut a);
        let e: f64 = b.gen_range(-1.0..=1.0);
        let _: f64 = b.gen_range(-0.0..=0.0);
        assert_eq!((env.e, env.integral, a.get_word_pos()), (e, e * 0.05, b.get_word_pos()));
    }

    #[test]
    fn a_turning_reference_and_the_error_to_the_next_sample() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let c = EnvConfig { ref_speed_max: 0.5, curvature_max: 2.0, error_to_next: true, ..cfg() };
        // An episode on a brisk, tight turn (the first one drawn).
        let mut env = std::iter::repeat_with(|| Env::new(&c, &mut rng))
            .find(|e| e.v_ref.abs() > 0.3 && e.turn_rate > 0.3)
            .unwrap();
        let mut seen = Vec::new();
        for _ in 0..200 {
            // The agent sees where the reference will be after the step.
            let vr = env.ref_velocity();
            assert!((env.observation()[0] - (env.e - vr * 0.05)).abs() < 1e-15);
            assert!(vr.abs() <= env.v_ref.abs() + 1e-12);
            seen.push(vr);
            env.step(0.0);
        }
        let (lo, hi) = seen.iter().fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
        assert!(hi - lo > 0.05, "the reference velocity does not turn: {lo} .. {hi}");
        // Normal starts near the path.
        let near = EnvConfig { start_sigma: 0.15, ..cfg() };
        let errs: Vec<f64> = (0..200).map(|_| Env::new(&near, &mut rng).e).collect();
        let sd = (errs.iter().map(|e| e * e).sum::<f64>() / 200.0).sqrt();
        assert!((0.12..0.18).contains(&sd), "standard deviation {sd}");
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
