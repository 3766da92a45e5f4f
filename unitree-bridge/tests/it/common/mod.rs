//! Shared harness of the end-to-end tests: real processes, real UDP on 127.0.0.1 (ports picked by
//! the kernel), a private iceoryx2 prefix per test, and polling with deadlines instead of sleeps.
//!
//! Each [`Stack`] guards its prefix ([`PrefixGuard`]): when the stack drops, whatever the prefix's
//! processes left in `/dev/shm` and `/tmp/iceoryx2` is cleaned up, and the test fails if anything
//! stays. Declare the stack before every [`Proc`] and every iceoryx2 node of its prefix, so that
//! those drop (stopped and reaped) first.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use obqac_ipc::IpcConfig;
use obqac_ipc::cleanup::PrefixGuard;
use obqac_unitree::codec::{HIGH_CMD_LEN, HighCmd, HighState, WireCrc};

pub const BRIDGE: &str = env!("CARGO_BIN_EXE_obqac-bridge");
pub const FAKE_GO1: &str = env!("CARGO_BIN_EXE_obqac-fake-go1");

/// A private stack: a config file with its own iceoryx2 prefix. On drop the file is removed and the
/// prefix is cleaned and checked for leftovers (the test fails if any remain): declare it before
/// the stack's processes and nodes.
pub struct Stack {
    pub name: String,
    pub ipc: IpcConfig,
    pub config: PathBuf,
    /// Last field: drops after everything else of the stack.
    _guard: PrefixGuard,
}

impl Stack {
    /// `sections` is TOML appended after `[ipc]` (e.g. a `[bridge]` and a `[fake_go1]` section).
    pub fn new(name: &str, sections: &str) -> Self {
        let pid = std::process::id();
        let guard = PrefixGuard::new(format!("t_bridge_{name}_{pid}"));
        let ipc = guard.ipc();
        let config = std::env::temp_dir().join(format!("obqac_{name}_{pid}.toml"));
        std::fs::write(&config, format!("[ipc]\nprefix = \"{}\"\n\n{sections}\n", ipc.prefix)).unwrap();
        Self { name: name.to_string(), ipc, config, _guard: guard }
    }

    fn log_path(&self, what: &str) -> PathBuf {
        std::env::temp_dir().join(format!("obqac_{}_{}_{what}.log", self.name, std::process::id()))
    }

    /// Starts `obqac-bridge --config <this stack> args...`.
    pub fn bridge(&self, args: &[&str]) -> Proc {
        self.bridge_env(args, &[])
    }

    /// Starts `obqac-bridge --config <this stack> args...` with extra environment variables.
    pub fn bridge_env(&self, args: &[&str], env: &[(&str, &str)]) -> Proc {
        Proc::spawn(BRIDGE, &self.config, args, env, self.log_path("bridge"))
    }

    /// Starts `obqac-fake-go1 --config <this stack> --bind 127.0.0.1:0 args...`.
    pub fn fake_go1(&self, args: &[&str]) -> Proc {
        let mut all = vec!["--bind", "127.0.0.1:0"];
        all.extend_from_slice(args);
        Proc::spawn(FAKE_GO1, &self.config, &all, &[], self.log_path("fake_go1"))
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.config);
    }
}

/// A spawned binary, stopped (SIGTERM, then SIGKILL) when dropped so no test leaves it behind.
pub struct Proc {
    child: Option<Child>,
    /// The address it printed as `listening on ADDR`.
    pub addr: SocketAddr,
    pub log: PathBuf,
}

impl Proc {
    fn spawn(bin: &str, config: &PathBuf, args: &[&str], env: &[(&str, &str)], log: PathBuf) -> Self {
        let stderr = std::fs::File::create(&log).unwrap();
        let mut child = Command::new(bin)
            .arg("--config")
            .arg(config)
            .args(args)
            .env("RUST_LOG", "info")
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut proc = Self { child: Some(child), addr: "0.0.0.0:0".parse().unwrap(), log };
        let line = rx.recv_timeout(Duration::from_secs(10)).unwrap_or_else(|_| {
            panic!("{bin} did not print its address; log:\n{}", proc.log_text());
        });
        proc.addr = line.strip_prefix("listening on ").expect(&line).parse().unwrap();
        proc
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Sends SIGTERM.
    pub fn sigterm(&self) {
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(self.pid(), libc::SIGTERM) };
    }

