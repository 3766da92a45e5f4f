//! The one real-time thread set-up of the stack (the controller's loop thread and the bridge's send
//! thread): 1 ns timer slack, CPU pinning, `SCHED_FIFO`, `mlockall` and a pre-faulted stack, each
//! only when asked for, each best effort. What failed is reported, never fatal: a process without
//! the rights runs without real-time priority and says so (ros2_control does the same).
//!
//! Both configuration sections name the request the same way: `core`, `priority`, `lock_memory`.

/// What a thread asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtRequest {
    /// Pin the calling thread to this CPU (`None`: leave the affinity as it is).
    pub core: Option<usize>,
    /// `SCHED_FIFO` at this priority, 1..=99 (0: stay `SCHED_OTHER`).
    pub priority: i32,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` the process.
    pub lock_memory: bool,
}

/// What the set-up achieved: each requested step's result, or why not.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtSetup {
    /// Pinned to this core, or why not (`None`: not asked).
    pub pinned: Option<Result<usize, String>>,
    /// `SCHED_FIFO` at this priority, or why not (`None`: not asked).
    pub fifo: Option<Result<i32, String>>,
    /// `mlockall` succeeded, or why not (`None`: not asked).
    pub mlock: Option<Result<(), String>>,
    /// The 1 ns timer slack was set, or why not (the 50 us default shows up as wake-up jitter).
    pub slack: Result<(), String>,
}

impl RtSetup {
    /// Every step that was asked for and failed, in words.
    pub fn failures(&self) -> Vec<String> {
        let mut out = vec![];
        if let Some(Err(e)) = &self.pinned {
            out.push(e.clone());
        }
        if let Some(Err(e)) = &self.fifo {
            out.push(e.clone());
        }
        if let Some(Err(e)) = &self.mlock {
            out.push(e.clone());
        }
        if let Err(e) = &self.slack {
            out.push(e.clone());
        }
        out
    }
}

fn errno_text(what: &str) -> String {
    let e = std::io::Error::last_os_error();
    let hint = match e.raw_os_error() {
        Some(libc::EPERM) => " (needs CAP_SYS_NICE / CAP_IPC_LOCK or LimitRTPRIO / LimitMEMLOCK)",
        Some(libc::ENOMEM) => " (RLIMIT_MEMLOCK too small)",
        Some(libc::EINVAL) => " (no such CPU in the process's CPU mask?)",
        _ => "",
    };
    format!("{what}: {e}{hint}")
}

/// Applies `req` to the calling thread (and, for `lock_memory`, the process). Call on the thread
/// that will run the loop, after its ports exist and before the loop starts: the messages are
/// built here, never in the loop.
pub fn setup_this_thread(req: RtRequest) -> RtSetup {
    // SAFETY: prctl(PR_SET_TIMERSLACK) only changes the calling thread's timer slack.
    let slack = if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } == 0 {
        Ok(())
    } else {
        Err(errno_text("prctl(PR_SET_TIMERSLACK)"))
    };
    let pinned = req.core.map(|core| {
        if core >= libc::CPU_SETSIZE as usize {
            return Err(format!("cannot pin to core {core}: beyond CPU_SETSIZE"));
        }
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays within it (checked
        // above); sched_setaffinity(0) changes the calling thread only.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(core, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 { Ok(core) } else { Err(errno_text(&format!("pin to core {core}"))) }
    });
    let fifo = (req.priority > 0).then(|| {
        let param = libc::sched_param { sched_priority: req.priority };
        // SAFETY: plain syscall on the calling thread (pid 0) with a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            Ok(req.priority)
        } else {
            Err(errno_text(&format!("sched_setscheduler(SCHED_FIFO, {})", req.priority)))
        }
    });
    let mlock = req.lock_memory.then(|| {
        // SAFETY: mlockall has no memory-safety preconditions.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            Ok(())
        } else {
            Err(errno_text("mlockall"))
        }
    });
    prefault_stack();
    RtSetup { pinned, fifo, mlock, slack }
}

/// Touches 64 KiB of the stack so that the loop's first deep call does not page-fault.
#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; 64 * 1024];
    for b in buf.iter_mut().step_by(4096) {
        // SAFETY: writing to our own stack buffer; volatile so the touch is not optimised away.
        unsafe { std::ptr::write_volatile(b, 1) };
    }
    std::hint::black_box(&buf);
}

/// Moves the calling thread back to `SCHED_OTHER` (priority 0). A thread inherits the scheduling
/// policy of the thread that spawned it, so a helper thread spawned by a `SCHED_FIFO` loop would
/// otherwise compete with that loop at real-time priority. Lowering is always permitted; the CPU
/// affinity is left as it is.
pub fn demote_this_thread() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is the calling thread; param lives for the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn current_cpus() -> Vec<usize> {
        // SAFETY: a zeroed set is valid; sched_getaffinity(0) fills it for the calling thread.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set), 0);
            (0..libc::CPU_SETSIZE as usize).filter(|c| libc::CPU_ISSET(*c, &set)).collect()
        }
    }

    #[test]
    fn nothing_asked_changes_nothing_but_the_slack() {
        std::thread::spawn(|| {
            let before = current_cpus();
            let s = setup_this_thread(RtRequest { core: None, priority: 0, lock_memory: false });
            assert_eq!((s.pinned, s.fifo, s.mlock), (None, None, None));
            assert_eq!(current_cpus(), before);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn pinning_moves_the_calling_thread_only_and_a_bad_core_is_reported() {
        std::thread::spawn(|| {
            let allowed = current_cpus();
            let core = *allowed.last().unwrap();
            let s = setup_this_thread(RtRequest { core: Some(core), priority: 0, lock_memory: false });
            assert_eq!(s.pinned, Some(Ok(core)));
            assert_eq!(current_cpus(), [core]);
            let s = setup_this_thread(RtRequest { core: Some(1023), priority: 0, lock_memory: false });
            assert!(matches!(s.pinned, Some(Err(_))) || allowed.contains(&1023), "{s:?}");
            assert!(!s.failures().is_empty() || allowed.contains(&1023));
        })
        .join()
        .unwrap();
    }

    #[test]
    fn a_fifo_request_is_granted_or_explained() {
        std::thread::spawn(|| {
            let s = setup_this_thread(RtRequest { core: None, priority: 10, lock_memory: false });
            match s.fifo {
                Some(Ok(p)) => {
                    assert_eq!(p, 10);
                    // SAFETY: query of the calling thread's policy.
                    assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_FIFO);
                    demote_this_thread().unwrap();
                    // SAFETY: as above.
                    assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_OTHER);
                }
                Some(Err(e)) => assert!(e.contains("SCHED_FIFO"), "{e}"),
                None => panic!("asked for SCHED_FIFO"),
            }
        })
        .join()
        .unwrap();
    }
}
