//! The real-time loop thread: owns every iceoryx2 port of the daemon (`ipc::Service` ports are
//! `!Send`, so they are created on this thread and never leave it), sleeps on the absolute grid,
//! runs the [`Engine`] once per slot, publishes the command and the status, answers operator
//! requests, feeds the systemd watchdog and hands records to the non-RT thread.
//!
//! Nothing here calls the system allocator, locks or formats after start-up: inputs are copied out
//! of shared memory, iceoryx2's own small loan records come from a pre-faulted pool
//! ([`obqac_ipc::pool_alloc`]),
//! new configurations arrive through an SPSC ring and the old ones leave through another (so they
//! are dropped on the non-RT thread), records leave through the telemetry ring.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use obqac_ipc::services::{CONTROLLER_STATUS, GNSS_FIX, IMU_SAMPLE, ROBOT_STATE, Svc, VELOCITY_COMMAND};
use obqac_ipc::{
    ControllerState, ControllerStatus, CtlServer, GnssFix, ImuSample, IpcConfig, IpcError, RobotState,
    TopicPublisher, TopicSubscriber, VelocityCommand, create_node, mono_ns,
};

use super::engine::Engine;
use super::loop_timer::{LoopTimer, RtSetup, block_signals_on_this_thread};
use super::prepared::Prepared;
use super::telemetry::{Shared, Telemetry, TelemetrySender};
use obqac_ipc::rt_thread::{RtRequest, setup_this_thread};
use obqac_ipc::sd_notify::SdNotify;

/// Hold cycles published after SIGTERM/SIGINT before the loop exits.
pub const STOP_HOLD_CYCLES: u32 = 3;

/// The daemon's iceoryx2 ports.
pub struct Ports {
    gnss: TopicSubscriber<GnssFix>,
    imu: TopicSubscriber<ImuSample>,
    robot: TopicSubscriber<RobotState>,
    command: TopicPublisher<VelocityCommand>,
    status: TopicPublisher<ControllerStatus>,
    ctl: CtlServer,
    _node: iceoryx2::node::Node<Svc>,
}

impl Ports {
    /// Opens every service of the daemon in the configured prefix. The command service is created
    /// first: a second daemon on the same prefix fails here, before it publishes anything.
    pub fn open(ipc: &IpcConfig) -> Result<Self, IpcError> {
        let node = create_node(ipc, "obqac_controller")?;
        let ctl = CtlServer::new(&node)?;
        Ok(Self {
            gnss: TopicSubscriber::new(&node, GNSS_FIX)?,
            imu: TopicSubscriber::new(&node, IMU_SAMPLE)?,
            robot: TopicSubscriber::new(&node, ROBOT_STATE)?,
            command: TopicPublisher::new(&node, VELOCITY_COMMAND)?,
            status: TopicPublisher::new(&node, CONTROLLER_STATUS)?,
            ctl,
            _node: node,
        })
    }
}

/// The two ends of the configuration hand-over, as the loop holds them.
pub struct Handover {
    /// New configurations from the reload thread.
    pub incoming: rtrb::Consumer<Box<Prepared>>,
    /// Old configurations back to the reload thread, to be dropped there.
    pub retired: rtrb::Producer<Box<Prepared>>,
}

/// The loop and everything it owns.
pub struct RtLoop {
    ports: Ports,
    /// The cycle logic.
    pub engine: Engine,
    telemetry: TelemetrySender,
    shared: Arc<Shared>,
    handover: Handover,
    sd: SdNotify,
    watchdog_every: u64,
    stop_cycles_left: u32,
}

impl RtLoop {
    /// Assembles the loop (on the thread that will run it).
    pub fn new(
        ports: Ports,
        prepared: Box<Prepared>,
        telemetry: TelemetrySender,
        shared: Arc<Shared>,
        handover: Handover,
        sd: SdNotify,
    ) -> Self {
        let period = prepared.period_ns();
        let watchdog_every = sd.watchdog().map_or(u64::MAX, |w| (w.as_nanos() as u64 / 4 / period).max(1));
        shared.generation.store(prepared.generation, Ordering::Relaxed);
        Self {
            ports,
            engine: Engine::new(prepared),
            telemetry,
            shared,
            handover,
            sd,
            watchdog_every,
            stop_cycles_left: STOP_HOLD_CYCLES,
        }
    }

