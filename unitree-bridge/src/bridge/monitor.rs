//! The bridge's one non-real-time thread: every [`POLL`] it reads the loop's [`Health`] and says
//! what changed, in the log and in systemd's `STATUS=`. The loop itself formats nothing.
//!
//! What it says, all rate-limited as the loop used to do it: watchdog transitions (walking / zero
//! and why) at most once a second with the number suppressed in between, robot link up and lost,
//! publish failures at most once a second, the counted link problems every `log_interval_s`, and
//! the start of the shutdown zeroing. [`Monitor`] decides ([`Monitor::poll`], a pure function of
//! a [`Snapshot`] and the time); [`emit`] writes.

#![forbid(unsafe_code)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use obqac_ipc::sd_notify::SdNotify;
use obqac_ipc::services::{ROBOT_STATE, TransferFailure};
use obqac_ipc::{IpcError, mono_ns};
use tracing::{debug, info, warn};

use super::command::ZeroReason;
use super::config::BridgeConfig;
use super::health::{Health, LoopFault, Snapshot};
use super::state::LinkStats;

/// How often the monitor looks at the loop's report.
pub const POLL: Duration = Duration::from_millis(10);

/// Watchdog transitions and publish failures are logged at most once per this interval.
const TRANSITION_LOG_NS: u64 = 1_000_000_000;

/// The log lines keep the target they had when the loop wrote them itself, so `RUST_LOG` filters
/// and log readers keep working.
const TARGET: &str = "obqac_unitree::bridge::run";

/// One thing to say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Report {
    /// The commands are fresh again: walking.
    Walking {
        /// Transitions not logged since the previous one that was.
        suppressed: u64,
    },
    /// Zero velocity, and why.
    Zero {
        /// Why.
        reason: ZeroReason,
        /// Transitions not logged since the previous one that was.
        suppressed: u64,
    },
    /// No HighState since start-up (expected until the robot answers).
    NoStateYet,
    /// The robot link came up.
    LinkUp {
        /// Valid HighState received so far.
        received: u64,
    },
    /// The robot link was lost.
    LinkLost {
        /// Age of the newest HighState then, ms.
        age_ms: u64,
    },
    /// Publishing `RobotState` failed.
    PublishFailed(LoopFault),
    /// Datagrams dropped (or send-timer periods missed) since the previous summary.
    Problems {
        /// Bad CRC.
        crc_errors: u64,
        /// Wrong length or head.
        malformed: u64,
        /// From another address.
        wrong_source: u64,
        /// `send_to` failures.
        send_errors: u64,
        /// Send-timer periods skipped.
        overruns: u64,
    },
    /// The link counters (every summary, at debug level).
    Counters {
        /// HighCmd sent.
        sent: u64,
        /// Valid HighState received.
        received: u64,
    },
    /// The shutdown zeroing began.
    Stopping {
        /// `shutdown_zero_s`.
        seconds: f64,
    },
}

/// What the monitor has seen and said so far.
#[derive(Debug, Clone)]
pub struct Monitor {
    log_interval_ns: u64,
    shutdown_zero_s: f64,
    seen_verdict_changes: u64,
    suppressed: u64,
    next_transition_log: u64,
    seen_link_changes: u64,
    link_lost: Option<bool>,
    seen_publish_failures: u64,
    next_publish_error_log: u64,
    last: LinkStats,
    next_summary: u64,
    stopping: bool,
}

impl Monitor {
    /// For a bridge started at `start_ns`: the first summary comes a second later.
    pub fn new(cfg: &BridgeConfig, start_ns: u64) -> Self {
        Self {
            log_interval_ns: (cfg.log_interval_s * 1e9) as u64,
            shutdown_zero_s: cfg.shutdown_zero_s,
            seen_verdict_changes: 0,
            suppressed: 0,
            next_transition_log: 0,
            seen_link_changes: 0,
            link_lost: None,
            seen_publish_failures: 0,
            next_publish_error_log: 0,
            last: LinkStats::default(),
            next_summary: start_ns + 1_000_000_000,
            stopping: false,
        }
    }

