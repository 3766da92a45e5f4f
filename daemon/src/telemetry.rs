//! What the loop hands to the non-real-time thread: one record per cycle plus sparse events, through
//! a bounded lock-free SPSC ring (`rtrb`). Pushing never blocks and never allocates; a full ring
//! drops the record and counts it. Also the fixed-size histograms behind `ctl status` percentiles.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use obqac_ipc::{ControllerState, CtlCommand, CtlOutcome};
use serde::{Deserialize, Serialize};

/// Capacity of the ring: 10 s of cycles at 20 Hz plus events.
pub const QUEUE_CAPACITY: usize = 512;

/// Flags of a [`CycleRecord`].
pub mod flags {
    /// The controller's `step` ran this cycle.
    pub const STEPPED: u32 = 1 << 0;
    /// Tracking began this cycle (anchored, k = 0, controller reset).
    pub const BEGIN: u32 = 1 << 1;
    /// Tracking resumed this cycle (controller reset).
    pub const RESUME: u32 = 1 << 2;
    /// The compute overran the budget.
    pub const OVERRUN: u32 = 1 << 3;
    /// The cycle woke later than the lateness limit.
    pub const LATE: u32 = 1 << 4;
    /// The controller used its fallback.
    pub const FALLBACK: u32 = 1 << 5;
    /// A new configuration was switched in at the start of this cycle.
    pub const RELOADED: u32 = 1 << 6;
    /// The published command is a hold.
    pub const HOLD: u32 = 1 << 7;
    /// The daemon is shutting down.
    pub const STOPPING: u32 = 1 << 8;
}

/// Everything about one cycle (the recorder's row). Plain `Copy` data.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CycleRecord {
    /// Cycle counter (= the command's seq).
    pub cycle: u64,
    /// Intended start on the grid, monotonic ns.
    pub t_grid_ns: u64,
    /// Actual wake-up, monotonic ns.
    pub t_wake_ns: u64,
    /// Command published, monotonic ns.
    pub t_pub_ns: u64,
    /// Wake-up lateness, ns.
    pub lateness_ns: u64,
    /// Compute time of the controller step, ns (0 when it did not run).
    pub compute_ns: u64,
    /// [`ControllerState`] after the cycle, as a byte.
    pub state: u8,
    /// Hold causes.
    pub hold_causes: u32,
    /// `flags::*`.
    pub flags: u32,
    /// Configuration generation in use.
    pub generation: u64,
    /// Reference index k used by the step.
    pub ref_index: u64,
    /// Pose used, `(theta, x, y, z)`.
    #[serde(with = "nan_array")]
    pub pose: [f64; 4],
    /// Anchor pose of the path (the pose at start), NaN for `anchor = "absolute"` or before a start.
    #[serde(with = "nan_array")]
    pub anchor: [f64; 4],
    /// Anchored reference `P_k`.
    #[serde(with = "nan_array")]
    pub reference: [f64; 4],
    /// Anchored reference `P_{k+1}`.
    #[serde(with = "nan_array")]
    pub reference_next: [f64; 4],
    /// Command the step was given as the previous one.
    #[serde(with = "nan_array")]
    pub u_prev: [f64; 4],
    /// The controller's output (NaN when it did not run).
    #[serde(with = "nan_array")]
    pub u_ctrl: [f64; 4],
    /// The published command (zeros for hold).
    #[serde(with = "nan_array")]
    pub u: [f64; 4],
    /// The controller's slack.
    #[serde(with = "nan_array")]
    pub slack: [f64; 4],
    /// Ages of the GNSS fix, IMU sample, robot state, ns.
    pub input_age_ns: [u64; 3],
    /// Sequence numbers of the GNSS fix, IMU sample, robot state used.
    pub input_seq: [u64; 3],
    /// Deadline misses so far.
    pub overruns: u64,
    /// Grid slots skipped so far.
    pub missed_cycles: u64,
    /// The GNSS fix used: latitude, longitude (degrees), ellipsoidal height (m); NaN when none
    /// (and in recordings made before this field existed).
    #[serde(default = "nan3", with = "nan_vec")]
    pub gnss_llh: [f64; 3],
    /// Its 1-sigma (east, north, up) from GST, m; NaN when absent.
    #[serde(default = "nan3", with = "nan_vec")]
    pub gnss_sigma_enu: [f64; 3],
    /// Electrical power drawn from the robot's battery, W (NaN: no fresh robot state; absent in
    /// recordings made before it was recorded).
    #[serde(with = "nan_f64", default = "nan")]
    pub power_w: f64,
    /// Remote button bits of the newest fresh robot state.
    #[serde(default)]
    pub remote_buttons: u16,
    /// What the remote did since start (zeros in recordings made before it was recorded).
    #[serde(default)]
    pub remote: RemoteRecord,
    /// Status warning bits (`ControllerStatus::WARN_*`).
    #[serde(default)]
    pub warnings: u8,
}