    /// One cycle at grid slot `t_grid_ns` (the caller has slept until then). Returns false once the
    /// loop should exit (shutdown hold published).
    pub fn run_cycle(&mut self, t_grid_ns: u64) -> bool {
        let t_wake = mono_ns();
        // Cycle boundary: switch to a prepared configuration if one is waiting and the old one can
        // be handed back.
        if self.handover.retired.slots() > 0
            && let Ok(new) = self.handover.incoming.pop()
        {
            let generation = new.generation;
            let old = self.engine.swap_prepared(new);
            let _ = self.handover.retired.push(old);
            self.shared.generation.store(generation, Ordering::Relaxed);
        }
        if self.shared.term.load(Ordering::Relaxed) {
            self.engine.request_stop();
        }
        let inputs = &mut self.engine.inputs;
        if let Ok(Some(s)) = self.ports.gnss.latest() {
            inputs.gnss = Some(s);
        }
        if let Ok(Some(s)) = self.ports.imu.latest() {
            inputs.imu = Some(s);
        }
        if let Ok(Some(s)) = self.ports.robot.latest() {
            inputs.robot = Some(s);
        }
        self.ports.gnss.clear_notifications();
        self.ports.imu.clear_notifications();
        self.ports.robot.clear_notifications();
        // Freshness is judged after the samples were taken, so a sample stamped by another core
        // between the wake-up and the read is not "in the future".
        self.engine.begin_cycle(mono_ns());
        let engine = &mut self.engine;
        let shared = &*self.shared;
        let _ = self.ports.ctl.serve(|req| engine.handle_request(req, t_wake, shared));
        let out = self.engine.end_cycle(t_grid_ns, t_wake, mono_ns);
        let published = self.ports.command.publish(out.command).is_ok();
        let t_pub = mono_ns();
        let _ = self.ports.status.publish(out.status);
        let mut record = out.record;
        record.t_pub_ns = t_pub;
        self.telemetry.push(Telemetry::Cycle(record), shared);
        if !published {
            self.telemetry.push(
                Telemetry::Event(super::telemetry::Event::PublishFailed { cycle: record.cycle }),
                shared,
            );
        }
        let telemetry = &mut self.telemetry;
        self.engine.drain_events(|e| telemetry.push(Telemetry::Event(e), shared));
        if record.cycle.is_multiple_of(self.watchdog_every) && self.engine.state() != ControllerState::Fault {
            self.sd.watchdog_ping();
        }
        if self.engine.stopping() {
            self.stop_cycles_left = self.stop_cycles_left.saturating_sub(1);
            return self.stop_cycles_left > 0;
        }
        true
    }

    /// Runs until shutdown on the absolute grid starting one period from now.
    pub fn run(mut self) {
        let period = self.engine.prepared().period_ns();
        let mut timer = LoopTimer::new(mono_ns() + period, period);
        loop {
            let slot = timer.wait();
            if !self.run_cycle(slot) {
                break;
            }
            let skipped = timer.advance(mono_ns());
            self.engine.add_missed(skipped);
        }
        self.shared.loop_done.store(true, Ordering::Release);
    }
}

/// What the loop thread reports once it is ready (or why it could not start). The set-up holds the
/// process's CPU latency request: the receiver keeps it until the process exits.
pub type Ready = Result<RtSetup, String>;

/// The loop thread's real-time set-up, from `[controller]` (also what `bench_loop` gives the
/// platform-floor thread it measures beside the loop).
pub fn rt_request(c: &obqac_core::setup::ControllerConfig) -> RtRequest {
    RtRequest {
        core: c.core,
        priority: c.priority,
        lock_memory: c.lock_memory,
        cpu_latency_us: c.cpu_latency_us,
    }
}

/// Spawns the loop thread: it opens the ports, sets itself up for real time, reports through
/// `ready`, then runs until shutdown.
pub fn spawn(
    prepared: Box<Prepared>,
    telemetry: TelemetrySender,
    shared: Arc<Shared>,
    handover: Handover,
    ready: std::sync::mpsc::Sender<Ready>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new().name("obqac-rt".into()).stack_size(512 * 1024).spawn(move || {
        block_signals_on_this_thread();
        let ports = match Ports::open(&prepared.cfg.ipc) {
            Ok(p) => p,
            Err(e) => {
                let _ = ready.send(Err(e.to_string()));
                shared.loop_done.store(true, Ordering::Release);
                return;
            }
        };
        let request = rt_request(prepared.cfg.controller());
        let rt = RtLoop::new(ports, prepared, telemetry, Arc::clone(&shared), handover, SdNotify::from_env());
        let setup = setup_this_thread(request);
        // Before the ready message: `ctl status` reports the request from the first cycle on.
        shared.store_cpu_latency(&setup);
        drop(shared);
        let _ = ready.send(Ok(setup));
        // From here on iceoryx2's per-sample loan records come from the pre-faulted pool (after
        // the hand-over message: the channel allocates its block once, off the pool).
        obqac_ipc::pool_alloc::serve_this_thread();
        rt.run();
    })
}
