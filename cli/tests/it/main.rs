//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod bounded;
mod compare_bound;
mod config_bounds;
mod config_example;
mod daemon_process;
mod field_routes;
mod plots;
mod replay;
mod scratch;
mod tune;
