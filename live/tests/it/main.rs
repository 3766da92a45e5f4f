//! The integration tests of this crate, as one test binary. (They also make `cargo test` build the
//! `obqac-live` binary with the test run's features, for the live-view tests of the whole stack.)

mod bad_config;
