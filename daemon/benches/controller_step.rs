//! Cost of one OBQAC step (closed form and Clarabel) on realistic inputs, and of the paper's
//! simulated experiment with 100 Monte Carlo trials.
//!
//! The step inputs are recorded from a closed-loop paper-sim run started 3 m from the lemniscate,
//! so they cover the saturated approach and steady tracking; each iteration takes the next one.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use obqac::control::obqac::SolverChoice;
use obqac::control::{Controller, Obqac, ObqacGains, StepInput};
use obqac::model::{self, Control, State};
use obqac::sim::run::{Start, run_trials};
use obqac::sim::{Experiment, Scenario};
use obqac_ipc::ConfigFile;

fn paper_sim() -> Experiment {
    Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default())
        .expect("the paper-sim scenario is valid")
}

fn controller(exp: &Experiment, solver: SolverChoice) -> Obqac {
    let setup = exp.run_setup();
    Obqac::new(ObqacGains { solver, ..ObqacGains::default() }, setup.limits, setup.ts).expect("default gains")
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
        let u = ctrl.step(&StepInput { q, reference: exp.reference.window(k, 1), u_prev }).u;
        q = model::step(&q, &u, ts);
        u_prev = u;
    }
    out
}

fn bench_step(c: &mut Criterion) {
    let exp = paper_sim();
    let inputs = recorded_inputs(&exp);
    let mut group = c.benchmark_group("obqac_step");
    for (name, solver) in [("closed_form", SolverChoice::Clamp), ("clarabel", SolverChoice::Clarabel)] {
        let mut ctrl = controller(&exp, solver);
        let mut i = 0;
        group.bench_function(name, |b| {
            b.iter(|| {
                let (k, q, u_prev) = inputs[i];
                i = (i + 1) % inputs.len();
                let input = StepInput { q, reference: exp.reference.window(k, 1), u_prev };
                black_box(ctrl.step(black_box(&input)))
            })
        });
    }
    group.finish();
}

fn bench_trials(c: &mut Criterion) {
    let exp = paper_sim();
    let setup = exp.run_setup();
    let (limits, ts) = (setup.limits, setup.ts);
    let make = || -> Box<dyn Controller> {
        Box::new(Obqac::new(ObqacGains::default(), limits, ts).expect("default gains"))
    };
    let mut group = c.benchmark_group("paper_sim");
    group.sample_size(10);
    group.bench_function("paper_sim_100_trials", |b| {
        b.iter(|| black_box(run_trials(make, &setup, &exp.sim, Start::Random, 100, 1, &|| {})))
    });
    group.finish();
}

criterion_group!(benches, bench_step, bench_trials);
criterion_main!(benches);
