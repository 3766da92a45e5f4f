//! `obqac config check FILE`: validates every section of a configuration file, naming the key and
//! the allowed range of every problem.

use std::path::PathBuf;

use clap::Args;
use obqac_ipc::config::{ConfigFile, IpcConfig, SECTIONS};

use super::CliError;
use crate::config::{ControllerConfig, ControllerKind, LimitsConfig};
use crate::control::ControllerSpec;
use crate::path::PathConfig;
use crate::rt::prepared::{Prepared, lever_arm};
use crate::rt::recorder::RecorderConfig;

/// Arguments of `obqac config check`.
#[derive(Args, Debug, Clone)]
pub struct ConfigCheckArgs {
    /// The configuration file.
    pub file: PathBuf,
}

/// Sections owned by other crates' binaries: known here, validated by their owners.
const OWNED_ELSEWHERE: &[(&str, &str)] = &[
    ("gps", "obqac-gps"),
    ("imu", "obqac-imu"),
    ("bridge", "obqac-bridge"),
    ("fake_go1", "obqac-fake-go1"),
    ("fake_sensors", "obqac-fake-sensors"),
];

/// Checks one section: `None` when the file does not have it.
fn check_section(file: &ConfigFile, name: &str) -> Option<Result<String, String>> {
    if !file.has(name) {
        return None;
    }
    let e = |r: Result<(), String>| r.map(|_| "ok".to_string());
    Some(match name {
        "ipc" => e(file.section::<IpcConfig>(name).map(drop).map_err(|e| e.to_string())),
        "controller" => e(file.section::<ControllerConfig>(name).map(drop).map_err(|e| e.to_string())),
        "path" => e(file
            .section::<PathConfig>(name)
            .map_err(|e| e.to_string())
            .and_then(|p| p.reference(0.05, 1).map(drop).map_err(|e| e.to_string()))),
        "limits" => e(file.section::<LimitsConfig>(name).map(drop).map_err(|e| e.to_string())),
        "obqac" | "nmpc" | "inmpc" | "lqr" => {
            let kind = match name {
                "obqac" => ControllerKind::Obqac,
                "nmpc" => ControllerKind::Nmpc,
                "inmpc" => ControllerKind::Inmpc,
                _ => ControllerKind::Lqr,
            };
            e(ControllerSpec::from_config(kind, file, None).map(drop).map_err(|e| e.to_string()))
        }
        "sim" => e(file.section::<crate::sim::SimConfig>(name).map(drop).map_err(|e| e.to_string())),
        "recorder" => e(file.section::<RecorderConfig>(name).map(drop).map_err(|e| e.to_string())),
        other => match OWNED_ELSEWHERE.iter().find(|(s, _)| *s == other) {
            Some((_, owner)) => {
                let lever = if other == "gps" {
                    lever_arm(file).map(drop).map_err(|e| e.to_string())
                } else {
                    Ok(())
                };
                lever.map(|_| format!("known section; its keys are validated by {owner} --check"))
            }
            None => Err(format!("section [{other}] has no validator in obqac")),
        },
    })
}

/// Runs `obqac config check`.
pub fn run(args: &ConfigCheckArgs) -> Result<(), CliError> {
    let file = ConfigFile::load(&args.file).map_err(CliError::usage)?;
    let mut failures = 0;
    for name in SECTIONS {
        match check_section(&file, name) {
            None => {}
            Some(Ok(msg)) => println!("[{name}] {msg}"),
            Some(Err(e)) => {
                failures += 1;
                println!("[{name}] INVALID: {e}");
            }
        }
    }
    match Prepared::from_file(&file, None) {
        Ok(_) => println!("obqac-controller: the file is valid for the daemon"),
        Err(e) => {
            failures += 1;
            println!("obqac-controller: INVALID: {e}");
        }
    }
    if failures > 0 {
        return Err(CliError::Usage(format!("{}: {failures} problem(s)", args.file.display())));
    }
    println!("{}: valid", args.file.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_section_is_checked_or_known() {
        let f = ConfigFile::parse(
            "[ipc]\nprefix = \"a\"\n[controller]\n[path]\n[limits]\n[obqac]\n[recorder]\n[sim]\n\
             [bridge]\nrobot_addr = \"x\"\n[gps]\nantenna_lever_arm_m = [0.1, 0.0, 0.3]\n",
            "t",
        )
        .unwrap();
        for s in ["ipc", "controller", "path", "limits", "obqac", "recorder", "sim", "bridge", "gps"] {
            assert!(check_section(&f, s).unwrap().is_ok(), "{s}: {:?}", check_section(&f, s));
        }
        assert!(check_section(&f, "imu").is_none());
        let bad = ConfigFile::parse(
            "[controller]\nbudget_s = 9.0\n[recorder]\nmax_file_mb = 0.0\n[gps]\nantenna_lever_arm_m = 1\n",
            "t",
        )
        .unwrap();
        for (s, key) in [
            ("controller", "controller.budget_s"),
            ("recorder", "recorder.max_file_mb"),
            ("gps", "gps.antenna_lever_arm_m"),
        ] {
            let e = check_section(&bad, s).unwrap().unwrap_err();
            assert!(e.contains(key), "{s}: {e}");
        }
    }
}
