//! The loop body makes no system allocator call after start-up, counted by a global allocator that
//! counts the calls made on the loop's thread.
//!
//! Our part of the cycle (pose assembly, state machine, operator commands, anchored reference window,
//! controller step, command/status/record, telemetry push, configuration switch) makes no allocator
//! call at all (second test, plain allocator). iceoryx2 0.10 itself allocates one small
//! reference-counted loan state per published sample (`Publisher::loan_uninit` ->
//! `ChunkMutSharedState::new`, freed on send); the daemon's [`PoolAllocator`] serves those from its
//! pre-faulted pool, so the full `RtLoop::run_cycle` (first test, the daemon's allocator in front of
//! the counting one) reaches the system allocator zero times per cycle.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;
use std::time::Duration;

use obqac_daemon::prepared::Prepared;
use obqac_daemon::runtime::{Handover, Ports, RtLoop};
use obqac_daemon::telemetry::{self, Shared};
use obqac_ipc::pool_alloc::{self, PoolAllocator};
use obqac_ipc::sd_notify::SdNotify;
use obqac_ipc::services::{CONTROLLER_STATUS, GNSS_FIX, ROBOT_STATE, VELOCITY_COMMAND};
use obqac_ipc::{
    ConfigFile, ControllerState, CtlClient, CtlCommand, GnssFix, IpcConfig, RobotState, TopicPublisher,
    TopicSubscriber, create_node, mono_ns,
};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    let _ = COUNTING.try_with(|c| {
        if c.get() {
            let _ = COUNT.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; counting touches only const thread-locals.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        note();
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(l) }
    }
}

/// The daemon's allocator, in front of the counting one: what reaches `Counting` is what the daemon
/// would ask of the system allocator.
#[global_allocator]
static GLOBAL: PoolAllocator<Counting> = PoolAllocator::new(Counting);

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    COUNT.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(|n| n.get()))
}

fn prepared(text: &str, generation: u64) -> Box<Prepared> {
    let mut p = Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap();
    p.generation = generation;
    Box::new(p)
}

