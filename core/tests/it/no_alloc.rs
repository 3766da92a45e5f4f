//! Which controllers' `step()` touches the heap after set-up: the claim the README makes, tested
//! for every controller kind. OBQAC with the closed form and the LTV LQR allocate nothing (they
//! may run in the real-time loop allocation-free); OBQAC with Clarabel allocates once per step
//! (inside Clarabel), the RL agent's actor allocates nothing, the NMPC and the iNMPC allocate in
//! their solver every step. A counting global allocator counts the allocations made by this thread
//! while a window is open (other test threads are not counted).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use obqac_core::config::ConfigFile;
use obqac_core::control::obqac::SolverChoice;
use obqac_core::control::{Controller, ControllerSpec, Obqac, ObqacGains, ObqacLaw, StepInput};
use obqac_core::model::{self, Control, State};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::{Experiment, Scenario};
use obqac_core::time::FrozenClock;

struct Counting;

thread_local! {
    static OPEN: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the allocator can be called while thread-locals are being torn down.
    let _ = OPEN.try_with(|open| {
        if open.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread while `f` runs.
fn count_allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    OPEN.with(|o| o.set(true));
    f();
    OPEN.with(|o| o.set(false));
    COUNT.with(|c| c.get())
}

/// Drives `ctrl` along the paper-sim lemniscate from 3 m away and returns the allocations made by
/// `step()` calls after a warm-up (the plant is stepped outside the counting window).
fn allocations_in_steps(solver: SolverChoice) -> u64 {
    let exp = Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default()).unwrap();
    let setup = exp.run_setup();
    let gains = ObqacGains { solver, ..ObqacGains::default() };
    allocations_in_steps_of(&exp, Box::new(Obqac::new(gains, setup.limits, setup.ts).unwrap()), 2000)
}

/// The allocations of `kind` (built from its default section) over `steps` steps.
fn allocations_of_kind(kind: ControllerKind, steps: usize) -> u64 {
    let exp = Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default()).unwrap();
    let setup = exp.run_setup();
    let ctrl = ControllerSpec::from_config(kind, &ConfigFile::default(), None)
        .unwrap()
        .build(setup.limits, setup.ts)
        .unwrap();
    allocations_in_steps_of(&exp, ctrl, steps)
}

fn allocations_in_steps_of(exp: &Experiment, mut ctrl: Box<dyn Controller>, steps: usize) -> u64 {
    let setup = exp.run_setup();
    let p0 = exp.reference.at(0);
    let mut q = State::new(p0[0] + 2.5, p0[1] + 3.0, p0[2], p0[3]);
    let mut u_prev = Control::zeros();
    let mut total = 0;
    for k in 0..steps {
        let input = StepInput {
            q,
            reference: exp.reference.window(k, ctrl.preview()),
            u_prev,
            clock: &FrozenClock,
            deadline: None,
        };
        let mut out = None;
        let n = count_allocations(|| out = Some(ctrl.step(&input)));
        let out = out.unwrap();
        if k >= 50 {
            total += n;
        }
        q = model::step(&q, &out.u, setup.ts);
        u_prev = out.u;
    }
    total
}

#[test]
fn the_counter_sees_allocations() {
    let n = count_allocations(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert_eq!(n, 1);
}

#[test]
fn obqac_step_with_the_closed_form_allocates_nothing() {
    assert_eq!(allocations_in_steps(SolverChoice::Clamp), 0);
}

#[test]
fn obqac_step_with_clarabel_allocates_once_per_step_as_documented() {
    // Measured: exactly one allocation per step, inside Clarabel's `solve()` (our wrapper reuses
    // its buffers). Most likely its internal timers: resetting the "solve" timer drops the nested
    // timer maps, which the next solve rebuilds. So the Clarabel path (only needed for a
    // non-diagonal W) is not allocation-free, and the README says so. This pins the documented
    // figure: a change either way (a Clarabel that stops allocating, or a wrapper that starts)
    // fails here and must be reflected in the README.
    let n = allocations_in_steps(SolverChoice::Clarabel);
    println!("clarabel: {n} allocations in 1950 steps ({:.1} per step)", n as f64 / 1950.0);
    assert!(
        (1..=2 * 1950).contains(&n),
        "{n} allocations in 1950 Clarabel steps (documented: about one per step)"
    );
}

#[test]
fn obqac_step_with_the_braking_law_allocates_nothing() {
    // The braking-aware law (closed form plus the intercept scan) may run in the real-time loop.
    let exp = Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default()).unwrap();
    let setup = exp.run_setup();
    let gains = ObqacGains { law: ObqacLaw::Braking, ..ObqacGains::default() };
    let ctrl = Obqac::new(gains, setup.limits, setup.ts).unwrap();
    assert_eq!(ctrl.solver_name(), "clamp");
    assert_eq!(allocations_in_steps_of(&exp, Box::new(ctrl), 2000), 0);
}

#[test]
fn the_ltv_lqr_step_allocates_nothing() {
    assert_eq!(allocations_of_kind(ControllerKind::Lqr, 600), 0);
}

#[test]
fn the_rl_step_allocates_nothing() {
    // The shipped policy's actor: fixed-size arrays, evaluated on the stack.
    assert_eq!(allocations_of_kind(ControllerKind::Rl, 600), 0);
}

#[test]
fn the_distilled_step_allocates_nothing() {
    // The network's buffers are allocated when the controller is built, never in a step.
    assert_eq!(allocations_of_kind(ControllerKind::Distilled, 600), 0);
}

#[test]
fn the_nmpc_and_inmpc_steps_allocate_as_documented() {
    // Not claimed allocation-free: the README says they allocate in their solver. This pins that
    // (a solver that stops allocating fails here, and the README and the loop test should then
    // claim it). How many per step depends on the solver's iterations, which its wall-clock
    // limit (Clarabel's time limit) cuts on a loaded machine: 73 in 100 steps was seen under load.
    for kind in [ControllerKind::Nmpc, ControllerKind::Inmpc] {
        let n = allocations_of_kind(kind, 150);
        println!("{}: {n} allocations in 100 steps", kind.name());
        assert!(n > 0, "{}: no allocation in 100 steps (documented: it allocates)", kind.name());
    }
}
