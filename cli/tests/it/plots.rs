//! Every figure is written as a non-trivial PNG and an SVG.

use std::path::{Path, PathBuf};

use obqac::plots::{plot_compare, plot_run, plot_trials};
use obqac::trials::run_trials;
use obqac_core::control::{Controller, Obqac, ObqacGains};
use obqac_core::sim::run::{RunSetup, Start, run_once, trial_rng};
use obqac_core::sim::{Experiment, RunResult, Scenario};
use obqac_ipc::ConfigFile;

/// The paper's scenario shortened to one lap.
fn experiment() -> Experiment {
    let user = ConfigFile::parse("[path]\nlaps = 1\n", "test").unwrap();
    Experiment::new(Some(Scenario::PaperSim), &user).unwrap()
}

fn run(exp: &Experiment, gains: ObqacGains) -> RunResult {
    let setup: RunSetup<'_> = exp.run_setup();
    let mut ctrl = Obqac::new(gains, setup.limits, setup.ts).unwrap();
    let start = Start::Fixed { distance: 3.0, bearing: 2.0, dheading: 2.5 };
    let mut rng = trial_rng(7, 0);
    let q0 = start.pose(&exp.reference, &exp.sim, &mut rng);
    run_once(&mut ctrl, &setup, q0, &mut rng)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("obqac-plots-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn check(files: &[PathBuf], names: &[&str], dir: &Path) {
    for name in names {
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{name}.{ext}"));
            assert!(files.contains(&path), "{} not returned", path.display());
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if ext == "png" {
                assert!(bytes.len() > 5_000, "{} is only {} bytes", path.display(), bytes.len());
                assert_eq!(&bytes[1..4], b"PNG");
            } else {
                assert!(String::from_utf8_lossy(&bytes).contains("<svg"), "{} is not SVG", path.display());
            }
        }
    }
    assert_eq!(files.len(), 2 * names.len());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn run_trials_and_compare_figures_are_written() {
    let exp = experiment();
    let setup = exp.run_setup();
    let limits = setup.limits;
    let ts = setup.ts;

    let obqac = run(&exp, ObqacGains::default());
    let dir = scratch("run");
    let files = plot_run(&dir, &obqac, &exp.reference, &limits, ts).unwrap();
    check(&files, &["xy", "metrics", "profiles"], &dir);

    let make = || -> Box<dyn Controller> { Box::new(Obqac::new(ObqacGains::default(), limits, ts).unwrap()) };
    let trials = run_trials(make, &setup, &exp.sim, Start::Random, 12, 3, &|| {});
    let dir = scratch("trials");
    let files = plot_trials(&dir, &trials).unwrap();
    check(&files, &["trials"], &dir);

    // A second controller stands in for the LQR: the literal eq. 7 law, named "lqr" here.
    let other = run(&exp, ObqacGains::literal_eq7());
    let runs = [("obqac".to_string(), &obqac), ("lqr".to_string(), &other)];
    let pareto = [("obqac".to_string(), 0.004, 150.0), ("nmpc-20".to_string(), 0.003, 2.0e6)];
    let dir = scratch("compare");
    let files = plot_compare(&dir, &runs, &limits, ts, &pareto).unwrap();
    check(&files, &["compare_metrics", "compare_profiles", "pareto"], &dir);
}

#[test]
fn an_empty_run_is_an_error_not_a_panic() {
    let exp = experiment();
    let mut r = run(&exp, ObqacGains::default());
    r.log.clear();
    let dir = scratch("empty");
    assert!(plot_run(&dir, &r, &exp.reference, &exp.run_setup().limits, 0.05).is_err());
    assert!(plot_trials(&dir, &[]).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}
