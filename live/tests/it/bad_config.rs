//! `obqac-live` refuses a bad `[live]` section before it binds anything, naming the key.

use std::process::Command;

fn run_with(toml: &str, name: &str) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("obqac_live_bad_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("obqac.toml");
    std::fs::write(&file, format!("[ipc]\nprefix = \"live_bad_{name}_{}\"\n{toml}", std::process::id()))
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_obqac-live")).arg("--config").arg(&file).output().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn a_bad_bind_address_or_an_unknown_key_is_refused_naming_it() {
    let (code, err) = run_with("[live]\nbind_addr = \"nowhere\"\n", "addr");
    assert_ne!(code, Some(0), "{err}");
    assert!(err.contains("live.bind_addr"), "{err}");
    let (code, err) = run_with("[live]\nrate = 5.0\n", "key");
    assert_ne!(code, Some(0), "{err}");
    assert!(err.contains("rate"), "{err}");
}