    /// Non-blocking: the exit status if it has exited.
    pub fn try_exit(&mut self) -> Option<ExitStatus> {
        self.child.as_mut().unwrap().try_wait().unwrap()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let Some(mut child) = self.child.take() else { return };
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        // SAFETY: signalling our own child by its pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.kill();
        let _ = child.wait();
    }
}

/// Calls `f` every millisecond until it returns `Some` or `timeout` passes.
pub fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A UDP socket on 127.0.0.1 that plays the robot for the bridge.
pub struct FakeRobotSocket {
    pub socket: UdpSocket,
    pub addr: SocketAddr,
}

impl FakeRobotSocket {
    pub fn new() -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        let one: libc::c_int = 1;
        // SAFETY: setsockopt on our socket with a c_int option value that lives for the call.
        let rc = unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_TIMESTAMPNS,
                (&one as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        assert_eq!(rc, 0, "SO_TIMESTAMPNS");
        let addr = socket.local_addr().unwrap();
        Self { socket, addr }
    }

    /// The next datagram decoded as HighCmd, with its source and the kernel's arrival time
    /// ([`realtime_ns`] clock), so a test thread that runs late does not blame the bridge.
    pub fn recv_cmd(&self) -> Option<(HighCmd, WireCrc, SocketAddr, u64)> {
        let (buf, len, from, t) = self.recv_raw()?;
        assert_eq!(len, HIGH_CMD_LEN, "the bridge only sends HighCmd");
        let d = HighCmd::decode(&buf[..len]).expect("the bridge sends valid HighCmd");
        Some((d.packet, d.crc, from, t))
    }

    fn recv_raw(&self) -> Option<([u8; 2048], usize, SocketAddr, u64)> {
        let mut buf = [0u8; 2048];
        let mut name: libc::sockaddr_in = unsafe { std::mem::zeroed() };
        let mut iov = libc::iovec { iov_base: buf.as_mut_ptr().cast(), iov_len: buf.len() };
        let mut control = [0u64; 16];
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_name = (&mut name as *mut libc::sockaddr_in).cast();
        msg.msg_namelen = std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t;
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control.as_mut_ptr().cast();
        msg.msg_controllen = std::mem::size_of_val(&control);
        // SAFETY: every pointer in msg refers to a live local buffer of the stated size.
        let n = unsafe { libc::recvmsg(self.socket.as_raw_fd(), &mut msg, 0) };
        if n < 0 {
            return None;
        }
        let mut t = realtime_ns();
        // SAFETY: walking the control buffer the kernel filled, with the libc CMSG helpers.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMPNS {
                    let ts = std::ptr::read_unaligned(libc::CMSG_DATA(c) as *const libc::timespec);
                    t = ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        let ip = std::net::Ipv4Addr::from(u32::from_be(name.sin_addr.s_addr));
        let from = SocketAddr::from((ip, u16::from_be(name.sin_port)));
        Some((buf, n as usize, from, t))
    }

    /// Discards every datagram already queued.
    pub fn drain(&self) {
        self.socket.set_nonblocking(true).unwrap();
        while self.recv_raw().is_some() {}
        self.socket.set_nonblocking(false).unwrap();
    }

    /// Sends a HighState to `to`.
    pub fn send_state(&self, s: &HighState, to: SocketAddr) {
        self.socket.send_to(&s.encode(WireCrc::Encrypted), to).unwrap();
    }
}

/// `CLOCK_REALTIME` in ns, the clock of the kernel's receive timestamps.
pub fn realtime_ns() -> u64 {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap();
    d.as_nanos() as u64
}

/// True when a HighCmd asks for no motion.
pub fn is_zero(c: &HighCmd) -> bool {
    c.velocity == [0.0, 0.0] && c.yaw_speed == 0.0
}
