//! Cost of one OBQAC step (closed form, Clarabel, and the braking-aware law with and without the
//! intercept scan), of one RL-agent step (the shipped policy's actor, both axes) and of one
//! distilled-law step (the shipped policy's network) on realistic
//! inputs (the paper's simulated
//! experiment with 100 Monte Carlo trials is `cargo bench -p obqac --bench trials`).
//!
//! The step inputs are recorded from a closed-loop paper-sim run started 3 m from the lemniscate,
//! so they cover the saturated approach and steady tracking; each iteration takes the next one.

use std::hint::black_box;

use criterion::{Bencher, Criterion, criterion_group, criterion_main};
use obqac_core::config::ConfigFile;
use obqac_core::control::obqac::SolverChoice;
use obqac_core::control::obqac_braking::BrakingParams;
use obqac_core::control::{Controller, Obqac, ObqacGains, ObqacLaw, StepInput};
use obqac_core::model::{self, Control, State};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::{Experiment, Scenario};
use obqac_core::time::FrozenClock;

fn paper_sim() -> Experiment {
    Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default())
        .expect("the paper-sim scenario is valid")
}

fn controller(exp: &Experiment, solver: SolverChoice) -> Obqac {
    with_gains(exp, ObqacGains { solver, ..ObqacGains::default() })
}

fn with_gains(exp: &Experiment, gains: ObqacGains) -> Obqac {
    let setup = exp.run_setup();
    Obqac::new(gains, setup.limits, setup.ts).expect("default gains")
}

/// The braking law with the default parameters and with a 60-step intercept scan.
fn braking(exp: &Experiment, intercept_steps: usize) -> Obqac {
    let braking = BrakingParams { intercept_steps, ..BrakingParams::default() };
    with_gains(exp, ObqacGains { law: ObqacLaw::Braking, braking, ..ObqacGains::default() })
}

/// `(k, q_k, u_{k-1})` along one closed-loop run.
fn recorded_inputs(exp: &Experiment) -> Vec<(usize, State, Control)> {
    let mut ctrl = controller(exp, SolverChoice::Clamp);
    let ts = exp.ts();
    let p0 = exp.reference.at(0);
    let mut q = State::new(p0[0] + 2.0, p0[1] + 3.0 * 2.2f64.cos(), p0[2] + 3.0 * 2.2f64.sin(), p0[3]);
    let mut u_prev = Control::zeros();
    let mut out = Vec::with_capacity(exp.reference.last_index);
    for k in 0..exp.reference.last_index {
        out.push((k, q, u_prev));
        let u = ctrl
            .step(&StepInput {
                q,
                reference: exp.reference.window(k, 1),
                u_prev,
                clock: &FrozenClock,
                deadline: None,
            })
            .u;
        q = model::step(&q, &u, ts);
        u_prev = u;
    }
    out
}

/// Steps `ctrl` on the recorded inputs, the next one each iteration (`i` carries on across
/// criterion's samples, so every input is used alike).
fn step_through(
    b: &mut Bencher,
    ctrl: &mut dyn Controller,
    exp: &Experiment,
    inputs: &[(usize, State, Control)],
    i: &mut usize,
) {
    let preview = ctrl.preview();
    b.iter(|| {
        let (k, q, u_prev) = inputs[*i];
        *i = (*i + 1) % inputs.len();
        let input = StepInput {
            q,
            reference: exp.reference.window(k, preview),
            u_prev,
            clock: &FrozenClock,
            deadline: None,
        };
        black_box(ctrl.step(black_box(&input)))
    })
}

fn bench_step(c: &mut Criterion) {
    let exp = paper_sim();
    let inputs = recorded_inputs(&exp);
    let mut group = c.benchmark_group("obqac_step");
    let controllers = [
        ("closed_form", controller(&exp, SolverChoice::Clamp)),
        ("clarabel", controller(&exp, SolverChoice::Clarabel)),
        ("braking", braking(&exp, 0)),
        ("braking_intercept_60", braking(&exp, 60)),
    ];
    for (name, mut ctrl) in controllers {
        let mut i = 0;
        group.bench_function(name, |b| step_through(b, &mut ctrl, &exp, &inputs, &mut i));
    }
    group.finish();
    // The RL agent (target: median <= 2 us) on the same inputs.
    let spec = exp.spec(Some(ControllerKind::Rl), None).expect("the shipped policy loads");
    let setup = exp.run_setup();
    let mut ctrl = spec.build(setup.limits, setup.ts).expect("the RL agent builds");
    let mut i = 0;
    c.bench_function("rl_step", |b| step_through(b, ctrl.as_mut(), &exp, &inputs, &mut i));
    // The distilled law (target: median <= 2 us): features over its preview and one network pass.
    let spec = exp.spec(Some(ControllerKind::Distilled), None).expect("the shipped policy loads");
    let mut ctrl = spec.build(setup.limits, setup.ts).expect("the distilled law builds");
    let mut i = 0;
    c.bench_function("distilled_step", |b| step_through(b, ctrl.as_mut(), &exp, &inputs, &mut i));
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
