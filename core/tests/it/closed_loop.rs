//! Closed-loop behaviour of OBQAC in the paper's simulated experiment.

use std::f64::consts::PI;

use obqac_core::config::ConfigFile;
use obqac_core::control::ObqacGains;
use obqac_core::control::{Controller, Obqac};
use obqac_core::sim::run::{RunSetup, Start, run_once, trial_rng};
use obqac_core::sim::{Experiment, Scenario};

fn paper_sim() -> Experiment {
    Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default()).unwrap()
}

fn run(exp: &Experiment, gains: ObqacGains, start: Start) -> obqac_core::sim::RunResult {
    let setup: RunSetup<'_> = exp.run_setup();
    let mut ctrl: Box<dyn Controller> = Box::new(Obqac::new(gains, setup.limits, setup.ts).unwrap());
    let mut rng = trial_rng(1, 0);
    let q0 = start.pose(&exp.reference, &exp.sim, &mut rng);
    run_once(ctrl.as_mut(), &setup, q0, &mut rng)
}

#[test]
fn default_law_reaches_the_path_from_every_bearing_and_heading_without_violations() {
    let exp = paper_sim();
    for b in 0..8 {
        for h in 0..4 {
            let start = Start::Fixed {
                distance: 3.0,
                bearing: b as f64 * PI / 4.0,
                dheading: -PI + h as f64 * PI / 2.0,
            };
            let r = run(&exp, ObqacGains::default(), start);
            let m = &r.metrics;
            let reach = m
                .reach_step
                .unwrap_or_else(|| panic!("never reached from {start:?}: final err {}", m.final_pos_err_m));
            assert!(reach < 1000, "reach {reach} from {start:?}");
            assert_eq!(m.constraint_violations, 0, "violations from {start:?}");
            assert!(m.max_pos_err_after_reach_m < 0.05);
            assert_eq!(m.k, exp.reference.last_index);
        }
    }
}

#[test]
fn literal_eq7_does_not_converge_under_the_paper_limits() {
    let exp = paper_sim();
    let start = Start::Fixed { distance: 3.0, bearing: 0.0, dheading: PI };
    let literal = run(&exp, ObqacGains::literal_eq7(), start);
    let default = run(&exp, ObqacGains::default(), start);
    assert_eq!(literal.metrics.reach_step, None);
    assert!(literal.metrics.final_pos_err_m > 0.5, "literal final err {}", literal.metrics.final_pos_err_m);
    assert!(default.metrics.final_pos_err_m < 0.05);
    assert!(literal.metrics.xi > 3.0 * default.metrics.xi);
}