/// The remote's counters since start and the cause of its last takeover, as in the status
/// (`ControllerStatus::remote_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RemoteRecord {
    /// Pauses from the pause combination.
    pub pauses: u32,
    /// Accepted resumes from the resume combination.
    pub resumes: u32,
    /// Refused resumes.
    pub refused: u32,
    /// Takeover holds (a stick, or an implausible block, while tracking).
    pub takeovers: u32,
    /// Implausible remote blocks seen.
    pub invalid: u32,
    /// [`obqac_ipc::remote::TakeoverCause`] of the last takeover, as a byte.
    pub last_takeover: u8,
}

fn nan3() -> [f64; 3] {
    [f64::NAN; 3]
}

fn nan() -> f64 {
    f64::NAN
}

impl CycleRecord {
    /// The state.
    pub fn controller_state(&self) -> ControllerState {
        ControllerState::from_u8(self.state)
    }

    /// True when the flag is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }
}

/// Sparse events of the loop (logged by the non-RT thread, rate-limited there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The state changed.
    State {
        /// Cycle.
        cycle: u64,
        /// Before.
        from: ControllerState,
        /// After.
        to: ControllerState,
        /// Hold causes after.
        causes: u32,
    },
    /// An operator command was handled.
    Ctl {
        /// Cycle.
        cycle: u64,
        /// Command (None: unknown byte).
        command: Option<CtlCommand>,
        /// Outcome.
        outcome: CtlOutcome,
    },
    /// A deadline miss.
    Deadline {
        /// Cycle.
        cycle: u64,
        /// Compute time, ns.
        compute_ns: u64,
        /// Lateness, ns.
        lateness_ns: u64,
    },
    /// Grid slots were skipped.
    Missed {
        /// Cycle.
        cycle: u64,
        /// Slots skipped.
        slots: u64,
    },
    /// A new configuration is in use.
    Reloaded {
        /// Cycle.
        cycle: u64,
        /// Generation.
        generation: u64,
        /// The path changed while tracking: the loop went to hold.
        held: bool,
    },
    /// The loop stalled: the gap to the previous cycle exceeded a period by more than
    /// `controller.max_stall_s`.
    Stall {
        /// Cycle.
        cycle: u64,
        /// How much longer than a period the gap was, ns.
        stalled_ns: u64,
    },
    /// The remote asked for something (see [`RemoteAction`]).
    Remote {
        /// Cycle.
        cycle: u64,
        /// What the remote asked for and what came of it.
        action: RemoteAction,
        /// For a resume: the outcome, as for `obqac ctl resume`.
        outcome: CtlOutcome,
    },
    /// The safety net noticed something (a GNSS jump and its settling, a battery warning).
    Safety {
        /// Cycle.
        cycle: u64,
        /// What.
        event: crate::safety::SafetyEvent,
    },
    /// Publishing failed.
    PublishFailed {
        /// Cycle.
        cycle: u64,
    },
}

/// What the remote did (in [`Event::Remote`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemoteAction {
    /// The pause combination: hold.
    Pause,
    /// A stick beyond the deadband while tracking: hold.
    Takeover,
    /// An implausible remote block while tracking: hold.
    Invalid,
    /// The resume combination (the outcome says whether it resumed).
    Resume,
    /// The resume combination while a stick was beyond the deadband: refused.
    ResumeSticksMoved,
}

