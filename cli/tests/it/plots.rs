//! Every figure is written as a non-trivial PNG and an SVG.

use std::path::{Path, PathBuf};

use obqac::plots::{plot_compare, plot_learning_curve, plot_run, plot_tradeoff, plot_trials};
use obqac::train::EpisodeRecord;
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

/// The tick labels of every axis in an SVG written by plotters: each axis draws its labels one
/// after the other, x labels centred on one baseline (`text-anchor="middle"`, `dy="0.76em"`) and
/// y labels right-aligned on one column (`text-anchor="end"`, `dy="0.5ex"`); a run of such texts
/// on one line is one axis (captions and axis names stand alone on theirs).
fn axis_labels(svg: &str) -> Vec<Vec<String>> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[at..].split('"').next()?.to_string())
    };
    let mut axes: Vec<Vec<String>> = Vec::new();
    let mut last: Option<(String, String)> = None;
    for chunk in svg.split("<text").skip(1) {
        let Some((tag, rest)) = chunk.split_once('>') else { continue };
        let label = rest.split("</text>").next().unwrap_or("").trim().to_string();
        let anchor = attr(tag, "text-anchor").unwrap_or_default();
        let dy = attr(tag, "dy").unwrap_or_default();
        let line = match (anchor.as_str(), dy.as_str()) {
            _ if tag.contains("transform=") => None,
            ("middle", "0.76em") => attr(tag, "y").map(|y| ("x".to_string(), y)),
            ("end", "0.5ex") => attr(tag, "x").map(|x| ("y".to_string(), x)),
            _ => None,
        };
        match (&line, &last) {
            (Some(l), Some(prev)) if l == prev => axes.last_mut().expect("run started").push(label),
            (Some(_), _) => axes.push(vec![label]),
            (None, _) => {}
        }
        last = line;
    }
    axes
}

/// Every axis of every figure labels its ticks with distinct values; the running ψ of one run
/// lies near 1e-6..1e-4 on a linear axis, where a fixed number of decimals repeats one label.
#[test]
fn every_axis_of_every_figure_has_distinct_tick_labels() {
    let exp = experiment();
    let setup = exp.run_setup();
    let (limits, ts) = (setup.limits, setup.ts);
    let mut obqac = run(&exp, ObqacGains::default());
    // Step times as a real run measures them (0.5 to 2.3 µs): a running ψ of about 1e-5..5e-5.
    for (k, r) in obqac.log.iter_mut().enumerate() {
        r.compute_ns = 500 + 300 * (k as u64 % 7);
    }
    let other = run(&exp, ObqacGains::literal_eq7());
    let make = || -> Box<dyn Controller> { Box::new(Obqac::new(ObqacGains::default(), limits, ts).unwrap()) };
    let trials = run_trials(make, &setup, &exp.sim, Start::Random, 12, 3, &|| {});
    let curve: Vec<EpisodeRecord> = (1..=300u64)
        .map(|episode| EpisodeRecord {
            episode,
            ret: -50.0 + 0.1 * episode as f64,
            success: episode % 3 == 0,
            critic_loss: 2.0 / episode as f64,
            actor_loss: 0.5,
            eval: (episode % 50 == 0).then_some((episode as f64 / 300.0, -40.0 + 0.1 * episode as f64)),
        })
        .collect();
    let dir = scratch("ticks");
    let mut files = plot_run(&dir, &obqac, &exp.reference, &limits, ts).unwrap();
    files.extend(plot_trials(&dir, &trials).unwrap());
    let runs = [("obqac".to_string(), &obqac), ("lqr".to_string(), &other)];
    let pareto = [("obqac".to_string(), 0.004, 150.0), ("nmpc-20".to_string(), 0.003, 2.0e6)];
    files.extend(plot_compare(&dir, &runs, &limits, ts, &pareto).unwrap());
    files.extend(plot_learning_curve(&dir, &curve).unwrap());
    files.extend(
        plot_tradeoff(&dir, &[(0.0042, 61.0, false), (0.0040, 58.0, true), (0.0041, 64.0, false)]).unwrap(),
    );
    let mut problems = Vec::new();
    for svg in files.iter().filter(|f| f.extension().is_some_and(|e| e == "svg")) {
        let text = std::fs::read_to_string(svg).unwrap();
        let axes = axis_labels(&text);
        assert!(axes.iter().filter(|a| a.len() > 1).count() >= 2, "{}: no axes found", svg.display());
        for labels in &axes {
            let mut seen = std::collections::BTreeSet::new();
            if labels.iter().any(|l| !seen.insert(l)) {
                problems.push(format!("{}: {labels:?}", svg.file_name().unwrap().to_string_lossy()));
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(problems.is_empty(), "axes with repeated tick labels:\n{}", problems.join("\n"));
}
