//! One control cycle, without I/O: from the newest inputs, the operator's commands and the clock to
//! the command, the status and the cycle record. The real-time loop ([`super::runtime`]) wraps it
//! with iceoryx2 ports and the timer; `obqac replay` re-runs its controller part offline.
//!
//! Allocation-free after construction: the controller (closed-form ones), the reference window
//! (preallocated scratch), the histograms and the state machine touch only owned memory.
//!
//! A cycle's parts, one module each: `step` (the timed controller step), `decide` (the deadline
//! rule, what is published, the end of the path), `record` and `status` (what the cycle records
//! and publishes, the status made from the record); `anchor` places the path.

mod anchor;
mod decide;
mod record;
mod status;
mod step;

pub use anchor::{AnchorTransform, anchored_window, resume_index};
pub use decide::AT_REST;

use obqac_ipc::{
    ControllerState, ControllerStatus, CtlCommand, CtlOutcome, CtlReply, CtlRequest, VelocityCommand,
};

use super::pose::{self, Inputs, Pose};
use super::prepared::Prepared;
use super::remote::RemoteWatch;
use super::safety::{SafetyEvent, SafetyInputs, SafetyWatch};
use super::state_machine::{Actions, StateMachine};
use super::telemetry::{CycleRecord, Event, Histogram, RemoteAction, RemoteRecord, Shared, flags};
use obqac_core::model::{Control, State};
use obqac_core::path::Anchor;
use record::Cycle;
use step::Step;

/// The result of one cycle.
#[derive(Debug, Clone, Copy)]
pub struct CycleOutput {
    /// The command to publish.
    pub command: VelocityCommand,
    /// The status to publish.
    pub status: ControllerStatus,
    /// The record (its `t_pub_ns` is filled in after publishing).
    pub record: CycleRecord,
}

/// Loop state carried from cycle to cycle.
pub struct Engine {
    prepared: Box<Prepared>,
    sm: StateMachine,
    k: usize,
    u_prev: Control,
    anchor_pose: [f64; 4],
    anchor: Option<AnchorTransform>,
    /// After a reload changed the path mid-run: the lap to look for the resume index in.
    remap_lap: Option<u32>,
    /// Newest inputs.
    pub inputs: Inputs,
    pose: Pose,
    cycle: u64,
    overruns: u64,
    missed_cycles: u64,
    lateness: Histogram,
    compute: Histogram,
    last_status: ControllerStatus,
    pending_flags: u32,
    stopping: bool,
    /// Wake-up time of the previous cycle (stall detection).
    last_wake_ns: Option<u64>,
    events: [Option<Event>; 8],
    n_events: usize,
    remote: RemoteWatch,
    remote_counts: RemoteCounts,
    /// The newest robot state is fresh (its power and remote block count).
    robot_fresh: bool,
    /// The safety net's cycle-to-cycle state.
    safety: SafetyWatch,
    /// Status warning bits of this cycle.
    warnings: u8,
    /// Holds each safety-net cause latched since start (in `HOLD_CAUSE_NAMES` order from
    /// `geofence`).
    safety_trips: [u32; 6],
}

/// What the remote did since start (in the status).
#[derive(Debug, Clone, Copy, Default)]
struct RemoteCounts {
    pauses: u32,
    resumes: u32,
    takeovers: u32,
    refused: u32,
    invalid: u32,
    /// Why the last takeover held.
    last_takeover: obqac_ipc::remote::TakeoverCause,
}

impl RemoteCounts {
    /// The counters as a cycle record keeps them.
    fn record(&self) -> RemoteRecord {
        RemoteRecord {
            pauses: self.pauses,
            resumes: self.resumes,
            refused: self.refused,
            takeovers: self.takeovers,
            invalid: self.invalid,
            last_takeover: self.last_takeover as u8,
        }
    }
}

