//! The integration tests of this crate, as one test binary (one link against the workspace's
//! dependencies instead of one per file).

mod ctl_reply_cpu_latency;
mod deadline_rules;
mod foxglove_layout;
mod gnss_gates;
mod loop_no_alloc;
mod reload_path_change;
mod systemd_units;
