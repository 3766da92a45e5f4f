//! Path-tracking controllers behind one interface: from the measured pose, a preview of the
//! reference and the previously applied command to the next command.

#![forbid(unsafe_code)]

pub mod distilled;
pub mod factory;
pub mod limits;
pub mod lqr;
pub mod mpc;
pub mod obqac;
pub mod obqac_braking;
pub mod qp;
pub mod rl;

use std::time::Duration;

use crate::model::{Control, State};
use crate::time::Clock;

pub use factory::{BuildError, ControllerSpec};
pub use limits::{Bounds, Limits, Violations};
pub use obqac::{Obqac, ObqacGains, ObqacLaw};

/// What a controller sees at step k.
#[derive(Clone, Copy)]
pub struct StepInput<'a> {
    /// Measured pose `q_k`.
    pub q: State,
    /// Reference preview: `reference[0] = P_k`, `reference[1] = P_{k+1}`, ... as far as the
    /// controller's [`Controller::preview`] asks (the caller repeats the last point at the end of
    /// a path). Headings are continuous; controllers wrap the differences.
    pub reference: &'a [State],
    /// The command applied at step k-1 (zeros at start).
    pub u_prev: Control,
    /// The caller's clock: a controller that bounds its own compute time (the NMPC's
    /// `time_budget_s`) measures it on this clock, never on the system's.
    pub clock: &'a dyn Clock,
    /// The latest instant on `clock` the step may run to, if the caller has one; the NMPC stops
    /// at the earlier of this and its own cap.
    pub deadline: Option<Duration>,
}

/// What a controller returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// The command to apply.
    pub u: Control,
    /// The controller's unconstrained wish minus what it got (zeros where not meaningful).
    pub slack: Control,
    /// Iterations of the inner solver (0 for closed forms).
    pub iterations: u32,
    /// True when the controller's own method failed and it applied its safe fallback.
    pub fallback: bool,
}

/// A path-tracking controller. `step` must not allocate for the closed-form controllers and must
/// never panic on finite input.
pub trait Controller: Send {
    /// Short name used in reports (`obqac`, `nmpc-20`, ...).
    fn name(&self) -> String;
    /// Number of future references needed: `reference` must hold at least `preview() + 1` poses.
    fn preview(&self) -> usize;
    /// Clears internal memory (integrators, warm starts) before a new run.
    fn reset(&mut self);
    /// Computes the command of step k.
    fn step(&mut self, input: &StepInput<'_>) -> StepOutput;
}
