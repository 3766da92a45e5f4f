//! One control step of the baselines in the paper's scenario: NMPC N = 20 and N = 10 (RTI),
//! iNMPC N = 20, full SQP N = 20, LTV LQR N = 20, and OBQAC for scale.
//!
//! Each criterion benchmark times the controller inside a running closed loop: the robot starts
//! on `P_0`, 300 steps are run before timing (a warm start like that of a running loop), and
//! every timed iteration is the next step of that loop (plant step included, ~10 ns). After the
//! criterion runs, whole closed-loop runs from 3 m away are timed step by step for the tail
//! percentiles criterion's batch means do not show, with and without the steps during which
//! the thread was preempted (the VM shows scheduler stalls of several ms under load).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use obqac_core::config::ConfigFile;
use obqac_core::control::{Controller, StepInput};
use obqac_core::model::{Control, State, step};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::{Experiment, Scenario};
use obqac_core::time::FrozenClock;

/// A closed loop that can be advanced one step at a time.
struct Loop<'a> {
    exp: &'a Experiment,
    ctrl: Box<dyn Controller>,
    k: usize,
    q: State,
    u_prev: Control,
}

impl<'a> Loop<'a> {
    fn new(exp: &'a Experiment, ctrl: Box<dyn Controller>, q0: State) -> Self {
        Self { exp, ctrl, k: 0, q: q0, u_prev: Control::zeros() }
    }

    /// One controller step and one plant step; restarts from `P_0` at the end of the path.
    fn advance(&mut self) -> obqac_core::control::StepOutput {
        if self.k >= self.exp.reference.last_index {
            self.ctrl.reset();
            (self.k, self.q, self.u_prev) = (0, self.exp.reference.at(0), Control::zeros());
        }
        let reference = self.exp.reference.window(self.k, self.ctrl.preview());
        let out = self.ctrl.step(&StepInput {
            q: self.q,
            reference,
            u_prev: self.u_prev,
            clock: &FrozenClock,
            deadline: None,
        });
        self.q = step(&self.q, &out.u, self.exp.ts());
        self.u_prev = out.u;
        self.k += 1;
        out
    }
}

fn bench_one(c: &mut Criterion, exp: &Experiment, name: &str, kind: ControllerKind, horizon: usize) {
    let setup = exp.run_setup();
    let spec = exp.spec(Some(kind), Some(horizon)).unwrap();
    let mut lp = Loop::new(exp, spec.build(setup.limits, setup.ts).unwrap(), exp.reference.at(0));
    for _ in 0..300 {
        lp.advance();
    }
    c.bench_function(name, |b| b.iter(|| black_box(lp.advance())));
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

/// Involuntary context switches of this thread so far (Linux), to spot preempted steps.
fn preemptions() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/thread-self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("nonvoluntary_ctxt_switches:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Per-step percentiles over whole closed-loop runs of the paper's scenario (random 3 m starts,
/// the transient included), over all steps and over the steps that were not preempted.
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
    let k = exp.reference.last_index;
    println!("closed-loop step time, 3 paper-sim runs of {k} steps from random 3 m starts:");
    for (name, kind, n) in cases {
        let spec = exp.spec(Some(kind), Some(n)).unwrap();
        let (mut all, mut calm) = (Vec::new(), Vec::new());
        for trial in 0..3 {
            let mut rng = obqac_core::sim::run::trial_rng(1, trial);
            let q0 = obqac_core::sim::Start::Random.pose(&exp.reference, &exp.sim, &mut rng);
            let mut lp = Loop::new(&exp, spec.build(setup.limits, setup.ts).unwrap(), q0);
            for _ in 0..k {
                let before = preemptions();
                let t0 = Instant::now();
                black_box(lp.advance());
                let ns = t0.elapsed().as_nanos() as u64;
                all.push(ns);
                if before.is_some() && before == preemptions() {
                    calm.push(ns);
                }
            }
        }
        let show = |v: &mut Vec<u64>| {
            v.sort_unstable();
            let p = |q: f64| obqac_core::analysis::metrics::percentile_sorted(v, q) as f64 / 1e3;
            format!("p50 {:>7.1} us  p99 {:>7.1} us  max {:>7.1} us", p(50.0), p(99.0), p(100.0))
        };
        let n_calm = calm.len();
        println!("  {name:<9} all steps: {}", show(&mut all));
        println!("  {:<9} not preempted ({n_calm} steps): {}", "", show(&mut calm));
    }
}

criterion_group!(benches, baselines);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    closed_loop_percentiles();
}
