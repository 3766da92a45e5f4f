//! The crate layout by dependency (README, "Repository layout"): the pure core and the real-time
//! daemon must not link what they must not link. Checked with `cargo tree` on the normal
//! dependencies (dev-dependencies do not ship), so a new dependency that breaks the layering fails
//! here, wherever it was added.

use std::process::Command;

/// The crates in the normal dependency tree of `package`.
fn normal_dependencies(package: &str) -> Vec<String> {
    tree(&["-p", package])
}

/// The crates `cargo tree SELECTION` lists (normal dependencies, features resolved over the
/// packages the selection names, as cargo resolves them for a build with that selection).
fn tree(selection: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["tree", "--offline"])
        .args(selection)
        .args(["-e", "normal", "--prefix", "none", "--format", "{p}"])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("running cargo tree");
    assert!(out.status.success(), "cargo tree {selection:?}: {}", String::from_utf8_lossy(&out.stderr));
    let mut names: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

fn assert_none_of(package: &str, forbidden: &[&str]) {
    let deps = normal_dependencies(package);
    assert!(deps.iter().any(|d| d == package), "cargo tree did not list {package} itself: {deps:?}");
    let found: Vec<&&str> = forbidden.iter().filter(|f| deps.iter().any(|d| d == *f)).collect();
    assert!(
        found.is_empty(),
        "{package} depends on {found:?} (see `cargo tree -p {package} -e normal -i NAME`)"
    );
}

#[test]
fn the_core_links_no_runtime_io_or_tooling_crate() {
    assert_none_of(
        "obqac-core",
        &[
            "iceoryx2",
            "libc",
            "tracing-subscriber",
            "plotters",
            "rayon",
            "indicatif",
            "mcap",
            "clap",
            "tokio",
            "candle-core",
            "candle-nn",
        ],
    );
}

#[test]
fn the_daemon_links_no_plotting_parallelism_driver_or_bridge_crate() {
    assert_none_of(
        "obqac-daemon",
        // The Foxglove SDK only for its message types: its WebSocket server (tokio) is obqac-live's.
        &[
            "plotters",
            "rayon",
            "indicatif",
            "obqac-sensors",
            "obqac-unitree",
            "obqac",
            "tokio",
            "obqac-live",
            "candle-core",
            "candle-nn",
        ],
    );
}

/// The tool (`cargo run --bin obqac -- demo` builds it first) needs neither the trainer's network
/// library (`obqac-train`'s) nor the live view's WebSocket server (`obqac-live`'s own binary).
#[test]
fn the_tool_links_no_network_library_or_websocket_server() {
    assert_none_of("obqac", &["candle-core", "candle-nn", "tokio", "obqac-train"]);
}

/// `cargo run --release --bin obqac` (the README's first command) selects the workspace's default
/// members and resolves features over them: they must be the tool alone, or the live view's and
/// the trainer's feature choices are compiled into the tool's dependencies.
#[test]
fn a_command_without_a_package_builds_the_tool_alone() {
    let deps = tree(&[]);
    assert!(deps.iter().any(|d| d == "obqac"), "cargo tree did not list the tool: {deps:?}");
    for f in ["tokio", "candle-core", "obqac-train", "obqac-hil-tests"] {
        assert!(!deps.iter().any(|d| d == f), "`cargo tree` (the default selection) lists {f}");
    }
}

#[test]
fn the_core_forbids_unsafe_code() {
    let lib = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../core/src/lib.rs")).unwrap();
    assert!(
        lib.lines().any(|l| l.trim() == "#![forbid(unsafe_code)]"),
        "core/src/lib.rs must forbid unsafe code"
    );
}
