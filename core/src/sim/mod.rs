//! The kinematic simulator of the paper's experiments: a plant (eq. 1 with optional noise,
//! actuator lag and delay), scenarios, single runs and reproducible Monte Carlo trials.

#![forbid(unsafe_code)]

pub mod config;
pub mod experiment;
pub mod plant;
pub mod run;
pub mod scenario;

pub use config::{SimConfig, StartMode};
pub use experiment::Experiment;
pub use run::{RunResult, RunSetup, Start, Trials, run_once, run_trial, run_trials};
pub use scenario::Scenario;
