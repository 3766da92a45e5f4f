//! The real `obqac-controller` process, real iceoryx2 shared memory, real config files: fake pose
//! publishers in this process, a subscriber of the commands and status, operator commands through
//! the real `obqac ctl`. Every test has its own `[ipc] prefix`, so they run in parallel.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use obqac_daemon::recorder;
use obqac_ipc::cleanup::PrefixGuard;
use obqac_ipc::services::{CONTROLLER_STATUS, GNSS_FIX, IMU_SAMPLE, ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    ControllerState, ControllerStatus, CtlCommand, CtlOutcome, GnssFix, ImuSample, IpcConfig, RobotState,
    TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};

const TS: u64 = 50_000_000;

/// A running daemon in a private prefix and temp dir; killed and cleaned up on drop.
struct Daemon {
    child: Option<Child>,
    dir: PathBuf,
    config: PathBuf,
    ipc: IpcConfig,
    /// Dropped after the child was killed and reaped: removes the prefix's shared memory and
    /// fails the test if anything stays. (The test's own ports are locals declared after the
    /// daemon, so they are closed before.)
    _guard: PrefixGuard,
    /// One daemon at a time in this test binary (dropped last): several tracking daemons and their
    /// observers at once on a 2-core machine starve an observer thread, which then misses samples
    /// that the daemon did publish.
    _serial: std::sync::MutexGuard<'static, ()>,
}

static ONE_DAEMON: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The test config: `extra` goes into `[controller]` (and may open further sections after it).
/// Wake-up lateness is tolerated up to one period: host preemption on a shared 2-core VM makes
/// ~10 ms late wake-ups a matter of seconds to minutes, and these tests check the loop's logic
/// (the compute budget, overrun injection and the lateness rule have their own unit tests).
fn base_config(prefix: &str, dir: &Path, extra: &str) -> String {
    let source = if extra.contains("pose_source") { "" } else { "pose_source = \"odometry\"\n" };
    format!(
        "[ipc]\nprefix = \"{prefix}\"\n[recorder]\ndir = \"{}\"\n[controller]\npriority = 0\n\
         max_lateness_s = 0.05\n{source}robot_max_age_s = 0.1\nhealthy_before_resume_s = 0.2\n{extra}",
        dir.join("runs").display()
    )
}

impl Daemon {
    fn start(name: &str, controller_extra: &str) -> Self {
        Self::start_with(name, controller_extra, |_| {})
    }

    /// [`Self::start`], with `adjust` applied to the daemon's command first.
    fn start_with(name: &str, controller_extra: &str, adjust: impl FnOnce(&mut Command)) -> Self {
        let serial = ONE_DAEMON.lock().unwrap_or_else(|e| e.into_inner());
        let prefix = format!("t_daemon_{name}_{}", std::process::id());
        let dir = std::env::temp_dir().join(&prefix);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("obqac.toml");
        std::fs::write(&config, base_config(&prefix, &dir, controller_extra)).unwrap();
        let log = std::fs::File::create(dir.join("daemon.log")).unwrap();
        let mut cmd = Command::new(obqac::stack::test_binary("obqac-controller"));
        cmd.arg("--config")
            .arg(&config)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log);
        adjust(&mut cmd);
        let child = cmd.spawn().unwrap();
        let d = Self {
            child: Some(child),
            dir,
            config,
            _guard: PrefixGuard::new(&prefix),
            ipc: IpcConfig { prefix },
            _serial: serial,
        };
        d.wait_ready();
        d
    }

    fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("daemon.log")).unwrap_or_default()
    }

    fn wait_ready(&self) {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !self.log().contains("obqac-controller ready") {
            assert!(Instant::now() < deadline, "daemon not ready:\n{}", self.log());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn signal(&self, sig: i32) {
        // SAFETY: kill(2) on our own child's pid.
        assert_eq!(unsafe { libc::kill(self.pid(), sig) }, 0);
    }

    fn rewrite(&self, controller_extra: &str) {
        let text = base_config(&self.ipc.prefix, &self.dir, controller_extra);
        std::fs::File::create(&self.config).unwrap().write_all(text.as_bytes()).unwrap();
    }

    fn ctl(&self, cmd: CtlCommand) -> obqac_ipc::CtlReply {
        obqac::commands::ctl::call(&self.ipc, cmd, Duration::from_secs(2)).unwrap()
    }

    /// `obqac ctl --config FILE VERB` through the real binary: (exit code, stdout, stderr).
    fn ctl_cli(&self, verb: &str) -> (i32, String, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_obqac"))
            .args(["ctl", "--config"])
            .arg(&self.config)
            .arg(verb)
            .output()
            .unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into(),
            String::from_utf8_lossy(&out.stderr).into(),
        )
    }

    fn wait_exit(&mut self, timeout: Duration) -> std::process::ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child.as_mut().unwrap().try_wait().unwrap() {
                self.child = None;
                return s;
            }
            assert!(Instant::now() < deadline, "daemon did not exit:\n{}", self.log());
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            eprintln!("daemon log ({}):\n{}", self.dir.display(), self.log());
        }
    }
}

