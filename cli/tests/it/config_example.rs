//! `systemd/obqac.toml`, the installed stack's example configuration, must always pass
//! `obqac config check`, list every key of every section (set, or commented out for keys without a
//! fixed default), and agree with the key declarations (default, range, restart-only), which
//! agree with the code: so it can never drift from the code.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use obqac::commands::config_check::{DECLARATIONS, check_file, declarations, read_section};
use obqac_ipc::config::{ConfigFile, SECTIONS};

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

/// One key as the example writes it: its value (`None` when commented out) and the comment block
/// above it (and the section's introduction).
struct Written {
    value: Option<String>,
    comment: String,
    section_intro: String,
}

fn written(text: &str) -> BTreeMap<(String, String), Written> {
    let mut out = BTreeMap::new();
    let (mut section, mut intro, mut block) = (String::new(), String::new(), String::new());
    let mut in_intro = false;
    for line in text.lines() {
        let line = line.trim();
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            (section, intro, block, in_intro) = (name.to_string(), String::new(), String::new(), true);
            continue;
        }
        if line.is_empty() || line.starts_with("# ----") {
            block.clear();
            continue;
        }
        let body = line.strip_prefix("# ");
        let (commented, kv) = match body {
            Some(b) => (true, b),
            None => (false, line),
        };
        if let Some((key, value)) = kv.split_once(" = ")
            && !key.is_empty()
            && key.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            let value = (!commented).then(|| value.to_string());
            out.insert(
                (section.clone(), key.to_string()),
                Written { value, comment: block.clone(), section_intro: intro.clone() },
            );
            block.clear();
            in_intro = false;
            continue;
        }
        let words = line.trim_start_matches('#').trim();
        if in_intro && block.is_empty() && !words.is_empty() {
            intro += words;
            intro.push(' ');
        }
        block += words;
        block.push(' ');
    }
    out
}

fn toml_value(text: &str) -> toml::Value {
    let doc: toml::Table = format!("v = {text}").parse().unwrap_or_else(|e| panic!("{text}: {e}"));
    doc["v"].clone()
}

/// Numbers written in a comment: `1e5`, `0.999999`, `pi`, `0x7fff`, with a sign.
fn number(text: &str) -> Option<f64> {
    let t = text.trim();
    let (neg, t) = t.strip_prefix('-').map_or((false, t), |r| (true, r));
    let v = match t {
        "pi" => std::f64::consts::PI,
        _ if t.starts_with("0x") => i64::from_str_radix(&t[2..], 16).ok()? as f64,
        _ => t.replace('_', "").parse().ok()?,
    };
    Some(if neg { -v } else { v })
}

/// Every interval `[a, b]` / `(a, b]` and every integer range `a..b` written in `comment`.
fn ranges_in(comment: &str) -> Vec<(char, f64, f64)> {
    let mut out = vec![];
    let chars: Vec<char> = comment.chars().collect();
    for (i, c) in chars.iter().enumerate() {
        if (*c == '[' || *c == '(')
            && let Some(end) = chars[i..].iter().position(|c| *c == ']')
        {
            let inner: String = chars[i + 1..i + end].iter().collect();
            if let Some((a, b)) = inner.split_once(", ")
                && let (Some(a), Some(b)) = (number(a), number(b))
            {
                out.push((*c, a, b));
            }
        }
    }
    for word in comment.split([' ', ',', '(', ')', ';', ':']) {
        if let Some((a, b)) = word.trim_end_matches('.').split_once("..")
            && let (Some(a), Some(b)) = (number(a), number(b))
        {
            out.push(('.', a, b));
        }
    }
    out
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn the_example_and_the_key_declarations_agree() {
    use obqac_core::config::schema::{Allowed, Apply};
    let text = std::fs::read_to_string(example()).unwrap();
    let file = written(&text);
    let mut problems = vec![];
    for keys in DECLARATIONS {
        for k in keys.keys {
            let id = format!("{}.{}", keys.section, k.name);
            let Some(w) = file.get(&(keys.section.to_string(), k.name.to_string())) else {
                problems.push(format!("{id}: declared but missing from systemd/obqac.toml"));
                continue;
            };
            let deployment = w.comment.contains("DEPLOYMENT");
            match (k.default, &w.value) {
                (None, Some(v)) if !deployment => {
                    problems.push(format!("{id}: has no fixed default but the example sets {v}"))
                }
                (Some(d), None) => {
                    problems.push(format!("{id}: default {d} but the example comments it out"))
                }
                (Some(d), Some(v)) if !deployment && toml_value(d) != toml_value(v) => {
                    problems.push(format!("{id}: declared default {d}, the example says {v}"))
                }
                _ => {}
            }
            let found = ranges_in(&w.comment);
            let ok = match k.allowed {
                Allowed::Number { lo, hi, open_lo } => found
                    .iter()
                    .any(|(b, a, c)| *b == if open_lo { '(' } else { '[' } && close(*a, lo) && close(*c, hi)),
                Allowed::Integer { lo, hi } => {
                    found.iter().any(|(_, a, c)| close(*a, lo as f64) && close(*c, hi as f64))
                }
                Allowed::OneOf(names) => names.iter().all(|n| w.comment.contains(&format!("\"{n}\""))),
                Allowed::Bool | Allowed::Rule(_) => true,
            };
            if !ok {
                problems.push(format!("{id}: the example's comment does not say {}", k.allowed.describe()));
            }
            let says_restart = w.comment.to_lowercase().contains("restart-only")
                || w.section_intro.to_lowercase().contains("restart-only");
            if (k.apply == Apply::Restart) != says_restart {
                problems.push(format!("{id}: declared {}, the example says otherwise", k.apply.name()));
            }
        }
    }
    for (section, key) in file.keys() {
        if declarations(section).is_none_or(|d| !d.keys.iter().any(|k| k.name == key)) {
            problems.push(format!("{section}.{key}: in systemd/obqac.toml but not declared"));
        }
    }
    assert!(
        problems.is_empty(),
        "systemd/obqac.toml and the declarations disagree:\n{}",
        problems.join("\n")
    );
}

#[test]
fn every_section_is_declared_and_every_accepted_key_is_declared() {
    let names: Vec<&str> = DECLARATIONS.iter().map(|k| k.section).collect();
    assert_eq!(names, SECTIONS, "DECLARATIONS must follow SECTIONS");
    for keys in DECLARATIONS {
        let mut accepted = accepted_keys(keys.section);
        let mut declared: Vec<String> = keys.keys.iter().map(|k| k.name.to_string()).collect();
        accepted.sort();
        declared.sort();
        assert_eq!(
            accepted, declared,
            "[{}]: the keys serde accepts and the declared keys differ",
            keys.section
        );
    }
}

/// A file setting every declared default reads into the same values as an empty file: the
/// declarations' defaults are the code's.
#[test]
fn declared_defaults_are_the_code_defaults() {
    let empty = ConfigFile::parse("", "empty").unwrap();
    for keys in DECLARATIONS {
        let mut text = format!("[{}]\n", keys.section);
        for k in keys.keys {
            if let Some(d) = k.default {
                text += &format!("{} = {d}\n", k.name);
            }
        }
        let set = ConfigFile::parse(&text, "declared defaults").unwrap();
        let from_declared = read_section(&set, keys.section).unwrap_or_else(|e| panic!("{text}\n{e}"));
        let from_code = read_section(&empty, keys.section).unwrap();
        assert_eq!(from_declared, from_code, "[{}]: declared defaults differ from the code's", keys.section);
    }
}
