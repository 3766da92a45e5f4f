//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod baselines;
mod bound;
mod box_check;
mod braking_every_start;
mod braking_property;
mod closed_loop;
mod distilled_property;
mod geo_routes;
mod no_alloc;
mod qp_property;