/// Publishes fake pose inputs at 100 Hz on its own thread (iceoryx2 ports are not `Send`).
struct FakeSensors {
    stop: Arc<AtomicBool>,
    paused: Arc<AtomicBool>,
    last_pub_ns: Arc<AtomicU64>,
    handle: Option<JoinHandle<()>>,
}

#[derive(Clone, Copy)]
enum Source {
    Odometry,
    /// GNSS antenna at (x, y), IMU heading.
    GnssImu {
        x: f64,
        y: f64,
        heading: f64,
    },
}

impl FakeSensors {
    fn start(ipc: &IpcConfig, source: Source) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let paused = Arc::new(AtomicBool::new(false));
        let last_pub_ns = Arc::new(AtomicU64::new(0));
        let (s, p, l, ipc) = (stop.clone(), paused.clone(), last_pub_ns.clone(), ipc.clone());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let handle = std::thread::spawn(move || {
            let node = create_node(&ipc, "test_fake_sensors").unwrap();
            let robot = TopicPublisher::new(&node, ROBOT_STATE).unwrap();
            let gnss = TopicPublisher::new(&node, GNSS_FIX).unwrap();
            let imu = TopicPublisher::new(&node, IMU_SAMPLE).unwrap();
            ready_tx.send(()).unwrap();
            let mut seq = 0;
            while !s.load(Ordering::Relaxed) {
                if !p.load(Ordering::Relaxed) {
                    seq += 1;
                    let now = mono_ns();
                    robot
                        .publish(RobotState {
                            t_rx_ns: now,
                            seq,
                            odom_position: [0.1, 0.0, 0.0],
                            imu_rpy: [0.0, 0.0, 0.0],
                            body_height: 0.3,
                            ..RobotState::default()
                        })
                        .unwrap();
                    if let Source::GnssImu { x, y, heading } = source {
                        gnss.publish(GnssFix {
                            t_rx_ns: now,
                            seq,
                            quality: 4,
                            flags: GnssFix::FLAG_POSITION_VALID,
                            enu: [x, y, 0.0],
                            ..GnssFix::default()
                        })
                        .unwrap();
                        imu.publish(ImuSample {
                            t_rx_ns: now,
                            seq,
                            heading_enu_rad: heading,
                            roll_rad: 0.0,
                            pitch_rad: 0.0,
                            flags: ImuSample::FLAG_HAS_ATTITUDE,
                            ..ImuSample::default()
                        })
                        .unwrap();
                    }
                    l.store(mono_ns(), Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        });
        ready_rx.recv_timeout(Duration::from_secs(5)).unwrap();
        Self { stop, paused, last_pub_ns, handle: Some(handle) }
    }

    fn pause(&self) -> u64 {
        self.paused.store(true, Ordering::Relaxed);
        std::thread::sleep(Duration::from_millis(20));
        self.last_pub_ns.load(Ordering::Relaxed)
    }

    fn resume(&self) {
        self.paused.store(false, Ordering::Relaxed);
    }
}

impl Drop for FakeSensors {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A drain this long after the previous one may have lost samples (4 buffered cycles of 50 ms,
/// less a margin for the daemon's own lateness).
const LATE_DRAIN: Duration = Duration::from_millis(150);

/// Subscribes to the daemon's commands and status.
struct Observer {
    commands: TopicSubscriber<VelocityCommand>,
    status: TopicSubscriber<ControllerStatus>,
    _node: iceoryx2::node::Node<obqac_ipc::services::Svc>,
    seen_cmd: Vec<VelocityCommand>,
    seen_status: Vec<ControllerStatus>,
    last_drain: Option<Instant>,
    /// Indices into `seen_cmd` of the first command drained after the observer itself was late:
    /// a descheduled test process can lose samples there (the buffer covers 4 cycles).
    late_at: Vec<usize>,
}

impl Observer {
    fn new(ipc: &IpcConfig) -> Self {
        let node = create_node(ipc, "test_observer").unwrap();
        Self {
            commands: TopicSubscriber::new(&node, VELOCITY_COMMAND).unwrap(),
            status: TopicSubscriber::new(&node, CONTROLLER_STATUS).unwrap(),
            _node: node,
            seen_cmd: Vec::new(),
            seen_status: Vec::new(),
            last_drain: None,
            late_at: Vec::new(),
        }
    }

    /// Asserts that the daemon published a command every cycle: consecutive sequence numbers,
    /// except right after a drain of ours that came later than the subscriber buffer covers.
    fn assert_no_missing_command(&self) {
        for (i, w) in self.seen_cmd.windows(2).enumerate() {
            if w[1].seq != w[0].seq + 1 {
                assert!(
                    self.late_at.contains(&(i + 1)),
                    "a cycle is missing: seq {} after {}",
                    w[1].seq,
                    w[0].seq
                );
                assert!(w[1].seq > w[0].seq, "sequence went back: {} after {}", w[1].seq, w[0].seq);
            }
        }
    }

    /// Collects for `d` (every sample; the subscriber buffer covers 4 cycles, we poll at 5 ms).
    fn collect(&mut self, d: Duration) -> (Vec<VelocityCommand>, Vec<ControllerStatus>) {
        let end = Instant::now() + d;
        let (mut c, mut s) = (Vec::new(), Vec::new());
        while Instant::now() < end {
            let now = Instant::now();
            if self.last_drain.is_some_and(|t| now - t > LATE_DRAIN) {
                self.late_at.push(self.seen_cmd.len() + c.len());
            }
            self.last_drain = Some(now);
            self.commands.drain(|x| c.push(x)).unwrap();
            self.status.drain(|x| s.push(x)).unwrap();
            std::thread::sleep(Duration::from_millis(5));
        }
        self.seen_cmd.extend(&c);
        self.seen_status.extend(&s);
        (c, s)
    }

    /// Collects until `f` holds for a command, or panics after `timeout`.
    fn until(&mut self, timeout: Duration, mut f: impl FnMut(&VelocityCommand, &ControllerStatus) -> bool) {
        let end = Instant::now() + timeout;
        loop {
            let (c, s) = self.collect(Duration::from_millis(20));
            if c.iter().zip(s.iter()).any(|(c, s)| f(c, s))
                || s.iter().any(|s| c.iter().any(|c| c.seq == s.cycle && f(c, s)))
            {
                return;
            }
            assert!(Instant::now() < end, "condition not met; last status {:?}", self.seen_status.last());
        }
    }
}

fn state(c: &VelocityCommand) -> ControllerState {
    ControllerState::from_u8(c.state)
}

#[test]
fn commands_at_ts_hold_until_ctl_start_then_track() {
    let d = Daemon::start("ts", "");
    let _sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    let (cmds, status) = obs.collect(Duration::from_millis(1500));
    assert!(cmds.len() >= 25, "{} commands in 1.5 s", cmds.len());
    // never moves before an operator start
    assert!(cmds.iter().all(|c| c.hold == 1 && state(c) == ControllerState::Idle && c.u == [0.0; 4]));
    // one command per period on the grid: no cycle missing, the typical interval is Ts and the
    // grid does not drift. (Single intervals are not bounded: on a loaded machine a SCHED_OTHER
    // wake-up can be tens of ms late; the lateness rule is tested in deadline_rules.rs.)
    obs.assert_no_missing_command();
    let mut intervals: Vec<u64> = cmds
        .windows(2)
        .map(|w| w[1].t_computed_ns.saturating_sub(w[0].t_computed_ns) / (w[1].seq - w[0].seq).max(1))
        .collect();
    intervals.sort_unstable();
    let median = intervals[intervals.len() / 2];
    assert!(median.abs_diff(TS) < 2_000_000, "median interval {median} ns");
    let span = cmds.last().unwrap().t_computed_ns - cmds[0].t_computed_ns;
    let mean = span as f64 / (cmds.last().unwrap().seq - cmds[0].seq) as f64;
    assert!((mean / TS as f64 - 1.0).abs() < 0.05, "mean period {mean} ns");
    for c in &cmds {
        assert_eq!(c.valid_until_ns - c.t_computed_ns, 2 * TS);
    }
    assert!(status.len() >= 25 && status.iter().all(|s| s.state == 0));
    assert_eq!(status.last().unwrap().hold_causes, 0, "fresh odometry is a healthy input");

    let (code, out, err) = d.ctl_cli("start");
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("start: accepted"), "{out}");
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0 && state(c) == ControllerState::Tracking);
    let (cmds, _) = obs.collect(Duration::from_millis(500));
    assert!(
        cmds.iter().all(|c| c.hold == 0
            && state(c) == ControllerState::Tracking
            && c.is_applicable(c.t_computed_ns))
    );
    assert!(cmds.iter().any(|c| c.u[1] > 0.0), "the robot is asked to move: {:?}", cmds.last());

    let (code, out, _) = d.ctl_cli("status");
    assert_eq!(code, 0);
    assert!(out.contains("state          tracking"), "{out}");
    assert!(out.contains("hold causes    none"), "{out}");
    // a second start is refused with a clear answer and a non-zero status
    let (code, _, err) = d.ctl_cli("start");
    assert_eq!(code, 1);
    assert!(err.contains("not allowed in the current state"), "{err}");
    let (code, out, _) = d.ctl_cli("stop");
    assert_eq!(code, 0, "{out}");
    obs.until(Duration::from_millis(300), |c, _| c.hold == 1 && state(c) == ControllerState::Idle);
}

#[test]
fn stale_input_gives_hold_within_one_cycle_and_resume_needs_an_operator() {
    let d = Daemon::start("stale", "");
    let sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    obs.collect(Duration::from_millis(300));
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Start).outcome), CtlOutcome::Accepted);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0);
    let last = sensors.pause();
    // robot_max_age_s = 0.1: the first cycle at or after last + 0.1 s must hold
    let stale_at = last + 100_000_000;
    let (cmds, status) = obs.collect(Duration::from_millis(400));
    assert!(cmds.iter().any(|c| c.hold == 1), "no hold after the input went stale");
    // Judged by grid slot, not by when a command was computed (a loaded machine wakes SCHED_OTHER
    // late): a cycle judges freshness after its slot, so every cycle whose slot is at or after
    // the stale instant holds. Slots are estimated from the least-late cycle seen, which puts them
    // at most a few ms late, never early.
    let grid0 = cmds.iter().map(|c| c.t_computed_ns - c.seq * TS).min().unwrap();
    for c in cmds.iter().filter(|c| grid0 + c.seq * TS >= stale_at + 3_000_000) {
        assert_eq!(
            c.hold,
            1,
            "cycle {} (slot {:.1} ms after the input became stale) moved",
            c.seq,
            (grid0 + c.seq * TS - stale_at) as f64 * 1e-6
        );
    }
    let s = status.last().unwrap();
    assert_eq!(ControllerState::from_u8(s.state), ControllerState::Hold);
    assert!(s.hold_causes & ControllerStatus::HOLD_POSE_STALE != 0, "{:#x}", s.hold_causes);

    // inputs back: still hold (no auto resume), resume refused until healthy for 0.2 s
    sensors.resume();
    obs.collect(Duration::from_millis(60));
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Resume).outcome), CtlOutcome::NotHealthyLongEnough);
    let (cmds, _) = obs.collect(Duration::from_millis(400));
    assert!(cmds.iter().all(|c| c.hold == 1), "left hold without an operator resume");
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Resume).outcome), CtlOutcome::Accepted);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0 && state(c) == ControllerState::Tracking);
}

