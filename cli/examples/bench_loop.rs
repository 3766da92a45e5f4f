//! Measures the real daemon: `cargo build --release -p obqac-daemon && cargo run --release -p obqac
//! --example bench_loop -- [SECONDS] [CONFIG TOML]`.
//!
//! Spawns `obqac-controller` (release, next to this example) with a private prefix and the recorder
//! on, publishes fake odometry at 100 Hz, starts tracking, lets it run, stops it with SIGTERM and
//! then reads the recording: wake-up lateness, wake -> command published, pose sample available ->
//! command published, deadline misses; RSS and CPU of the daemon from /proc.
//!
//! Before and after the daemon's run, for as long as it, it measures the platform's floor: a bare
//! thread with the loop's real-time set-up (`[controller]` core, priority, memory lock, CPU latency
//! request) sleeping on an absolute grid of the loop's period ([`obqac_ipc::rt_floor`]). It prints
//! both and the daemon's lateness over the pooled floor, against the targets (p50 <= 1.3 x,
//! p99 <= 1.5 x; pose -> command p99 <= 0.4 ms). Right after each floor run, when Debian's
//! `cyclictest` is installed (`rt-tests`), it runs cyclictest with the same set-up for as long and
//! prints it beside the floor, and the controller against both.

use std::time::{Duration, Instant};

use obqac::commands::report::loop_stats;
use obqac_daemon::prepared::DaemonConfig;
use obqac_daemon::recorder;
use obqac_daemon::runtime::rt_request;
use obqac_daemon::telemetry::flags;
use obqac_ipc::rt_floor::{self, Floor, ratio};
use obqac_ipc::services::ROBOT_STATE;
use obqac_ipc::{ConfigFile, CtlCommand, IpcConfig, RobotState, TopicPublisher, create_node, mono_ns};

fn proc_stat(pid: u32) -> (u64, u64) {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = f.get(11).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0)
        + f.get(12).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss_kb = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    (ticks, rss_kb)
}

fn pct(v: &mut [u64], p: f64) -> u64 {
    v.sort_unstable();
    obqac_core::analysis::metrics::percentile_sorted(v, p)
}

