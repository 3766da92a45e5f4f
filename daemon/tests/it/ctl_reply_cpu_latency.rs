//! `ctl status` carries the daemon's CPU latency request as the loop thread stored it in the shared
//! atomics: state, errno and the bound asked for.

use std::sync::atomic::Ordering;

use obqac_daemon::engine::Engine;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::telemetry::Shared;
use obqac_ipc::rt_thread::{CpuLatencyState, RtRequest, setup_this_thread};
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

#[test]
fn the_status_reply_carries_the_cpu_latency_request_from_the_shared_atomics() {
    let mut e = engine("[controller]\npose_source = \"odometry\"\n");
    assert_eq!(e.prepared().cfg.controller().cpu_latency_us, 0, "the default asks for 0 us");
    let shared = Shared::default();
    shared.cpu_latency_state.store(CpuLatencyState::NoPermission as u8, Ordering::Relaxed);
    shared.cpu_latency_errno.store(libc::EACCES, Ordering::Relaxed);
    shared.cpu_latency_us.store(0, Ordering::Relaxed);
    let r = status(&mut e, &shared);
    assert_eq!((r.cpu_latency, r.cpu_latency_errno, r.cpu_latency_us), (2, libc::EACCES, 0));
    assert_eq!(
        CpuLatencyState::from_u8(r.cpu_latency).describe(r.cpu_latency_errno, r.cpu_latency_us),
        "not held: no permission (Permission denied; asked 0 us)"
    );
}

#[test]
fn what_the_set_up_achieved_is_what_the_reply_says() {
    // The same steps as `runtime::spawn`: set up, store, answer.
    let mut e = engine("[controller]\npose_source = \"odometry\"\ncpu_latency_us = 50\n");
    let c = e.prepared().cfg.controller();
    let req = RtRequest { cpu_latency_us: c.cpu_latency_us, ..RtRequest::NOTHING };
    let setup = std::thread::spawn(move || setup_this_thread(req)).join().unwrap();
    let (state, errno, us) = setup.cpu_latency_state();
    let shared = Shared::default();
    shared.cpu_latency_state.store(state as u8, Ordering::Relaxed);
    shared.cpu_latency_errno.store(errno, Ordering::Relaxed);
    shared.cpu_latency_us.store(us, Ordering::Relaxed);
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
    assert_eq!(off.prepared().cfg.controller().cpu_latency_us, -1);
    let s = setup_this_thread(RtRequest { cpu_latency_us: -1, ..RtRequest::NOTHING });
    assert_eq!(s.cpu_latency_state(), (CpuLatencyState::Off, 0, -1));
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
