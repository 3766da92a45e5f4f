//! `obqac-bridge --measure SECONDS`: records the send schedule and the command-to-wire latency of the
//! real loop, while a thread in the same process publishes commands at 50 Hz with a random phase
//! through real iceoryx2 shared memory.
//!
//! Definitions: *lateness* = time `send_to` returned minus the grid deadline of that period;
//! *period jitter* = |interval between two consecutive periodic sends - period|; *latency* = time
//! `send_to` returned minus the command's `t_computed_ns`, stamped just before `publish`, so it
//! includes the iceoryx2 hand-over and the wake-up.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use obqac_ipc::rt_floor::{Floor, ratio};
use obqac_ipc::services::VELOCITY_COMMAND;
use obqac_ipc::{IpcConfig, TopicPublisher, VelocityCommand, create_node, mono_ns};
use rand::{Rng, SeedableRng};

/// Collects timing samples into preallocated buffers.
#[derive(Debug)]
pub struct Recorder {
    period_ns: u64,
    lateness: Vec<u64>,
    jitter: Vec<u64>,
    latency: Vec<u64>,
    last_periodic: Option<(u64, u64)>,
}

impl Recorder {
    /// Sized for `duration_ns` at `period_ns`.
    pub fn new(period_ns: u64, duration_ns: u64) -> Self {
        let n = (duration_ns / period_ns.max(1)) as usize + 16;
        Self {
            period_ns,
            lateness: Vec::with_capacity(n),
            jitter: Vec::with_capacity(n),
            latency: Vec::with_capacity(n / 4 + 16),
            last_periodic: None,
        }
    }

    /// A periodic send whose grid deadline was `deadline_ns`, completed at `sent_ns`.
    pub fn periodic_send(&mut self, deadline_ns: u64, sent_ns: u64) {
        if self.lateness.len() < self.lateness.capacity() {
            self.lateness.push(sent_ns.saturating_sub(deadline_ns));
        }
        if let Some((prev_deadline, prev_sent)) = self.last_periodic {
            // Only consecutive grid slots measure the period.
            if deadline_ns == prev_deadline + self.period_ns && self.jitter.len() < self.jitter.capacity() {
                self.jitter.push((sent_ns - prev_sent).abs_diff(self.period_ns));
            }
        }
        self.last_periodic = Some((deadline_ns, sent_ns));
    }

    /// A send that carried a new command stamped `t_computed_ns`, completed at `sent_ns`.
    pub fn command_send(&mut self, t_computed_ns: u64, sent_ns: u64) {
        if self.latency.len() < self.latency.capacity() && t_computed_ns > 0 {
            self.latency.push(sent_ns.saturating_sub(t_computed_ns));
        }
    }

    /// Percentiles of everything recorded.
    pub fn report(mut self) -> MeasureReport {
        MeasureReport {
            period_ns: self.period_ns,
            lateness: Percentiles::of(&mut self.lateness),
            jitter: Percentiles::of(&mut self.jitter),
            latency: Percentiles::of(&mut self.latency),
        }
    }
}

pub use obqac_ipc::rt_floor::Percentiles;

/// The measurement's result.
#[derive(Debug, Clone, Copy)]
pub struct MeasureReport {
    /// Send period, ns.
    pub period_ns: u64,
    /// Periodic-send lateness against the absolute grid.
    pub lateness: Percentiles,
    /// Period jitter.
    pub jitter: Percentiles,
    /// Command sample -> HighCmd on the socket.
    pub latency: Percentiles,
}

impl std::fmt::Display for MeasureReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "rate: {:.1} Hz", 1e9 / self.period_ns as f64)?;
        writeln!(f, "{}", line("send_period_jitter", &self.jitter))?;
        writeln!(f, "{}", line("send_lateness", &self.lateness))?;
        writeln!(f, "{}", line("command_to_wire_latency", &self.latency))
    }
}

/// One report line: `name: n=.. p50=..us p99=..us max=..us`.
fn line(name: &str, p: &Percentiles) -> String {
    let us = |ns: u64| ns as f64 / 1000.0;
    format!("{name}: n={} p50={:.1}us p99={:.1}us max={:.1}us", p.n, us(p.p50), us(p.p99), us(p.max))
}

/// The platform-floor part of the report: the bare thread's runs before and after the bridge's,
/// pooled, and the bridge's figures over the pooled floor (the target: jitter p99 <= 1.5 x).
pub fn floor_report(report: &MeasureReport, before: &Floor, after: &Floor) -> String {
    let floor = before.pooled(after);
    let (jitter, lateness) = (floor.jitter(), floor.lateness());
    format!(
        "floor_before: {before}\nfloor_after: {after}\n{}\n{}\n\
         send_period_jitter_vs_floor: p50 {:.2}x p99 {:.2}x (target p99 <= 1.5x)\n\
         send_lateness_vs_floor: p50 {:.2}x p99 {:.2}x\n",
        line("floor_period_jitter", &jitter),
        line("floor_lateness", &lateness),
        ratio(report.jitter.p50, jitter.p50),
        ratio(report.jitter.p99, jitter.p99),
        ratio(report.lateness.p50, lateness.p50),
        ratio(report.lateness.p99, lateness.p99),
    )
}

/// Publishes forward-walk commands at about 50 Hz with a random phase until `stop` is set.
pub fn spawn_command_source(ipc: IpcConfig, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let Ok(node) = create_node(&ipc, "obqac_bridge_measure") else { return };
        let Ok(publisher) = TopicPublisher::new(&node, VELOCITY_COMMAND) else { return };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut seq = 0;
        while !stop.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_micros(19_000 + rng.gen_range(0..2_000)));
            seq += 1;
            let now = mono_ns();
            let cmd = VelocityCommand {
                seq,
                t_computed_ns: now,
                valid_until_ns: now + 200_000_000,
                u: [0.0, 0.1, 0.0, 0.0],
                body_height_m: f64::NAN,
                ..VelocityCommand::default()
            };
            let _ = publisher.publish(cmd);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_counts_only_consecutive_slots() {
        let mut r = Recorder::new(1000, 1_000_000);
        r.periodic_send(1000, 1010);
        r.periodic_send(2000, 2030); // 1020 apart: jitter 20
        r.periodic_send(4000, 4000); // skipped a slot: no jitter sample
        r.command_send(3500, 4000);
        let rep = r.report();
        assert_eq!((rep.jitter.n, rep.jitter.max), (1, 20));
        assert_eq!((rep.lateness.n, rep.lateness.max), (3, 30));
        assert_eq!(rep.latency.max, 500);
    }
}
