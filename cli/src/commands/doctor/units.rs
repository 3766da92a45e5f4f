//! The systemd units of the stack: installed, enabled and active (skipped with a note where
//! systemd is not PID 1, as in containers and CI).

use std::process::Command;

use super::Check;

/// Where `systemd/install.sh` installs the units.
pub const INSTALL_DIR: &str = "/etc/systemd/system";

/// The units `systemd/install.sh` installs for the Go1 (for the Go2, [`GO2_BRIDGE_UNIT`] in the
/// place of `obqac-bridge.service`).
pub const UNITS: [&str; 6] = [
    "obqac.target",
    "obqac-controller.service",
    "obqac-gps.service",
    "obqac-imu.service",
    "obqac-bridge.service",
    "obqac-live.service",
];

fn systemctl(verb: &str, unit: &str) -> Option<String> {
    let out = Command::new("systemctl").args([verb, unit]).output().ok()?;
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn unit(name: &str) -> Check {
    let enabled = systemctl("is-enabled", name).unwrap_or_default();
    let active = systemctl("is-active", name).unwrap_or_default();
    let text = format!("{name}: {enabled}, {active}");
    match (enabled.as_str(), active.as_str()) {
        ("" | "not-found", _) => {
            Check::fail("systemd unit", text, "install the units: sudo systemd/install.sh")
        }
        (_, "failed") => Check::fail(
            "systemd unit",
            text,
            format!("read journalctl -u {name}, fix, systemctl restart {name}"),
        ),
        ("enabled" | "static" | "linked", _) => Check::ok("systemd unit", text),
        _ => Check::warn("systemd unit", text, format!("systemctl enable {name} (starts at boot)")),
    }
}

/// The Go2's bridge unit.
pub const GO2_BRIDGE_UNIT: &str = "obqac-go2-bridge.service";

/// The unit checks for `robot`'s stack.
pub fn checks(robot: crate::stack::RobotKind) -> Vec<Check> {
    let pid1 = std::fs::read_to_string("/proc/1/comm").unwrap_or_default();
    if pid1.trim() != "systemd" {
        return vec![Check::ok(
            "systemd units",
            format!("skipped: PID 1 is `{}`, not systemd (a container or CI)", pid1.trim()),
        )];
    }
    let go2 = robot == crate::stack::RobotKind::Go2;
    UNITS
        .iter()
        .map(|u| if go2 && *u == "obqac-bridge.service" { GO2_BRIDGE_UNIT } else { u })
        .map(unit)
        .collect()
}
