//! `obqac compare --bound` as a user runs it (the real binary): the JSON has the bound row, every
//! controller's `Xi / bound` per trial is its `Xi` over that start's bound and never below 1 (the
//! bound is warm-started from the best of them, so no controller within the limits beats it), the
//! table shows the row and the column, and without `--bound` nothing of it appears.

use std::process::Command;

use serde_json::Value;

fn obqac(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_obqac")).args(args).output().expect("run obqac")
}

/// A small comparison of both OBQAC laws on field-circle starts, plus `extra`.
fn compare(trials: &str, extra: &[&str]) -> std::process::Output {
    let run =
        ["compare", "--scenario", "field-circle", "--seed", "3", "--controllers", "obqac,obqac-braking"];
    let args: Vec<&str> =
        run.iter().copied().chain(["--trials", trials]).chain(extra.iter().copied()).collect();
    obqac(&args)
}

fn json(extra: &[&str]) -> Value {
    let out = compare("2", extra);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn the_json_has_the_bound_row_and_every_ratio_is_at_least_one() {
    const TOL: f64 = 1e-9;
    let doc = json(&["--bound", "--json"]);
    let bound = &doc["bound"];
    let trials = bound["trials"].as_array().expect("bound.trials");
    assert_eq!(trials.len(), 2);
    assert_eq!(bound["summary"]["trials"], 2);
    let bound_xi: Vec<f64> = trials.iter().map(|t| t["bound"]["Xi"].as_f64().unwrap()).collect();
    for t in trials {
        assert!(t["bound"]["Xi"].as_f64().unwrap() > 0.0, "{t}");
        assert_eq!(t["bound"]["constraint_violations"], 0, "{t}");
        assert!(t["status"].is_string() && t["warm_start"].is_string(), "{t}");
    }
    let mut best_ratio = [f64::INFINITY; 2];
    for c in doc["controllers"].as_array().unwrap() {
        let ratios = c["xi_over_bound"]["trials"].as_array().expect("xi_over_bound.trials");
        assert_eq!(ratios.len(), 2, "{}", c["label"]);
        for (i, r) in ratios.iter().enumerate() {
            let r = r.as_f64().unwrap();
            let xi = c["metrics"][i]["Xi"].as_f64().unwrap();
            assert!((r - xi / bound_xi[i]).abs() < 1e-12, "{}: trial {i}", c["label"]);
            assert!(r >= 1.0 - TOL, "{} beats the bound on trial {i}: Xi / bound = {r}", c["label"]);
            best_ratio[i] = best_ratio[i].min(r);
        }
        let s = &c["xi_over_bound"]["summary"];
        for key in ["mean", "median", "max"] {
            assert!(s[key].as_f64().unwrap() >= 1.0 - TOL, "{}: {key}", c["label"]);
        }
    }
    // The solver improved on its warm start somewhere (a bound equal to the best controller would
    // pass the checks above without solving anything).
    assert!(best_ratio.iter().any(|&r| r > 1.0 + 1e-6), "no start improved: {best_ratio:?}");
}

#[test]
fn the_table_shows_the_bound_row_and_column_and_nothing_without_the_flag() {
    let out = compare("1", &["--bound", "--markdown"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let md = String::from_utf8(out.stdout).unwrap();
    assert!(md.contains("| Xi / bound, mean / median / max |"), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| bound |") && l.ends_with("| 1 |")), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| obqac-braking |")), "{md}");

    let doc = json(&["--json"]);
    assert!(doc.get("bound").is_none(), "bound without --bound");
    assert!(doc["controllers"][0].get("xi_over_bound").is_none());
}
