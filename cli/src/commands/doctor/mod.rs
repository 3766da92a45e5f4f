//! `obqac doctor --config FILE`: the field-day checks, in order, one line each (`ok`, `warn` or
//! `FAIL` with the fix): the configuration, the robot link (its own UDP socket, so run it while
//! `obqac-bridge` is stopped), each serial device (for the service's user), the iceoryx2 prefix,
//! the real-time set-up of each process with a priority (for its service's user) and the systemd
//! units. Exit status 0 when nothing failed, 1 otherwise (2 for bad arguments).

mod go2;
mod realtime;
mod robot;
mod serial;
mod service_user;
mod units;

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use obqac_ipc::ConfigFile;

use super::CliError;

/// Arguments of `obqac doctor`.
#[derive(Args, Debug, Clone)]
pub struct DoctorArgs {
    /// The stack's configuration file.
    #[arg(long, default_value = obqac_ipc::config::DEFAULT_CONFIG_PATH)]
    pub config: PathBuf,
    /// How long to wait for the robot's HighState and for each serial device's bytes, s.
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    pub timeout_s: f64,
    /// Check device access and real-time rights for this user (default: the `User=` of each
    /// installed `obqac-*.service` unit, else `obqac`, the shipped units' user).
    #[arg(long, value_name = "NAME")]
    pub service_user: Option<String>,
    /// Where the installed units are read from (`User=`, groups, real-time grants).
    #[arg(long, value_name = "DIR", default_value = units::INSTALL_DIR)]
    pub units_dir: PathBuf,
}

/// Who the services run as: `--service-user`, else each unit's `User=`.
#[derive(Debug, Clone)]
pub struct Users<'a> {
    /// `--service-user`.
    pub flag: Option<&'a str>,
    /// The folder of the installed units.
    pub units_dir: &'a std::path::Path,
}

impl Users<'_> {
    /// Who `unit` runs as, or the failing check `name` when that user does not exist.
    pub fn of(&self, unit: &str, name: &str) -> Result<service_user::Subject, Check> {
        service_user::subject(self.flag, self.units_dir, unit)
            .map_err(|(what, fix)| Check::fail(name, what, fix))
    }
}

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Fine.
    Ok,
    /// Works, but worth a look (or could not be checked here).
    Warn,
    /// Will not work as configured.
    Fail,
}

impl Level {
    /// The word printed.
    pub fn word(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Warn => "warn",
            Self::Fail => "FAIL",
        }
    }
}

/// One line of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What was checked (`robot link`, `gps device`, ...).
    pub name: String,
    /// The verdict.
    pub level: Level,
    /// What was found.
    pub text: String,
    /// What to do about it (warn and FAIL).
    pub fix: Option<String>,
}

impl Check {
    /// A passed check.
    pub fn ok(name: &str, text: impl Into<String>) -> Self {
        Self { name: name.into(), level: Level::Ok, text: text.into(), fix: None }
    }

    /// A warning with its fix.
    pub fn warn(name: &str, text: impl Into<String>, fix: impl Into<String>) -> Self {
        Self { name: name.into(), level: Level::Warn, text: text.into(), fix: Some(fix.into()) }
    }

    /// A failure with its fix.
    pub fn fail(name: &str, text: impl Into<String>, fix: impl Into<String>) -> Self {
        Self { name: name.into(), level: Level::Fail, text: text.into(), fix: Some(fix.into()) }
    }

    /// The printed line.
    pub fn line(&self) -> String {
        let fix = self.fix.as_ref().map_or(String::new(), |f| format!("; fix: {f}"));
        format!("{:<4}  {}: {}{fix}", self.level.word(), self.name, self.text)
    }
}

/// The configuration, as `obqac config check` reads it.
fn config_check(path: &std::path::Path) -> (Check, Option<ConfigFile>) {
    match super::config_check::check_file(path) {
        Ok(summary) => {
            let file = ConfigFile::load(path).ok();
            (Check::ok("config", summary), file)
        }
        Err(problems) => (
            Check::fail(
                "config",
                format!("{}: {}", path.display(), problems.join("; ")),
                "correct the keys named (obqac config keys lists every key and its range)",
            ),
            None,
        ),
    }
}

