//! Metrics of closed-loop runs and the convergence-time analysis of the paper.

#![forbid(unsafe_code)]

pub mod bound;
pub mod metrics;
pub mod reach;
pub mod summary;
