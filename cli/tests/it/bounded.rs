//! The bounded-error criterion as a user runs it (the real binary, fixed seeds): the shipped RL
//! agent stays bounded from the authors' near starts on the field circle, its bounded share falls
//! with the start distance and with the reference speed, the sweeps draw their figures, an agent
//! that stands still is never bounded, and the new flags refuse what they cannot run.

use std::process::{Command, Output};

use serde_json::Value;

use super::scratch::Dir;
use obqac_core::control::rl::policy::{PolicyFile, SHIPPED_NAME, SHIPPED_TEXT};

fn obqac(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_obqac")).args(args).output().expect("run obqac")
}

fn json(args: &[&str]) -> Value {
    let out = obqac(args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON")
}

/// 20 trials of `controllers` on the field circle, seed 1, plus `extra`, as JSON.
fn field_circle(controllers: &str, extra: &[&str]) -> Value {
    let base =
        ["compare", "--scenario", "field-circle", "--trials", "20", "--seed", "1", "--json", "--controllers"];
    let args: Vec<&str> = base.iter().copied().chain([controllers]).chain(extra.iter().copied()).collect();
    json(&args)
}

/// `(bounded, trials)` of controller `label` at every point of a sweep.
fn shares(rows: &Value, label: &str) -> Vec<(u64, u64)> {
    let rows = rows.as_array().expect("sweep rows");
    rows.iter()
        .map(|r| {
            let c = r["bounded"].as_array().unwrap().iter().find(|c| c[0] == label).expect("label");
            (c[1].as_u64().unwrap(), c[2].as_u64().unwrap())
        })
        .collect()
}

#[test]
fn the_shipped_agent_is_bounded_from_near_starts_on_the_field_circle() {
    let doc = field_circle("rl", &[]);
    let rl = &doc["controllers"][0];
    let s = &rl["summary"];
    assert_eq!((s["trials"].as_u64(), s["bounded_within_m"].as_f64()), (Some(20), Some(0.5)));
    let bounded = s["bounded"].as_u64().unwrap();
    assert!(bounded >= 18, "bounded on {bounded}/20 near starts, the paper's picture is >= 90 %");
    // Low but not converging: never within the reach thresholds, yet a tail error within the bound.
    assert_eq!(s["reached"], 0, "{s}");
    let tail = s["tail_pos_err_m"]["median"].as_f64().unwrap();
    assert!(tail > 0.05 && tail < 0.5, "median tail error {tail} m");
    for m in rl["metrics"].as_array().unwrap() {
        let max = m["tail_max_pos_err_m"].as_f64().unwrap();
        assert_eq!(m["bounded"].as_bool(), Some(max <= 0.5), "{m}");
    }
}

#[test]
fn the_bounded_share_falls_with_start_distance_and_with_speed_and_the_sweeps_draw() {
    let dir = Dir::new("bounded", "sweeps");
    let plot = dir.0.to_str().unwrap();
    let extra =
        ["--start-kind", "gaussian", "--start-distance", "0.15,1.5", "--speeds", "0.35,0.48", "--plot", plot];
    let doc = field_circle("rl", &extra);
    let by_distance = shares(&doc["start_distance_sweep"], "rl");
    let by_speed = shares(&doc["speed_sweep"], "rl");
    assert!(by_distance[0].0 >= 18 && by_distance[1].0 < by_distance[0].0, "{by_distance:?}");
    assert!(by_speed[0].0 >= 18 && by_speed[1].0 < by_speed[0].0, "{by_speed:?}");
    assert_eq!(doc["start_distance_sweep"][0]["start"], "gaussian");
    assert_eq!(doc["speed_sweep"][1]["speed_mps"], 0.48);
    for name in ["sweep_start_distance", "sweep_speed"] {
        for ext in ["png", "svg"] {
            let f = dir.0.join(format!("{name}.{ext}"));
            let len = std::fs::metadata(&f).map_or(0, |m| m.len());
            assert!(len > 1000, "{} missing or empty", f.display());
        }
    }
}

#[test]
fn an_agent_that_stands_still_is_never_bounded() {
    // The shipped policy with its output layer zeroed: tanh(0) = 0, so it never accelerates and
    // the robot stays where it starts while the reference leaves.
    let mut policy = PolicyFile::parse(SHIPPED_TEXT, SHIPPED_NAME).unwrap();
    policy.actor.w4.iter_mut().for_each(|w| *w = 0.0);
    policy.actor.b4 = vec![0.0];
    let dir = Dir::new("bounded", "still");
    let file = dir.file("still.toml", &policy.to_text());
    let config = dir.file("rl.toml", &format!("[rl]\npolicy = {:?}\n", file.to_str().unwrap()));
    let doc = field_circle("rl,obqac", &["--config", config.to_str().unwrap()]);
    let (still, obqac) = (&doc["controllers"][0], &doc["controllers"][1]);
    assert_eq!(still["summary"]["bounded"], 0, "{}", still["summary"]);
    assert!(still["max_abs_u"].as_array().unwrap().iter().all(|u| u == 0.0), "it moved");
    // The same starts, the same criterion: a controller that tracks passes it.
    assert_eq!(obqac["summary"]["bounded"], 20, "{}", obqac["summary"]);

    let config = config.to_str().unwrap();
    let run =
        json(&["sim", "--scenario", "field-circle", "--controller", "rl", "--config", config, "--json"]);
    assert_eq!(run["bounded"], false, "{run}");
    assert!(run["tail_pos_err_m"].as_f64().unwrap() > 0.5, "{run}");
}

#[test]
fn the_tables_show_the_criterion_and_its_flag_moves_the_bound() {
    let out = obqac(&[
        "compare",
        "--scenario",
        "field-circle",
        "--trials",
        "2",
        "--controllers",
        "obqac,rl",
        "--bounded-within",
        "0.01",
        "--markdown",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let md = String::from_utf8(out.stdout).unwrap();
    assert!(md.contains("| bounded | tail err [m] |"), "{md}");
    // Within 1 cm: the RL agent's lag fails it, OBQAC (on the path within a few steps) passes.
    assert!(md.lines().any(|l| l.starts_with("| rl |") && l.contains("| 0/2 |")), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| obqac |") && l.contains("| 2/2 |")), "{md}");
    assert!(md.contains("within 0.01 m over the last 75 %"), "{md}");

    let out = obqac(&["sim", "--scenario", "field-circle", "--controller", "rl"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.lines().any(|l| l.starts_with("bounded") && l.contains("yes")), "{text}");
}

#[test]
fn speeds_above_the_velocity_box_and_bad_bounds_are_refused() {
    let refused = |args: &[&str], expect: &[&str]| {
        let out = obqac(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        for e in expect {
            assert!(err.contains(e), "{args:?}: `{e}` not in {err}");
        }
    };
    let compare = ["compare", "--scenario", "field-circle", "--trials", "1", "--controllers", "rl"];
    let with = |extra: &[&'static str]| -> Vec<&str> { compare.iter().chain(extra).copied().collect() };
    refused(
        &with(&["--speeds", "0.35,0.6"]),
        &["--speeds 0.6", "path.speed_mps", "must be below the velocity limit 0.5 m/s"],
    );
    refused(&with(&["--speeds", "0.35,0"]), &["--speeds 0", "positive"]);
    refused(&with(&["--bounded-within", "0"]), &["--bounded-within", "(0, 100] m"]);
    refused(&["sim", "--bounded-within", "nan"], &["--bounded-within", "(0, 100] m"]);
    refused(&with(&["--start-kind", "square"]), &["--start-kind", "gaussian", "ring"]);
    refused(&with(&["--start-kind", "gaussian"]), &["--start-distance"]);
}
