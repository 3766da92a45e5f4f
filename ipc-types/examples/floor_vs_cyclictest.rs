//! Checks the platform floor ([`obqac_ipc::rt_floor::measure`]) against cyclictest (Debian's
//! `rt-tests`), run alternately with the same set-up: `cargo run --release -p obqac-ipc --example
//! floor_vs_cyclictest -- [SECONDS] [ROUNDS] [CORE] [PRIORITY] [PERIOD_US]` (defaults 30 s, 4
//! rounds, core 1, SCHED_FIFO 80, 50 000 us: the controller's grid; CORE `none` leaves both
//! unpinned). Needs the rights for SCHED_FIFO, mlockall and /dev/cpu_dma_latency.
//!
//! Each round measures our floor thread and `cyclictest -m -p PRIORITY -a CORE -i PERIOD_US
//! --latency=0` for as many wake-ups, the one first in odd rounds and the other in even ones. It
//! prints both, per round and pooled, with the ratios; the floor is the floor when both ratios are
//! within 10 %. Our samples are truncated to whole microseconds as cyclictest's are.

use obqac_ipc::rt_floor::{self, Percentiles, ratio};
use obqac_ipc::rt_thread::RtRequest;

fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args().nth(i).and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn line(what: &str, p: &Percentiles) -> String {
    let us = |ns: u64| ns as f64 / 1e3;
    format!(
        "{what:<11} n {:>6}  p50 {:>6.1} us  p99 {:>6.1} us  max {:>8.1} us",
        p.n,
        us(p.p50),
        us(p.p99),
        us(p.max)
    )
}

fn main() {
    let secs: u64 = arg(1, 30);
    let rounds: u32 = arg(2, 4);
    let core: Option<usize> = match std::env::args().nth(3).as_deref() {
        Some("none") => None,
        other => Some(other.and_then(|s| s.parse().ok()).unwrap_or(1)),
    };
    let priority: i32 = arg(4, 80);
    let period_us: u64 = arg(5, 50_000);
    let (period_ns, duration_ns) = (period_us * 1000, secs * 1_000_000_000);
    let request = RtRequest { core, priority, lock_memory: true, cpu_latency_us: 0 };
    println!("{rounds} rounds of {secs} s each, core {core:?}, SCHED_FIFO {priority}, period {period_us} us");
    let (mut ours_all, mut theirs_all) = (Vec::new(), Vec::new());
    for round in 1..=rounds {
        let floor = || rt_floor::measure(request, period_ns, duration_ns).expect("floor");
        let reference = || rt_floor::cyclictest(request, period_ns, duration_ns).expect("cyclictest");
        let (floor, mut theirs) = if round % 2 == 1 {
            let f = floor();
            (f, reference())
        } else {
            let t = reference();
            (floor(), t)
        };
        for w in &floor.setup_failures {
            println!("WARNING: the floor thread's set-up failed: {w}");
        }
        let mut ours: Vec<u64> = floor.samples.lateness_ns.iter().map(|ns| ns / 1000 * 1000).collect();
        ours_all.extend_from_slice(&ours);
        theirs_all.extend_from_slice(&theirs);
        let (o, t) = (Percentiles::of(&mut ours), Percentiles::of(&mut theirs));
        println!("round {round} ({} first)", if round % 2 == 1 { "floor" } else { "cyclictest" });
        println!("  {}", line("floor", &o));
        println!("  {}", line("cyclictest", &t));
        println!("  floor / cyclictest: p50 {:.2} x, p99 {:.2} x", ratio(o.p50, t.p50), ratio(o.p99, t.p99));
    }
    let (o, t) = (Percentiles::of(&mut ours_all), Percentiles::of(&mut theirs_all));
    println!("pooled");
    println!("  {}", line("floor", &o));
    println!("  {}", line("cyclictest", &t));
    let (r50, r99) = (ratio(o.p50, t.p50), ratio(o.p99, t.p99));
    let agree = (0.9..=1.1).contains(&r50) && (0.9..=1.1).contains(&r99);
    println!(
        "  floor / cyclictest: p50 {r50:.2} x, p99 {r99:.2} x: {}",
        if agree { "agree within 10 %" } else { "DO NOT agree within 10 %" }
    );
}