#[test]
fn overrun_injection_by_reload_holds_in_that_cycle_and_latches_a_fault() {
    let mut d = Daemon::start("overrun", "overrun_burst = 3\n");
    let _sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    obs.collect(Duration::from_millis(200));
    d.ctl(CtlCommand::Start);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0);
    // valid SIGHUP: inject 30 ms of compute per step against a 25 ms budget
    d.rewrite("overrun_burst = 3\ndebug_extra_compute_s = 0.03\n");
    d.signal(libc::SIGHUP);
    obs.until(Duration::from_secs(3), |c, _| state(c) == ControllerState::Fault);
    let (cmds, status) = (obs.seen_cmd.clone(), obs.seen_status.clone());
    let overran: Vec<&ControllerStatus> = status.iter().filter(|s| s.compute_ns > 25_000_000).collect();
    assert!(overran.len() >= 3, "{} overrunning cycles", overran.len());
    for s in &overran {
        let c = cmds.iter().find(|c| c.seq == s.cycle).expect("command of the overrunning cycle");
        assert_eq!(c.hold, 1, "cycle {} overran ({} ns) but published motion", s.cycle, s.compute_ns);
        assert!(s.hold_causes & ControllerStatus::HOLD_DEADLINE != 0);
    }
    // before the injection the same loop published motion, so the hold is the overrun's doing
    assert!(cmds.iter().any(|c| c.hold == 0 && c.seq < overran[0].cycle));
    let r = d.ctl(CtlCommand::Status);
    assert_eq!(r.config_generation, 2);
    assert_eq!(ControllerState::from_u8(r.status.state), ControllerState::Fault);
    assert!(r.status.hold_causes & ControllerStatus::HOLD_OVERRUN != 0);
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Resume).outcome), CtlOutcome::WrongState);
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Start).outcome), CtlOutcome::WrongState);
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Stop).outcome), CtlOutcome::Accepted);
    obs.until(Duration::from_millis(300), |c, _| state(c) == ControllerState::Idle);
    assert!(d.log().contains("deadline miss"), "{}", d.log());
    d.signal(libc::SIGTERM);
    assert!(d.wait_exit(Duration::from_secs(5)).success());
}