impl RemoteAction {
    /// A sentence for the log.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Pause => "pause pressed: hold",
            Self::Takeover => "stick moved beyond remote.stick_deadband while tracking: hold (takeover)",
            Self::Invalid => "implausible remote block (stick not finite or beyond 1) while tracking: hold",
            Self::Resume => "resume pressed",
            Self::ResumeSticksMoved => "resume pressed with a stick beyond remote.stick_deadband: refused",
        }
    }
}

/// One item of the ring.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Telemetry {
    /// A cycle.
    Cycle(CycleRecord),
    /// An event.
    Event(Event),
}

/// Counters and flags shared between the loop and the non-RT thread (atomics only).
#[derive(Debug, Default)]
pub struct Shared {
    /// Set by the signal handler of SIGTERM/SIGINT.
    pub term: std::sync::Arc<AtomicBool>,
    /// Set by the signal handler of SIGHUP.
    pub hup: std::sync::Arc<AtomicBool>,
    /// Set by the loop on `ctl reload`.
    pub reload_requested: AtomicBool,
    /// Reloads processed (applied or rejected) by the non-RT thread.
    pub reloads_processed: AtomicU64,
    /// Reloads rejected.
    pub reload_failures: AtomicU64,
    /// Telemetry items dropped because the ring was full.
    pub telemetry_drops: AtomicU64,
    /// Generation the loop runs.
    pub generation: AtomicU64,
    /// Generation the newest valid reload will run as (= `generation` once the loop took it).
    pub accepted_generation: AtomicU64,
    /// `obqac_ipc::RecorderState` as a byte, set by the non-RT thread.
    pub recorder_state: std::sync::atomic::AtomicU8,
    /// The OS error that stopped the recorder (0: none, or not an OS error).
    pub recorder_errno: std::sync::atomic::AtomicI32,
    /// The CPU latency request (`CpuLatencyState` as a byte), set once by the loop thread.
    pub cpu_latency_state: std::sync::atomic::AtomicU8,
    /// Its errno when it is not held, 0 otherwise.
    pub cpu_latency_errno: std::sync::atomic::AtomicI32,
    /// The bound asked for, us (-1: off).
    pub cpu_latency_us: std::sync::atomic::AtomicI32,
    /// The loop has finished.
    pub loop_done: AtomicBool,
}

impl Shared {
    /// Stores what the loop thread's real-time set-up achieved of the CPU latency request, for
    /// `ctl status` (the loop thread does this once, before its first cycle).
    pub fn store_cpu_latency(&self, setup: &obqac_ipc::rt_thread::RtSetup) {
        use std::sync::atomic::Ordering::Relaxed;
        let (state, errno, us) = setup.cpu_latency_state();
        self.cpu_latency_state.store(state as u8, Relaxed);
        self.cpu_latency_errno.store(errno, Relaxed);
        self.cpu_latency_us.store(us, Relaxed);
    }

    /// Relaxed load helper.
    pub fn get(v: &AtomicU64) -> u64 {
        v.load(Ordering::Relaxed)
    }
}

/// The loop's end of the ring.
pub struct TelemetrySender {
    producer: rtrb::Producer<Telemetry>,
}

impl TelemetrySender {
    /// Pushes without blocking; a full ring drops the item and counts it.
    pub fn push(&mut self, item: Telemetry, shared: &Shared) {
        if self.producer.push(item).is_err() {
            shared.telemetry_drops.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Creates the ring.
pub fn channel(capacity: usize) -> (TelemetrySender, rtrb::Consumer<Telemetry>) {
    let (producer, consumer) = rtrb::RingBuffer::new(capacity);
    (TelemetrySender { producer }, consumer)
}

/// A fixed histogram of durations: 10 µs buckets up to 20 ms, plus an overflow bucket and the max.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Box<[u32; Self::BUCKETS]>,
    overflow: u32,
    count: u64,
    max: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self { buckets: Box::new([0; Self::BUCKETS]), overflow: 0, count: 0, max: 0 }
    }
}

impl Histogram {
    const BUCKETS: usize = 2000;
    const WIDTH_NS: u64 = 10_000;

