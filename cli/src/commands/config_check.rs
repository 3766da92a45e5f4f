//! `obqac config check FILE`: validates every section of a configuration file with the validator
//! of the crate that owns it (the controller's here, `[bridge]`/`[fake_go1]` with obqac-unitree's,
//! `[go2]`/`[fake_go2]` with obqac-go2's,
//! `[gps]`/`[imu]`/`[fake_sensors]` with obqac-sensors'), naming the key and the allowed range of
//! every problem. Starts nothing. Exit status 2 on an invalid file, 0 with a one-line summary.

use std::path::PathBuf;

use clap::Args;
use obqac_core::config::schema::Keys;
use obqac_core::control::ControllerSpec;
use obqac_core::control::distilled::DistilledConfig;
use obqac_core::control::lqr::LqrConfig;
use obqac_core::control::mpc::{InmpcConfig, NmpcConfig};
use obqac_core::control::rl::RlConfig;
use obqac_core::path::PathConfig;
use obqac_core::setup::{ControllerConfig, ControllerKind, LimitsConfig, ObqacConfig};
use obqac_core::sim::config::SIM_KEYS;
use obqac_daemon::prepared::{DAEMON_SECTIONS, Prepared, lever_arm};
use obqac_daemon::recorder::RecorderConfig;
use obqac_daemon::remote::RemoteConfig;
use obqac_go2::config::{FakeGo2Config, Go2Config};
use obqac_go2::config_keys as go2_keys;
use obqac_ipc::config::{ConfigFile, IpcConfig, SECTIONS, Validate};
use obqac_live::{LIVE_KEYS, LiveConfig};
use obqac_ros2::{ROS2_KEYS, Ros2Config};
use obqac_sensors::config::{FakeSensorsConfig, GpsConfig, ImuConfig};
use obqac_sensors::config_keys as keys;
use obqac_unitree::bridge::BridgeConfig;
use obqac_unitree::config_keys as bridge_keys;
use obqac_unitree::fake_go1::FakeGo1Config;

use super::CliError;

/// Arguments of `obqac config check`.
#[derive(Args, Debug, Clone)]
pub struct ConfigCheckArgs {
    /// The configuration file.
    pub file: PathBuf,
}

/// Every section's key declarations, in [`SECTIONS`] order: what `obqac config keys` prints and
/// what the documented example is held to. The daemon's sections are [`DAEMON_SECTIONS`].
pub const DECLARATIONS: [&Keys; SECTIONS.len()] = in_sections_order(
    &DAEMON_SECTIONS,
    &[
        &SIM_KEYS,
        &keys::GPS_KEYS,
        &keys::IMU_KEYS,
        &bridge_keys::BRIDGE_KEYS,
        &bridge_keys::FAKE_GO1_KEYS,
        &go2_keys::GO2_KEYS,
        &go2_keys::FAKE_GO2_KEYS,
        &crate::stack::config::ROBOT_KEYS,
        &keys::FAKE_SENSORS_KEYS,
        &LIVE_KEYS,
        &ROS2_KEYS,
    ],
);

/// `daemon` and `others` in [`SECTIONS`] order; does not compile unless every section is declared
/// exactly once.
const fn in_sections_order<const N: usize>(
    daemon: &[&'static Keys],
    others: &[&'static Keys],
) -> [&'static Keys; N] {
    assert!(daemon.len() + others.len() == N, "as many declarations as SECTIONS");
    let mut out = [daemon[0]; N];
    let mut i = 0;
    while i < N {
        let mut found = None;
        let mut j = 0;
        while j < N {
            let k = if j < daemon.len() { daemon[j] } else { others[j - daemon.len()] };
            if same(k.section, SECTIONS[i]) {
                assert!(found.is_none(), "a section declared twice");
                found = Some(k);
            }
            j += 1;
        }
        match found {
            Some(k) => out[i] = k,
            None => panic!("a section without declarations"),
        }
        i += 1;
    }
    out
}

/// `a == b`, in a constant.
const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut i = 0;
    while i < a.len() && a.len() == b.len() && a[i] == b[i] {
        i += 1;
    }
    i == a.len() && a.len() == b.len()
}

/// The declarations of section `name`.
pub fn declarations(name: &str) -> Option<&'static Keys> {
    DECLARATIONS.iter().copied().find(|k| k.section == name)
}

