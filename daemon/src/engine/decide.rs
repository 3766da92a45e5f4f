//! The verdict of one cycle after its step: the deadline rule, what is published, and the end of
//! the path.

use obqac_core::model::Control;
use obqac_ipc::ControllerState;

use super::step::Step;
use crate::state_machine::StateMachine;

/// Commands below this magnitude on every axis count as "at rest" for the end of the path.
pub const AT_REST: f64 = 1e-3;

/// What one cycle publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Verdict {
    /// The cycle woke too late or overran its budget: it publishes hold and counts towards the burst.
    pub missed: bool,
    /// The command to publish (None: hold).
    pub u: Option<Control>,
}

impl Verdict {
    /// The published velocities (zeros for hold).
    pub fn command(&self) -> Control {
        self.u.unwrap_or_else(Control::zeros)
    }
}

/// Applies the deadline rule to `sm` and decides the command: only a cycle still tracking after
/// the verdict publishes the step's command. `tracking` is the state before the step, `past_end`
/// whether the reference index has gone past the path's last reference; at rest there, the path
/// is finished.
pub(super) fn decide(
    sm: &mut StateMachine,
    tracking: bool,
    late: bool,
    past_end: bool,
    step: &Step,
) -> Verdict {
    let missed = late || step.overrun;
    sm.deadline(missed);
    let still_tracking = sm.state() == ControllerState::Tracking;
    let verdict = Verdict { missed, u: step.u.filter(|_| still_tracking) };
    if tracking && still_tracking && past_end && verdict.command().iter().all(|v| v.abs() < AT_REST) {
        sm.finish();
    }
    verdict
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state_machine::StateConfig;
    use obqac_ipc::CtlCommand;

    fn tracking() -> StateMachine {
        let mut sm = StateMachine::new(StateConfig {
            healthy_before_resume_ns: 0,
            auto_resume: false,
            overrun_burst: 2,
        });
        sm.observe_inputs(0, 0);
        sm.command(CtlCommand::Start, 0);
        assert_eq!(sm.state(), ControllerState::Tracking);
        sm
    }

    fn stepped(u: [f64; 4]) -> Step {
        Step { stepped: true, u: Some(Control::from(u)), ..Step::NONE }
    }

    #[test]
    fn an_on_time_step_publishes_its_command() {
        let mut sm = tracking();
        let v = decide(&mut sm, true, false, false, &stepped([0.1, 0.2, 0.0, 0.0]));
        assert_eq!(v, Verdict { missed: false, u: Some(Control::from([0.1, 0.2, 0.0, 0.0])) });
        assert_eq!(sm.state(), ControllerState::Tracking);
    }

    #[test]
    fn a_late_or_overrunning_cycle_holds_and_a_burst_faults() {
        let mut sm = tracking();
        let v = decide(&mut sm, true, true, false, &Step::NONE);
        assert_eq!(v, Verdict { missed: true, u: None });
        assert_eq!(v.command(), Control::zeros());
        let overrun = Step { overrun: true, u: None, ..stepped([0.0; 4]) };
        assert!(decide(&mut sm, true, false, false, &overrun).missed);
        assert_eq!(sm.state(), ControllerState::Fault);
        // a step's command is never published outside tracking
        assert_eq!(decide(&mut sm, false, false, false, &stepped([0.1; 4])).u, None);
    }

    #[test]
    fn the_path_finishes_past_its_end_at_rest_only() {
        let mut sm = tracking();
        decide(&mut sm, true, false, true, &stepped([0.1, 0.0, 0.0, 0.0]));
        assert_eq!(sm.state(), ControllerState::Tracking, "still moving");
        decide(&mut sm, true, false, false, &stepped([0.0; 4]));
        assert_eq!(sm.state(), ControllerState::Tracking, "not past the end");
        decide(&mut sm, true, false, true, &stepped([1e-4, 0.0, 0.0, 0.0]));
        assert_eq!(sm.state(), ControllerState::Finished);
    }
}