impl Engine {
    /// An engine in idle with the start-up configuration.
    pub fn new(prepared: Box<Prepared>) -> Self {
        let sm = StateMachine::new(prepared.state);
        Self {
            prepared,
            sm,
            k: 0,
            u_prev: Control::zeros(),
            anchor_pose: [f64::NAN; 4],
            anchor: None,
            remap_lap: None,
            inputs: Inputs::default(),
            pose: Pose {
                q: [f64::NAN; 4],
                causes: super::state_machine::INPUT_CAUSES,
                ages_ns: [u64::MAX; 3],
            },
            cycle: 0,
            overruns: 0,
            missed_cycles: 0,
            lateness: Histogram::default(),
            compute: Histogram::default(),
            last_status: ControllerStatus::default(),
            pending_flags: 0,
            stopping: false,
            last_wake_ns: None,
            events: [None; 8],
            n_events: 0,
            remote: RemoteWatch::default(),
            remote_counts: RemoteCounts::default(),
            robot_fresh: false,
            safety: SafetyWatch::default(),
            warnings: 0,
            safety_trips: [0; 6],
        }
    }

    /// How many times each safety-net cause held since start (geofence, off_path, gnss_jump,
    /// battery_low, tilt, robot_mode).
    pub fn safety_trips(&self) -> [u32; 6] {
        self.safety_trips
    }

    /// The safety-net checks that need no reference, before the operator's commands: the
    /// faults that stand, the warnings, and a hold in this cycle for a new fault while tracking.
    fn safety_cycle(&mut self, now_ns: u64) {
        let p = &*self.prepared;
        let imu_fresh =
            |s: &&obqac_ipc::ImuSample| obqac_ipc::age_ns(s.t_rx_ns, now_ns) <= p.pose.imu_max_age_ns;
        let inputs = SafetyInputs {
            now_ns,
            q: self.pose.q,
            tracking: self.sm.state() == ControllerState::Tracking,
            robot: self.inputs.robot.as_ref().filter(|_| self.robot_fresh),
            imu: self.inputs.imu.as_ref().filter(imu_fresh),
            gnss: self.inputs.gnss.as_ref(),
            u_prev: self.u_prev.into(),
        };
        let mut events: [Option<SafetyEvent>; 4] = [None; 4];
        let mut n = 0;
        let verdict = self.safety.check(&p.safety, p.fence.as_ref(), &inputs, |e| {
            if let Some(slot) = events.get_mut(n) {
                *slot = Some(e);
                n += 1;
            }
        });
        for event in events.into_iter().flatten() {
            self.event(Event::Safety { cycle: self.cycle, event });
        }
        self.sm.observe_safety(verdict.standing);
        self.warnings = verdict.warnings;
        if verdict.trip != 0 {
            self.trip(verdict.trip);
        }
    }

    /// Latches safety-net causes (tracking only). After an off-path hold or a GNSS jump the
    /// resume continues from the path's reference nearest the robot, as after a path reload.
    fn trip(&mut self, causes: u32) {
        let before = self.sm.state();
        if before != ControllerState::Tracking {
            return;
        }
        if causes & (ControllerStatus::HOLD_OFF_PATH | ControllerStatus::HOLD_GNSS_JUMP) != 0 {
            let lap = self.prepared.reference.lap(self.k);
            self.remap_lap.get_or_insert(lap);
        }
        for (i, (bit, _)) in ControllerStatus::HOLD_CAUSE_NAMES[12..].iter().enumerate() {
            if causes & bit != 0 {
                self.safety_trips[i] = self.safety_trips[i].saturating_add(1);
            }
        }
        self.sm.force_hold(causes);
        self.note_state_change(before);
    }

    /// The configuration in use.
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    /// The state.
    pub fn state(&self) -> ControllerState {
        self.sm.state()
    }

    /// The last published status.
    pub fn last_status(&self) -> &ControllerStatus {
        &self.last_status
    }

    /// True once shutdown was requested.
    pub fn stopping(&self) -> bool {
        self.stopping
    }

    fn event(&mut self, e: Event) {
        if let Some(slot) = self.events.get_mut(self.n_events) {
            *slot = Some(e);
            self.n_events += 1;
        }
    }

    /// Takes the events of this cycle (call after [`Self::end_cycle`]).
    pub fn drain_events(&mut self, mut f: impl FnMut(Event)) {
        for slot in self.events.iter_mut().take(self.n_events) {
            if let Some(e) = slot.take() {
                f(e);
            }
        }
        self.n_events = 0;
    }

