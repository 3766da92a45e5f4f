//! One control step of the baselines, in the steady state of the paper's scenario: NMPC N = 20
//! and N = 10 (RTI), iNMPC N = 20, full SQP N = 20, LTV LQR N = 20, and OBQAC for scale.
//!
//! Each benchmark first drives the controller along the path for a few hundred steps (so that
//! the warm start is that of a running loop), then times steps at a fixed window of states taken
//! from that run, cycling through them.

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use obqac::config::ControllerKind;
use obqac::control::{Controller, StepInput};
use obqac::model::{Control, State, step};
use obqac::sim::{Experiment, Scenario};
use obqac_ipc::ConfigFile;

/// States and previous commands of a closed-loop run from `P_0` (steps `k0..k0 + n`).
fn trajectory(
    exp: &Experiment,
    ctrl: &mut dyn Controller,
    k0: usize,
    n: usize,
) -> Vec<(usize, State, Control)> {
    let ts = exp.ts();
    let (mut q, mut u_prev) = (exp.reference.at(0), Control::zeros());
    let mut out = Vec::with_capacity(n);
    for k in 0..k0 + n {
        if k >= k0 {
            out.push((k, q, u_prev));
        }
        let o = ctrl.step(&StepInput { q, reference: exp.reference.window(k, ctrl.preview()), u_prev });
        q = step(&q, &o.u, ts);
        u_prev = o.u;
    }
    out
}

fn bench_one(c: &mut Criterion, exp: &Experiment, name: &str, kind: ControllerKind, horizon: usize) {
    let setup = exp.run_setup();
    let spec = exp.spec(Some(kind), Some(horizon)).unwrap();
    let mut ctrl = spec.build(setup.limits, setup.ts).unwrap();
    let states = trajectory(exp, ctrl.as_mut(), 300, 200);
    let mut i = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (k, q, u_prev) = states[i % states.len()];
            i += 1;
            let input = StepInput { q, reference: exp.reference.window(k, ctrl.preview()), u_prev };
            black_box(ctrl.step(black_box(&input)))
        })
    });
}

fn baselines(c: &mut Criterion) {
    let user =
        ConfigFile::parse("[nmpc]\ntime_budget_s = 1.0\n[inmpc]\ntime_budget_s = 1.0\n", "bench").unwrap();
    let exp = Experiment::new(Some(Scenario::PaperSim), &user).unwrap();
    bench_one(c, &exp, "nmpc_rti_n20_step", ControllerKind::Nmpc, 20);
    bench_one(c, &exp, "nmpc_rti_n10_step", ControllerKind::Nmpc, 10);
    bench_one(c, &exp, "inmpc_rti_n20_step", ControllerKind::Inmpc, 20);
    bench_one(c, &exp, "lqr_n20_step", ControllerKind::Lqr, 20);
    bench_one(c, &exp, "obqac_step", ControllerKind::Obqac, 1);
    let sqp = ConfigFile::parse("[nmpc]\nscheme = \"sqp\"\ntime_budget_s = 1.0\n", "bench").unwrap();
    let exp = Experiment::new(Some(Scenario::PaperSim), &sqp).unwrap();
    bench_one(c, &exp, "nmpc_sqp_n20_step", ControllerKind::Nmpc, 20);
}

/// Per-step percentiles over whole closed-loop runs of the paper's scenario (3 m start, the
/// transient included), which criterion's batch means do not show.
fn closed_loop_percentiles() {
    let user =
        ConfigFile::parse("[nmpc]\ntime_budget_s = 1.0\n[inmpc]\ntime_budget_s = 1.0\n", "bench").unwrap();
    let exp = Experiment::new(Some(Scenario::PaperSim), &user).unwrap();
    let setup = exp.run_setup();
    let cases = [
        ("nmpc-20", ControllerKind::Nmpc, 20),
        ("nmpc-10", ControllerKind::Nmpc, 10),
        ("inmpc-20", ControllerKind::Inmpc, 20),
        ("lqr", ControllerKind::Lqr, 20),
        ("obqac", ControllerKind::Obqac, 1),
    ];
    println!("closed-loop step time over 3 paper-sim runs (2141 steps each, from 3 m):");
    for (name, kind, n) in cases {
        let spec = exp.spec(Some(kind), Some(n)).unwrap();
        let mut times = Vec::new();
        for trial in 0..3 {
            let mut ctrl = spec.build(setup.limits, setup.ts).unwrap();
            let mut rng = obqac::sim::run::trial_rng(1, trial);
            let q0 = obqac::sim::Start::Random.pose(&exp.reference, &exp.sim, &mut rng);
            let r = obqac::sim::run_once(ctrl.as_mut(), &setup, q0, &mut rng);
            times.extend(r.log.iter().map(|s| s.compute_ns));
        }
        times.sort_unstable();
        let p = |q: f64| obqac::analysis::metrics::percentile_sorted(&times, q) as f64 / 1e3;
        println!("  {name:<9} p50 {:>8.1} us  p99 {:>8.1} us  max {:>8.1} us", p(50.0), p(99.0), p(100.0));
    }
}

criterion_group!(benches, baselines);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    closed_loop_percentiles();
}
