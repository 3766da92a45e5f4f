//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod bridge_watchdog_and_link;
mod bridge_with_fake_go1;
mod cli_exit;
mod common;
mod sd_notify;
