//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod train_distil;
mod train_rl;
