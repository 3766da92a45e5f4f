//! Cost of the paper's simulated experiment with 100 Monte Carlo trials of OBQAC, run in parallel
//! as `obqac sim --trials 100` runs them.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use obqac::trials::run_trials;
use obqac_core::config::ConfigFile;
use obqac_core::control::{Controller, Obqac, ObqacGains};
use obqac_core::sim::run::Start;
use obqac_core::sim::{Experiment, Scenario};

fn bench_trials(c: &mut Criterion) {
    let exp = Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default())
        .expect("the paper-sim scenario is valid");
    let setup = exp.run_setup().with_clock(&obqac_ipc::MonoClock);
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

criterion_group!(benches, bench_trials);
criterion_main!(benches);
