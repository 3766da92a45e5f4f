//! Closed-loop runs: one trial, and the trials of a reproducible Monte Carlo batch (each with its
//! own random stream, so a caller may run them in any order or in parallel).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::SimConfig;
use super::config::StartMode;
use super::plant::{Plant, PlantOptions};
use crate::analysis::metrics::{self, Metrics, StepRecord};
use crate::control::{Controller, Limits, StepInput};
use crate::model::{Control, State};
use crate::path::{End, Reference};
use crate::time::{Clock, FrozenClock};

/// The robot's initial pose, or how to draw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// Drawn per trial as `[sim]` says.
    Random,
    /// `distance` metres from `P_0` along world bearing `bearing`, heading = path heading + `dheading`.
    Fixed {
        /// Metres from `P_0`.
        distance: f64,
        /// World bearing from `P_0`, rad.
        bearing: f64,
        /// Offset from the path heading at `P_0`, rad.
        dheading: f64,
    },
}

impl Start {
    /// The initial pose for one trial.
    pub fn pose(&self, reference: &Reference, sim: &SimConfig, rng: &mut impl Rng) -> State {
        let p0 = reference.at(0);
        match *self {
            Start::Fixed { distance, bearing, dheading } => State::new(
                p0[0] + dheading,
                p0[1] + distance * bearing.cos(),
                p0[2] + distance * bearing.sin(),
                p0[3],
            ),
            Start::Random => match sim.start {
                StartMode::Ring => {
                    let bearing = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
                    let heading = rng.gen_range(-std::f64::consts::PI..=std::f64::consts::PI);
                    let d = sim.start_distance_m;
                    State::new(heading, p0[1] + d * bearing.cos(), p0[2] + d * bearing.sin(), p0[3])
                }
                StartMode::Gaussian => {
                    let mut q = p0;
                    if sim.start_sigma_m > 0.0 {
                        let n = Normal::new(0.0, sim.start_sigma_m).expect("validated sigma");
                        q[1] += n.sample(rng);
                        q[2] += n.sample(rng);
                    }
                    q
                }
            },
        }
    }
}

/// The outcome of one closed-loop run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Controller name.
    pub controller: String,
    /// Initial pose.
    pub start: State,
    /// Per-step log.
    pub log: Vec<StepRecord>,
    /// The run's metrics.
    pub metrics: Metrics,
}

/// Everything a run needs besides the controller.
#[derive(Clone)]
pub struct RunSetup<'a> {
    /// The reference trajectory.
    pub reference: &'a Reference,
    /// Command limits (for the metrics' violation count).
    pub limits: Limits,
    /// Sampling period, s.
    pub ts: f64,
    /// Plant imperfections.
    pub plant: PlantOptions,
    /// With a stopping path: extra steps allowed to come to rest.
    pub settle_steps: usize,
    /// The clock the controllers' compute times are measured on (and an NMPC's wall-time cap).
    /// [`FrozenClock`] by default: compute times 0, no cap.
    pub clock: &'a dyn Clock,
}

impl<'a> RunSetup<'a> {
    /// The same set-up measuring compute times on `clock`.
    pub fn with_clock(self, clock: &'a dyn Clock) -> Self {
        Self { clock, ..self }
    }
}

/// Shared by every set-up that was given no clock.
pub static NO_CLOCK: FrozenClock = FrozenClock;

/// Runs one closed loop from `q0`. The run ends when the reference reaches its last sample
/// (`K` steps) or, for a stopping path, once the robot is also at rest near the end point.
pub fn run_once(ctrl: &mut dyn Controller, setup: &RunSetup<'_>, q0: State, rng: &mut impl Rng) -> RunResult {
    ctrl.reset();
    let reference = setup.reference;
    let preview = ctrl.preview();
    let mut plant = Plant::new(q0, setup.plant, setup.ts);
    let mut u_prev = Control::zeros();
    let max_steps = reference.last_index + if reference.end == End::Stop { setup.settle_steps } else { 0 };
    let mut log = Vec::with_capacity(max_steps);
    for k in 0..max_steps {
        let q_meas = plant.measure(rng);
        let clock = setup.clock;
        let input =
            StepInput { q: q_meas, reference: reference.window(k, preview), u_prev, clock, deadline: None };
        let t0 = clock.now();
        let out = ctrl.step(&input);
        let compute_ns = clock.now().saturating_sub(t0).as_nanos() as u64;
        plant.apply(&out.u);
        let rec = StepRecord {
            k,
            q: plant.pose().into(),
            p: reference.at(k + 1).into(),
            u: out.u.into(),
            slack: out.slack.into(),
            compute_ns,
            fallback: out.fallback,
        };
        log.push(rec);
        u_prev = out.u;
        let at_rest = out.u.iter().all(|v| v.abs() < 1e-3) && rec.pos_err() < metrics::REACH_POS_M;
        if k + 1 >= reference.last_index && reference.end == End::Stop && at_rest {
            break;
        }
    }
    let metrics = metrics::compute(&log, &setup.limits, setup.ts, Control::zeros());
    RunResult { controller: ctrl.name(), start: q0, log, metrics }
}

/// Results of Monte Carlo trials, in trial order.
pub type Trials = Vec<RunResult>;

/// The random generator of trial `i`: one ChaCha stream per trial, so results do not depend on
/// how the trials are scheduled.
pub fn trial_rng(seed: u64, trial: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(trial);
    rng
}

/// Trial `i` of a batch seeded with `seed`: its own random stream ([`trial_rng`]), its start drawn
/// from it, a fresh controller from `make`. Batches are the same however their trials are
/// scheduled.
pub fn run_trial(
    make: &dyn Fn() -> Box<dyn Controller>,
    setup: &RunSetup<'_>,
    sim: &SimConfig,
    start: Start,
    seed: u64,
    i: usize,
) -> RunResult {
    let mut rng = trial_rng(seed, i as u64);
    let q0 = start.pose(setup.reference, sim, &mut rng);
    let mut ctrl = make();
    run_once(ctrl.as_mut(), setup, q0, &mut rng)
}

/// Runs `n` trials one after another (the `obqac` tool runs them in parallel, with the same
/// results).
pub fn run_trials(
    make: &dyn Fn() -> Box<dyn Controller>,
    setup: &RunSetup<'_>,
    sim: &SimConfig,
    start: Start,
    n: usize,
    seed: u64,
) -> Trials {
    (0..n).map(|i| run_trial(make, setup, sim, start, seed, i)).collect()
}
