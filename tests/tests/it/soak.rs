//! A long run of the whole stack (ignored by default; run it with
//! `cargo test --release -p obqac-hil-tests --test it soak -- --ignored --nocapture`, optionally with
//! `OBQAC_SOAK_S=600`): zero missed deadlines, no memory growth of the controller, loop statistics,
//! with the controller and the bridge at the deployment's real-time set-up (needs the rights).

use crate::common;

use std::time::Duration;

use obqac_core::sim::Scenario;
use obqac_ipc::{ControllerState, CtlCommand};

/// The resident set of `pid`; a process gone or a status unread fails the test (a 0 would pass
/// the growth check).
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_else(|e| panic!("cannot read the status of the controller (pid {pid}): {e}"));
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no VmRSS in the status of pid {pid}:\n{status}"))
}

#[test]
#[ignore = "10-minute soak; run by hand (see the README)"]
fn ten_minutes_of_tracking_without_a_missed_deadline_or_memory_growth() {
    let _x = common::exclusive();
    let secs: f64 = std::env::var("OBQAC_SOAK_S").ok().and_then(|v| v.parse().ok()).unwrap_or(600.0);
    let laps = (secs * 0.35 / 12.566).ceil() as u32 + 1;
    // The deployment's real-time set-up (systemd/obqac.toml), not the HIL tests' SCHED_OTHER: a
    // soak that asks for zero missed deadlines measures the loop as it runs on the robot.
    let rt = "[controller]\ncore = 1\npriority = 80\nlock_memory = true\ncpu_latency_us = 0\n\
              [bridge]\npriority = 80\nlock_memory = true\ncpu_latency_us = 0\n";
    let mut h = common::launch("soak", Scenario::FieldCircle, &[&format!("[path]\nlaps = {laps}\n"), rt], 11);
    h.start_tracking();
    h.run_for(Duration::from_secs(5));
    let pid = h.stack.proc("obqac-controller").unwrap().pid();
    let rss0 = rss_kib(pid);
    let first = h.obs.ctl(CtlCommand::Status).unwrap();
    let mut left = secs - 5.0;
    while left > 0.0 {
        let chunk = left.min(10.0);
        h.run_for(Duration::from_secs_f64(chunk));
        h.obs.statuses.clear();
        h.obs.records.clear();
        left -= chunk;
    }
    let last = h.obs.ctl(CtlCommand::Status).unwrap();
    let rss1 = rss_kib(pid);
    eprintln!(
        "soak {secs} s: cycles {}, overruns {}, missed {}, lateness p99 {} us max {} us, compute p99 {} ns max {} ns, telemetry drops {}, RSS {} -> {} KiB",
        last.status.cycle - first.status.cycle,
        last.status.overruns - first.status.overruns,
        last.status.missed_cycles - first.status.missed_cycles,
        last.lateness_p99_ns / 1000,
        last.lateness_max_ns / 1000,
        last.compute_p99_ns,
        last.compute_max_ns,
        last.telemetry_drops,
        rss0,
        rss1
    );
    assert_eq!(ControllerState::from_u8(last.status.state), ControllerState::Tracking);
    assert_eq!(last.status.overruns, first.status.overruns, "missed deadlines during the soak");
    assert!(rss1 <= rss0 + 1024, "controller RSS grew from {rss0} to {rss1} KiB");
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "{bad:?}");
}
