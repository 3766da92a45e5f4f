//! The real-time set-up of every process with a priority (`obqac-controller`, `obqac-bridge`):
//! whether SCHED_FIFO at its `priority` and `mlockall` (when `lock_memory`) are permitted to its
//! service's user (tried when that is the user running doctor and no unit is installed, else read
//! from the installed unit's grants), whether its `core` exists, and the CPU frequency governor of
//! each core used.

use obqac_core::setup::ControllerConfig;
use obqac_ipc::ConfigFile;
use obqac_ipc::rt_thread::RtRequest;
use obqac_unitree::bridge::BridgeConfig;

use super::service_user::{Subject, Unit};
use super::{Check, Level, Users};

/// Tries SCHED_FIFO at `priority` on a short-lived thread (the process's own threads keep their
/// policy).
fn fifo_permitted(priority: i32) -> Result<(), std::io::Error> {
    std::thread::spawn(move || {
        let param = libc::sched_param { sched_priority: priority };
        // SAFETY: sets the policy of this (temporary) thread only, with a parameter we own.
        let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 { Ok(()) } else { Err(std::io::Error::from_raw_os_error(rc)) }
    })
    .join()
    .unwrap_or_else(|_| Err(std::io::Error::other("the probe thread panicked")))
}

/// Tries `mlockall` and undoes it at once.
fn mlock_permitted() -> Result<(), std::io::Error> {
    // SAFETY: mlockall/munlockall take flags only; doctor is short-lived and unlocks at once.
    if unsafe { libc::mlockall(libc::MCL_CURRENT) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    unsafe { libc::munlockall() };
    Ok(())
}

/// A process of the stack with a real-time set-up: its name, its unit, its config section and
/// what it asks for.
struct RtProcess {
    name: &'static str,
    unit: &'static str,
    section: &'static str,
    request: RtRequest,
}

/// What a unit grants its service, when the service's user is not the one running doctor: the
/// right to a SCHED_FIFO priority (`CAP_SYS_NICE` or `LimitRTPRIO=`), or to lock its memory
/// (`CAP_IPC_LOCK` or `LimitMEMLOCK=infinity`); `Err` says what is missing.
fn unit_grants(unit: &Unit, fifo: Option<i32>) -> Result<String, String> {
    let path = unit.path.display();
    match fifo {
        Some(p) => {
            if unit.grants("CAP_SYS_NICE") {
                Ok(format!("granted by {path} (AmbientCapabilities=CAP_SYS_NICE)"))
            } else if unit.limit_rtprio.is_some_and(|l| l >= p as u64) {
                Ok(format!("granted by {path} (LimitRTPRIO={})", unit.limit_rtprio.unwrap_or(0)))
            } else {
                Err(format!("{path} grants neither CAP_SYS_NICE nor LimitRTPRIO >= {p}"))
            }
        }
        None => {
            if unit.grants("CAP_IPC_LOCK") {
                Ok(format!("granted by {path} (AmbientCapabilities=CAP_IPC_LOCK)"))
            } else if unit.limit_memlock == Some(u64::MAX) {
                Ok(format!("granted by {path} (LimitMEMLOCK=infinity)"))
            } else {
                Err(format!("{path} grants neither CAP_IPC_LOCK nor LimitMEMLOCK=infinity"))
            }
        }
    }
}

/// Whether the service's user gets what `probe` tries: tried here when that user runs doctor and
/// no unit is installed, read from the unit's grants otherwise (a named user without a unit
/// cannot be judged from here: its limits come from how it is started).
fn permitted(
    who: &Subject,
    fifo: Option<i32>,
    probe: impl FnOnce() -> Result<(), std::io::Error>,
) -> Result<String, (Level, String)> {
    match &who.unit {
        Some(_) if who.account.uid == 0 => Ok("uid 0 holds every capability".into()),
        Some(u) => unit_grants(u, fifo).map_err(|e| (Level::Fail, e)),
        None if who.is_current() => {
            probe().map(|()| "tried: permitted".to_string()).map_err(|e| (Level::Fail, format!("tried: {e}")))
        }
        None => Err((
            Level::Warn,
            "no unit installed to read its grants from, and it is not the user running doctor".into(),
        )),
    }
}

fn verdict(name: &str, text: String, outcome: Result<String, (Level, String)>, fix: &str) -> Check {
    match outcome {
        Ok(how) => Check::ok(name, format!("{text}: {how}")),
        Err((Level::Warn, why)) => Check::warn(
            name,
            format!("{text}: {why}"),
            format!("run doctor as that user (sudo -u USER obqac doctor ...), or {fix}"),
        ),
        Err((_, why)) => Check::fail(name, format!("{text} refused: {why}"), fix.to_string()),
    }
}

fn scheduling(p: &RtProcess, who: &Subject) -> Check {
    const NAME: &str = "sched_fifo";
    let priority = p.request.priority;
    if priority == 0 {
        return Check::warn(
            NAME,
            format!("{}: {}.priority = 0: it runs SCHED_OTHER", p.name, p.section),
            format!("set {}.priority (80 in the deployment) for the timing targets", p.section),
        );
    }
    let text = format!("{}: SCHED_FIFO at priority {priority} for {}", p.name, who.describe());
    let fix = format!(
        "grant it in {} (LimitRTPRIO=90 and AmbientCapabilities=CAP_SYS_NICE, as systemd/{} does), or raise the user's rtprio limit",
        p.unit, p.unit
    );
    verdict(NAME, text, permitted(who, Some(priority), || fifo_permitted(priority)), &fix)
}

fn locking(p: &RtProcess, who: &Subject) -> Check {
    const NAME: &str = "mlock";
    if !p.request.lock_memory {
        let (level_warn, why) = if p.section == "controller" {
            (true, "page faults in the loop miss deadlines: set it to true")
        } else {
            (false, "")
        };
        let text = format!("{}: {}.lock_memory = false", p.name, p.section);
        return if level_warn {
            Check::warn(NAME, text, why)
        } else {
            Check::ok(NAME, format!("{text} (not asked for)"))
        };
    }
    let text = format!("{}: mlockall for {}", p.name, who.describe());
    let fix = format!(
        "grant it in {} (LimitMEMLOCK=infinity, as systemd/{} does), or raise the user's memlock limit",
        p.unit, p.unit
    );
    verdict(NAME, text, permitted(who, None, mlock_permitted), &fix)
}

fn cpus_online() -> usize {
    // SAFETY: sysconf only reads a system value.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

fn core(p: &RtProcess) -> Check {
    const NAME: &str = "cpu core";
    let n = cpus_online();
    let key = format!("{}.core", p.section);
    match p.request.core {
        None if p.section == "controller" => Check::warn(
            NAME,
            format!("{}: {key} is not set ({n} CPUs online)", p.name),
            format!("pin the loop: set {key}"),
        ),
        None => Check::ok(NAME, format!("{}: {key} is not set: not pinned ({n} CPUs online)", p.name)),
        Some(k) if k < n => Check::ok(NAME, format!("{}: {key} = {k} exists ({n} CPUs online)", p.name)),
        Some(k) => Check::fail(
            NAME,
            format!("{}: {key} = {k}, but only CPUs 0..{} are online", p.name, n - 1),
            format!("set {key} to one of 0..{}", n - 1),
        ),
    }
}

fn governor(cpu: usize) -> Check {
    const NAME: &str = "cpu governor";
    let path = format!("/sys/devices/system/cpu/cpu{cpu}/cpufreq/scaling_governor");
    match std::fs::read_to_string(&path) {
        Err(_) => {
            Check::ok(NAME, format!("cpu{cpu} has no cpufreq governor (a VM, or the frequency is fixed)"))
        }
        Ok(g) if g.trim() == "performance" => Check::ok(NAME, format!("cpu{cpu}: performance")),
        Ok(g) => Check::warn(
            NAME,
            format!("cpu{cpu}: {}", g.trim()),
            format!("frequency changes add latency: echo performance > {path}"),
        ),
    }
}

/// The processes with a real-time set-up (the GNSS and IMU drivers have none: SCHED_OTHER).
fn processes(file: &ConfigFile) -> Result<Vec<RtProcess>, Check> {
    let c: ControllerConfig = file
        .section("controller")
        .map_err(|e| Check::fail("real time", e.to_string(), "fix [controller]"))?;
    let robot = file.section::<crate::stack::RobotConfig>("robot").map(|r| r.kind).unwrap_or_default();
    let bridge = match robot {
        crate::stack::RobotKind::Go1 => {
            let b: BridgeConfig = file
                .section("bridge")
                .map_err(|e| Check::fail("real time", e.to_string(), "fix [bridge]"))?;
            RtProcess {
                name: "obqac-bridge",
                unit: "obqac-bridge.service",
                section: "bridge",
                request: b.rt_request(),
            }
        }
        crate::stack::RobotKind::Go2 => {
            let g: obqac_go2::config::Go2Config =
                file.section("go2").map_err(|e| Check::fail("real time", e.to_string(), "fix [go2]"))?;
            RtProcess {
                name: "obqac-go2-bridge",
                unit: "obqac-go2-bridge.service",
                section: "go2",
                request: g.rt_request(),
            }
        }
    };
    Ok(vec![
        RtProcess {
            name: "obqac-controller",
            unit: "obqac-controller.service",
            section: "controller",
            request: obqac_daemon::runtime::rt_request(&c),
        },
        bridge,
    ])
}

/// The real-time checks: for each process with a priority, SCHED_FIFO and mlock for its
/// service's user, its core; the governor of each core used.
pub fn checks(file: &ConfigFile, users: &Users) -> Vec<Check> {
    let procs = match processes(file) {
        Ok(p) => p,
        Err(c) => return vec![c],
    };
    let mut out = vec![];
    for p in &procs {
        match users.of(p.unit, "sched_fifo") {
            Ok(who) => {
                out.push(scheduling(p, &who));
                out.push(locking(p, &who));
            }
            Err(mut c) => {
                c.text = format!("{}: {}", p.name, c.text);
                out.push(c);
            }
        }
        out.push(core(p));
    }
    let mut cpus: Vec<usize> = procs.iter().map(|p| p.request.core.unwrap_or(0)).collect();
    cpus.sort_unstable();
    cpus.dedup();
    out.extend(cpus.into_iter().map(governor));
    out.push(Check::ok(
        "sched_fifo",
        "obqac-gps, obqac-imu: no priority key, they run SCHED_OTHER (nothing to check)",
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::super::service_user::{Account, Source, account, current_account};
    use super::*;

    fn process(priority: i32) -> RtProcess {
        RtProcess {
            name: "obqac-bridge",
            unit: "obqac-bridge.service",
            section: "bridge",
            request: RtRequest { core: None, priority, lock_memory: true, cpu_latency_us: -1 },
        }
    }

    /// A user that is neither root nor the one running the test, with `unit` as its unit.
    fn other(unit: Option<Unit>) -> Option<Subject> {
        let me = current_account().uid;
        let a = account("nobody").filter(|a| a.uid != me && a.uid != 0).unwrap_or(Account {
            name: "someone".into(),
            uid: me.wrapping_add(12_345),
            groups: vec![],
        });
        (a.uid != me).then_some(Subject { account: a, source: Source::Flag, unit })
    }

    fn unit(caps: &[&str], rtprio: Option<u64>, memlock: Option<u64>) -> Unit {
        Unit {
            path: "/etc/systemd/system/obqac-bridge.service".into(),
            ambient_capabilities: caps.iter().map(|c| c.to_string()).collect(),
            limit_rtprio: rtprio,
            limit_memlock: memlock,
            ..Unit::default()
        }
    }

    #[test]
    fn the_units_grants_decide_for_a_user_other_than_the_one_running_doctor() {
        let Some(granted) = other(Some(unit(&[], Some(90), Some(u64::MAX)))) else { return };
        let c = scheduling(&process(80), &granted);
        assert_eq!(c.level, Level::Ok, "{}", c.line());
        assert!(c.text.contains("obqac-bridge") && c.text.contains("priority 80"), "{}", c.line());
        assert!(c.text.contains(&granted.account.name) && c.text.contains("LimitRTPRIO=90"), "{}", c.line());
        assert_eq!(locking(&process(80), &granted).level, Level::Ok);

        let low = other(Some(unit(&[], Some(50), None))).unwrap();
        let c = scheduling(&process(80), &low);
        assert_eq!(c.level, Level::Fail, "{}", c.line());
        assert!(
            c.text.contains("LimitRTPRIO >= 80") && c.fix.as_ref().unwrap().contains("obqac-bridge.service")
        );
        assert_eq!(locking(&process(80), &low).level, Level::Fail, "no memlock grant");

        let cap = other(Some(unit(&["CAP_SYS_NICE", "CAP_IPC_LOCK"], None, None))).unwrap();
        assert_eq!(scheduling(&process(99), &cap).level, Level::Ok);
        assert_eq!(locking(&process(99), &cap).level, Level::Ok);

        // no unit to read and not the user running doctor: cannot be judged from here
        let unknown = other(None).unwrap();
        let c = scheduling(&process(80), &unknown);
        assert_eq!(c.level, Level::Warn, "{}", c.line());
        // priority 0 is SCHED_OTHER: a warning naming the key
        let c = scheduling(&process(0), &cap);
        assert_eq!(c.level, Level::Warn);
        assert!(c.text.contains("bridge.priority = 0"), "{}", c.line());
    }

    #[test]
    fn both_the_controllers_and_the_bridges_priority_are_checked() {
        let file = ConfigFile::parse(
            "[controller]\npriority = 70\ncore = 1\n[bridge]\npriority = 60\nlock_memory = false\n",
            "test",
        )
        .unwrap();
        let p = processes(&file).unwrap();
        let got: Vec<(&str, &str, i32)> = p.iter().map(|p| (p.name, p.section, p.request.priority)).collect();
        assert_eq!(got, [("obqac-controller", "controller", 70), ("obqac-bridge", "bridge", 60)]);
        let go2 = ConfigFile::parse(
            "[robot]\nkind = \"go2\"\n[bridge]\npriority = 60\n[go2]\npriority = 65\n",
            "t",
        )
        .unwrap();
        let g: Vec<(&str, &str, i32)> =
            processes(&go2).unwrap().iter().map(|p| (p.name, p.section, p.request.priority)).collect();
        assert_eq!(g[1], ("obqac-go2-bridge", "go2", 65), "on a Go2 the Go2 bridge's own keys");
        assert_eq!(p[0].request.core, Some(1));
        assert!(!p[1].request.lock_memory);
        // the bridge does not ask to lock its memory: nothing to check
        let who = other(Some(unit(&[], None, None)));
        if let Some(who) = who {
            assert_eq!(locking(&p[1], &who).level, Level::Ok);
            assert_eq!(scheduling(&p[1], &who).level, Level::Fail, "no grant for priority 60");
        }
    }
}