#[test]
fn the_full_loop_cycle_never_reaches_the_system_allocator() {
    // first local, so dropped last: after every port of the prefix was closed
    let _guard = obqac_ipc::cleanup::PrefixGuard::new(format!("t_noalloc_{}", std::process::id()));
    let ipc = IpcConfig { prefix: format!("t_noalloc_{}", std::process::id()) };
    let text = format!(
        "[ipc]\nprefix = \"{}\"\n[controller]\npose_source = \"odometry\"\npriority = 0\n\
         healthy_before_resume_s = 0.0\n[path]\nanchor = \"start_pose\"\n",
        ipc.prefix
    );
    let shared = Arc::new(Shared::default());
    let (tx, mut rx) = telemetry::channel(telemetry::QUEUE_CAPACITY);
    let (mut to_loop, incoming) = rtrb::RingBuffer::new(2);
    let (retired, mut from_loop) = rtrb::RingBuffer::new(4);
    let ports = Ports::open(&ipc).unwrap();
    // what `runtime::spawn` does on the loop thread once the ports are open
    pool_alloc::serve_this_thread();
    let mut rt = RtLoop::new(
        ports,
        prepared(&text, 1),
        tx,
        Arc::clone(&shared),
        Handover { incoming, retired },
        SdNotify::disabled(),
    );
    let node = create_node(&ipc, "t_fake").unwrap();
    let robot = TopicPublisher::new(&node, ROBOT_STATE).unwrap();
    let commands = TopicSubscriber::new(&node, VELOCITY_COMMAND).unwrap();
    let mut seq = 0;
    let mut publish = |x: f64| {
        seq += 1;
        robot
            .publish(RobotState {
                t_rx_ns: mono_ns(),
                seq,
                odom_position: [x, 0.0, 0.0],
                body_height: 0.3,
                ..RobotState::default()
            })
            .unwrap();
    };
    let mut cycle = |rt: &mut RtLoop| {
        let t = mono_ns();
        let (go_on, n) = counted(|| rt.run_cycle(t));
        assert!(go_on);
        while rx.pop().is_ok() {}
        while from_loop.pop().is_ok() {}
        n
    };
    // warm-up: first samples, first request on the connection
    for _ in 0..5 {
        publish(0.0);
        cycle(&mut rt);
    }
    let ask = |rt: &mut RtLoop, cmd: CtlCommand, cycle: &mut dyn FnMut(&mut RtLoop) -> u64| {
        std::thread::scope(|s| {
            let ipc = &ipc;
            let h = s.spawn(move || {
                let node = create_node(ipc, "t_ctl").unwrap();
                let mut client = CtlClient::new(&node, ipc).unwrap();
                client.call(cmd, Duration::from_secs(2)).unwrap()
            });
            // the client needs a moment to send; cycle until it has its answer
            let mut n = 0;
            while !h.is_finished() {
                std::thread::sleep(Duration::from_millis(5));
                n += cycle(rt);
            }
            (h.join().unwrap(), n)
        })
    };
    let _ = ask(&mut rt, CtlCommand::Status, &mut cycle);
    // slots held by the test's own set-up on this thread (its node and ports)
    let slots = pool_alloc::slots_in_use();

    // iceoryx2 still loans two records per cycle, but from the pool
    const PER_CYCLE: u64 = 0;
    // idle cycles with fresh inputs
    for _ in 0..20 {
        publish(0.0);
        assert_eq!(cycle(&mut rt), PER_CYCLE, "an idle cycle allocated");
    }
    // an operator request from a new client, served inside the cycle (iceoryx2 allocates for the
    // new connection, from the pool)
    let (reply, n) = ask(&mut rt, CtlCommand::Start, &mut cycle);
    assert_eq!(reply.outcome, 0);
    assert_eq!(n, 0, "a new operator connection reached the system allocator");
    assert_eq!(rt.engine.state(), ControllerState::Tracking);
    // tracking cycles: pose assembly, anchored window, controller step, publish, telemetry
    for i in 0..50 {
        publish(0.001 * i as f64);
        assert_eq!(cycle(&mut rt), PER_CYCLE, "tracking cycle {i} allocated");
    }
    let cmd = commands.latest().unwrap().unwrap();
    assert_eq!((cmd.hold, ControllerState::from_u8(cmd.state)), (0, ControllerState::Tracking));
    // peers joining mid-run, as another process would: an observer of the status and a restarted
    // GNSS driver; the loop's side of the new connections is made inside its cycles
    std::thread::scope(|s| {
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        let ipc = &ipc;
        s.spawn(move || {
            let node = create_node(ipc, "t_peers").unwrap();
            let status = TopicSubscriber::new(&node, CONTROLLER_STATUS).unwrap();
            let gnss = TopicPublisher::new(&node, GNSS_FIX).unwrap();
            gnss.publish(GnssFix::default()).unwrap();
            ready_tx.send(()).unwrap();
            let _ = done_rx.recv();
            drop((status, gnss));
        });
        ready_rx.recv().unwrap();
        for i in 0..20 {
            publish(0.05);
            let n = cycle(&mut rt);
            assert_eq!(
                n,
                PER_CYCLE,
                "cycle {i} after peers joined allocated (largest past the pool: {} B)",
                pool_alloc::largest_fallback_bytes()
            );
        }
        done_tx.send(()).unwrap();
    });
    // a configuration switch at the cycle boundary (the box was built off the loop)
    assert!(to_loop.push(prepared(&text.replace("[path]", "[obqac]\nk = 0.95\n[path]"), 2)).is_ok());
    publish(0.05);
    assert_eq!(cycle(&mut rt), PER_CYCLE, "switching the configuration allocated");
    assert_eq!(rt.engine.prepared().generation, 2);
    for _ in 0..10 {
        publish(0.05);
        assert_eq!(cycle(&mut rt), PER_CYCLE);
    }
    // a stale input and the hold it causes: the robot state must age past its 0.2 s limit on the
    // real monotonic clock the loop reads (not a wait for a subscriber: time itself must pass)
    std::thread::sleep(Duration::from_millis(250));
    assert_eq!(cycle(&mut rt), PER_CYCLE);
    assert_eq!(rt.engine.state(), ControllerState::Hold);
    // shutdown hold
    shared.term.store(true, std::sync::atomic::Ordering::Relaxed);
    let t = mono_ns();
    let (_, n) = counted(|| rt.run_cycle(t));
    assert_eq!(n, PER_CYCLE);
    assert!(pool_alloc::slots_in_use() <= slots + 1, "loan records were not returned to the pool");
}

#[test]
fn our_part_of_the_cycle_does_not_allocate() {
    engine_cycles_allocate_nothing("obqac");
}

/// The LTV LQR is claimed allocation-free too (`obqac-core`'s `no_alloc` test): the loop with it.
#[test]
fn our_part_of_the_cycle_does_not_allocate_with_the_lqr() {
    engine_cycles_allocate_nothing("lqr");
}

