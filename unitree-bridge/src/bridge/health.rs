//! What the real-time loop tells the rest of the process, without waiting, formatting or
//! allocating: counters and latched states in atomics, and the newest publish failure in a slot the
//! loop only `try_lock`s (so it never waits for the reader). [`super::monitor`] reads them on a
//! thread of its own and turns them into log lines and `STATUS=` messages.
//!
//! Writers (the loop) store values first and bump an event counter last, with `Release`; the reader
//! loads the counter with `Acquire` first, so it never sees a new count with older values.

#![forbid(unsafe_code)]

use std::io;
use std::sync::Mutex;
use std::sync::atomic::Ordering::{Acquire, Relaxed, Release};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64};

use obqac_ipc::IpcError;
use obqac_ipc::services::TransferFailure;

use super::command::ZeroReason;
use super::state::LinkStats;

/// A failure on the loop's I/O path, as plain values: nothing is formatted or allocated when one
/// happens (the text is only built if someone displays it, off the loop).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LoopFault {
    /// `send_to` towards the robot failed (counted as `send_errors`): the interface is down, the
    /// route is gone, or the socket buffer is full.
    #[error("cannot send HighCmd: {kind:?} (os error {errno})")]
    Send {
        /// What kind of failure.
        kind: io::ErrorKind,
        /// The OS error number (0 when there is none).
        errno: i32,
    },
    /// `recv_from` failed with something else than "would block" (counted as `malformed`), e.g. an
    /// ICMP error reported on the socket.
    #[error("cannot receive from the robot socket: {kind:?} (os error {errno})")]
    Receive {
        /// What kind of failure.
        kind: io::ErrorKind,
        /// The OS error number (0 when there is none).
        errno: i32,
    },
    /// Publishing `RobotState` failed: iceoryx2's error (the shared memory of a peer is gone or
    /// corrupt).
    #[error("cannot publish RobotState: {0:?}")]
    Publish(TransferFailure),
    /// Publishing failed with an [`IpcError`] that carries no transfer failure (the publisher never
    /// returns one today; kept so that no error is lost if it starts to).
    #[error("cannot publish RobotState")]
    PublishOther,
}

impl LoopFault {
    /// From a failed `send_to`.
    pub fn send(e: &io::Error) -> Self {
        Self::Send { kind: e.kind(), errno: e.raw_os_error().unwrap_or(0) }
    }

    /// From a failed `recv_from`.
    pub fn receive(e: &io::Error) -> Self {
        Self::Receive { kind: e.kind(), errno: e.raw_os_error().unwrap_or(0) }
    }

    /// From a failed publish.
    pub fn publish(e: &IpcError) -> Self {
        match e {
            IpcError::Transfer { failure, .. } => Self::Publish(*failure),
            _ => Self::PublishOther,
        }
    }
}

/// The loop's shared report, written by the loop and read by the monitor thread.
#[derive(Debug, Default)]
pub struct Health {
    sent: AtomicU64,
    send_errors: AtomicU64,
    received: AtomicU64,
    crc_errors: AtomicU64,
    malformed: AtomicU64,
    wrong_source: AtomicU64,
    overruns: AtomicU64,
    last_rx_ns: AtomicU64,
    /// [`verdict_code`] of the newest verdict change.
    verdict: AtomicU8,
    verdict_changes: AtomicU64,
    link_lost: AtomicBool,
    link_changes: AtomicU64,
    /// Age of the newest HighState when the link was last found lost, ms.
    lost_age_ms: AtomicU64,
    /// Valid HighState received when the link last came up.
    up_received: AtomicU64,
    publish_failures: AtomicU64,
    last_publish_failure: Mutex<Option<LoopFault>>,
    stopping: AtomicBool,
}

