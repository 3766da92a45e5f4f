//! `obqac train rl` as a user runs it (the tool runs this crate's `obqac-train` beside it): a
//! tiny training run (a few short episodes) through the real
//! binary writes a policy file, a learning curve and its figure; the actor's loss falls; the
//! file round-trips and is reproduced from the seed; `obqac sim --controller rl` runs it; a bad
//! policy file is refused with its name.

use std::path::{Path, PathBuf};

use crate::tool::{self, obqac};

use obqac_core::control::rl::policy::PolicyFile;

fn dir(name: &str) -> PathBuf {
    tool::dir("train", name)
}

/// Trains 6 episodes of 200 steps with an update every step into `dir` on `threads` threads;
/// returns the policy path.
fn tiny_run(dir: &Path, seed: &str, threads: &str) -> PathBuf {
    tiny_run_with(dir, seed, threads, &[])
}

/// [`tiny_run`] with more flags.
fn tiny_run_with(dir: &Path, seed: &str, threads: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join("policy.toml");
    let base = [
        "train",
        "rl",
        "--episodes",
        "6",
        "--episode-steps",
        "200",
        "--learn-every",
        "1",
        "--eval-every",
        "3",
        "--seed",
        seed,
        "--threads",
        threads,
        "--out",
        out.to_str().unwrap(),
    ];
    let args: Vec<&str> = base.iter().copied().chain(extra.iter().copied()).collect();
    let o = obqac(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// The actor losses (`-mean Q(s, actor(s))`, what DDPG's actor minimises) of the curve CSV, per
/// episode. The critic's TD loss is not expected to fall: its targets grow as it learns the
/// returns (measured: 0.0008 to 0.25 over this run, 0.2 to 2 over the shipped one).
fn actor_losses(csv: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("episode,return,success,critic_loss,actor_loss,eval_success,eval_return"));
    lines.filter_map(|l| l.split(',').nth(4).and_then(|v| v.parse().ok())).collect()
}

#[test]
fn a_tiny_run_learns_writes_and_reproduces_its_policy() {
    let d = dir("tiny");
    let policy = tiny_run(&d, "5", "1");
    let losses = actor_losses(&d.join("policy.curve.csv"));
    assert_eq!(losses.len(), 6, "{losses:?}");
    assert!(losses[5] < losses[0] - 0.1, "the actor's loss does not fall: {losses:?}");
    assert!(d.join("learning_curve.png").is_file() && d.join("learning_curve.svg").is_file());

    let text = std::fs::read_to_string(&policy).unwrap();
    let p = PolicyFile::load(&policy).unwrap();
    assert_eq!(p.to_text(), text, "the file round-trips");
    assert_eq!((p.training.seed, p.training.episodes, p.training.episode_steps), (5, 6, 200));

    // the same seed on two threads: the same file (the thread count changes the speed only)
    let again = tiny_run(&dir("tiny_again"), "5", "2");
    assert_eq!(std::fs::read_to_string(again).unwrap(), text, "not reproduced from the seed");
    let other = tiny_run(&dir("tiny_other"), "6", "1");
    assert_ne!(std::fs::read_to_string(other).unwrap(), text, "the seed changes nothing");

    // The trained file drives the simulator.
    let cfg = d.join("sim.toml");
    std::fs::write(&cfg, format!("[controller]\nkind = \"rl\"\n[rl]\npolicy = {policy:?}\n")).unwrap();
    let o = obqac(&["sim", "--scenario", "field-circle", "--config", cfg.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("\"controller\": \"rl\""));
}

#[test]
fn the_authors_training_set_up_is_recorded_in_the_policy_file() {
    let d = dir("authors");
    let authors =
        ["--start-sigma", "0.15", "--action-max", "0.15", "--error-to", "next", "--curvature-max", "2"];
    let policy = tiny_run_with(&d, "5", "1", &authors);
    let p = PolicyFile::load(&policy).unwrap();
    assert_eq!((p.training.start_sigma_m, p.training.curvature_max_per_m), (0.15, 2.0));
    assert_eq!(p.scaling.action_max_mps2, 0.15);
    assert_eq!(p.scaling.error_to, obqac_core::control::rl::policy::ErrorTo::Next);
    // Without the options the file says nothing of them (older files read the same).
    let plain = std::fs::read_to_string(tiny_run(&dir("authors_plain"), "5", "1")).unwrap();
    assert!(!plain.contains("start_sigma_m") && !plain.contains("error_to"), "{}", &plain[..600]);
    // Above the scenario's rate box the action bound is refused, naming the flag.
    let o = obqac(&["train", "rl", "--episodes", "1", "--action-max", "0.3", "--out", "/nonexistent/p.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--action-max = 0.3"));
}

#[test]
fn a_bad_policy_file_is_refused_with_its_name() {
    let d = dir("bad");
    let policy = d.join("cut.toml");
    let shipped = obqac_core::control::rl::policy::SHIPPED_TEXT;
    std::fs::write(&policy, &shipped[..shipped.len() / 3]).unwrap();
    let cfg = d.join("sim.toml");
    std::fs::write(&cfg, format!("[rl]\npolicy = {policy:?}\n")).unwrap();
    let o = obqac(&["sim", "--controller", "rl", "--config", cfg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(&format!("RL policy {}", policy.display())), "{err}");
}
