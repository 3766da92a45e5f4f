//! The simulated robot: eq. 1 driven by the commanded velocity through an optional pure delay
//! (in steps) and a first-order lag, observed with optional Gaussian pose noise.
//!
//! Without lag the plant is the paper's discrete eq. 1, one step per period. With a lag the
//! velocity changes during the period, so the plant integrates the lag and eq. 1 over
//! [`LAG_SUBSTEPS`] substeps, as a real robot (and the fake Go1 at 500 Hz) would: applying the
//! end-of-period velocity for the whole period would make the lag look half a period shorter.

use std::collections::VecDeque;

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::model::{Control, State, step};

/// Substeps per period when the plant has an actuator lag (25 = the fake Go1's 500 Hz at Ts = 50 ms).
pub const LAG_SUBSTEPS: usize = 25;

/// Plant imperfections; all zero is the paper's ideal plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantOptions {
    /// Standard deviation of the measured x and y, m.
    pub noise_pos_sigma_m: f64,
    /// Standard deviation of the measured heading, rad.
    pub noise_heading_sigma_rad: f64,
    /// Time constant of the first-order velocity lag, s (0 = none).
    pub actuator_tau_s: f64,
    /// Pure command delay, steps.
    pub delay_steps: usize,
}

/// The simulated robot.
pub struct Plant {
    q: State,
    v: Control,
    queue: VecDeque<Control>,
    opts: PlantOptions,
    /// Lag factor per substep.
    alpha: f64,
    substeps: usize,
    ts: f64,
}

impl Plant {
    /// A robot at rest at `q0`.
    pub fn new(q0: State, opts: PlantOptions, ts: f64) -> Self {
        let substeps = if opts.actuator_tau_s > 0.0 { LAG_SUBSTEPS } else { 1 };
        let dt = ts / substeps as f64;
        let alpha = if opts.actuator_tau_s > 0.0 { 1.0 - (-dt / opts.actuator_tau_s).exp() } else { 1.0 };
        let queue = std::iter::repeat_n(Control::zeros(), opts.delay_steps).collect();
        Self { q: q0, v: Control::zeros(), queue, opts, alpha, substeps, ts }
    }

    /// True pose.
    pub fn pose(&self) -> State {
        self.q
    }

    /// True velocity after delay and lag.
    pub fn velocity(&self) -> Control {
        self.v
    }

    /// A noisy measurement of the pose.
    pub fn measure(&self, rng: &mut impl Rng) -> State {
        let mut m = self.q;
        if self.opts.noise_pos_sigma_m > 0.0 {
            let n = Normal::new(0.0, self.opts.noise_pos_sigma_m).expect("sigma validated");
            m[1] += n.sample(rng);
            m[2] += n.sample(rng);
        }
        if self.opts.noise_heading_sigma_rad > 0.0 {
            let n = Normal::new(0.0, self.opts.noise_heading_sigma_rad).expect("sigma validated");
            m[0] += n.sample(rng);
        }
        m
    }

    /// Applies command `u` for one period.
    pub fn apply(&mut self, u: &Control) {
        self.queue.push_back(*u);
        let u_eff = self.queue.pop_front().unwrap_or(*u);
        let dt = self.ts / self.substeps as f64;
        for _ in 0..self.substeps {
            self.v += (u_eff - self.v) * self.alpha;
            self.q = step(&self.q, &self.v, dt);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_plant_follows_eq1() {
        let mut p = Plant::new(State::zeros(), PlantOptions::default(), 0.1);
        p.apply(&Control::new(0.0, 1.0, 0.0, 0.0));
        assert!((p.pose()[1] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn delay_and_lag_slow_the_response() {
        let opts = PlantOptions { delay_steps: 2, actuator_tau_s: 0.1, ..Default::default() };
        let mut p = Plant::new(State::zeros(), opts, 0.1);
        let u = Control::new(0.0, 1.0, 0.0, 0.0);
        p.apply(&u);
        p.apply(&u);
        assert_eq!(p.velocity(), Control::zeros());
        p.apply(&u);
        // after one period of lag the velocity is 1 - e^(-Ts/tau)
        assert!((p.velocity()[1] - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
        // and the distance covered is the integral of the lagged velocity, less than v * Ts
        let expected = 0.1 - 0.1 * (1.0 - (-1.0f64).exp());
        assert!((p.pose()[1] - expected).abs() < 2e-3, "x {} vs {expected}", p.pose()[1]);
    }
}
