//! The braking-aware law against the authors' law on paper-sim, start by start: on the 100
//! random starts of seed 1 (the ones `obqac compare --scenario paper-sim --trials 100 --seed 1`
//! runs) and on 24 deterministic starts 3 m away (bearings
//! 0..315 degrees by 45, heading offsets 0, 90 and 180 degrees), its Xi is lower on every start,
//! its reach-step median is at most 220 and it never leaves the velocity or rate box.

use obqac_core::analysis::metrics::Metrics;
use obqac_core::analysis::summary::Stat;
use obqac_core::config::ConfigFile;
use obqac_core::control::{Controller, ControllerSpec, ObqacGains, ObqacLaw};
use obqac_core::sim::run::{Start, run_trial};
use obqac_core::sim::{Experiment, Scenario};

fn paper_sim() -> Experiment {
    Experiment::new(Some(Scenario::PaperSim), &ConfigFile::default()).unwrap()
}

/// The metrics of both laws (default parameters) on the same start.
fn both(exp: &Experiment, start: Start, seed: u64, i: usize) -> (Metrics, Metrics) {
    let setup = exp.run_setup();
    let run = |law| {
        let spec = ControllerSpec::Obqac(ObqacGains { law, ..ObqacGains::default() });
        let make = || -> Box<dyn Controller> { spec.build(setup.limits, setup.ts).unwrap() };
        run_trial(&make, &setup, &exp.sim, start, seed, i).metrics
    };
    (run(ObqacLaw::Authors), run(ObqacLaw::Braking))
}

fn fixed_starts() -> Vec<Start> {
    let mut out = Vec::new();
    for b in (0..360).step_by(45) {
        for h in [0.0f64, 90.0, 180.0] {
            out.push(Start::Fixed {
                distance: 3.0,
                bearing: (b as f64).to_radians(),
                dheading: h.to_radians(),
            });
        }
    }
    out
}

#[test]
fn the_braking_law_has_a_lower_xi_than_the_authors_law_on_every_start() {
    let exp = paper_sim();
    let mut runs: Vec<(String, Metrics, Metrics)> = (0..100)
        .map(|i| {
            let (a, b) = both(&exp, Start::Random, 1, i);
            (format!("seed 1 trial {i}"), a, b)
        })
        .collect();
    for s in fixed_starts() {
        let (a, b) = both(&exp, s, 1, 0);
        runs.push((format!("{s:?}"), a, b));
    }
    assert_eq!(runs.len(), 124);
    for (name, a, b) in &runs {
        assert!(b.xi < a.xi, "{name}: braking Xi {} >= authors' {}", b.xi, a.xi);
        assert_eq!(b.constraint_violations, 0, "{name}");
        assert!(b.reach_step.is_some(), "{name}: the braking law never reached");
    }
    // The reach-step median over the seed-1 starts, as `obqac compare` reports it (a lower mean
    // Xi follows from the per-start check above).
    let braking: Vec<&Metrics> = runs[..100].iter().map(|(_, _, b)| b).collect();
    let median = Stat::of(braking.iter().filter_map(|m| m.reach_step).map(|s| s as f64)).unwrap().median;
    assert!(median <= 220.0, "reach-step median {median}");
}