/// Reads section `name` into its type (defaults where absent) and validates it; `Debug` text of
/// the value, or the problem.
fn parsed<T>(file: &ConfigFile, name: &str) -> Result<String, String>
where
    T: serde::de::DeserializeOwned + Default + Validate + std::fmt::Debug,
{
    file.section::<T>(name).map(|v| format!("{v:?}")).map_err(|e| e.to_string())
}

/// Section `name` of `file` as its owner reads it (the `Debug` text of the value, defaults where
/// the file is silent), or the problem; the owner's extra checks included.
pub fn read_section(file: &ConfigFile, name: &str) -> Result<String, String> {
    let also = |r: Result<String, String>, extra: Result<(), String>| r.and_then(|v| extra.map(|()| v));
    match name {
        "ipc" => parsed::<IpcConfig>(file, name),
        "controller" => parsed::<ControllerConfig>(file, name),
        "path" => PathConfig::from_file(file)
            .map_err(|e| e.to_string())
            .and_then(|p| p.reference(0.05, 1).map(|_| format!("{p:?}")).map_err(|e| e.to_string())),
        "limits" => parsed::<LimitsConfig>(file, name),
        "obqac" | "nmpc" | "inmpc" | "lqr" | "rl" | "distilled" => {
            let kind = ControllerKind::from_name(name).expect("a controller section");
            let text = match kind {
                ControllerKind::Obqac => parsed::<ObqacConfig>(file, name),
                ControllerKind::Nmpc => parsed::<NmpcConfig>(file, name),
                ControllerKind::Inmpc => parsed::<InmpcConfig>(file, name),
                ControllerKind::Lqr => parsed::<LqrConfig>(file, name),
                ControllerKind::Rl => parsed::<RlConfig>(file, name),
                ControllerKind::Distilled => parsed::<DistilledConfig>(file, name),
            };
            also(text, ControllerSpec::from_config(kind, file, None).map(drop).map_err(|e| e.to_string()))
        }
        "sim" => parsed::<obqac_core::sim::SimConfig>(file, name),
        "recorder" => parsed::<RecorderConfig>(file, name),
        "remote" => parsed::<RemoteConfig>(file, name),
        "geofence" => also(
            parsed::<obqac_core::geo::GeofenceConfig>(file, name),
            obqac_core::geo::site::datum(file).map_err(|e| e.to_string()).and_then(|d| {
                obqac_core::geo::fence::from_config(file, &d).map(drop).map_err(|e| e.to_string())
            }),
        ),
        "bridge" => parsed::<BridgeConfig>(file, name),
        "fake_go1" => parsed::<FakeGo1Config>(file, name),
        "go2" => parsed::<Go2Config>(file, name),
        "fake_go2" => parsed::<FakeGo2Config>(file, name),
        "robot" => parsed::<crate::stack::RobotConfig>(file, name),
        // The controller reads the antenna lever arm from [gps] too: check its view as well.
        "gps" => also(
            GpsConfig::from_file(file).map(|v| format!("{v:?}")).map_err(|e| e.to_string()),
            lever_arm(file).map(drop).map_err(|e| e.to_string()),
        ),
        "imu" => parsed::<ImuConfig>(file, name),
        "fake_sensors" => parsed::<FakeSensorsConfig>(file, name),
        // obqac-live also holds its rate to the controller's.
        "live" => also(
            parsed::<LiveConfig>(file, name),
            LiveConfig::from_file(file).map(drop).map_err(|e| e.to_string()),
        ),
        // obqac-ros2 holds its rate to the controller's too.
        "ros2" => also(
            parsed::<Ros2Config>(file, name),
            Ros2Config::from_file(file).map(drop).map_err(|e| e.to_string()),
        ),
        other => Err(format!("section [{other}] has no validator in obqac")),
    }
}

