//! The daemon's states and every transition between them, as a pure function of operator commands,
//! input health, deadline misses and the end of the path. No I/O, no allocation, no clock: the
//! caller passes the time.
//!
//! ```text
//!  idle --start--> tracking --end of path, at rest--> finished
//!   ^                |  ^
//!   |        (cause) v  | resume (healthy >= healthy_before_resume_s) / auto resume
//!   +------stop----- hold
//!   +------stop----- fault <--overrun burst-- (any state)
//! ```
//! `stop` returns every state to idle. Start is only ever an operator action, so the robot never
//! moves at daemon start.

use obqac_ipc::{ControllerState, ControllerStatus, CtlCommand, CtlOutcome};

/// Hold causes that come from the inputs (re-evaluated every cycle).
pub const INPUT_CAUSES: u32 = ControllerStatus::HOLD_POSE_STALE
    | ControllerStatus::HOLD_GNSS_QUALITY
    | ControllerStatus::HOLD_ROBOT_LINK
    | ControllerStatus::HOLD_IMU;

/// Hold causes that only an operator resume leaves (never an auto resume): the operator's own
/// pause or takeover (by `ctl` or the remote), a reload that changed the path, shutdown, a stall.
pub const OPERATOR_CAUSES: u32 = ControllerStatus::HOLD_OPERATOR
    | ControllerStatus::HOLD_RELOAD
    | ControllerStatus::HOLD_SHUTDOWN
    | ControllerStatus::HOLD_STALL
    | ControllerStatus::HOLD_REMOTE_PAUSE
    | ControllerStatus::HOLD_REMOTE_TAKEOVER
    | ControllerStatus::HOLD_GEOFENCE
    | ControllerStatus::HOLD_OFF_PATH
    | ControllerStatus::HOLD_BATTERY_LOW
    | ControllerStatus::HOLD_TILT
    | ControllerStatus::HOLD_ROBOT_MODE;

/// The one safety-net cause that leaves by itself: a GNSS jump, once the fixes have been
/// consistent for `gps.jump_settle_s` (and nothing else holds).
pub const SELF_CLEARING_CAUSES: u32 = ControllerStatus::HOLD_GNSS_JUMP;

/// Settings of the state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateConfig {
    /// Inputs must be continuously healthy this long before leaving hold, ns.
    pub healthy_before_resume_ns: u64,
    /// Leave hold without an operator resume (never after an operator pause or a reload hold).
    pub auto_resume: bool,
    /// Consecutive deadline misses that latch a fault.
    pub overrun_burst: u32,
}

/// What the loop must do after a transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Actions {
    /// Tracking (re)starts from the beginning of the path: anchor, k = 0, reset the controller.
    pub begin: bool,
    /// Tracking resumes after a hold: reset the controller (integrators), keep k.
    pub resume: bool,
}

/// The state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateMachine {
    cfg: StateConfig,
    state: ControllerState,
    /// Causes that put the machine into hold (latched until the hold is left).
    latched: u32,
    /// Input causes of the last cycle.
    current: u32,
    /// Start of the current healthy stretch, ns (None while unhealthy).
    healthy_since_ns: Option<u64>,
    consecutive_misses: u32,
    /// Safety-net faults that still stand this cycle (a resume or a start is refused).
    standing: u32,
}

impl StateMachine {
    /// A machine in idle.
    pub fn new(cfg: StateConfig) -> Self {
        Self {
            cfg,
            state: ControllerState::Idle,
            latched: 0,
            current: INPUT_CAUSES,
            healthy_since_ns: None,
            consecutive_misses: 0,
            standing: 0,
        }
    }

    /// Records which safety-net faults still stand this cycle (call with the inputs).
    pub fn observe_safety(&mut self, standing: u32) {
        self.standing = standing;
    }

    /// The safety-net faults that stand.
    pub fn standing(&self) -> u32 {
        self.standing
    }

    /// Replaces the settings (after a reload); the state is kept.
    pub fn set_config(&mut self, cfg: StateConfig) {
        self.cfg = cfg;
    }

    /// The current state.
    pub fn state(&self) -> ControllerState {
        self.state
    }

    /// Latched hold causes plus the current input causes.
    pub fn causes(&self) -> u32 {
        match self.state {
            ControllerState::Hold | ControllerState::Fault => self.latched | self.current,
            _ => self.current,
        }
    }

    /// How long the inputs have been healthy at `now_ns`, ns (0 when unhealthy).
    pub fn healthy_for_ns(&self, now_ns: u64) -> u64 {
        self.healthy_since_ns.map_or(0, |t| now_ns.saturating_sub(t))
    }

