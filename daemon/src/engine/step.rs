//! The controller step of one cycle, timed against the budget.

use obqac_core::control::StepInput;
use obqac_core::model::{Control, State};

use crate::prepared::Prepared;

/// What the controller step of one cycle gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Step {
    /// The step ran.
    pub stepped: bool,
    /// The controller applied its safe fallback.
    pub fallback: bool,
    /// It took longer than the budget.
    pub overrun: bool,
    /// Its duration on the loop's clock, ns (0 without a step).
    pub compute_ns: u64,
    /// The controller's output (NaN without a step).
    pub u_ctrl: [f64; 4],
    /// Its slack (NaN without a step).
    pub slack: [f64; 4],
    /// The command the step allows: on time and finite (None: hold).
    pub u: Option<Control>,
}

impl Step {
    /// No step ran this cycle.
    pub const NONE: Self = Self {
        stepped: false,
        fallback: false,
        overrun: false,
        compute_ns: 0,
        u_ctrl: [f64::NAN; 4],
        slack: [f64::NAN; 4],
        u: None,
    };
}

/// Runs the controller on the window `p.window` (filled by the caller) from pose `q`, busy-waiting
/// the injected extra compute inside the timing, so an injected overrun counts as a real one.
pub(super) fn step(p: &mut Prepared, q: State, u_prev: Control, clock: &impl Fn() -> u64) -> Step {
    let t0 = clock();
    let out = p.controller.step(&StepInput {
        q,
        reference: &p.window,
        u_prev,
        clock: &obqac_ipc::MonoClock,
        deadline: None,
    });
    let extra = p.debug_extra_ns();
    if extra > 0 {
        while clock() < t0 + extra {
            std::hint::spin_loop();
        }
    }
    let compute_ns = clock() - t0;
    let overrun = compute_ns > p.budget_ns();
    Step {
        stepped: true,
        fallback: out.fallback,
        overrun,
        compute_ns,
        u_ctrl: out.u.into(),
        slack: out.slack.into(),
        u: (!overrun && out.u.iter().all(|v| v.is_finite())).then_some(out.u),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::anchored_window;
    use obqac_ipc::ConfigFile;
    use std::cell::Cell;

    fn prepared(text: &str) -> Prepared {
        let mut p = Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap();
        anchored_window(&p.reference, None, 0, p.preview, &mut p.window);
        p
    }

    /// A clock that advances `tick` ns per reading.
    fn ticking(tick: u64) -> impl Fn() -> u64 {
        let now = Cell::new(0);
        move || {
            now.set(now.get() + tick);
            now.get()
        }
    }

    #[test]
    fn a_step_within_the_budget_allows_its_command() {
        let mut p = prepared("");
        let q = p.reference.at(0);
        let s = step(&mut p, q, Control::zeros(), &ticking(1_000));
        assert!(s.stepped && !s.overrun);
        assert_eq!(s.compute_ns, 1_000);
        assert_eq!(s.u.map(<[f64; 4]>::from), Some(s.u_ctrl));
    }

    #[test]
    fn injected_compute_counts_and_an_overrun_allows_no_command() {
        // 30 ms of extra compute against the default 25 ms budget
        let mut p = prepared("[controller]\ndebug_extra_compute_s = 0.03\n");
        let q = p.reference.at(0);
        let s = step(&mut p, q, Control::zeros(), &ticking(1_000_000));
        assert!(s.stepped && s.overrun);
        assert_eq!(s.compute_ns, 31_000_000);
        assert!(s.u.is_none() && s.u_ctrl.iter().all(|v| v.is_finite()));
        assert!(Step::NONE.u_ctrl.iter().all(|v| v.is_nan()) && !Step::NONE.stepped);
    }
}
