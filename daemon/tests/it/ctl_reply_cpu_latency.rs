//! `ctl status` carries the daemon's CPU latency request as the loop thread's real-time set-up
//! achieved it: state, errno and the bound asked for, stored by the loop thread
//! ([`Shared::store_cpu_latency`]) and read by the reply.

use obqac_daemon::engine::Engine;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::telemetry::Shared;
use obqac_ipc::rt_thread::{CpuLatencyError, CpuLatencyState, RtRequest, RtSetup, setup_this_thread};
use obqac_ipc::{ConfigFile, CtlCommand, CtlRequest};

fn engine(text: &str) -> Engine {
    Engine::new(Box::new(Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap()))
}

fn status(e: &mut Engine, shared: &Shared) -> obqac_ipc::CtlReply {
    e.begin_cycle(1_000_000_000);
    e.handle_request(
        &CtlRequest { seq: 1, command: CtlCommand::Status as u8, _pad: [0; 7] },
        1_000_000_000,
        shared,
    )
}

/// A set-up whose request was refused with `errno`, asking for `us`.
fn refused(errno: i32, us: i32) -> RtSetup {
    let mut s = setup_this_thread(RtRequest { cpu_latency_us: -1, ..RtRequest::NOTHING });
    s.cpu_latency = Some(Err(CpuLatencyError {
        path: "/dev/cpu_dma_latency".into(),
        us,
        source: std::io::Error::from_raw_os_error(errno),
    }));
    s
}

#[test]
fn a_refused_request_is_reported_with_its_reason_and_bound() {
    let mut e = engine("[controller]\npose_source = \"odometry\"\n");
    assert_eq!(e.prepared().cfg.controller().cpu_latency_us, 0, "the default asks for 0 us");
    for (errno, us, state) in
        [(libc::EACCES, 0, CpuLatencyState::NoPermission), (libc::ENOENT, 20, CpuLatencyState::NoDevice)]
    {
        let shared = Shared::default();
        shared.store_cpu_latency(&refused(errno, us));
        let r = status(&mut e, &shared);
        assert_eq!(
            (CpuLatencyState::from_u8(r.cpu_latency), r.cpu_latency_errno, r.cpu_latency_us),
            (state, errno, us)
        );
    }
    let shared = Shared::default();
    shared.store_cpu_latency(&refused(libc::EACCES, 0));
    let r = status(&mut e, &shared);
    assert_eq!(
        CpuLatencyState::from_u8(r.cpu_latency).describe(r.cpu_latency_errno, r.cpu_latency_us),
        "not held: no permission (Permission denied; asked 0 us)"
    );
}

#[test]
fn what_the_set_up_achieved_is_what_the_reply_says() {
    let mut e = engine("[controller]\npose_source = \"odometry\"\ncpu_latency_us = 50\n");
    let c = e.prepared().cfg.controller();
    let req = obqac_daemon::runtime::rt_request(c);
    assert_eq!(req.cpu_latency_us, 50, "the configured bound reaches the request");
    let setup = std::thread::spawn(move || setup_this_thread(req)).join().unwrap();
    let shared = Shared::default();
    shared.store_cpu_latency(&setup);
    let r = status(&mut e, &shared);
    assert_eq!(r.cpu_latency_us, 50);
    match &setup.cpu_latency {
        Some(Ok(_)) => assert_eq!(
            (CpuLatencyState::from_u8(r.cpu_latency), r.cpu_latency_errno),
            (CpuLatencyState::Held, 0)
        ),
        Some(Err(err)) => {
            assert_ne!(CpuLatencyState::from_u8(r.cpu_latency), CpuLatencyState::Held, "{err}");
            assert_eq!(r.cpu_latency_errno, err.errno());
        }
        None => panic!("asked for 50 us"),
    }
    let off = engine("[controller]\npose_source = \"odometry\"\ncpu_latency_us = -1\n");
    let shared = Shared::default();
    shared.store_cpu_latency(&setup_this_thread(obqac_daemon::runtime::rt_request(
        off.prepared().cfg.controller(),
    )));
    let r = status(&mut engine("[controller]\npose_source = \"odometry\"\n"), &shared);
    assert_eq!((CpuLatencyState::from_u8(r.cpu_latency), r.cpu_latency_us), (CpuLatencyState::Off, -1));
}

#[test]
fn the_bound_is_range_checked_through_the_declaration() {
    for bad in ["-2", "100001"] {
        let text = format!("[controller]\npose_source = \"odometry\"\ncpu_latency_us = {bad}\n");
        let err = Prepared::from_file(&ConfigFile::parse(&text, "t.toml").unwrap(), None).err().expect(bad);
        let msg = format!("{err:#}");
        assert!(msg.contains("controller.cpu_latency_us") && msg.contains("-1"), "{msg}");
    }
}
