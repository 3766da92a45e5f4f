//! The real-time set-up of `obqac-controller`: whether SCHED_FIFO at `controller.priority` and
//! `mlockall` are permitted to this user, whether `controller.core` exists and may be used, and the
//! CPU frequency governor of that core.

use obqac_core::setup::ControllerConfig;
use obqac_ipc::ConfigFile;

use super::Check;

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

fn scheduling(c: &ControllerConfig) -> Check {
    const NAME: &str = "sched_fifo";
    if c.priority == 0 {
        return Check::warn(
            NAME,
            "controller.priority = 0: the loop runs SCHED_OTHER",
            "set controller.priority (80 in the deployment) for the timing targets",
        );
    }
    match fifo_permitted(c.priority) {
        Ok(()) => Check::ok(NAME, format!("SCHED_FIFO at priority {} is permitted", c.priority)),
        Err(e) => Check::fail(
            NAME,
            format!("SCHED_FIFO at priority {} refused: {e}", c.priority),
            "run as the service (its unit grants LimitRTPRIO/CAP_SYS_NICE), or raise the user's rtprio limit",
        ),
    }
}

fn locking(c: &ControllerConfig) -> Check {
    const NAME: &str = "mlock";
    if !c.lock_memory {
        return Check::warn(
            NAME,
            "controller.lock_memory = false",
            "set it to true: page faults in the loop miss deadlines",
        );
    }
    match mlock_permitted() {
        Ok(()) => Check::ok(NAME, "mlockall is permitted"),
        Err(e) => Check::fail(
            NAME,
            format!("mlockall refused: {e}"),
            "run as the service (its unit sets LimitMEMLOCK=infinity), or raise the user's memlock limit",
        ),
    }
}

fn cpus_online() -> usize {
    // SAFETY: sysconf only reads a system value.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

fn core(c: &ControllerConfig) -> Check {
    const NAME: &str = "cpu core";
    let n = cpus_online();
    match c.core {
        None => Check::warn(
            NAME,
            format!("controller.core is not set ({n} CPUs online)"),
            "pin the loop: set controller.core",
        ),
        Some(k) if k < n => Check::ok(NAME, format!("controller.core = {k} exists ({n} CPUs online)")),
        Some(k) => Check::fail(
            NAME,
            format!("controller.core = {k}, but only CPUs 0..{} are online", n - 1),
            format!("set controller.core to one of 0..{}", n - 1),
        ),
    }
}

fn governor(c: &ControllerConfig) -> Check {
    const NAME: &str = "cpu governor";
    let cpu = c.core.unwrap_or(0);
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

/// The real-time checks.
pub fn checks(file: &ConfigFile) -> Vec<Check> {
    match file.section::<ControllerConfig>("controller") {
        Ok(c) => vec![scheduling(&c), locking(&c), core(&c), governor(&c)],
        Err(e) => vec![Check::fail("real time", e.to_string(), "fix [controller]")],
    }
}
