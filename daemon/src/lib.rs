//! OBQAC: a single-step optimisation-based kinematic path-tracking controller for the Unitree Go1
//! (Deniz & Auat Cheein), with the paper's baselines, paths, kinematic simulator and metrics.

pub mod analysis;
pub mod cli;
pub mod config;
pub mod control;
pub mod model;
pub mod path;
pub mod rt;
pub mod sim;
pub mod stack;