    /// What to say about `snap` at `now_ns`, appended to `out` in the order it happened.
    /// `take_failure` gives the newest publish failure the loop kept.
    pub fn poll(
        &mut self,
        snap: &Snapshot,
        now_ns: u64,
        take_failure: impl FnOnce() -> Option<LoopFault>,
        out: &mut Vec<Report>,
    ) {
        self.verdict(snap, now_ns, out);
        self.link(snap, out);
        if snap.publish_failures != self.seen_publish_failures {
            self.seen_publish_failures = snap.publish_failures;
            if now_ns >= self.next_publish_error_log
                && let Some(f) = take_failure()
            {
                out.push(Report::PublishFailed(f));
                self.next_publish_error_log = now_ns + TRANSITION_LOG_NS;
            }
        }
        if now_ns >= self.next_summary {
            self.summary(&snap.stats, now_ns, out);
        }
        if snap.stopping && !self.stopping {
            self.stopping = true;
            out.push(Report::Stopping { seconds: self.shutdown_zero_s });
        }
    }

    /// Each verdict change is a transition: logged when a second has passed since the last one
    /// logged, otherwise counted as suppressed. Changes seen in one poll are one transition to the
    /// newest verdict, the ones before it suppressed.
    fn verdict(&mut self, snap: &Snapshot, now_ns: u64, out: &mut Vec<Report>) {
        let n = snap.verdict_changes.wrapping_sub(self.seen_verdict_changes);
        if n == 0 {
            return;
        }
        self.seen_verdict_changes = snap.verdict_changes;
        if now_ns < self.next_transition_log {
            self.suppressed += n;
            return;
        }
        let suppressed = std::mem::take(&mut self.suppressed) + (n - 1);
        out.push(match snap.verdict {
            None => Report::Walking { suppressed },
            Some(reason) => Report::Zero { reason, suppressed },
        });
        self.next_transition_log = now_ns + TRANSITION_LOG_NS;
    }

    /// Link changes: the newest, and the one before it when several happened since the last poll
    /// (older flips are not told one by one).
    fn link(&mut self, snap: &Snapshot, out: &mut Vec<Report>) {
        let n = snap.link_changes.wrapping_sub(self.seen_link_changes);
        if n == 0 {
            return;
        }
        self.seen_link_changes = snap.link_changes;
        let lost = snap.link_lost;
        if n >= 3 {
            self.link_lost = Some(lost);
        }
        if n >= 2 {
            self.link_transition(!lost, snap, out);
        }
        self.link_transition(lost, snap, out);
    }

    fn link_transition(&mut self, lost: bool, snap: &Snapshot, out: &mut Vec<Report>) {
        match (self.link_lost, lost) {
            // The first "lost" at start-up is expected until the robot answers.
            (None, true) => out.push(Report::NoStateYet),
            (_, false) => out.push(Report::LinkUp { received: snap.up_received }),
            (Some(false), true) => out.push(Report::LinkLost { age_ms: snap.lost_age_ms }),
            (Some(true), true) => {}
        }
        self.link_lost = Some(lost);
    }

    fn summary(&mut self, s: &LinkStats, now_ns: u64, out: &mut Vec<Report>) {
        let l = &self.last;
        let (crc_errors, malformed, wrong_source, send_errors, overruns) = (
            s.crc_errors - l.crc_errors,
            s.malformed - l.malformed,
            s.wrong_source - l.wrong_source,
            s.send_errors - l.send_errors,
            s.overruns - l.overruns,
        );
        if crc_errors + malformed + wrong_source + send_errors + overruns > 0 {
            out.push(Report::Problems { crc_errors, malformed, wrong_source, send_errors, overruns });
        }
        out.push(Report::Counters { sent: s.sent, received: s.received });
        self.last = *s;
        self.next_summary = now_ns + self.log_interval_ns;
    }
}