    /// Switches to a new configuration at a cycle boundary; returns the old one (to be dropped off
    /// the real-time thread). A changed path while tracking puts the loop into hold; the next
    /// resume continues from the new path's reference nearest the robot ([`resume_index`]).
    pub fn swap_prepared(&mut self, new: Box<Prepared>) -> Box<Prepared> {
        let path_changed = new.cfg.setup.path != self.prepared.cfg.setup.path;
        if path_changed && self.sm.state() != ControllerState::Idle {
            let lap = self.prepared.reference.lap(self.k);
            // a second reload before the resume keeps the lap of the index still in use
            self.remap_lap.get_or_insert(lap);
        }
        let old = std::mem::replace(&mut self.prepared, new);
        self.sm.set_config(self.prepared.state);
        self.prepared.controller.reset();
        let held =
            path_changed && matches!(self.sm.state(), ControllerState::Tracking | ControllerState::Hold);
        if held {
            self.sm.force_hold(ControllerStatus::HOLD_RELOAD);
        }
        if let Some(q0) = Some(self.anchor_pose).filter(|q| q[0].is_finite()) {
            self.anchor = Some(AnchorTransform::new(&self.prepared.reference, &q0));
        }
        self.pending_flags |= flags::RELOADED | flags::RESUME;
        self.event(Event::Reloaded { cycle: self.cycle, generation: self.prepared.generation, held });
        old
    }

    /// Starts a cycle: assembles the pose from the newest inputs at wake-up time.
    pub fn begin_cycle(&mut self, t_wake_ns: u64) {
        self.pose = pose::assemble(&self.prepared.pose, &self.inputs, t_wake_ns);
        self.sm.observe_inputs(self.pose.causes, t_wake_ns);
        self.robot_fresh = self.inputs.robot.is_some_and(|r| {
            r.link_lost == 0 && obqac_ipc::age_ns(r.t_rx_ns, t_wake_ns) <= self.prepared.robot_max_age_ns
        });
        self.safety_cycle(t_wake_ns);
        self.remote_cycle(t_wake_ns);
    }

    /// Acts on the remote block of the newest fresh robot state: pause and takeover hold in this
    /// cycle, resume as `ctl resume` does.
    fn remote_cycle(&mut self, now_ns: u64) {
        let Some(r) = self.inputs.robot.filter(|_| self.robot_fresh) else { return };
        let seen = self.remote.observe(&self.prepared.remote, r.seq, r.remote_buttons, r.remote_sticks);
        let before = self.sm.state();
        let tracking_or_hold = matches!(before, ControllerState::Tracking | ControllerState::Hold);
        let accepted = obqac_ipc::CtlOutcome::Accepted;
        if seen.invalid {
            self.remote_counts.invalid = self.remote_counts.invalid.saturating_add(1);
        }
        if seen.pause && tracking_or_hold {
            self.sm.force_hold(ControllerStatus::HOLD_REMOTE_PAUSE);
            self.remote_counts.pauses = self.remote_counts.pauses.saturating_add(1);
            self.event(Event::Remote { cycle: self.cycle, action: RemoteAction::Pause, outcome: accepted });
        } else if seen.takeover && before == ControllerState::Tracking {
            self.sm.force_hold(ControllerStatus::HOLD_REMOTE_TAKEOVER);
            self.remote_counts.takeovers = self.remote_counts.takeovers.saturating_add(1);
            let (action, cause) = if seen.invalid {
                (RemoteAction::Invalid, obqac_ipc::remote::TakeoverCause::Implausible)
            } else {
                (RemoteAction::Takeover, obqac_ipc::remote::TakeoverCause::Stick)
            };
            self.remote_counts.last_takeover = cause;
            self.event(Event::Remote { cycle: self.cycle, action, outcome: accepted });
        } else if seen.resume {
            let (action, outcome) = if seen.sticks_out || self.stopping {
                let why = if self.stopping {
                    obqac_ipc::CtlOutcome::ShuttingDown
                } else {
                    obqac_ipc::CtlOutcome::WrongState
                };
                (RemoteAction::ResumeSticksMoved, why)
            } else {
                let (outcome, actions) = self.sm.command(CtlCommand::Resume, now_ns);
                self.apply_actions(actions);
                (RemoteAction::Resume, outcome)
            };
            if outcome == accepted {
                self.remote_counts.resumes = self.remote_counts.resumes.saturating_add(1);
            } else {
                self.remote_counts.refused = self.remote_counts.refused.saturating_add(1);
            }
            self.event(Event::Remote { cycle: self.cycle, action, outcome });
        }
        self.note_state_change(before);
    }