fn main() {
    let secs: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(150);
    let extra = std::env::args().nth(2).unwrap_or_default();
    let prefix = format!("bench_loop_{}", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("obqac.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\n[recorder]\ndir = \"{}\"\n[controller]\npose_source = \"odometry\"\n{extra}\n",
            dir.join("runs").display()
        ),
    )
    .unwrap();
    let daemon_cfg = DaemonConfig::from_file(&ConfigFile::load(&config).unwrap()).unwrap();
    let request = rt_request(daemon_cfg.controller());
    let period_ns = (daemon_cfg.controller().period_s * 1e9).round() as u64;
    let floor = |when: &str| -> Floor {
        let f = rt_floor::measure(request, period_ns, secs * 1_000_000_000).unwrap();
        println!("floor {when}: {f}");
        f
    };
    // The reference the floor is checked against: cyclictest with the same set-up, right after it.
    let reference = |when: &str, f: &Floor| -> Vec<u64> {
        match rt_floor::cyclictest(request, period_ns, secs * 1_000_000_000) {
            Ok(mut v) => {
                let (c, l) = (rt_floor::Percentiles::of(&mut v), f.lateness());
                println!(
                    "cyclictest {when}: lateness p50 {:.1} us p99 {:.1} us max {:.1} us; floor / cyclictest p50 {:.2}x p99 {:.2}x",
                    c.p50 as f64 / 1e3,
                    c.p99 as f64 / 1e3,
                    c.max as f64 / 1e3,
                    ratio(l.p50, c.p50),
                    ratio(l.p99, c.p99)
                );
                v
            }
            Err(e) => {
                println!("cyclictest {when}: not run ({e})");
                Vec::new()
            }
        }
    };
    let before = floor("before");
    let mut cyclic = reference("before", &before);
    let exe = std::env::current_exe().unwrap();
    let daemon = exe.parent().unwrap().parent().unwrap().join("obqac-controller");
    let mut child = std::process::Command::new(&daemon)
        .arg("--config")
        .arg(&config)
        .stderr(std::fs::File::create(dir.join("daemon.log")).unwrap())
        .spawn()
        .expect("build obqac-controller with --release first");
    let pid = child.id();
    let ipc = IpcConfig { prefix };
    let node = create_node(&ipc, "bench_fake_odometry").unwrap();
    let robot = TopicPublisher::new(&node, ROBOT_STATE).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let publish = |seq: u64| {
        robot
            .publish(RobotState {
                t_rx_ns: mono_ns(),
                seq,
                odom_position: [0.0, 0.0, 0.0],
                body_height: 0.3,
                ..RobotState::default()
            })
            .unwrap();
    };
    for s in 0..20 {
        publish(s);
        std::thread::sleep(Duration::from_millis(10));
    }
    let reply = obqac::commands::ctl::call(&ipc, CtlCommand::Start, Duration::from_secs(2)).unwrap();
    println!("start: outcome {}", reply.outcome);
    let (ticks0, _) = proc_stat(pid);
    let t0 = Instant::now();
    let mut seq = 20;
    let mut rss_max = 0;
    let mut next = Instant::now();
    while t0.elapsed() < Duration::from_secs(secs) {
        seq += 1;
        publish(seq);
        next += Duration::from_millis(10);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        if seq % 100 == 0 {
            rss_max = rss_max.max(proc_stat(pid).1);
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let (ticks1, rss) = proc_stat(pid);
    let hz = 100.0; // USER_HZ on Linux
    let cpu = (ticks1 - ticks0) as f64 / hz / elapsed * 100.0;
    // SAFETY: kill(2) on our child.
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    let run = std::fs::read_dir(dir.join("runs")).unwrap().next().unwrap().unwrap().path();
    let rec = recorder::read(&run).unwrap();
    let stats = loop_stats(&rec.cycles);
    let tracking: Vec<_> = rec.cycles.iter().filter(|c| c.has(flags::STEPPED)).collect();
    // pose sample available -> command published: the sample is taken at wake-up, so a sample that
    // arrives just before its cycle's grid instant waits the wake-up lateness, then the cycle's work.
    let mut avail: Vec<u64> = tracking.iter().map(|c| c.lateness_ns + (c.t_pub_ns - c.t_wake_ns)).collect();
    let mut wake_pub: Vec<u64> = tracking.iter().map(|c| c.t_pub_ns - c.t_wake_ns).collect();
    let mut late: Vec<u64> = rec.cycles.iter().map(|c| c.lateness_ns).collect();
    let mut age: Vec<u64> = tracking.iter().map(|c| c.input_age_ns[2]).collect();
    let mut compute: Vec<u64> = tracking.iter().map(|c| c.compute_ns).collect();
    let us = |v: u64| v as f64 * 1e-3;
    println!(
        "daemon exit: {status:?}; {elapsed:.0} s at 20 Hz, {} cycles, {} tracking",
        rec.cycles.len(),
        tracking.len()
    );
    println!(
        "wake-up lateness us: p50 {:.0} p99 {:.0} p99.9 {:.0} max {:.0}",
        us(pct(&mut late, 50.0)),
        us(pct(&mut late, 99.0)),
        us(pct(&mut late, 99.9)),
        us(late.iter().copied().max().unwrap_or(0))
    );
    println!(
        "wake -> command published us: p50 {:.1} p99 {:.1} max {:.1}",
        us(pct(&mut wake_pub, 50.0)),
        us(pct(&mut wake_pub, 99.0)),
        us(wake_pub.iter().copied().max().unwrap_or(0))
    );
    println!(
        "pose available at the grid instant -> command published us: p50 {:.0} p99 {:.0} max {:.0}",
        us(pct(&mut avail, 50.0)),
        us(pct(&mut avail, 99.0)),
        us(avail.iter().copied().max().unwrap_or(0))
    );
    println!(
        "controller compute us: p50 {:.1} p99 {:.1} max {:.1}",
        us(pct(&mut compute, 50.0)),
        us(pct(&mut compute, 99.0)),
        us(compute.iter().copied().max().unwrap_or(0))
    );
    println!(
        "pose age at wake-up (100 Hz publisher) ms: p50 {:.2} p99 {:.2}",
        us(pct(&mut age, 50.0)) * 1e-3,
        us(pct(&mut age, 99.0)) * 1e-3
    );
    println!(
        "deadline misses {}, skipped slots {}, record gaps {}; RSS {} KiB (max sampled {} KiB); CPU {:.2} % of one core",
        stats.deadline_misses, stats.skipped_slots, stats.gaps, rss, rss_max, cpu
    );
    let after = floor("after");
    cyclic.extend(reference("after", &after));
    let floor = before.pooled(&after).lateness();
    let mut late_again: Vec<u64> = rec.cycles.iter().map(|c| c.lateness_ns).collect();
    let ours = rt_floor::Percentiles::of(&mut late_again);
    if !cyclic.is_empty() {
        let c = rt_floor::Percentiles::of(&mut cyclic);
        println!(
            "cyclictest (pooled) lateness us: p50 {:.1} p99 {:.1}; floor / cyclictest: p50 {:.2}x p99 {:.2}x; controller / cyclictest: p50 {:.2}x p99 {:.2}x",
            us(c.p50),
            us(c.p99),
            ratio(floor.p50, c.p50),
            ratio(floor.p99, c.p99),
            ratio(ours.p50, c.p50),
            ratio(ours.p99, c.p99)
        );
    }
    println!(
        "floor (pooled) lateness us: p50 {:.1} p99 {:.1}; controller / floor: p50 {:.2}x (target <= 1.3x) p99 {:.2}x (target <= 1.5x)",
        us(floor.p50),
        us(floor.p99),
        ratio(ours.p50, floor.p50),
        ratio(ours.p99, floor.p99)
    );
    println!(
        "pose at the grid instant -> command p99 {:.0} us (target <= 400 us)",
        us(pct(&mut avail, 99.0))
    );
    let log = std::fs::read_to_string(dir.join("daemon.log")).unwrap_or_default();
    for l in log.lines().filter(|l| l.contains("WARN") || l.contains("SCHED") || l.contains("pinned")) {
        println!("daemon: {l}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
