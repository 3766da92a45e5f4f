//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod broken_pipe;
mod common;
mod end_to_end;
mod exit_status;
mod gpsd_corpus;
mod never_panic;
mod never_panic_plausibility;
mod plausibility_replay;
mod replay_json;
mod sd_notify;