    fn apply_actions(&mut self, a: Actions) {
        if a.begin {
            self.k = 0;
            self.remap_lap = None;
            self.anchor_pose = match self.prepared.cfg.setup.path.anchor {
                Anchor::StartPose => self.pose.q,
                Anchor::Absolute => [f64::NAN; 4],
            };
            self.anchor = (self.prepared.cfg.setup.path.anchor == Anchor::StartPose)
                .then(|| AnchorTransform::new(&self.prepared.reference, &self.pose.q));
            self.pending_flags |= flags::BEGIN;
        }
        if a.resume
            && let Some(lap) = self.remap_lap.take()
        {
            let p = &*self.prepared;
            self.k = resume_index(&p.reference, self.anchor.as_ref(), lap, &self.pose.q);
        }
        if a.begin || a.resume {
            self.safety.rearm();
            self.prepared.controller.reset();
            self.u_prev = Control::zeros();
            self.pending_flags |= if a.begin { 0 } else { flags::RESUME };
        }
    }

    /// Handles one operator request (between [`Self::begin_cycle`] and [`Self::end_cycle`]).
    pub fn handle_request(&mut self, req: &CtlRequest, now_ns: u64, shared: &Shared) -> CtlReply {
        let command = CtlCommand::from_u8(req.command);
        let before = self.sm.state();
        let outcome = match command {
            None => CtlOutcome::UnknownCommand,
            Some(CtlCommand::Status) => CtlOutcome::Accepted,
            Some(_) if self.stopping => CtlOutcome::ShuttingDown,
            Some(cmd) => {
                let (outcome, actions) = self.sm.command(cmd, now_ns);
                self.apply_actions(actions);
                if cmd == CtlCommand::Reload {
                    shared.reload_requested.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                outcome
            }
        };
        if command != Some(CtlCommand::Status) {
            self.event(Event::Ctl { cycle: self.cycle, command, outcome });
        }
        self.note_state_change(before);
        let recorder_errno = shared.recorder_errno.load(std::sync::atomic::Ordering::Relaxed);
        CtlReply {
            seq: req.seq,
            status: self.last_status,
            config_generation: self.prepared.generation,
            accepted_generation: Shared::get(&shared.accepted_generation).max(self.prepared.generation),
            config_digest: self.prepared.source_digest,
            config_origin: self.prepared.source_origin,
            recorder: shared.recorder_state.load(std::sync::atomic::Ordering::Relaxed),
            recorder_errno,
            _pad2: 0,
            reloads_processed: Shared::get(&shared.reloads_processed),
            reload_failures: Shared::get(&shared.reload_failures),
            telemetry_drops: Shared::get(&shared.telemetry_drops),
            lateness_p99_ns: self.lateness.percentile(99.0),
            lateness_max_ns: self.lateness.max(),
            compute_p99_ns: self.compute.percentile(99.0),
            compute_max_ns: self.compute.max(),
            healthy_for_ns: self.sm.healthy_for_ns(now_ns),
            pid: std::process::id(),
            outcome: outcome as u8,
            command: req.command,
            _pad: 0,
            cpu_latency: shared.cpu_latency_state.load(std::sync::atomic::Ordering::Relaxed),
            _pad3: [0; 3],
            cpu_latency_errno: shared.cpu_latency_errno.load(std::sync::atomic::Ordering::Relaxed),
            cpu_latency_us: shared.cpu_latency_us.load(std::sync::atomic::Ordering::Relaxed),
            _pad4: 0,
            safety_trips: self.safety_trips,
        }
    }

    fn note_state_change(&mut self, before: ControllerState) {
        let to = self.sm.state();
        if to != before {
            self.event(Event::State { cycle: self.cycle, from: before, to, causes: self.sm.causes() });
        }
    }

    /// The reference is placed: a `start_pose` path has its anchor.
    fn anchor_known(&self) -> bool {
        self.anchor.is_some() || self.prepared.cfg.setup.path.anchor == Anchor::Absolute
    }

    /// Requests shutdown: from now on every command is a hold.
    pub fn request_stop(&mut self) {
        if !self.stopping {
            self.stopping = true;
            let before = self.sm.state();
            self.sm.command(CtlCommand::Stop, 0);
            self.note_state_change(before);
        }
    }

    /// Latches a stall hold when the previous cycle woke up more than a period plus
    /// `max_stall_s` ago: covers a stop anywhere in the loop, in its sleep as well as in a cycle.
    fn watch_stall(&mut self, t_wake_ns: u64) {
        let gap = self.last_wake_ns.map_or(0, |t| t_wake_ns.saturating_sub(t));
        self.last_wake_ns = Some(t_wake_ns);
        let stalled_ns = gap.saturating_sub(self.prepared.period_ns());
        if stalled_ns > self.prepared.max_stall_ns {
            self.sm.stall();
            self.event(Event::Stall { cycle: self.cycle, stalled_ns });
        }
    }

    /// Adds skipped grid slots (counted in the status).
    pub fn add_missed(&mut self, slots: u64) {
        if slots > 0 {
            self.missed_cycles += slots;
            self.event(Event::Missed { cycle: self.cycle, slots });
        }
    }

    /// Finishes the cycle: state update, controller step within the budget, the command.
    /// `clock` is the monotonic clock (a parameter so that tests can drive time).
    pub fn end_cycle(&mut self, t_grid_ns: u64, t_wake_ns: u64, clock: impl Fn() -> u64) -> CycleOutput {
        let before = self.sm.state();
        self.watch_stall(t_wake_ns);
        let actions = self.sm.cycle(t_wake_ns);
        self.apply_actions(actions);
        let lateness_ns = t_wake_ns.saturating_sub(t_grid_ns);
        let late = lateness_ns > self.prepared.max_lateness_ns();
        let pending_flags = std::mem::take(&mut self.pending_flags);
        let k = self.k;
        let p = &mut *self.prepared;
        anchored_window(&p.reference, self.anchor.as_ref(), k, p.preview, &mut p.window);
        let p_k = p.window[0];
        let p_next = p.window.get(1).copied().unwrap_or(p_k);
        if self.sm.state() == ControllerState::Tracking
            && self.anchor_known()
            && self.safety.off_path(&self.prepared.safety, self.pose.q, p_k.into())
        {
            self.trip(ControllerStatus::HOLD_OFF_PATH);
        }
        let p = &mut *self.prepared;
        let tracking = self.sm.state() == ControllerState::Tracking;
        let step = if tracking && !late {
            let s = step::step(p, State::from(self.pose.q), self.u_prev, &clock);
            self.compute.add(s.compute_ns);
            self.k += 1;
            s
        } else {
            Step::NONE
        };
        let past_end = self.k > self.prepared.reference.last_index;
        let verdict = decide::decide(&mut self.sm, tracking, late, past_end, &step);
        if verdict.missed {
            self.overruns += 1;
        }
        let u_prev = std::mem::replace(&mut self.u_prev, verdict.command());
        self.lateness.add(lateness_ns);
        let t_done = clock();
        let state = self.sm.state();
        let valid_for = self.prepared.valid_for_ns();
        let command = status::command(self.cycle, t_done, valid_for, state, verdict.u, p_next[3]);
        let cycle = Cycle { t_grid_ns, t_wake_ns, lateness_ns, late, k, p_k, p_next, pending_flags };
        let record = self.record(&cycle, &step, &verdict, u_prev);
        let status = status::status(&record, &p_k, self.prepared.reference.lap(k));
        self.last_status = status;
        if verdict.missed {
            let compute_ns = step.compute_ns;
            self.event(Event::Deadline { cycle: self.cycle, compute_ns, lateness_ns });
        }
        self.note_state_change(before);
        self.cycle += 1;
        CycleOutput { command, status, record }
    }
}