#[test]
fn invalid_sighup_keeps_the_old_config_and_repeated_reloads_miss_no_deadline() {
    let d = Daemon::start("sighup", "");
    let _sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    obs.collect(Duration::from_millis(200));
    d.ctl(CtlCommand::Start);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0);
    d.rewrite("budget_s = 7.0\n");
    d.signal(libc::SIGHUP);
    let deadline = Instant::now() + Duration::from_secs(3);
    while d.ctl(CtlCommand::Status).reload_failures < 1 {
        assert!(Instant::now() < deadline, "{}", d.log());
    }
    let r = d.ctl(CtlCommand::Status);
    assert_eq!((r.config_generation, r.reloads_processed), (1, 1));
    assert!(d.log().contains("controller.budget_s = 7"), "{}", d.log());
    let (cmds, _) = obs.collect(Duration::from_millis(300));
    assert!(cmds.iter().all(|c| c.hold == 0), "an invalid reload disturbed tracking");
    let (code, _, err) = d.ctl_cli("reload");
    assert_eq!(code, 1);
    assert!(err.contains("reload rejected") && err.contains("controller.budget_s"), "{err}");

    // 20 valid reloads in a row, one every 30 ms, while tracking: no deadline miss, no gap
    d.rewrite("budget_s = 0.02\ncore = 0\n");
    let before = d.ctl(CtlCommand::Status);
    for _ in 0..20 {
        d.signal(libc::SIGHUP);
        obs.collect(Duration::from_millis(30));
    }
    obs.collect(Duration::from_millis(300));
    let after = d.ctl(CtlCommand::Status);
    assert!(after.config_generation >= 3, "generation {}", after.config_generation);
    assert_eq!(after.status.overruns, before.status.overruns, "a reload made the loop miss a deadline");
    assert_eq!(after.status.missed_cycles, 0);
    assert_eq!(ControllerState::from_u8(after.status.state), ControllerState::Tracking);
    obs.assert_no_missing_command();
    assert!(d.log().contains("controller.core changed"), "{}", d.log());
}

