//! Shared vocabulary of the obqac processes: the samples they exchange over iceoryx2, the services
//! those samples travel on, the monotonic clock they are stamped with, the loader of the one
//! configuration file the whole stack shares, and the pool allocator that keeps iceoryx2's small
//! allocations off the system allocator on the real-time threads.

#![warn(missing_docs)]

pub mod cleanup;
pub mod config;
pub mod dds_domain;
pub mod exit;
pub mod logging;
pub mod pool_alloc;
pub mod remote;
pub mod rt_floor;
pub mod rt_thread;
pub mod samples;
pub mod sd_notify;
pub mod services;

pub use config::{ConfigError, ConfigFile, IpcConfig, Validate};
pub use samples::*;
pub use services::{
    CtlClient, CtlError, CtlServer, IpcError, Topic, TopicPublisher, TopicSubscriber, create_node,
};

/// `CLOCK_MONOTONIC` in nanoseconds: the time base of every sample's `*_ns` field.
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A [`mono_ns`] stamp of this machine as Unix nanoseconds (the time base of the Foxglove and ROS 2
/// views): the stamp's age subtracted from the wall clock now.
pub fn unix_ns_of_mono(mono: u64) -> u64 {
    let now =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    now.saturating_sub(mono_ns().saturating_sub(mono))
}

/// Calls `tick` every `1 / rate_hz` s until `stop` is set: the loop of the non-real-time views
/// (`obqac-live`, `obqac-ros2`). A late tick is not made up for (the next one is a period later).
pub fn tick_at(rate_hz: f64, stop: &std::sync::atomic::AtomicBool, mut tick: impl FnMut()) {
    let period = std::time::Duration::from_secs_f64(1.0 / rate_hz);
    let mut next = std::time::Instant::now();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        tick();
        next += period;
        let now = std::time::Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}

/// [`mono_ns`] as the core's [`obqac_core::time::Clock`]: the clock the daemon and the tool hand
/// to the controllers (the NMPC's wall-time cap) and to the simulator's compute-time measurement.
#[derive(Debug, Default, Clone, Copy)]
pub struct MonoClock;

impl obqac_core::time::Clock for MonoClock {
    fn now(&self) -> std::time::Duration {
        std::time::Duration::from_nanos(mono_ns())
    }
}

/// Stamps at most this far after the reader's `now` count as fresh (age 0): a process reads its
/// clock, then takes a sample that another core stamped a moment later. Further in the future
/// means a broken clock or sample, and counts as never received.
pub const MAX_FUTURE_STAMP_NS: u64 = 100_000_000;

/// Age of a monotonic timestamp at `now_ns`: [`NEVER`] when the stamp is 0 (never received) or
/// more than [`MAX_FUTURE_STAMP_NS`] in the future, 0 when it is only slightly in the future.
pub fn age_ns(stamp_ns: u64, now_ns: u64) -> u64 {
    if stamp_ns == 0 {
        NEVER
    } else if stamp_ns <= now_ns {
        now_ns - stamp_ns
    } else if stamp_ns - now_ns <= MAX_FUTURE_STAMP_NS {
        0
    } else {
        NEVER
    }
}