/// 400 engine cycles with `kind` through start, pause, resume, a stale input, a configuration
/// switch and stop: none may allocate.
fn engine_cycles_allocate_nothing(kind: &str) {
    use obqac_daemon::engine::Engine;
    use obqac_daemon::telemetry::Telemetry;
    use obqac_ipc::CtlRequest;

    let text = format!(
        "[controller]\nkind = \"{kind}\"\npose_source = \"odometry\"\nhealthy_before_resume_s = 0.0\n\
         [path]\nanchor = \"start_pose\"\n"
    );
    let text = text.as_str();
    let shared = Shared::default();
    let (mut tx, mut rx) = telemetry::channel(telemetry::QUEUE_CAPACITY);
    let mut engine = Engine::new(prepared(text, 1));
    let mut next = Some(prepared(&text.replace("[path]", "[obqac]\nk = 0.95\n[path]"), 2));
    let mut retired = None;
    let t0 = mono_ns();
    for i in 0..400u64 {
        let now = t0 + i * 50_000_000;
        let robot = RobotState {
            t_rx_ns: if (300..310).contains(&i) { 1 } else { now },
            seq: i,
            odom_position: [0.001 * i as f64, 0.0, 0.0],
            body_height: 0.3,
            ..RobotState::default()
        };
        let (_, n) = counted(|| {
            if i == 200 {
                retired = Some(engine.swap_prepared(next.take().unwrap()));
            }
            engine.inputs.robot = Some(robot);
            engine.begin_cycle(now);
            let cmd = match i {
                10 => Some(CtlCommand::Start),
                100 => Some(CtlCommand::Pause),
                120 => Some(CtlCommand::Resume),
                320 => Some(CtlCommand::Resume),
                390 => Some(CtlCommand::Stop),
                _ if i % 7 == 0 => Some(CtlCommand::Status),
                _ => None,
            };
            if let Some(c) = cmd {
                let _ = engine.handle_request(
                    &CtlRequest { seq: i, command: c as u8, _pad: [0; 7] },
                    now,
                    &shared,
                );
            }
            let out = engine.end_cycle(now, now, mono_ns);
            tx.push(Telemetry::Cycle(out.record), &shared);
            engine.drain_events(|e| tx.push(Telemetry::Event(e), &shared));
            out.command
        });
        assert_eq!(n, 0, "cycle {i} allocated (state {:?})", engine.state());
        while rx.pop().is_ok() {}
        if i == 50 {
            assert_eq!(engine.state(), ControllerState::Tracking);
        }
        if i == 305 {
            assert_eq!(engine.state(), ControllerState::Hold);
        }
    }
    assert_eq!(retired.unwrap().generation, 1);
    assert_eq!(engine.state(), ControllerState::Idle);
}

/// The safety net's checks, trips, events and refusals in the loop: a fence, a low battery
/// warning, a tilt that holds and a refused resume while it stands.
#[test]
fn the_safety_net_checks_allocate_nothing() {
    use obqac_daemon::engine::Engine;
    use obqac_daemon::telemetry::Telemetry;
    use obqac_ipc::CtlRequest;

    let text = "[controller]\npose_source = \"odometry\"\nhealthy_before_resume_s = 0.0\nmax_path_error_m = 0.0\n\
                [path]\nanchor = \"start_pose\"\n\
                [geofence]\npolygon_enu = [[-50, -50], [50, -50], [50, 50], [-50, 50]]\n";
    let shared = Shared::default();
    let (mut tx, mut rx) = telemetry::channel(telemetry::QUEUE_CAPACITY);
    let mut engine = Engine::new(prepared(text, 1));
    let t0 = mono_ns();
    for i in 0..300u64 {
        let now = t0 + i * 50_000_000;
        let tilted = (100..120).contains(&i);
        let robot = RobotState {
            t_rx_ns: now,
            seq: i,
            odom_position: [0.001 * i as f64, 0.0, 0.0],
            imu_rpy: [0.0, if tilted { 0.9 } else { 0.0 }, 0.0],
            body_height: 0.3,
            battery_soc: 20,
            mode: 2,
            ..RobotState::default()
        };
        let (_, n) = counted(|| {
            engine.inputs.robot = Some(robot);
            engine.begin_cycle(now);
            let cmd = match i {
                10 => Some(CtlCommand::Start),
                110 | 130 => Some(CtlCommand::Resume),
                _ => None,
            };
            if let Some(c) = cmd {
                let _ = engine.handle_request(
                    &CtlRequest { seq: i, command: c as u8, _pad: [0; 7] },
                    now,
                    &shared,
                );
            }
            let out = engine.end_cycle(now, now, mono_ns);
            tx.push(Telemetry::Cycle(out.record), &shared);
            engine.drain_events(|e| tx.push(Telemetry::Event(e), &shared));
            out.command
        });
        assert_eq!(n, 0, "cycle {i} allocated (state {:?})", engine.state());
        while rx.pop().is_ok() {}
        if i == 115 {
            assert_eq!(engine.state(), ControllerState::Hold, "tilt holds, resume refused while tilted");
        }
        if i == 200 {
            assert_eq!(engine.state(), ControllerState::Tracking, "resumed once upright");
        }
    }
    assert_eq!(engine.safety_trips()[4], 1, "one tilt hold");
}