/// Writes one report to the log (and, for the link and the shutdown, to systemd).
pub fn emit(report: &Report, sd: &SdNotify) {
    match *report {
        Report::Walking { suppressed } => info!(target: TARGET, suppressed, "commands fresh: walking"),
        Report::Zero { reason, suppressed } => {
            info!(target: TARGET, reason = reason.name(), suppressed, "zero velocity");
        }
        Report::NoStateYet => debug!(target: TARGET, "no HighState yet"),
        Report::LinkUp { received } => {
            sd.status("robot link up");
            info!(target: TARGET, received, "robot link up");
        }
        Report::LinkLost { age_ms } => {
            sd.status("robot link lost");
            warn!(target: TARGET, age_ms, "robot link lost");
        }
        Report::PublishFailed(fault) => match fault {
            // The text of the error the publisher returned.
            LoopFault::Publish(failure) => warn!(
                target: TARGET,
                error = %publish_error(failure),
                "cannot publish RobotState"
            ),
            other => warn!(target: TARGET, error = %other, "cannot publish RobotState"),
        },
        Report::Problems { crc_errors, malformed, wrong_source, send_errors, overruns } => warn!(
            target: TARGET,
            crc_errors,
            malformed,
            wrong_source,
            send_errors,
            overruns,
            "link problems since the last summary (datagrams dropped)"
        ),
        Report::Counters { sent, received } => debug!(target: TARGET, sent, received, "link counters"),
        Report::Stopping { seconds } => {
            sd.stopping();
            sd.status("stopping: sending zero velocity");
            info!(target: TARGET, seconds, "stopping: sending zero velocity");
        }
    }
}

/// The error `TopicPublisher::publish` returned for `failure`.
fn publish_error(failure: TransferFailure) -> IpcError {
    IpcError::Transfer { name: ROBOT_STATE.name, failure }
}

/// The running monitor thread; dropping it lets the thread say what is left, then joins it.
#[derive(Debug)]
pub struct MonitorThread {
    done: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

/// Starts the monitor thread on `health`. The thread first leaves any real-time scheduling it
/// inherited from the loop's thread ([`crate::rt::demote_this_thread`]).
pub fn spawn(health: Arc<Health>, sd: Arc<SdNotify>, mut monitor: Monitor) -> std::io::Result<MonitorThread> {
    let done = Arc::new(AtomicBool::new(false));
    let finish = done.clone();
    let handle = std::thread::Builder::new().name("bridge-monitor".into()).spawn(move || {
        if let Err(e) = crate::rt::demote_this_thread() {
            warn!(target: TARGET, "monitor thread keeps the loop's scheduling: {e}");
        }
        let mut out = Vec::with_capacity(16);
        loop {
            // Read the flag first: the last round then sees everything the loop did before it.
            let last_round = finish.load(Ordering::Acquire);
            monitor.poll(&health.snapshot(), mono_ns(), || health.take_publish_failure(), &mut out);
            for r in out.drain(..) {
                emit(&r, &sd);
            }
            if last_round {
                return;
            }
            std::thread::park_timeout(POLL);
        }
    })?;
    Ok(MonitorThread { done, handle: Some(handle) })
}

impl Drop for MonitorThread {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const S: u64 = 1_000 * MS;
    const T0: u64 = 100 * S;

    fn monitor() -> Monitor {
        Monitor::new(&BridgeConfig { log_interval_s: 5.0, ..BridgeConfig::default() }, T0)
    }

    fn poll(m: &mut Monitor, snap: &Snapshot, now: u64) -> Vec<Report> {
        let mut out = vec![];
        m.poll(snap, now, || None, &mut out);
        out
    }

    /// `poll` without the summaries, which come on their own clock.
    fn said(m: &mut Monitor, snap: &Snapshot, now: u64) -> Vec<Report> {
        poll(m, snap, now).into_iter().filter(|r| !matches!(r, Report::Counters { .. })).collect()
    }

    #[test]
    fn transitions_are_logged_at_most_once_a_second_with_the_suppressed_count() {
        let mut m = monitor();
        let mut snap =
            Snapshot { verdict: Some(ZeroReason::NoCommand), verdict_changes: 1, ..Snapshot::default() };
        assert_eq!(said(&mut m, &snap, T0), [Report::Zero { reason: ZeroReason::NoCommand, suppressed: 0 }]);
        assert_eq!(said(&mut m, &snap, T0 + 10 * MS), [], "no change, nothing said");
        snap = Snapshot { verdict: None, verdict_changes: 2, ..snap };
        assert_eq!(said(&mut m, &snap, T0 + 500 * MS), [], "within the second: suppressed");
        snap = Snapshot { verdict: Some(ZeroReason::Stale), verdict_changes: 3, ..snap };
        assert_eq!(said(&mut m, &snap, T0 + 990 * MS), []);
        snap = Snapshot { verdict: None, verdict_changes: 4, ..snap };
        assert_eq!(said(&mut m, &snap, T0 + S), [Report::Walking { suppressed: 2 }]);
        // three changes between two polls: one line for the newest, two suppressed
        snap = Snapshot { verdict: Some(ZeroReason::Hold), verdict_changes: 7, ..snap };
        assert_eq!(
            said(&mut m, &snap, T0 + 3 * S),
            [Report::Zero { reason: ZeroReason::Hold, suppressed: 2 }]
        );
    }