#[test]
fn sigterm_publishes_hold_for_three_cycles_then_exits_zero_and_leaves_a_recording() {
    let mut d = Daemon::start("term", "");
    let _sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    obs.collect(Duration::from_millis(200));
    d.ctl(CtlCommand::Start);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0);
    obs.collect(Duration::from_millis(300));
    d.signal(libc::SIGTERM);
    let status = d.wait_exit(Duration::from_secs(5));
    assert!(status.success(), "{status:?}");
    obs.collect(Duration::from_millis(50));
    let cmds = &obs.seen_cmd;
    let tail: Vec<_> = cmds.iter().rev().take_while(|c| c.hold == 1).collect();
    assert!(tail.len() >= 3, "only {} hold commands after SIGTERM", tail.len());
    assert!(cmds.iter().any(|c| c.hold == 0));

    let runs: Vec<_> = std::fs::read_dir(d.dir.join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    let rec = recorder::read(&runs[0]).unwrap();
    assert!(!rec.truncated);
    assert!(rec.config(1).is_some());
    assert_eq!(rec.cycles.len() as u64, rec.cycles.last().unwrap().cycle + 1, "every cycle recorded");
    assert!(rec.cycles.iter().any(|c| c.has(obqac_daemon::telemetry::flags::BEGIN)));
    assert!(rec.events.iter().any(|e| e.text.contains("idle -> tracking")));
    let last_cmd = cmds.last().unwrap();
    let last_rec = rec.cycles.last().unwrap();
    assert_eq!(last_rec.cycle, last_cmd.seq);
}

#[test]
fn gnss_imu_pose_is_corrected_by_the_lever_arm() {
    let prefix_extra = "pose_source = \"gnss_imu\"\ngnss_max_age_s = 0.1\nimu_max_age_s = 0.1\n[gps]\nantenna_lever_arm_m = [0.2, 0.1, 0.3]\n";
    let d = Daemon::start("gnss", &prefix_extra.replace("pose_source = \"gnss_imu\"\n", ""));
    // the base config says odometry: switch to gnss_imu by reload, which also proves the key is reloadable
    d.rewrite(prefix_extra);
    d.signal(libc::SIGHUP);
    let heading = std::f64::consts::FRAC_PI_2;
    let _sensors = FakeSensors::start(&d.ipc, Source::GnssImu { x: 10.0, y: 20.0, heading });
    let mut obs = Observer::new(&d.ipc);
    // The pose of the new source (the reload may land a few cycles after the first healthy pose
    // of the old one): the antenna position moved by the lever arm, rotated by the heading.
    let corrected = |s: &ControllerStatus| {
        (s.pose[0] - heading).abs() < 1e-12
            && (s.pose[1] - 10.1).abs() < 1e-9
            && (s.pose[2] - 19.8).abs() < 1e-9
    };
    obs.until(Duration::from_secs(3), |_, s| s.hold_causes == 0 && corrected(s));
    let s = *obs.seen_status.iter().rev().find(|s| corrected(s)).unwrap();
    assert!((s.pose[0] - heading).abs() < 1e-12);
    assert!((s.pose[1] - 10.1).abs() < 1e-9 && (s.pose[2] - 19.8).abs() < 1e-9, "{:?}", s.pose);
    assert_eq!(s.pose[3], 0.3, "z from the robot's body height");
}

#[test]
fn a_second_daemon_on_the_same_prefix_refuses_to_start() {
    let d = Daemon::start("twice", "");
    let out = Command::new(obqac::stack::test_binary("obqac-controller"))
        .arg("--config")
        .arg(&d.config)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("another obqac-controller"));
    assert_eq!(ControllerState::from_u8(d.ctl(CtlCommand::Status).status.state), ControllerState::Idle);
}

/// Writes `text` as the daemon's file and sends SIGHUP.
fn reload_with(d: &Daemon, controller_extra: &str) {
    d.rewrite(controller_extra);
    d.signal(libc::SIGHUP);
}