    /// Consecutive deadline misses so far.
    pub fn consecutive_misses(&self) -> u32 {
        self.consecutive_misses
    }

    fn healthy_long_enough(&self, now_ns: u64) -> bool {
        self.healthy_since_ns.is_some_and(|t| now_ns.saturating_sub(t) >= self.cfg.healthy_before_resume_ns)
    }

    /// The hold is latched by self-clearing causes only.
    fn only_self_clearing(&self) -> bool {
        self.latched & SELF_CLEARING_CAUSES != 0 && self.latched & !SELF_CLEARING_CAUSES == 0
    }

    fn enter_hold(&mut self, causes: u32) {
        if self.state != ControllerState::Hold {
            self.latched = 0;
        }
        self.state = ControllerState::Hold;
        self.latched |= causes;
    }

    /// Records the input health of this cycle (call before [`Self::command`] and [`Self::cycle`]).
    pub fn observe_inputs(&mut self, input_causes: u32, now_ns: u64) {
        self.current = input_causes & INPUT_CAUSES;
        if self.current == 0 {
            self.healthy_since_ns.get_or_insert(now_ns);
        } else {
            self.healthy_since_ns = None;
        }
    }

    /// An operator command at `now_ns`.
    pub fn command(&mut self, cmd: CtlCommand, now_ns: u64) -> (CtlOutcome, Actions) {
        use ControllerState as S;
        let none = Actions::default();
        match (cmd, self.state) {
            (CtlCommand::Status | CtlCommand::Reload, _) => (CtlOutcome::Accepted, none),
            (CtlCommand::Stop, _) => {
                self.state = S::Idle;
                self.latched = 0;
                self.consecutive_misses = 0;
                (CtlOutcome::Accepted, none)
            }
            (CtlCommand::Start, S::Idle) => {
                if self.current != 0 {
                    (CtlOutcome::InputsUnhealthy, none)
                } else if self.standing != 0 {
                    (CtlOutcome::SafetyFault, none)
                } else {
                    self.state = S::Tracking;
                    (CtlOutcome::Accepted, Actions { begin: true, resume: false })
                }
            }
            (CtlCommand::Start, _) => (CtlOutcome::WrongState, none),
            (CtlCommand::Pause, S::Tracking | S::Hold) => {
                self.enter_hold(ControllerStatus::HOLD_OPERATOR);
                (CtlOutcome::Accepted, none)
            }
            (CtlCommand::Pause, _) => (CtlOutcome::WrongState, none),
            (CtlCommand::Resume, S::Hold) => {
                if self.current != 0 {
                    (CtlOutcome::InputsUnhealthy, none)
                } else if self.standing != 0 {
                    (CtlOutcome::SafetyFault, none)
                } else if !self.healthy_long_enough(now_ns) {
                    (CtlOutcome::NotHealthyLongEnough, none)
                } else {
                    self.state = S::Tracking;
                    self.latched = 0;
                    (CtlOutcome::Accepted, Actions { begin: false, resume: true })
                }
            }
            (CtlCommand::Resume, _) => (CtlOutcome::WrongState, none),
        }
    }

    /// The loop stalled longer than its limit: tracking (or a hold) latches a stall hold, which
    /// only an operator resume leaves (never an auto resume: the loop's own timing is in doubt).
    pub fn stall(&mut self) {
        self.force_hold(ControllerStatus::HOLD_STALL);
    }

    /// A loop-initiated hold (a reload changed the path while tracking, or shutdown).
    pub fn force_hold(&mut self, cause: u32) {
        if matches!(self.state, ControllerState::Tracking | ControllerState::Hold) {
            self.enter_hold(cause);
        }
    }

    /// Once per cycle after the inputs were observed and commands handled: input faults put
    /// tracking into hold; in hold, an auto resume may happen. Returns the actions to take.
    pub fn cycle(&mut self, now_ns: u64) -> Actions {
        use ControllerState as S;
        match self.state {
            S::Tracking if self.current != 0 => {
                self.enter_hold(self.current);
                Actions::default()
            }
            S::Hold
                if (self.cfg.auto_resume || self.only_self_clearing())
                    && self.current == 0
                    && self.standing == 0
                    && self.latched & OPERATOR_CAUSES == 0
                    && self.healthy_long_enough(now_ns) =>
            {
                self.state = S::Tracking;
                self.latched = 0;
                Actions { begin: false, resume: true }
            }
            _ => Actions::default(),
        }
    }

