//! The whole-run bound (`obqac bound`): on the same start it is never above any controller's Xi
//! (here warm-started from the authors' OBQAC only, so beating the NMPC and the braking law is
//! the solver's doing), and its trajectory satisfies every constraint and the model.

use obqac_core::analysis::bound::{self, BoundParams};
use obqac_core::analysis::metrics::VIOLATION_TOL;
use obqac_core::config::ConfigFile;
use obqac_core::control::{ControllerSpec, ObqacLaw};
use obqac_core::model::{self, Control, State};
use obqac_core::setup::ControllerKind;
use obqac_core::sim::run::{RunResult, Start, run_trial};
use obqac_core::sim::{Experiment, Scenario};

fn run(exp: &Experiment, spec: &ControllerSpec, start: Start) -> RunResult {
    let setup = exp.run_setup();
    let make = || spec.build(setup.limits, setup.ts).unwrap();
    run_trial(&make, &setup, &exp.sim, start, 7, 0)
}

#[test]
fn the_bound_is_below_every_controller_and_feasible() {
    // A field circle from 1.5 m off P_0, heading off by 2 rad: a real approach, then tracking.
    let exp = Experiment::new(Some(Scenario::FieldCircle), &ConfigFile::default()).unwrap();
    let start = Start::Fixed { distance: 1.5, bearing: 2.5, dheading: 2.0 };
    let authors = exp.spec(Some(ControllerKind::Obqac), None).unwrap();
    let ControllerSpec::Obqac(mut g) = authors.clone() else { panic!("obqac spec") };
    g.law = ObqacLaw::Braking;
    let braking = ControllerSpec::Obqac(g);
    let nmpc = exp.spec(Some(ControllerKind::Nmpc), Some(20)).unwrap();
    let runs: Vec<RunResult> = [&authors, &braking, &nmpc].iter().map(|s| run(&exp, s, start)).collect();

    let setup = exp.run_setup();
    let warm: Vec<Control> = runs[0].log.iter().map(|r| Control::from(r.u)).collect();
    let b =
        bound::solve(setup.reference, runs[0].start, setup.limits, setup.ts, &warm, &BoundParams::default())
            .unwrap();
    println!(
        "bound Xi {:.6} ({:?}, {} SQP iterations); authors {:.6}, braking {:.6}, nmpc-20 {:.6}",
        b.metrics.xi, b.status, b.sqp_iterations, runs[0].metrics.xi, runs[1].metrics.xi, runs[2].metrics.xi
    );
    assert!(b.sqp_iterations >= 1, "the SQP accepted no iterate: {:?}", b.status);
    for r in &runs {
        assert!(
            b.metrics.xi <= r.metrics.xi,
            "bound {} above {} {}",
            b.metrics.xi,
            r.controller,
            r.metrics.xi
        );
    }
    assert!(b.metrics.xi < runs[0].metrics.xi, "no improvement over the warm start");

    // Feasibility, counted again here from the commands: velocity box, rate box from u = 0, and
    // the logged poses are eq. 1 rolled out from the start.
    assert_eq!(b.commands.len(), runs[0].log.len());
    assert_eq!(b.metrics.constraint_violations, 0);
    let mut prev = Control::zeros();
    let mut q: State = runs[0].start;
    for (u, rec) in b.commands.iter().zip(&b.log) {
        let v = setup.limits.violations(u, &prev, setup.ts, VIOLATION_TOL);
        assert_eq!(v.velocity + v.rate, 0, "u {u:?} after {prev:?}");
        q = model::step(&q, u, setup.ts);
        assert!((State::from(rec.q) - q).norm() < 1e-12);
        prev = *u;
    }
}