/// What the monitor reads, at one moment.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Snapshot {
    /// The link counters (`crc_form` is not mirrored: `None`).
    pub stats: LinkStats,
    /// The newest verdict: `None` walking, `Some(reason)` zero.
    pub verdict: Option<ZeroReason>,
    /// Verdict changes since start-up (the first datagram's verdict counts as one).
    pub verdict_changes: u64,
    /// The newest link verdict.
    pub link_lost: bool,
    /// Link verdict changes since start-up (the first verdict counts as one).
    pub link_changes: u64,
    /// Age of the newest HighState when the link was last found lost, ms.
    pub lost_age_ms: u64,
    /// Valid HighState received when the link last came up.
    pub up_received: u64,
    /// Failed publishes since start-up.
    pub publish_failures: u64,
    /// The stop request was seen and the shutdown zeroing began.
    pub stopping: bool,
}

/// [`Snapshot::verdict`] as a byte: 0 walking, then one code per [`ZeroReason`].
fn verdict_code(v: Option<ZeroReason>) -> u8 {
    match v {
        None => 0,
        Some(ZeroReason::NoCommand) => 1,
        Some(ZeroReason::Hold) => 2,
        Some(ZeroReason::Expired) => 3,
        Some(ZeroReason::Stale) => 4,
        Some(ZeroReason::NotFinite) => 5,
        Some(ZeroReason::Shutdown) => 6,
    }
}

fn verdict_of(code: u8) -> Option<ZeroReason> {
    match code {
        1 => Some(ZeroReason::NoCommand),
        2 => Some(ZeroReason::Hold),
        3 => Some(ZeroReason::Expired),
        4 => Some(ZeroReason::Stale),
        5 => Some(ZeroReason::NotFinite),
        6 => Some(ZeroReason::Shutdown),
        _ => None,
    }
}

impl Health {
    // --- the loop's side: stores and one atomic add, nothing else ---

    /// Mirrors the link counters.
    pub fn mirror(&self, s: &LinkStats) {
        self.sent.store(s.sent, Relaxed);
        self.send_errors.store(s.send_errors, Relaxed);
        self.received.store(s.received, Relaxed);
        self.crc_errors.store(s.crc_errors, Relaxed);
        self.malformed.store(s.malformed, Relaxed);
        self.wrong_source.store(s.wrong_source, Relaxed);
        self.overruns.store(s.overruns, Relaxed);
        self.last_rx_ns.store(s.last_rx_ns, Relaxed);
    }

    /// The verdict of the datagram just sent differs from the previous one.
    pub fn verdict_changed(&self, verdict: Option<ZeroReason>) {
        self.verdict.store(verdict_code(verdict), Relaxed);
        self.verdict_changes.fetch_add(1, Release);
    }

    /// The link verdict changed at `now_ns`.
    pub fn link_changed(&self, lost: bool, now_ns: u64, s: &LinkStats) {
        if lost {
            self.lost_age_ms.store(now_ns.saturating_sub(s.last_rx_ns) / 1_000_000, Relaxed);
        } else {
            self.up_received.store(s.received, Relaxed);
        }
        self.link_lost.store(lost, Relaxed);
        self.link_changes.fetch_add(1, Release);
    }

    /// A publish failed. The value is kept only when the slot is free this instant: the loop never
    /// waits for the reader (the count is always kept).
    pub fn publish_failed(&self, fault: LoopFault) {
        if let Ok(mut slot) = self.last_publish_failure.try_lock() {
            *slot = Some(fault);
        }
        self.publish_failures.fetch_add(1, Release);
    }

    /// The shutdown zeroing began.
    pub fn stopping(&self) {
        self.stopping.store(true, Release);
    }

    // --- the reader's side ---

    /// The state now.
    pub fn snapshot(&self) -> Snapshot {
        let verdict_changes = self.verdict_changes.load(Acquire);
        let link_changes = self.link_changes.load(Acquire);
        let publish_failures = self.publish_failures.load(Acquire);
        let stopping = self.stopping.load(Acquire);
        Snapshot {
            stats: LinkStats {
                sent: self.sent.load(Relaxed),
                send_errors: self.send_errors.load(Relaxed),
                received: self.received.load(Relaxed),
                crc_errors: self.crc_errors.load(Relaxed),
                malformed: self.malformed.load(Relaxed),
                wrong_source: self.wrong_source.load(Relaxed),
                last_rx_ns: self.last_rx_ns.load(Relaxed),
                crc_form: None,
                overruns: self.overruns.load(Relaxed),
            },
            verdict: verdict_of(self.verdict.load(Relaxed)),
            verdict_changes,
            link_lost: self.link_lost.load(Relaxed),
            link_changes,
            lost_age_ms: self.lost_age_ms.load(Relaxed),
            up_received: self.up_received.load(Relaxed),
            publish_failures,
            stopping,
        }
    }

