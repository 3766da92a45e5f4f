//! `obqac train distil` as a user runs it: a tiny run (two starts of the field circle, 40-step
//! teacher windows, one re-solving round) through the real binary writes a policy file and its
//! learning curve; a rerun reads the cached teacher data instead of solving again and gives the
//! same network bit for bit; `obqac sim --controller distilled` runs the file.

use std::path::{Path, PathBuf};

use crate::tool::{self, obqac};

use obqac_core::control::distilled::policy::DistilledPolicyFile;

fn dir(name: &str) -> PathBuf {
    tool::dir("distil", name)
}

/// The tiny run into `dir`; returns the policy path and the trainer's messages.
fn tiny_run(dir: &Path) -> (PathBuf, String) {
    let out = dir.join("policy.toml");
    let o = obqac(&[
        "train",
        "distil",
        "--scenario",
        "field-circle",
        "--starts",
        "2",
        "--window",
        "40",
        "--iterations",
        "3",
        "--rounds",
        "1",
        "--round-starts",
        "1",
        "--eval-starts",
        "0",
        "--epochs",
        "3",
        "--hidden",
        "16,16",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    (out, err)
}

#[test]
fn a_tiny_distillation_writes_a_policy_reproduced_from_its_seed_and_cached() {
    let (a, b) = (dir("a"), dir("b"));
    let (pa, first) = tiny_run(&a);
    assert!(!first.contains("cached teacher data"), "{first}");
    let (pb, _) = tiny_run(&b);
    let (fa, fb) = (DistilledPolicyFile::load(&pa).unwrap(), DistilledPolicyFile::load(&pb).unwrap());
    assert_eq!(fa.layer, fb.layer, "same seed, same network");
    assert_eq!(fa.hidden, vec![16, 16]);
    assert!(fa.training.dataset_states > 0 && fa.training.scenario == "field-circle");
    let curve = std::fs::read_to_string(pa.with_extension("curve.csv")).unwrap();
    assert!(curve.starts_with("round,epoch,dataset_states,loss"), "{curve}");
    assert_eq!(curve.lines().count(), 1 + 2 * 3, "two fits of three epochs: {curve}");
    let (pa2, again) = tiny_run(&a);
    assert!(again.contains("cached teacher data"), "{again}");
    assert_eq!(DistilledPolicyFile::load(&pa2).unwrap().layer, fa.layer, "the cache gives the same data");

    let cfg = a.join("sim.toml");
    std::fs::write(&cfg, format!("[distilled]\npolicy = {:?}\n", pa)).unwrap();
    let o = obqac(&[
        "sim",
        "--scenario",
        "field-circle",
        "--controller",
        "distilled",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}
