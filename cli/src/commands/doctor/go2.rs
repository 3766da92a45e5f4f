//! The robot checks on a Go2 (`[robot] kind = "go2"`): `obqac-go2-bridge --probe` listens on
//! `[go2]`'s domain and interface without commanding the robot (this tool links no DDS stack)
//! and reports whether the robot's participant was discovered and its state arrives, its mode,
//! and the battery. Only the Go2 EDU exposes DDS: an Air or a Pro stays silent here.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use obqac_go2::config::Go2Config;
use obqac_ipc::ConfigFile;

use super::Check;

/// The state of charge below which doctor warns, percent.
const LOW_SOC_PCT: u64 = 20;

/// The Go2 bridge: next to this tool (installed, or a build), else on the `PATH`.
fn bridge() -> std::path::PathBuf {
    crate::stack::find_binary("obqac-go2-bridge").unwrap_or_else(|| "obqac-go2-bridge".into())
}

/// The Go2 robot checks (one line when the probe cannot run or hears nothing).
pub fn checks(config: &Path, file: &ConfigFile, timeout: Duration) -> Vec<Check> {
    const NAME: &str = "robot link";
    let cfg: Go2Config = match file.section("go2") {
        Ok(c) => c,
        Err(e) => return vec![Check::fail(NAME, e.to_string(), "fix [go2]")],
    };
    let out = Command::new(bridge())
        .arg("--config")
        .arg(config)
        .args(["--probe", &format!("{}", timeout.as_secs_f64())])
        .output();
    let report: serde_json::Value = match out {
        Ok(o) if o.status.success() => match serde_json::from_slice(&o.stdout) {
            Ok(v) => v,
            Err(e) => {
                return vec![Check::fail(NAME, format!("unreadable probe report: {e}"), "rebuild the stack")];
            }
        },
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
            return vec![Check::fail(NAME, format!("obqac-go2-bridge --probe failed: {err}"), "fix [go2]")];
        }
        Err(e) => {
            return vec![Check::fail(
                NAME,
                format!("cannot run obqac-go2-bridge: {e}"),
                "install it next to obqac (systemd/install.sh)",
            )];
        }
    };
    let at = format!("domain {} on {}", cfg.domain_id, cfg.network_interface);
    let n = |k: &str| report[k].as_u64();
    if n("sport_states").unwrap_or(0) == 0 {
        return vec![Check::fail(
            NAME,
            format!("no rt/sportmodestate on {at} within {:.1} s", timeout.as_secs_f64()),
            "a Go2 EDU (the Air and Pro have no DDS access), switched on, cabled to this computer \
             (ping 192.168.123.161); go2.network_interface and go2.domain_id right?",
        )];
    }
    let mut out = vec![Check::ok(
        NAME,
        format!(
            "the Go2's sport state on {at} after {} ms ({} samples)",
            n("first_after_ms").unwrap_or(0),
            n("sport_states").unwrap_or(0)
        ),
    )];
    let mode = n("mode").unwrap_or(u64::MAX);
    out.push(if report["walk_capable"].as_bool() == Some(true) {
        Check::ok("robot mode", format!("sport mode {mode}: can walk"))
    } else {
        Check::warn(
            "robot mode",
            format!("sport mode {mode}: cannot walk"),
            "stand the robot up with its remote",
        )
    });
    out.push(match n("soc") {
        None => Check::warn("battery", "no rt/lowstate", "check the robot's low-level state service"),
        Some(soc) if soc < LOW_SOC_PCT => Check::warn("battery", format!("{soc} %"), "charge the battery"),
        Some(soc) => {
            Check::ok("battery", format!("{soc} %, {:.1} V", report["power_v"].as_f64().unwrap_or(f64::NAN)))
        }
    });
    out
}