/// Polls `ctl status` until `f` holds, or panics after `timeout`.
fn status_until(
    d: &Daemon,
    timeout: Duration,
    f: impl Fn(&obqac_ipc::CtlReply) -> bool,
) -> obqac_ipc::CtlReply {
    let deadline = Instant::now() + timeout;
    loop {
        let r = d.ctl(CtlCommand::Status);
        if f(&r) {
            return r;
        }
        assert!(Instant::now() < deadline, "condition not met; last reply {r:?}\n{}", d.log());
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A daemon that is tracking, fed by fake odometry and watched by an observer. Fields drop in
/// this order: the observer's and the sensors' ports close before the daemon (and its prefix
/// guard) goes.
struct Tracking {
    obs: Observer,
    _sensors: FakeSensors,
    d: Daemon,
}

/// Starts a daemon with `controller_extra`, feeds it and starts tracking.
fn tracking(name: &str, controller_extra: &str) -> Tracking {
    let d = Daemon::start(name, controller_extra);
    let sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let mut obs = Observer::new(&d.ipc);
    obs.collect(Duration::from_millis(200));
    d.ctl(CtlCommand::Start);
    obs.until(Duration::from_millis(300), |c, _| c.hold == 0);
    Tracking { obs, _sensors: sensors, d }
}

#[test]
fn a_sighup_with_a_path_implying_an_astronomical_reference_is_refused_and_tracking_goes_on() {
    let mut t = tracking("astro", "");
    let (obs, d) = (&mut t.obs, &t.d);
    reload_with(d, "[path]\nscale = 10000.0\nspeed_mps = 0.01\nend = \"loop\"\nlaps = 1000\n");
    let r = status_until(d, Duration::from_secs(5), |r| r.reloads_processed >= 1);
    assert_eq!((r.reload_failures, r.config_generation), (1, 1), "{}", d.log());
    assert!(d.log().contains("the reference would have"), "{}", d.log());
    let (cmds, _) = obs.collect(Duration::from_millis(300));
    assert!(cmds.iter().all(|c| c.hold == 0 && state(c) == ControllerState::Tracking), "tracking disturbed");
    let (code, _, err) = d.ctl_cli("reload");
    assert_eq!(code, 1);
    assert!(err.contains("reload rejected") && err.contains("(limit 500000)"), "{err}");
    assert_eq!(d.ctl(CtlCommand::Status).pid, d.pid() as u32, "the daemon is the one started");
}

#[test]
fn reloads_12_ms_apart_are_coalesced_and_the_newest_valid_file_wins() {
    let t = tracking("coalesce", "");
    let d = &t.d;
    for budget in ["0.011", "0.012", "0.013"] {
        reload_with(d, &format!("budget_s = {budget}\n"));
        std::thread::sleep(Duration::from_millis(12));
    }
    // SIGHUPs that arrive while one is being read merge into one: what counts is that the
    // newest file runs and no valid one was refused
    let third = std::fs::read(&d.config).unwrap();
    let newest = obqac_ipc::config::fnv1a64(&third);
    let r = status_until(d, Duration::from_secs(5), |r| {
        r.config_digest == newest && r.config_generation == r.accepted_generation
    });
    assert_eq!(r.reload_failures, 0, "{}", d.log());
    assert!(!d.log().contains("try again"), "{}", d.log());
    assert_eq!(
        r.config_digest,
        obqac_ipc::config::fnv1a64(&third),
        "the daemon does not run the newest file"
    );
    assert!((2..=4).contains(&r.config_generation), "generation {}", r.config_generation);
    // `ctl reload` says which generation runs and from which file
    let (code, out, err) = d.ctl_cli("reload");
    assert_eq!(code, 0, "{err}");
    let want = format!("is running, from {}", d.config.display());
    assert!(out.starts_with("reloaded: generation ") && out.contains(&want), "{out}");
    assert!(out.contains("the file on disk now"), "{out}");
    let r = d.ctl(CtlCommand::Status);
    assert_eq!(r.config_digest, obqac_ipc::config::fnv1a64(&third));
    let (_, out, _) = d.ctl_cli("status");
    assert!(out.contains(&format!("config file    {}", d.config.display())), "{out}");
}

#[test]
fn a_stall_of_the_controller_holds_until_an_operator_resume() {
    let mut t = tracking("stall", "");
    let (obs, d) = (&mut t.obs, &t.d);
    d.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(1));
    d.signal(libc::SIGCONT);
    obs.until(Duration::from_secs(2), |_, s| s.hold_causes & ControllerStatus::HOLD_STALL != 0);
    // fresh inputs, no operator: it stays in hold (before the fix it ramped up by itself)
    let (cmds, status) = obs.collect(Duration::from_millis(600));
    assert!(cmds.iter().all(|c| c.hold == 1 && c.u == [0.0; 4]), "moved after a stall without a resume");
    assert!(status.iter().all(|s| ControllerState::from_u8(s.state) == ControllerState::Hold));
    assert!(d.log().contains("the loop stalled for"), "{}", d.log());
    let (_, out, _) = d.ctl_cli("status");
    assert!(out.contains("stall"), "{out}");
    assert_eq!(CtlOutcome::from_u8(d.ctl(CtlCommand::Resume).outcome), CtlOutcome::Accepted);
    obs.until(Duration::from_millis(500), |c, _| c.hold == 0 && state(c) == ControllerState::Tracking);
}

#[test]
fn a_recorder_stopped_by_a_write_error_is_shown_in_ctl_status() {
    use std::os::unix::process::CommandExt;
    let d = Daemon::start_with("recfull", "", |cmd| {
        // SAFETY: signal(2) is async-signal-safe and only changes the child: a write past the
        // file size limit set below then fails with EFBIG instead of killing the process.
        unsafe {
            cmd.pre_exec(|| {
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
                Ok(())
            });
        }
    });
    let (_, out, _) = d.ctl_cli("status");
    assert!(out.contains("recorder       recording"), "{out}");
    // A disk that fills up, as a file size limit (set once the shared memory exists: iceoryx2
    // sizes its segments with ftruncate, which the limit would refuse).
    let lim = libc::rlimit { rlim_cur: 48 * 1024, rlim_max: 48 * 1024 };
    // SAFETY: prlimit(2) on our own child, with a valid struct and no old-limit pointer.
    assert_eq!(unsafe { libc::prlimit(d.pid(), libc::RLIMIT_FSIZE, &lim, std::ptr::null_mut()) }, 0);
    let _sensors = FakeSensors::start(&d.ipc, Source::Odometry);
    let r =
        status_until(&d, Duration::from_secs(20), |r| r.recorder == obqac_ipc::RecorderState::Stopped as u8);
    assert_eq!(r.recorder_errno, libc::EFBIG);
    let (_, out, _) = d.ctl_cli("status");
    assert!(out.contains("recorder       stopped: File too large"), "{out}");
    // the loop runs on
    let a = d.ctl(CtlCommand::Status).status.cycle;
    status_until(&d, Duration::from_secs(2), |r| r.status.cycle > a + 5);
}

#[test]
fn ctl_status_and_the_start_up_line_say_whether_the_cpu_latency_request_is_held() {
    let d = Daemon::start("cpulat", "cpu_latency_us = 50\n");
    let log = d.log();
    let ready = log.lines().find(|l| l.contains("obqac-controller ready")).expect(&log);
    assert!(
        ready.contains("CPU latency request held (50 us)")
            || ready.contains("CPU latency request not held: "),
        "{ready}"
    );
    let (_, out, _) = d.ctl_cli("status");
    let line = out.lines().find(|l| l.starts_with("cpu latency")).unwrap_or_else(|| panic!("{out}"));
    let held = line == "cpu latency    held (50 us)";
    assert!(held || line.starts_with("cpu latency    not held: "), "{line}");
    let r = d.ctl(CtlCommand::Status);
    assert_eq!((r.cpu_latency_us, r.cpu_latency == 1), (50, held));
    if !held {
        assert!(log.contains("CPU latency request of 50 us not held"), "{log}");
    }
    drop(d);
    let off = Daemon::start("cpulatoff", "cpu_latency_us = -1\n");
    let (_, out, _) = off.ctl_cli("status");
    assert!(out.contains("cpu latency    off (cpu_latency_us = -1)"), "{out}");
}

#[test]
fn ctl_output_into_a_closed_pipe_ends_quietly() {
    let d = Daemon::start("pipe", "");
    for args in [&["ctl", "--config"][..], &["ctl", "--json", "--config"][..]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_obqac"))
            .args(args)
            .arg(&d.config)
            .arg("status")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take()); // the reader goes away before anything is written
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
    }
}

