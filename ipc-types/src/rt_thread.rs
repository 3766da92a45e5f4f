//! The one real-time thread set-up of the stack (the controller's loop thread and the bridge's send
//! thread): 1 ns timer slack, CPU pinning, `SCHED_FIFO`, `mlockall` and a pre-faulted stack, each
//! only when asked for, each best effort. What failed is reported, never fatal: a process without
//! the rights runs without real-time priority and says so (ros2_control does the same).
//!
//! Also the process's CPU latency request (Linux PM QoS, [`CpuLatencyRequest`]): while it is held,
//! no core enters an idle state whose exit latency exceeds the bound, so a wake-up is not delayed
//! by a deep C-state exit. It is best effort like the rest.
//!
//! Both configuration sections name the request the same way: `core`, `priority`, `lock_memory`,
//! `cpu_latency_us`.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What a thread asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtRequest {
    /// Pin the calling thread to this CPU (`None`: leave the affinity as it is).
    pub core: Option<usize>,
    /// `SCHED_FIFO` at this priority, 1..=99 (0: stay `SCHED_OTHER`).
    pub priority: i32,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` the process.
    pub lock_memory: bool,
    /// Hold a CPU latency request of this many microseconds for the process's life
    /// ([`CpuLatencyRequest`]); negative: leave the idle governor alone.
    pub cpu_latency_us: i32,
}

impl RtRequest {
    /// Nothing asked for (the 1 ns timer slack is still set).
    pub const NOTHING: Self = Self { core: None, priority: 0, lock_memory: false, cpu_latency_us: -1 };
}

/// What the set-up achieved: each requested step's result, or why not. Holds the CPU latency
/// request: keep it alive until the process exits (dropping it ends the request).
#[derive(Debug)]
pub struct RtSetup {
    /// Pinned to this core, or why not (`None`: not asked).
    pub pinned: Option<Result<usize, String>>,
    /// `SCHED_FIFO` at this priority, or why not (`None`: not asked).
    pub fifo: Option<Result<i32, String>>,
    /// `mlockall` succeeded, or why not (`None`: not asked).
    pub mlock: Option<Result<(), String>>,
    /// The 1 ns timer slack was set, or why not (the 50 us default shows up as wake-up jitter).
    pub slack: Result<(), String>,
    /// The CPU latency request, held, or why not (`None`: not asked, `cpu_latency_us < 0`).
    pub cpu_latency: Option<Result<CpuLatencyRequest, CpuLatencyError>>,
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
        if let Some(Err(e)) = &self.cpu_latency {
            out.push(e.to_string());
        }
        out
    }

    /// The CPU latency request's state, its errno when it failed (0 otherwise) and the bound asked
    /// for (-1: off), as `obqac ctl status` carries them.
    pub fn cpu_latency_state(&self) -> (CpuLatencyState, i32, i32) {
        match &self.cpu_latency {
            None => (CpuLatencyState::Off, 0, -1),
            Some(Ok(r)) => (CpuLatencyState::Held, 0, r.us()),
            Some(Err(e)) => (e.state(), e.errno(), e.us),
        }
    }

    /// The CPU latency request in words, for the start-up log line.
    pub fn cpu_latency_text(&self) -> String {
        let (state, errno, us) = self.cpu_latency_state();
        state.describe(errno, us)
    }
}

/// The kernel's CPU latency request device (PM QoS `cpu_dma_latency`).
pub const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";

/// Largest bound accepted, us (0.1 s: beyond it no idle state is excluded on any current CPU).
pub const CPU_LATENCY_MAX_US: i32 = 100_000;

/// A held CPU latency request: the open device with the bound written to it as a binary `s32`.
/// The kernel keeps the request while the descriptor is open, so it ends when this is dropped (or
/// the process exits, however it exits).
#[derive(Debug)]
pub struct CpuLatencyRequest {
    file: File,
    us: i32,
    path: PathBuf,
}

impl CpuLatencyRequest {
    /// Holds a request of `us` microseconds on [`CPU_DMA_LATENCY`].
    pub fn open(us: i32) -> Result<Self, CpuLatencyError> {
        Self::open_at(Path::new(CPU_DMA_LATENCY), us)
    }

    /// Holds a request of `us` microseconds on the device at `path` (tests pass a regular file).
    pub fn open_at(path: &Path, us: i32) -> Result<Self, CpuLatencyError> {
        let err = |source| CpuLatencyError { path: path.to_path_buf(), us, source };
        let mut file = std::fs::OpenOptions::new().write(true).open(path).map_err(err)?;
        // One write of exactly 4 bytes: the kernel reads a binary s32 (any other length is parsed
        // as a hex string).
        match file.write(&us.to_ne_bytes()) {
            Ok(4) => Ok(Self { file, us, path: path.to_path_buf() }),
            Ok(n) => Err(err(std::io::Error::other(format!("short write ({n} of 4 bytes)")))),
            Err(e) => Err(err(e)),
        }
    }

    /// The bound written, us.
    pub fn us(&self) -> i32 {
        self.us
    }

    /// The device (or file) held open.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The open descriptor.
    pub fn file(&self) -> &File {
        &self.file
    }
}

/// Why a CPU latency request is not held: the path, the bound and the OS error.
#[derive(Debug)]
pub struct CpuLatencyError {
    /// The device that could not be opened or written.
    pub path: PathBuf,
    /// The bound asked for, us.
    pub us: i32,
    /// The OS error.
    pub source: std::io::Error,
}

impl CpuLatencyError {
    /// The OS error number (0 when it is not an OS error).
    pub fn errno(&self) -> i32 {
        self.source.raw_os_error().unwrap_or(0)
    }

    /// The state `obqac ctl status` reports.
    pub fn state(&self) -> CpuLatencyState {
        match self.source.raw_os_error() {
            Some(libc::EACCES | libc::EPERM | libc::EROFS) => CpuLatencyState::NoPermission,
            Some(libc::ENOENT | libc::ENODEV | libc::ENXIO | libc::ENOTDIR) => CpuLatencyState::NoDevice,
            _ => CpuLatencyState::Failed,
        }
    }
}

impl std::fmt::Display for CpuLatencyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let hint = match self.state() {
            CpuLatencyState::NoPermission => {
                " (the service user needs rw on the device: udev rule 99-obqac-cpu-dma-latency.rules and DeviceAllow in the unit)"
            }
            CpuLatencyState::NoDevice => {
                " (kernel without CONFIG_CPU_IDLE PM QoS, or a container without the device)"
            }
            _ => "",
        };
        write!(
            f,
            "CPU latency request of {} us not held: {}: {}{hint}; idle-state exit latencies add to wake-up lateness",
            self.us,
            self.path.display(),
            self.source
        )
    }
}

impl std::error::Error for CpuLatencyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// The CPU latency request as `obqac ctl status` reports it (`CtlReply::cpu_latency`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum CpuLatencyState {
    /// Not asked for (`cpu_latency_us = -1`).
    #[default]
    Off = 0,
    /// Held.
    Held = 1,
    /// Not held: no permission on the device.
    NoPermission = 2,
    /// Not held: no such device.
    NoDevice = 3,
    /// Not held: another error (see the errno).
    Failed = 4,
}

impl CpuLatencyState {
    /// From the wire byte (unknown values read as failed).
    pub fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::Off,
            1 => Self::Held,
            2 => Self::NoPermission,
            3 => Self::NoDevice,
            _ => Self::Failed,
        }
    }

    /// In words: "held (0 us)", "not held: permission denied (asked 0 us)", "off".
    pub fn describe(self, errno: i32, us: i32) -> String {
        let why = || {
            let e = std::io::Error::from_raw_os_error(errno).to_string();
            // "Permission denied (os error 13)" -> "Permission denied"
            e.split(" (os error").next().unwrap_or(&e).to_string()
        };
        match self {
            Self::Off => "off (cpu_latency_us = -1)".into(),
            Self::Held => format!("held ({us} us)"),
            Self::NoPermission => format!("not held: no permission ({}; asked {us} us)", why()),
            Self::NoDevice => format!("not held: no device ({}; asked {us} us)", why()),
            Self::Failed if errno != 0 => format!("not held: {} (asked {us} us)", why()),
            Self::Failed => format!("not held (asked {us} us; see the log)"),
        }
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
    let cpu_latency = (req.cpu_latency_us >= 0).then(|| CpuLatencyRequest::open(req.cpu_latency_us));
    prefault_stack();
    RtSetup { pinned, fifo, mlock, slack, cpu_latency }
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
            let s = setup_this_thread(RtRequest::NOTHING);
            assert_eq!((&s.pinned, &s.fifo, &s.mlock), (&None, &None, &None));
            assert!(s.cpu_latency.is_none());
            assert_eq!(s.cpu_latency_state(), (CpuLatencyState::Off, 0, -1));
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
            let s = setup_this_thread(RtRequest { core: Some(core), ..RtRequest::NOTHING });
            assert_eq!(s.pinned, Some(Ok(core)));
            assert_eq!(current_cpus(), [core]);
            let s = setup_this_thread(RtRequest { core: Some(1023), ..RtRequest::NOTHING });
            assert!(matches!(s.pinned, Some(Err(_))) || allowed.contains(&1023), "{s:?}");
            assert!(!s.failures().is_empty() || allowed.contains(&1023));
        })
        .join()
        .unwrap();
    }

    #[test]
    fn a_fifo_request_is_granted_or_explained() {
        std::thread::spawn(|| {
            let s = setup_this_thread(RtRequest { priority: 10, ..RtRequest::NOTHING });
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

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("obqac_cpu_latency_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// True when one of this process's descriptors links to `path`.
    fn fd_open_on(path: &Path) -> bool {
        let path = path.canonicalize().unwrap();
        std::fs::read_dir("/proc/self/fd")
            .unwrap()
            .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
            .any(|target| target == path)
    }

    #[test]
    fn a_request_writes_the_bound_as_a_binary_s32_and_keeps_the_descriptor_open() {
        let dir = temp_dir("held");
        let path = dir.join("cpu_dma_latency");
        std::fs::write(&path, b"").unwrap();
        let req = CpuLatencyRequest::open_at(&path, 12345).unwrap();
        assert_eq!(req.us(), 12345);
        assert_eq!(req.path(), path);
        assert_eq!(std::fs::read(&path).unwrap(), 12345i32.to_ne_bytes());
        assert!(fd_open_on(&path), "the descriptor is open while the request lives");
        // Still open later on: nothing closes it but the drop.
        std::thread::sleep(std::time::Duration::from_millis(20));
        assert!(fd_open_on(&path));
        drop(req);
        assert!(!fd_open_on(&path), "dropping the request closes the descriptor");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_device_is_a_typed_error_naming_the_path_and_the_reason() {
        let path = std::env::temp_dir().join(format!("obqac_no_such_dir_{}", std::process::id())).join("dev");
        let e = CpuLatencyRequest::open_at(&path, 0).unwrap_err();
        assert_eq!(e.state(), CpuLatencyState::NoDevice);
        assert_eq!(e.errno(), libc::ENOENT);
        assert_eq!(e.path, path);
        let text = e.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
        assert!(text.contains("No such file or directory"), "{text}");
        assert!(text.contains("0 us"), "{text}");
        assert_eq!(
            CpuLatencyState::NoDevice.describe(e.errno(), 0),
            "not held: no device (No such file or directory; asked 0 us)"
        );
    }

    #[test]
    fn permission_errors_are_reported_as_no_permission_with_the_fix() {
        for errno in [libc::EACCES, libc::EPERM] {
            let e = CpuLatencyError {
                path: PathBuf::from(CPU_DMA_LATENCY),
                us: 0,
                source: std::io::Error::from_raw_os_error(errno),
            };
            assert_eq!(e.state(), CpuLatencyState::NoPermission);
            assert!(e.to_string().contains("udev rule"), "{e}");
        }
        assert_eq!(CpuLatencyState::Held.describe(0, 50), "held (50 us)");
        assert_eq!(
            CpuLatencyState::from_u8(CpuLatencyState::NoPermission as u8),
            CpuLatencyState::NoPermission
        );
        assert_eq!(CpuLatencyState::from_u8(200), CpuLatencyState::Failed);
    }

    #[test]
    fn the_set_up_holds_the_request_or_says_why_not() {
        std::thread::spawn(|| {
            let s = setup_this_thread(RtRequest { cpu_latency_us: 0, ..RtRequest::NOTHING });
            let (state, errno, us) = s.cpu_latency_state();
            assert_eq!(us, 0);
            match &s.cpu_latency {
                Some(Ok(r)) => {
                    assert_eq!((state, errno), (CpuLatencyState::Held, 0));
                    assert_eq!(r.path(), Path::new(CPU_DMA_LATENCY));
                    assert!(
                        s.failures().is_empty() || s.failures().iter().all(|f| !f.contains("CPU latency"))
                    );
                }
                Some(Err(e)) => {
                    assert_ne!(state, CpuLatencyState::Held);
                    assert!(s.failures().iter().any(|f| f.contains(CPU_DMA_LATENCY)), "{e}");
                }
                None => panic!("asked for a CPU latency request"),
            }
        })
        .join()
        .unwrap();
    }

    /// Where the real device exists and is writable (root, or the udev rule), the kernel's
    /// effective bound (reading the device returns it as a binary s32) is at most ours while the
    /// request is held. Elsewhere this checks nothing beyond the error being typed.
    #[test]
    fn the_real_device_reports_an_effective_bound_no_larger_than_ours() {
        const US: i32 = 4321;
        match CpuLatencyRequest::open(US) {
            Ok(req) => {
                assert!(fd_open_on(Path::new(CPU_DMA_LATENCY)));
                let mut buf = [0u8; 4];
                let mut f = File::open(CPU_DMA_LATENCY).unwrap();
                std::io::Read::read_exact(&mut f, &mut buf).unwrap();
                let effective = i32::from_ne_bytes(buf);
                assert!((0..=US).contains(&effective), "effective {effective} us with {US} us held");
                drop(req);
            }
            Err(e) => assert_ne!(e.state(), CpuLatencyState::Held, "{e}"),
        }
    }
}
