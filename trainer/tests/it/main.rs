//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod tool;
mod train_distil;
mod train_rl;