    #[test]
    fn the_link_is_told_up_and_lost_and_the_start_up_loss_only_at_debug() {
        let mut m = monitor();
        let mut snap = Snapshot { link_lost: true, link_changes: 1, ..Snapshot::default() };
        assert_eq!(said(&mut m, &snap, T0), [Report::NoStateYet]);
        snap = Snapshot { link_lost: false, link_changes: 2, up_received: 3, ..snap };
        assert_eq!(said(&mut m, &snap, T0 + 10 * MS), [Report::LinkUp { received: 3 }]);
        snap = Snapshot { link_lost: true, link_changes: 3, lost_age_ms: 501, ..snap };
        assert_eq!(said(&mut m, &snap, T0 + 20 * MS), [Report::LinkLost { age_ms: 501 }]);
        assert_eq!(said(&mut m, &snap, T0 + 30 * MS), []);
        // lost -> up -> lost between two polls: both told, in order
        snap = Snapshot { link_lost: true, link_changes: 5, up_received: 9, lost_age_ms: 600, ..snap };
        assert_eq!(
            said(&mut m, &snap, T0 + 40 * MS),
            [Report::LinkUp { received: 9 }, Report::LinkLost { age_ms: 600 }]
        );
        // lost -> up -> lost -> up between two polls (3 changes): the last two are told
        snap = Snapshot { link_lost: false, link_changes: 8, up_received: 12, lost_age_ms: 700, ..snap };
        assert_eq!(
            said(&mut m, &snap, T0 + 50 * MS),
            [Report::LinkLost { age_ms: 700 }, Report::LinkUp { received: 12 }]
        );
    }

    #[test]
    fn publish_failures_are_told_at_most_once_a_second() {
        let mut m = monitor();
        let f = LoopFault::Publish(TransferFailure::Send(iceoryx2::port::SendError::ConnectionCorrupted));
        let mut out = vec![];
        let snap = Snapshot { publish_failures: 1, ..Snapshot::default() };
        m.poll(&snap, T0, || Some(f), &mut out);
        assert!(out.contains(&Report::PublishFailed(f)), "{out:?}");
        out.clear();
        let snap = Snapshot { publish_failures: 5, ..snap };
        m.poll(&snap, T0 + 500 * MS, || Some(f), &mut out);
        assert!(!out.contains(&Report::PublishFailed(f)), "within the second: {out:?}");
        let snap = Snapshot { publish_failures: 6, ..snap };
        m.poll(&snap, T0 + S, || Some(f), &mut out);
        assert!(out.contains(&Report::PublishFailed(f)), "{out:?}");
    }

    #[test]
    fn the_summary_counts_problems_since_the_previous_one_every_log_interval() {
        let mut m = monitor();
        let mut snap = Snapshot::default();
        assert_eq!(poll(&mut m, &snap, T0 + 999 * MS), [], "the first summary comes after a second");
        snap.stats =
            LinkStats { sent: 500, received: 400, crc_errors: 3, overruns: 1, ..LinkStats::default() };
        assert_eq!(
            poll(&mut m, &snap, T0 + S),
            [
                Report::Problems {
                    crc_errors: 3,
                    malformed: 0,
                    wrong_source: 0,
                    send_errors: 0,
                    overruns: 1
                },
                Report::Counters { sent: 500, received: 400 }
            ]
        );
        snap.stats.sent = 3000;
        assert_eq!(poll(&mut m, &snap, T0 + 5 * S), [], "log_interval_s is 5 s");
        assert_eq!(
            poll(&mut m, &snap, T0 + 6 * S),
            [Report::Counters { sent: 3000, received: 400 }],
            "no new problem: only the counters"
        );
    }

    #[test]
    fn the_shutdown_is_told_once() {
        let mut m = monitor();
        let snap = Snapshot { stopping: true, ..Snapshot::default() };
        assert_eq!(said(&mut m, &snap, T0), [Report::Stopping { seconds: 0.1 }]);
        assert_eq!(said(&mut m, &snap, T0 + 10 * MS), []);
    }
}