/// `VmHWM` (peak resident set) of a process, KiB.
fn peak_rss_kib(pid: i32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn the_largest_reference_and_a_burst_of_reloads_stay_within_the_stated_memory_bound() {
    // a 100 m line at 20 Hz with about 490,000 reference points (the limit is 500,000)
    let big = |speed: f64| format!("[path]\nkind = \"line\"\nspeed_mps = {speed}\n");
    let d = Daemon::start("membound", &big(0.004_082));
    for i in 0..6 {
        reload_with(&d, &big(0.004_082 + 1e-6 * f64::from(i + 1)));
        std::thread::sleep(Duration::from_millis(15));
    }
    let newest = obqac_ipc::config::fnv1a64(&std::fs::read(&d.config).unwrap());
    let r = status_until(&d, Duration::from_secs(20), |r| {
        r.config_digest == newest && r.config_generation == r.accepted_generation
    });
    assert_eq!(r.reload_failures, 0, "{}", d.log());
    let peak = peak_rss_kib(d.pid());
    eprintln!("peak RSS with the largest reference: {peak} KiB");
    // README: at most 128 MiB whatever the configuration (five configurations of at most 16 MB
    // of reference each, one being built, the process itself)
    assert!(peak < 128 * 1024, "peak RSS {peak} KiB");
}

/// `obqac-controller` speaks the systemd protocol on a real `NOTIFY_SOCKET`: `READY=1` once the
/// loop runs, `WATCHDOG=1` pings within the interval, `RELOADING=1` then `READY=1` again around a
/// SIGHUP, `STOPPING=1` on SIGTERM, in that order.
#[test]
fn the_daemon_speaks_sd_notify_on_a_real_socket() {
    use std::os::unix::net::UnixDatagram;
    let dir = std::env::temp_dir().join(format!("obqac_sdn_ctl_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("notify.sock");
    let sock = UnixDatagram::bind(&path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let socket_path = path.clone();
    let mut d = Daemon::start_with("sdnotify", "", move |cmd| {
        cmd.env("NOTIFY_SOCKET", &socket_path).env("WATCHDOG_USEC", "400000").env_remove("WATCHDOG_PID");
    });
    let mut seen: Vec<String> = vec![];
    let mut wait_for = |what: &str, after: usize| -> usize {
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut buf = [0u8; 4096];
        loop {
            if let Some(i) = seen.iter().skip(after).position(|m| m.lines().any(|l| l == what)) {
                return after + i;
            }
            assert!(Instant::now() < deadline, "no {what} after message {after}: {seen:?}");
            if let Ok(n) = sock.recv(&mut buf) {
                seen.push(String::from_utf8_lossy(&buf[..n]).into_owned());
            }
        }
    };
    let ready = wait_for("READY=1", 0);
    let ping = wait_for("WATCHDOG=1", ready);
    d.signal(libc::SIGHUP);
    let reloading = wait_for("RELOADING=1", ping);
    let ready_again = wait_for("READY=1", reloading);
    d.signal(libc::SIGTERM);
    wait_for("STOPPING=1", ready_again);
    assert!(d.wait_exit(Duration::from_secs(10)).success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_route_file_on_sighup_keeps_the_running_route_and_a_moved_datum_is_refused() {
    let routes = std::env::temp_dir().join(format!("t_daemon_georoute_files_{}", std::process::id()));
    std::fs::create_dir_all(&routes).unwrap();
    let route = routes.join("field.geojson");
    let line = |lon0: f64| {
        format!(r#"{{"type":"LineString","coordinates":[[{lon0},47.0],[{},47.0]]}}"#, lon0 + 0.0005)
    };
    std::fs::write(&route, line(8.5)).unwrap();
    let extra = format!(
        "[path]\nkind = \"geo\"\ngeo_file = {:?}\n[gps]\ndatum = \"route_start\"\n",
        route.display().to_string()
    );
    let d = Daemon::start("georoute", &extra);
    let failures = |n: u64| {
        let deadline = Instant::now() + Duration::from_secs(3);
        while d.ctl(CtlCommand::Status).reload_failures < n {
            assert!(Instant::now() < deadline, "{}", d.log());
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    // An unterminated XML element where the route was: refused, the running route kept.
    std::fs::write(&route, "<gpx version=\"1.1\"><trk><trkseg>").unwrap();
    d.signal(libc::SIGHUP);
    failures(1);
    assert_eq!(d.ctl(CtlCommand::Status).config_generation, 1);
    assert!(d.log().contains("field.geojson"), "{}", d.log());
    // A valid route starting 7.6 m further east: the datum would move under the GPS driver.
    std::fs::write(&route, line(8.5001)).unwrap();
    d.signal(libc::SIGHUP);
    failures(2);
    assert_eq!(d.ctl(CtlCommand::Status).config_generation, 1);
    assert!(d.log().contains("restart the stack"), "{}", d.log());
    // The same start again: accepted.
    std::fs::write(&route, line(8.5)).unwrap();
    d.signal(libc::SIGHUP);
    let deadline = Instant::now() + Duration::from_secs(3);
    while d.ctl(CtlCommand::Status).config_generation < 2 {
        assert!(Instant::now() < deadline, "{}", d.log());
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = std::fs::remove_dir_all(&routes);
}

#[test]
fn a_route_leaving_the_fence_is_refused_at_start_and_on_sighup_the_running_route_is_kept() {
    // at start: the default lemniscate leaves a 1 m square
    let small = "[geofence]\npolygon_enu = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]\n";
    let dir = std::env::temp_dir().join(format!("t_daemon_fence_start_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("obqac.toml");
    let prefix = format!("t_daemon_fence_start_{}", std::process::id());
    std::fs::write(&config, base_config(&prefix, &dir, small)).unwrap();
    let out = Command::new(obqac::stack::test_binary("obqac-controller"))
        .arg("--config")
        .arg(&config)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "started with a route outside the fence");
    assert!(err.contains("outside the geofence"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);

    // on SIGHUP: refused, the running route and generation kept
    let big = "[geofence]\npolygon_enu = [[-50, -50], [50, -50], [50, 50], [-50, 50]]\n";
    let d = Daemon::start("fence_sighup", big);
    d.rewrite(small);
    d.signal(libc::SIGHUP);
    let deadline = Instant::now() + Duration::from_secs(3);
    while d.ctl(CtlCommand::Status).reload_failures < 1 {
        assert!(Instant::now() < deadline, "{}", d.log());
    }
    assert_eq!(d.ctl(CtlCommand::Status).config_generation, 1);
    assert!(d.log().contains("outside the geofence"), "{}", d.log());
}