/// Checks one section: `None` when the file does not have it.
fn check_section(file: &ConfigFile, name: &str) -> Option<Result<String, String>> {
    file.has(name).then(|| read_section(file, name).map(|_| "ok".to_string()))
}

/// Runs `obqac config check`.
pub fn run(args: &ConfigCheckArgs) -> Result<(), CliError> {
    let summary = check_file(&args.file).map_err(|problems| {
        for p in &problems {
            eprintln!("{p}");
        }
        CliError::Usage(format!("{}: {} problem(s)", args.file.display(), problems.len()))
    })?;
    crate::outln!("{summary}");
    Ok(())
}

/// Checks a whole file: the one-line "ok" summary, or every problem found (each naming its key).
pub fn check_file(path: &std::path::Path) -> Result<String, Vec<String>> {
    let file = ConfigFile::load(path).map_err(|e| vec![e.to_string()])?;
    let mut problems = vec![];
    let mut present = vec![];
    for name in SECTIONS {
        match check_section(&file, name) {
            None => {}
            Some(Ok(_)) => present.push(*name),
            Some(Err(e)) => problems.push(format!("[{name}] INVALID: {e}")),
        }
    }
    // The sections together, as the controller daemon will build them.
    if let Err(e) = Prepared::from_file(&file, None) {
        problems.push(format!("obqac-controller: INVALID: {e}"));
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    Ok(format!(
        "ok: {}: {} section(s) valid ({}); defaults for the rest",
        path.display(),
        present.len(),
        present.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One real key per section, so a typo of it is an unknown key of that section.
    const FULL: &[(&str, &str)] = &[
        ("ipc", "prefix = \"t_check\""),
        ("controller", "period_s = 0.05"),
        ("path", "speed_mps = 0.35"),
        ("limits", "velocity_max = [1.0, 1.0, 1.0, 0.1]"),
        ("obqac", "k1 = 0.1"),
        ("nmpc", "horizon = 10"),
        ("inmpc", "horizon = 10"),
        ("lqr", "horizon = 10"),
        ("rl", concat!("policy = \"", env!("CARGO_MANIFEST_DIR"), "/../core/policies/rl-ddpg.toml\"")),
        (
            "distilled",
            concat!("policy = \"", env!("CARGO_MANIFEST_DIR"), "/../core/policies/distilled.toml\""),
        ),
        ("sim", "settle_s = 10.0"),
        ("gps", "baud = 57600"),
        ("imu", "baud = 115200"),
        ("bridge", "rate_hz = 500.0"),
        ("fake_go1", "state_rate_hz = 100.0"),
        ("go2", "move_rate_hz = 50.0"),
        ("fake_go2", "sport_state_rate_hz = 100.0"),
        ("robot", "kind = \"go2\""),
        ("fake_sensors", "gps_rate_hz = 10.0"),
        ("recorder", "max_file_mb = 64.0"),
        ("live", "rate_hz = 10.0"),
        ("ros2", "rate_hz = 10.0"),
        ("remote", "stick_deadband = 0.4"),
        ("geofence", "margin_m = 0.5"),
    ];

    fn text(typo_in: Option<&str>) -> String {
        FULL.iter()
            .map(|(s, kv)| {
                let kv = if Some(*s) == typo_in { kv.replacen(" =", "_typo =", 1) } else { kv.to_string() };
                format!("[{s}]\n{kv}\n")
            })
            .collect()
    }

    fn check_text(name: &str, text: &str) -> Result<String, Vec<String>> {
        let dir = std::env::temp_dir().join(format!("obqac_check_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("obqac.toml");
        std::fs::write(&path, text).unwrap();
        let r = check_file(&path);
        std::fs::remove_dir_all(&dir).unwrap();
        r
    }

    #[test]
    fn the_list_covers_every_section() {
        let mut names: Vec<_> = FULL.iter().map(|(s, _)| *s).collect();
        names.sort_unstable();
        let mut all = SECTIONS.to_vec();
        all.sort_unstable();
        assert_eq!(names, all);
    }

    #[test]
    fn a_full_valid_file_passes_with_a_one_line_summary() {
        let ok = check_text("full", &text(None)).unwrap();
        assert!(ok.starts_with("ok: ") && !ok.contains('\n'), "{ok}");
        assert!(ok.contains(&format!("{} section(s) valid", SECTIONS.len())), "{ok}");
    }

    #[test]
    fn a_typo_in_any_section_fails_naming_the_key() {
        for (section, kv) in FULL {
            let key = kv.split(" =").next().unwrap();
            let problems = check_text(section, &text(Some(section))).unwrap_err();
            let typo = format!("{key}_typo");
            assert!(
                problems.iter().any(|p| p.starts_with(&format!("[{section}]")) && p.contains(&typo)),
                "[{section}] {typo}: {problems:?}"
            );
        }
    }

    #[test]
    fn out_of_range_values_of_other_crates_name_their_key() {
        for (section, kv, key) in [
            ("bridge", "rate_hz = 5000.0", "bridge.rate_hz"),
            ("fake_go1", "loss_rate = 2.0", "fake_go1.loss_rate"),
            ("go2", "max_forward_mps = 9.0", "go2.max_forward_mps"),
            ("go2", "network_interface = \"\"", "go2.network_interface"),
            ("fake_go2", "low_state_rate_hz = 0.0", "fake_go2.low_state_rate_hz"),
            ("gps", "min_quality = 6", "gps.min_quality"),
            ("imu", "device_port = 3", "imu.device_port"),
            ("fake_sensors", "imu_rate_hz = 0.0", "fake_sensors.imu_rate_hz"),
            ("nmpc", "horizon = 0", "nmpc.horizon"),
            ("inmpc", "qi = [-1.0, 1.0]", "inmpc.qi"),
            ("lqr", "r = [0.1, 0.0, 0.1, 0.1]", "lqr.r[1]"),
            ("sim", "delay_steps = 1000", "sim.delay_steps"),
            ("recorder", "max_file_mb = 0.0", "recorder.max_file_mb"),
            ("live", "rate_hz = 25.0", "live.rate_hz"),
            ("live", "bind_addr = \"robot\"", "live.bind_addr"),
            ("ros2", "rate_hz = 25.0", "ros2.rate_hz"),
            ("ros2", "namespace = \"obqac\"", "ros2.namespace"),
            ("ros2", "domain_id = 300", "ros2.domain_id"),
        ] {
            let problems =
                check_text(&format!("{section}_range"), &format!("[{section}]\n{kv}\n")).unwrap_err();
            assert!(problems.iter().any(|p| p.contains(key)), "{key}: {problems:?}");
        }
    }

    #[test]
    fn every_section_is_checked() {
        let f = ConfigFile::parse(
            "[ipc]\nprefix = \"a\"\n[controller]\n[path]\n[limits]\n[obqac]\n[recorder]\n[sim]\n\
             [bridge]\nrobot_addr = \"x:1\"\n[gps]\nantenna_lever_arm_m = [0.1, 0.0, 0.3]\n",
            "t",
        )
        .unwrap();
        for s in ["ipc", "controller", "path", "limits", "obqac", "recorder", "sim", "bridge", "gps"] {
            assert!(check_section(&f, s).unwrap().is_ok(), "{s}: {:?}", check_section(&f, s));
        }
        assert!(check_section(&f, "imu").is_none());
        let bad = ConfigFile::parse(
            "[controller]\nbudget_s = 9.0\n[recorder]\nmax_file_mb = 0.0\n[gps]\nantenna_lever_arm_m = 1\n\
             [bridge]\nrobot_addr = \"x\"\n",
            "t",
        )
        .unwrap();
        for (s, key) in [
            ("controller", "controller.budget_s"),
            ("recorder", "recorder.max_file_mb"),
            ("gps", "antenna_lever_arm_m"),
            ("bridge", "bridge.robot_addr"),
        ] {
            let e = check_section(&bad, s).unwrap().unwrap_err();
            assert!(e.contains(key), "{s}: {e}");
        }
    }
}
