//! The units in `systemd/` pass `systemd-analyze verify`: copied into a temp dir with their
//! `ExecStart=`/`ExecReload=` binaries pointed at this build's binaries (verify checks that they
//! exist and are executable). Skipped, with a message, where `systemd-analyze` is missing, except
//! under CI (`CI` set, as `.ci/run` runs after installing it), where a missing tool fails.

use std::path::{Path, PathBuf};
use std::process::Command;

const UNITS: &[&str] = &[
    "obqac-gps.service",
    "obqac-imu.service",
    "obqac-bridge.service",
    "obqac-go2-bridge.service",
    "obqac-controller.service",
    "obqac-live.service",
    "obqac-ros2.service",
    "obqac.target",
];
const INSTALLED_BIN_DIR: &str = "/usr/local/bin/";

/// The directory of the built binaries: next to the test executable (`target/<profile>/deps`), or
/// its parent (`target/<profile>`).
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap();
    [deps, deps.parent().unwrap()]
        .into_iter()
        .find(|d| d.join("obqac-controller").is_file())
        .unwrap_or_else(|| deps.parent().unwrap())
        .to_path_buf()
}

fn user_exists(name: &str) -> bool {
    Command::new("getent").args(["passwd", name]).output().is_ok_and(|o| o.status.success())
}

/// Ensures the binaries the units start exist (`cargo test -p obqac` builds only this crate's).
fn ensure_built(bins: &Path) {
    let missing = [
        "obqac-gps",
        "obqac-imu",
        "obqac-bridge",
        "obqac-go2-bridge",
        "obqac-controller",
        "obqac-live",
        "obqac-ros2",
    ]
    .iter()
    .any(|b| !bins.join(b).is_file());
    if missing {
        let profile = if bins.ends_with("release") { vec!["--release"] } else { vec![] };
        let status = Command::new(env!("CARGO"))
            // From a member's directory `--bin` sees only that package: name them all.
            .args([
                "build",
                "--quiet",
                "-p",
                "obqac-sensors",
                "-p",
                "obqac-unitree",
                "-p",
                "obqac-go2",
                "-p",
                "obqac-daemon",
            ])
            .args(["-p", "obqac-live", "-p", "obqac-ros2", "--bins"])
            .args(profile)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .status()
            .unwrap();
        assert!(status.success(), "building the binaries the units start");
    }
}

#[test]
fn units_pass_systemd_analyze_verify() {
    if Command::new("systemd-analyze").arg("--version").output().is_err() {
        // .ci/run installs it: under CI a missing tool is a failure, not a pass
        assert!(std::env::var_os("CI").is_none(), "systemd-analyze is missing under CI (CI is set)");
        println!("SKIPPED: systemd-analyze is not installed (.ci/run installs Debian's systemd package)");
        return;
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../systemd");
    let bins = bin_dir();
    ensure_built(&bins);
    // The units run as the obqac user (created by install.sh). On a machine without it (a build
    // or CI box) verify would reject User=/Group=, and SupplementaryGroups= names groups for that
    // user, so those lines are dropped there; everything else is verified as installed.
    let drop_user = !user_exists("obqac");
    let dir = std::env::temp_dir().join(format!("obqac_units_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut paths = vec![];
    for unit in UNITS {
        let text = std::fs::read_to_string(src.join(unit)).unwrap();
        let rewritten: Vec<String> = text
            .lines()
            .filter(|l| {
                !(drop_user
                    && (l.starts_with("User=")
                        || l.starts_with("Group=")
                        || l.starts_with("SupplementaryGroups=")))
            })
            .map(|l| {
                if l.starts_with("ExecStart=") || l.starts_with("ExecReload=") {
                    l.replace(INSTALLED_BIN_DIR, &format!("{}/", bins.display()))
                } else {
                    l.to_string()
                }
            })
            .collect();
        let path = dir.join(unit);
        std::fs::write(&path, rewritten.join("\n") + "\n").unwrap();
        paths.push(path);
    }
    let out = Command::new("systemd-analyze").arg("verify").args(&paths).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(out.status.success(), "systemd-analyze verify failed ({}):\n{text}", out.status);
    let errors: Vec<&str> = text.lines().filter(|l| l.to_ascii_lowercase().contains("error")).collect();
    assert!(errors.is_empty(), "systemd-analyze verify reported errors:\n{text}");
    // Every unit's ExecStart binary was found (verify names missing ones, but be explicit).
    for unit in UNITS.iter().filter(|u| u.ends_with(".service")) {
        let name = unit.trim_end_matches(".service");
        assert!(bins.join(name).is_file(), "{} missing", bins.join(name).display());
    }
}