    /// Takes the newest publish failure kept, if any.
    pub fn take_publish_failure(&self) -> Option<LoopFault> {
        self.last_publish_failure.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_verdict_survives_the_byte_code() {
        let all = [
            None,
            Some(ZeroReason::NoCommand),
            Some(ZeroReason::Hold),
            Some(ZeroReason::Expired),
            Some(ZeroReason::Stale),
            Some(ZeroReason::NotFinite),
            Some(ZeroReason::Shutdown),
        ];
        for v in all {
            assert_eq!(verdict_of(verdict_code(v)), v);
        }
        let codes: std::collections::BTreeSet<u8> = all.iter().map(|v| verdict_code(*v)).collect();
        assert_eq!(codes.len(), all.len(), "one code per verdict");
    }

    #[test]
    fn the_snapshot_shows_what_the_loop_stored() {
        let h = Health::default();
        let stats = LinkStats {
            sent: 10,
            send_errors: 1,
            received: 7,
            crc_errors: 2,
            malformed: 3,
            wrong_source: 4,
            last_rx_ns: 5_000_000_000,
            overruns: 5,
            ..LinkStats::default()
        };
        h.mirror(&stats);
        h.verdict_changed(None);
        h.verdict_changed(Some(ZeroReason::Stale));
        h.link_changed(false, 5_000_000_000, &stats);
        h.link_changed(true, 5_750_000_000, &stats);
        let s = h.snapshot();
        assert_eq!(s.stats, stats);
        assert_eq!((s.verdict, s.verdict_changes), (Some(ZeroReason::Stale), 2));
        assert_eq!((s.link_lost, s.link_changes, s.lost_age_ms, s.up_received), (true, 2, 750, 7));
        assert!(!s.stopping);
        h.stopping();
        assert!(h.snapshot().stopping);
    }

    #[test]
    fn publish_failures_are_counted_and_the_newest_is_kept_until_taken() {
        let h = Health::default();
        let a = LoopFault::Publish(TransferFailure::Send(iceoryx2::port::SendError::ConnectionCorrupted));
        let b = LoopFault::Publish(TransferFailure::Send(iceoryx2::port::SendError::UnableToDeliver));
        h.publish_failed(a);
        h.publish_failed(b);
        assert_eq!(h.snapshot().publish_failures, 2);
        assert_eq!(h.take_publish_failure(), Some(b));
        assert_eq!(h.take_publish_failure(), None);
        // the loop never waits: with the slot held, the count still goes up and nothing blocks
        let held = h.last_publish_failure.lock().unwrap();
        h.publish_failed(a);
        drop(held);
        assert_eq!((h.snapshot().publish_failures, h.take_publish_failure()), (3, None));
    }

    #[test]
    fn io_faults_carry_the_os_error_and_the_publish_failure() {
        let e = io::Error::from_raw_os_error(libc::ENETUNREACH);
        assert_eq!(
            LoopFault::send(&e),
            LoopFault::Send { kind: io::ErrorKind::NetworkUnreachable, errno: libc::ENETUNREACH }
        );
        let e = io::Error::from_raw_os_error(libc::ECONNREFUSED);
        assert_eq!(
            LoopFault::receive(&e),
            LoopFault::Receive { kind: io::ErrorKind::ConnectionRefused, errno: libc::ECONNREFUSED }
        );
        let failure = TransferFailure::Send(iceoryx2::port::SendError::ConnectionCorrupted);
        let ipc = IpcError::Transfer { name: "robot/state", failure };
        assert_eq!(LoopFault::publish(&ipc), LoopFault::Publish(failure));
        assert_eq!(LoopFault::publish(&IpcError::BadPrefix("x".into())), LoopFault::PublishOther);
    }
}
