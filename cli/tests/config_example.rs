//! `systemd/obqac.toml`, the installed stack's example configuration, must always pass
//! `obqac config check`, and must list every key of every section (set, or commented out for keys
//! without a fixed default), so it can never drift from the code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use obqac::commands::config_check::check_file;
use obqac_ipc::config::SECTIONS;

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../systemd/obqac.toml")
}

#[test]
fn the_example_configuration_passes_config_check() {
    let summary = check_file(&example()).unwrap_or_else(|p| panic!("systemd/obqac.toml is invalid:\n{p:#?}"));
    assert!(summary.contains(&format!("{} section(s) valid", SECTIONS.len())), "{summary}");
}

/// Keys per section as written in the file: `key = ...` and `# key = ...` (no fixed default).
fn written_keys(text: &str) -> BTreeMap<String, Vec<String>> {
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut section = String::new();
    for line in text.lines() {
        let line = line.trim();
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_string();
            continue;
        }
        let body = line.strip_prefix("# ").unwrap_or(line);
        if let Some((key, _)) = body.split_once(" = ")
            && !key.is_empty()
            && key.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            out.entry(section.clone()).or_default().push(key.to_string());
        }
    }
    out
}

/// The keys a section accepts, as its own validator lists them for an unknown key.
fn accepted_keys(section: &str) -> Vec<String> {
    let dir = std::env::temp_dir().join(format!("obqac_example_{}_{section}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("probe.toml");
    std::fs::write(&path, format!("[{section}]\nzz_probe = 1\n")).unwrap();
    let problems = check_file(&path).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    let msg = problems.iter().find(|p| p.contains("zz_probe")).expect("the probe key is rejected");
    let list = msg.split("expected one of ").nth(1).or_else(|| msg.split("expected ").nth(1)).expect(msg);
    // serde says "expected `a`", "expected `a` or `b`" or "expected one of `a`, `b`, ...".
    list.split(", ").flat_map(|k| k.split(" or ")).map(|k| k.trim().trim_matches('`').to_string()).collect()
}

#[test]
fn the_example_configuration_lists_every_key_of_every_section() {
    let text = std::fs::read_to_string(example()).unwrap();
    let written = written_keys(&text);
    for section in SECTIONS {
        let have = written.get(*section).unwrap_or_else(|| panic!("[{section}] missing"));
        for key in accepted_keys(section) {
            assert!(have.contains(&key), "[{section}] {key} is not in systemd/obqac.toml");
        }
    }
}
