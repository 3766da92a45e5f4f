//! Running the built tool as a user does, and a fresh scratch folder per test.

use std::path::PathBuf;
use std::process::{Command, Output};

/// `obqac ARGS` from the built binaries.
pub fn obqac(args: &[&str]) -> Output {
    Command::new(obqac::stack::test_binary("obqac"))
        .args(args)
        .env_remove("RAYON_NUM_THREADS")
        // as a user runs the built tool: it finds `obqac-train` beside it (cargo built every binary
        // of the workspace before the tests) instead of building it again under `cargo run` rules
        .env_remove("CARGO")
        .output()
        .expect("obqac runs")
}

/// An empty folder `obqac_<prefix>_<name>_<pid>` in the temporary directory.
pub fn dir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("obqac_{prefix}_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
