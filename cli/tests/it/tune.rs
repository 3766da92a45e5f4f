//! `obqac tune` as a user runs it (the real binary): the same arguments give the same result
//! byte for byte, the result is a valid `[obqac]` snippet with no constraint violation, and bad
//! input exits 2 with a message naming it.

use std::process::Command;

fn obqac(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_obqac")).args(args).output().expect("run obqac")
}

const ARGS: &[&str] = &[
    "tune",
    "--scenario",
    "field-circle",
    "--law",
    "braking",
    "--trials",
    "3",
    "--seed",
    "5",
    "--rounds",
    "1",
    "--json",
];

#[test]
fn tune_is_reproducible_for_a_seed() {
    let a = obqac(ARGS);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let b = obqac(ARGS);
    assert_eq!(a.stdout, b.stdout, "two runs with the same seed differ");
    let doc: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let best = &doc["best"];
    assert_eq!(best["violations"], 0);
    assert!(doc["candidates"].as_array().unwrap().len() > 1);
    // Another seed draws other starts.
    let mut other: Vec<&str> = ARGS.to_vec();
    other[8] = "6";
    assert_ne!(obqac(&other).stdout, a.stdout);
}

/// The best candidate's figures are what `obqac sim` measures with its parameters on the same
/// starts: the search reports the runs it made, not a figure of another candidate.
#[test]
fn the_best_candidate_is_what_sim_measures_with_its_parameters() {
    let a = obqac(ARGS);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let best = &doc["best"];
    let mut snippet = String::from("[obqac]\nlaw = \"braking\"\n");
    for key in [
        "brake_gain_pos",
        "brake_gain_heading",
        "brake_accel_fraction",
        "intercept_steps",
        "intercept_speed_fraction",
        "brake_near_m",
    ] {
        snippet += &format!("{key} = {}\n", best[key]);
    }
    let dir = std::env::temp_dir().join(format!("obqac_tune_best_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("best.toml");
    std::fs::write(&file, &snippet).unwrap();
    let sim = obqac(&[
        "sim",
        "--scenario",
        "field-circle",
        "--config",
        file.to_str().unwrap(),
        "--trials",
        "3",
        "--seed",
        "5",
        "--json",
    ]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(sim.status.success(), "{snippet}\n{}", String::from_utf8_lossy(&sim.stderr));
    let runs: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    let xi: Vec<f64> = runs["trials"].as_array().unwrap().iter().map(|t| t["Xi"].as_f64().unwrap()).collect();
    assert_eq!(xi.len(), 3);
    let mean = xi.iter().sum::<f64>() / 3.0;
    let reported = best["Xi"].as_f64().unwrap();
    assert!(
        (mean - reported).abs() <= 1e-12 * reported.abs().max(1.0),
        "sim {mean} vs tune's best {reported}"
    );
}

#[test]
fn the_snippet_is_a_valid_obqac_section() {
    let out = obqac(&ARGS[..ARGS.len() - 1]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let start = text.find("[obqac]").expect("snippet");
    let end = text[start..].find("\n\n").map_or(text.len(), |e| start + e);
    let dir = std::env::temp_dir().join(format!("obqac_tune_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("tuned.toml");
    std::fs::write(&file, &text[start..end]).unwrap();
    let check = obqac(&["config", "check", file.to_str().unwrap()]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(check.status.success(), "{}\n{}", &text[start..end], String::from_utf8_lossy(&check.stderr));
}

#[test]
fn bad_input_exits_2_naming_it() {
    let dir = std::env::temp_dir().join(format!("obqac_tune_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[obqac]\nbrake_accel_fraction = 1.5\n").unwrap();
    let out = obqac(&["tune", "--config", file.to_str().unwrap(), "--trials", "1"]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("obqac.brake_accel_fraction = 1.5"));
    let out = obqac(&["tune", "--objective", "speed"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("speed"));
}