    /// Adds a value (allocation-free).
    pub fn add(&mut self, ns: u64) {
        let i = (ns / Self::WIDTH_NS) as usize;
        match self.buckets.get_mut(i) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow = self.overflow.saturating_add(1),
        }
        self.count += 1;
        self.max = self.max.max(ns);
    }

    /// Values added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Largest value.
    pub fn max(&self) -> u64 {
        self.max
    }

    /// Upper edge of the bucket holding the `p`-th percentile (nearest rank); the max when it lies
    /// in the overflow bucket.
    pub fn percentile(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p / 100.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &b) in self.buckets.iter().enumerate() {
            seen += u64::from(b);
            if seen >= rank {
                return ((i as u64 + 1) * Self::WIDTH_NS).min(self.max);
            }
        }
        self.max
    }
}

/// Serialises one `f64` with NaN as `null` and reads it back bit-exactly.
mod nan_f64 {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        (!v.is_nan()).then_some(*v).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// Serialises `[f64; 4]` with NaN as `null` (JSON has no NaN) and reads it back bit-exactly.
mod nan_array {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64; 4], s: S) -> Result<S::Ok, S::Error> {
        let o: [Option<f64>; 4] = v.map(|x| if x.is_nan() { None } else { Some(x) });
        o.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 4], D::Error> {
        let o = <[Option<f64>; 4]>::deserialize(d)?;
        Ok(o.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// Serialises `[f64; 3]` with NaN as `null`, as [`nan_array`] does.
mod nan_vec {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64; 3], s: S) -> Result<S::Ok, S::Error> {
        v.map(|x| if x.is_nan() { None } else { Some(x) }).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
        Ok(<[Option<f64>; 3]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_percentiles() {
        let mut h = Histogram::default();
        for i in 1..=100u64 {
            h.add(i * 10_000 - 1);
        }
        assert_eq!(h.percentile(50.0), 500_000);
        assert_eq!(h.percentile(99.0), 990_000);
        assert_eq!(h.max(), 999_999);
        h.add(1_000_000_000);
        assert_eq!(h.percentile(100.0), 1_000_000_000);
        assert_eq!(Histogram::default().percentile(99.0), 0);
    }

    #[test]
    fn full_ring_drops_and_counts() {
        let shared = Shared::default();
        let (mut tx, mut rx) = channel(2);
        for _ in 0..5 {
            tx.push(Telemetry::Event(Event::Missed { cycle: 1, slots: 1 }), &shared);
        }
        assert_eq!(Shared::get(&shared.telemetry_drops), 3);
        assert!(rx.pop().is_ok() && rx.pop().is_ok() && rx.pop().is_err());
    }

    #[test]
    fn records_without_the_power_fields_read_as_unknown_power() {
        let mut v =
            serde_json::to_value(CycleRecord { power_w: 57.5, remote_buttons: 3, ..CycleRecord::default() })
                .unwrap();
        assert_eq!((v["power_w"].as_f64(), v["remote_buttons"].as_u64()), (Some(57.5), Some(3)));
        let o = v.as_object_mut().unwrap();
        o.remove("power_w");
        o.remove("remote_buttons");
        let old: CycleRecord = serde_json::from_value(v).unwrap();
        assert!(old.power_w.is_nan());
        assert_eq!(old.remote_buttons, 0);
        let nan =
            serde_json::to_string(&CycleRecord { power_w: f64::NAN, ..CycleRecord::default() }).unwrap();
        assert!(nan.contains("\"power_w\":null"), "{nan}");
    }

    #[test]
    fn records_round_trip_through_json_bit_exactly() {
        let r = CycleRecord {
            cycle: 7,
            pose: [0.1 + 0.2, -1.0 / 3.0, f64::NAN, 1e-300],
            u: [std::f64::consts::PI, -0.0, 5e-324, 0.29],
            ..CycleRecord::default()
        };
        let text = serde_json::to_string(&r).unwrap();
        let back: CycleRecord = serde_json::from_str(&text).unwrap();
        for i in 0..4 {
            assert_eq!(back.pose[i].to_bits(), r.pose[i].to_bits(), "{text}");
            assert_eq!(back.u[i].to_bits(), r.u[i].to_bits(), "{text}");
        }
    }
}