    /// The deadline verdict of this cycle: a miss (budget overrun or late start) counts towards the
    /// burst; a burst latches a fault in any state. Returns true when the fault was just latched.
    pub fn deadline(&mut self, missed: bool) -> bool {
        if !missed {
            self.consecutive_misses = 0;
            return false;
        }
        self.consecutive_misses = self.consecutive_misses.saturating_add(1);
        if self.consecutive_misses >= self.cfg.overrun_burst && self.state != ControllerState::Fault {
            self.state = ControllerState::Fault;
            self.latched = ControllerStatus::HOLD_OVERRUN;
            return true;
        }
        false
    }

    /// The end of the path was reached with the robot at rest.
    pub fn finish(&mut self) {
        if self.state == ControllerState::Tracking {
            self.state = ControllerState::Finished;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ControllerState as S;
    use ControllerStatus as C;

    const MS: u64 = 1_000_000;

    fn sm() -> StateMachine {
        StateMachine::new(StateConfig {
            healthy_before_resume_ns: 500 * MS,
            auto_resume: false,
            overrun_burst: 3,
        })
    }

    fn healthy(sm: &mut StateMachine, t: u64) {
        sm.observe_inputs(0, t);
    }

    fn tracking_at(t: u64) -> StateMachine {
        let mut m = sm();
        healthy(&mut m, t);
        assert_eq!(
            m.command(CtlCommand::Start, t),
            (CtlOutcome::Accepted, Actions { begin: true, resume: false })
        );
        m
    }

    #[test]
    fn starts_idle_and_never_tracks_by_itself() {
        let mut m = sm();
        assert_eq!(m.state(), S::Idle);
        for t in 0..100 {
            healthy(&mut m, t * 50 * MS);
            assert_eq!(m.cycle(t * 50 * MS), Actions::default());
            m.deadline(false);
        }
        assert_eq!(m.state(), S::Idle);
    }

    #[test]
    fn start_needs_healthy_inputs_and_idle() {
        let mut m = sm();
        m.observe_inputs(C::HOLD_POSE_STALE, 0);
        assert_eq!(m.command(CtlCommand::Start, 0).0, CtlOutcome::InputsUnhealthy);
        assert_eq!(m.state(), S::Idle);
        healthy(&mut m, 1);
        assert_eq!(m.command(CtlCommand::Start, 1).0, CtlOutcome::Accepted);
        assert_eq!(m.state(), S::Tracking);
        assert_eq!(m.command(CtlCommand::Start, 2).0, CtlOutcome::WrongState);
    }

    #[test]
    fn every_input_cause_puts_tracking_into_hold_and_is_reported() {
        for cause in [C::HOLD_POSE_STALE, C::HOLD_GNSS_QUALITY, C::HOLD_ROBOT_LINK, C::HOLD_IMU] {
            let mut m = tracking_at(0);
            m.observe_inputs(cause, MS);
            m.cycle(MS);
            assert_eq!(m.state(), S::Hold, "cause {cause:#x}");
            assert_eq!(m.causes(), cause);
            // the latched cause stays visible after the input recovers
            healthy(&mut m, 2 * MS);
            m.cycle(2 * MS);
            assert_eq!(m.state(), S::Hold);
            assert_eq!(m.causes(), cause);
        }
    }

    #[test]
    fn resume_needs_healthy_inputs_for_the_configured_time() {
        let mut m = tracking_at(0);
        m.observe_inputs(C::HOLD_POSE_STALE, 10 * MS);
        m.cycle(10 * MS);
        assert_eq!(m.command(CtlCommand::Resume, 10 * MS).0, CtlOutcome::InputsUnhealthy);
        healthy(&mut m, 20 * MS);
        assert_eq!(m.command(CtlCommand::Resume, 519 * MS).0, CtlOutcome::NotHealthyLongEnough);
        assert_eq!(m.healthy_for_ns(519 * MS), 499 * MS);
        healthy(&mut m, 520 * MS);
        assert_eq!(
            m.command(CtlCommand::Resume, 520 * MS),
            (CtlOutcome::Accepted, Actions { begin: false, resume: true })
        );
        assert_eq!(m.state(), S::Tracking);
        assert_eq!(m.causes(), 0);
    }

    #[test]
    fn a_glitch_restarts_the_healthy_time() {
        let mut m = tracking_at(0);
        m.observe_inputs(C::HOLD_IMU, MS);
        m.cycle(MS);
        healthy(&mut m, 2 * MS);
        m.observe_inputs(C::HOLD_IMU, 400 * MS);
        healthy(&mut m, 450 * MS);
        assert_eq!(m.command(CtlCommand::Resume, 800 * MS).0, CtlOutcome::NotHealthyLongEnough);
        assert_eq!(m.command(CtlCommand::Resume, 950 * MS).0, CtlOutcome::Accepted);
    }

    #[test]
    fn no_auto_resume_by_default() {
        let mut m = tracking_at(0);
        m.observe_inputs(C::HOLD_POSE_STALE, MS);
        m.cycle(MS);
        for t in 2..100 {
            healthy(&mut m, t * 50 * MS);
            assert_eq!(m.cycle(t * 50 * MS), Actions::default());
        }
        assert_eq!(m.state(), S::Hold);
    }

    #[test]
    fn auto_resume_after_an_input_fault_but_never_after_a_pause() {
        let cfg = StateConfig { healthy_before_resume_ns: 100 * MS, auto_resume: true, overrun_burst: 3 };
        let mut m = StateMachine::new(cfg);
        healthy(&mut m, 0);
        m.command(CtlCommand::Start, 0);
        m.observe_inputs(C::HOLD_GNSS_QUALITY, MS);
        m.cycle(MS);
        healthy(&mut m, 2 * MS);
        assert_eq!(m.cycle(50 * MS), Actions::default());
        assert_eq!(m.cycle(102 * MS), Actions { begin: false, resume: true });
        assert_eq!(m.state(), S::Tracking);
        assert_eq!(m.command(CtlCommand::Pause, 200 * MS).0, CtlOutcome::Accepted);
        assert_eq!(m.causes(), C::HOLD_OPERATOR);
        assert_eq!(m.cycle(10_000 * MS), Actions::default());
        assert_eq!(m.state(), S::Hold);
        m.force_hold(C::HOLD_RELOAD);
        assert_eq!(m.causes(), C::HOLD_OPERATOR | C::HOLD_RELOAD);
    }

    #[test]
    fn remote_holds_never_auto_resume() {
        for cause in [C::HOLD_REMOTE_PAUSE, C::HOLD_REMOTE_TAKEOVER] {
            let cfg = StateConfig { healthy_before_resume_ns: 100 * MS, auto_resume: true, overrun_burst: 3 };
            let mut m = StateMachine::new(cfg);
            healthy(&mut m, 0);
            m.command(CtlCommand::Start, 0);
            m.force_hold(cause);
            for t in 1..100 {
                healthy(&mut m, t * 50 * MS);
                assert_eq!(m.cycle(t * 50 * MS), Actions::default());
            }
            assert_eq!((m.state(), m.causes()), (S::Hold, cause));
            assert_eq!(m.command(CtlCommand::Resume, 5000 * MS).0, CtlOutcome::Accepted);
        }
    }

    #[test]
    fn pause_and_resume() {
        let mut m = tracking_at(0);
        assert_eq!(m.command(CtlCommand::Pause, MS).0, CtlOutcome::Accepted);
        assert_eq!((m.state(), m.causes()), (S::Hold, C::HOLD_OPERATOR));
        assert_eq!(m.command(CtlCommand::Resume, 600 * MS).0, CtlOutcome::Accepted);
        assert_eq!(m.state(), S::Tracking);
        let mut idle = sm();
        assert_eq!(idle.command(CtlCommand::Pause, 0).0, CtlOutcome::WrongState);
        assert_eq!(idle.command(CtlCommand::Resume, 0).0, CtlOutcome::WrongState);
    }

    #[test]
    fn stop_returns_every_state_to_idle() {
        let mut tracking = tracking_at(0);
        let mut hold = tracking_at(0);
        hold.command(CtlCommand::Pause, MS);
        let mut finished = tracking_at(0);
        finished.finish();
        assert_eq!(finished.state(), S::Finished);
        let mut fault = tracking_at(0);
        for _ in 0..3 {
            fault.deadline(true);
        }
        assert_eq!(fault.state(), S::Fault);
        for m in [&mut tracking, &mut hold, &mut finished, &mut fault] {
            assert_eq!(m.command(CtlCommand::Stop, 2 * MS).0, CtlOutcome::Accepted);
            assert_eq!(m.state(), S::Idle);
            assert_eq!(m.consecutive_misses(), 0);
        }
    }

    #[test]
    fn overrun_burst_latches_a_fault_that_only_stop_clears() {
        let mut m = tracking_at(0);
        assert!(!m.deadline(true));
        assert!(!m.deadline(true));
        assert!(!m.deadline(false), "a good cycle resets the burst");
        assert!(!m.deadline(true));
        assert!(!m.deadline(true));
        assert_eq!(m.state(), S::Tracking);
        assert!(m.deadline(true));
        assert_eq!((m.state(), m.causes()), (S::Fault, C::HOLD_OVERRUN));
        healthy(&mut m, 10_000 * MS);
        m.cycle(10_000 * MS);
        for cmd in [CtlCommand::Start, CtlCommand::Resume, CtlCommand::Pause] {
            assert_eq!(m.command(cmd, 10_000 * MS).0, CtlOutcome::WrongState);
        }
        assert_eq!(m.state(), S::Fault);
        m.command(CtlCommand::Stop, 10_000 * MS);
        assert_eq!(m.state(), S::Idle);
    }

    #[test]
    fn a_burst_in_idle_also_latches() {
        let mut m = sm();
        for _ in 0..3 {
            m.deadline(true);
        }
        assert_eq!(m.state(), S::Fault);
    }

    #[test]
    fn finish_only_from_tracking_and_start_needs_stop_first() {
        let mut m = sm();
        m.finish();
        assert_eq!(m.state(), S::Idle);
        let mut m = tracking_at(0);
        m.finish();
        assert_eq!(m.state(), S::Finished);
        assert_eq!(m.command(CtlCommand::Start, MS).0, CtlOutcome::WrongState);
        assert_eq!(m.command(CtlCommand::Pause, MS).0, CtlOutcome::WrongState);
        // an input fault does not move finished
        m.observe_inputs(C::HOLD_IMU, 2 * MS);
        m.cycle(2 * MS);
        assert_eq!(m.state(), S::Finished);
    }

    #[test]
    fn status_and_reload_change_nothing() {
        let mut m = tracking_at(0);
        let before = m;
        assert_eq!(m.command(CtlCommand::Status, MS).0, CtlOutcome::Accepted);
        assert_eq!(m.command(CtlCommand::Reload, MS).0, CtlOutcome::Accepted);
        assert_eq!(m, before);
    }

    #[test]
    fn a_standing_safety_fault_refuses_resume_and_start_until_it_clears() {
        for cause in [C::HOLD_GEOFENCE, C::HOLD_BATTERY_LOW, C::HOLD_TILT, C::HOLD_ROBOT_MODE] {
            let mut m = tracking_at(0);
            m.observe_safety(cause);
            m.force_hold(cause);
            assert_eq!((m.state(), m.causes()), (S::Hold, cause));
            healthy(&mut m, 1000 * MS);
            assert_eq!(m.command(CtlCommand::Resume, 1000 * MS).0, CtlOutcome::SafetyFault);
            m.observe_safety(0);
            assert_eq!(m.cycle(2000 * MS), Actions::default(), "latched: never by itself");
            assert_eq!(m.command(CtlCommand::Resume, 2000 * MS).0, CtlOutcome::Accepted);
            m.command(CtlCommand::Stop, 2000 * MS);
            m.observe_safety(cause);
            assert_eq!(m.command(CtlCommand::Start, 2000 * MS).0, CtlOutcome::SafetyFault);
        }
    }

    #[test]
    fn safety_holds_never_auto_resume_but_a_gnss_jump_clears_by_itself_once_settled() {
        let cfg = StateConfig { healthy_before_resume_ns: 100 * MS, auto_resume: true, overrun_burst: 3 };
        let mut m = StateMachine::new(cfg);
        healthy(&mut m, 0);
        m.command(CtlCommand::Start, 0);
        m.force_hold(C::HOLD_OFF_PATH);
        assert_eq!(m.cycle(5000 * MS), Actions::default());
        assert_eq!(m.state(), S::Hold);
        let mut m = tracking_at(0);
        m.observe_safety(C::HOLD_GNSS_JUMP);
        m.force_hold(C::HOLD_GNSS_JUMP);
        healthy(&mut m, 10 * MS);
        assert_eq!(m.cycle(1000 * MS), Actions::default(), "not settled");
        m.observe_safety(0);
        assert_eq!(m.cycle(2000 * MS), Actions { begin: false, resume: true });
        assert_eq!(m.state(), S::Tracking);
        // a jump with another latched cause waits for the operator
        m.force_hold(C::HOLD_GNSS_JUMP | C::HOLD_OPERATOR);
        assert_eq!(m.cycle(9000 * MS), Actions::default());
    }

    #[test]
    fn force_hold_only_moves_tracking_or_hold() {
        let mut m = sm();
        m.force_hold(C::HOLD_RELOAD);
        assert_eq!(m.state(), S::Idle);
        let mut m = tracking_at(0);
        m.force_hold(C::HOLD_RELOAD);
        assert_eq!((m.state(), m.causes()), (S::Hold, C::HOLD_RELOAD));
    }
}