/// The iceoryx2 prefix: live nodes (a stack or tool of this prefix runs) and dead ones (stale).
fn ipc_check(file: &ConfigFile) -> Check {
    let prefix = match file.section::<obqac_ipc::IpcConfig>("ipc") {
        Ok(c) => c.prefix,
        Err(e) => return Check::fail("iceoryx2", e.to_string(), "fix [ipc] prefix"),
    };
    match obqac_ipc::cleanup::survey(&prefix) {
        Err(e) => {
            Check::fail("iceoryx2", format!("prefix `{prefix}`: {e}"), "check /dev/shm and /tmp/iceoryx2")
        }
        Ok(s) if !s.alive.is_empty() => Check::warn(
            "iceoryx2",
            format!("prefix `{prefix}`: {} live node(s): {}", s.alive.len(), s.alive.join(", ")),
            "a stack of this prefix runs: if it is not this one, give each stack its own [ipc] prefix",
        ),
        Ok(s) if s.dead > 0 => Check::warn(
            "iceoryx2",
            format!("prefix `{prefix}`: {} stale node(s) of crashed processes, {} files", s.dead, s.files),
            "harmless (the next process cleans them); or stop every process of the prefix and let it clean",
        ),
        Ok(s) => {
            Check::ok("iceoryx2", format!("prefix `{prefix}`: no live or stale node ({} files)", s.files))
        }
    }
}

/// The safety net as configured (the controller's view of the file).
fn safety_check(file: &ConfigFile) -> Check {
    let p = match obqac_daemon::prepared::Prepared::from_file(file, None) {
        Ok(p) => p,
        Err(e) => return Check::fail("safety net", e.to_string(), "correct the key named"),
    };
    let s = p.safety;
    let fence = p.fence.as_ref().map_or("off (no [geofence])".to_string(), |f| {
        format!("{} vertices, margin {} m", f.vertices().len(), f.margin_m())
    });
    let off = |v: f64, unit: &str| if v > 0.0 { format!("{v} {unit}") } else { "off".to_string() };
    let text = format!(
        "geofence {fence}; max_path_error_m {}; gps.max_jump_m {}, jump_settle_s {} s; battery min {}% warn {}%; max_tilt_rad {}",
        off(s.max_path_error_m, "m"),
        off(s.max_jump_m, "m"),
        s.jump_settle_ns as f64 * 1e-9,
        s.min_battery_soc,
        s.warn_battery_soc,
        s.max_tilt_rad,
    );
    if p.fence.is_none() {
        Check::warn("safety net", text, "set [geofence] file or polygon_enu for field work")
    } else {
        Check::ok("safety net", text)
    }
}

/// Every check in order.
pub fn checks(args: &DoctorArgs) -> Vec<Check> {
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let (config, file) = config_check(&args.config);
    let mut out = vec![config];
    let Some(file) = file else { return out };
    out.push(safety_check(&file));
    let users = Users { flag: args.service_user.as_deref(), units_dir: &args.units_dir };
    let robot = file.section::<crate::stack::RobotConfig>("robot").map(|r| r.kind).unwrap_or_default();
    match robot {
        crate::stack::RobotKind::Go1 => out.extend(robot::checks(&file, timeout)),
        crate::stack::RobotKind::Go2 => out.extend(go2::checks(&args.config, &file, timeout)),
    }
    out.extend(serial::checks(&file, timeout, &users));
    out.push(ipc_check(&file));
    out.extend(realtime::checks(&file, &users));
    out.extend(units::checks(robot));
    out
}

/// Runs `obqac doctor`.
pub fn run(args: &DoctorArgs) -> Result<(), CliError> {
    if !(args.timeout_s.is_finite() && (0.1..=60.0).contains(&args.timeout_s)) {
        return Err(CliError::Usage(format!("--timeout-s {}: must be in [0.1, 60] s", args.timeout_s)));
    }
    let all = checks(args);
    for c in &all {
        crate::outln!("{}", c.line());
    }
    let failed = all.iter().filter(|c| c.level == Level::Fail).count();
    let warned = all.iter().filter(|c| c.level == Level::Warn).count();
    if failed > 0 {
        return Err(CliError::Runtime(anyhow::anyhow!("{failed} check(s) failed, {warned} warning(s)")));
    }
    crate::outln!("{} checks: nothing failed, {warned} warning(s)", all.len());
    Ok(())
}
