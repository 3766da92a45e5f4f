//! Remote-controller takeover against the running stack: the fake Go1's simulated remote
//! (`sim/remote`) presses buttons and moves sticks in the real HighState `wirelessRemote` block,
//! the real bridge decodes it, and the controller acts on it. Checked on the controller's status
//! and on what the fake robot's body does.

use crate::common;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::Hil;
use obqac::stack::FakeRemote;
use obqac_core::sim::Scenario;
use obqac_ipc::remote::Buttons as B;
use obqac_ipc::remote::TakeoverCause;
use obqac_ipc::{ControllerState, ControllerStatus, CtlCommand, IpcConfig, RemoteInput, RemoteInputMode};

/// The defaults of `[remote]`.
pub(crate) const PAUSE: u16 = B::L1 | B::X;
const RESUME: u16 = B::L1 | B::Y;

/// The simulated remote in the test's hand (unwrapping).
pub(crate) struct Remote(FakeRemote);

impl Remote {
    pub(crate) fn new(h: &Hil) -> Self {
        Self(FakeRemote::new(&IpcConfig { prefix: h.stack.spec.prefix.clone() }).unwrap())
    }

    fn send(&mut self, input: RemoteInput) {
        self.0.send(input).unwrap();
    }

    pub(crate) fn buttons(&mut self, buttons: u16) {
        self.0.buttons(buttons).unwrap();
    }

    fn sticks(&mut self, sticks: [f32; 4]) {
        self.0.sticks(sticks).unwrap();
    }

    pub(crate) fn release(&mut self) {
        self.buttons(0);
    }
}

fn status(h: &Hil) -> ControllerStatus {
    *h.obs.last_status().expect("a status")
}

pub(crate) fn wait_status(
    h: &mut Hil,
    what: &str,
    timeout: Duration,
    cond: impl Fn(&ControllerStatus) -> bool,
) -> ControllerStatus {
    h.wait_for(timeout, what, |o| o.last_status().is_some_and(&cond));
    status(h)
}

pub(crate) fn state(s: &ControllerStatus) -> ControllerState {
    ControllerState::from_u8(s.state)
}

/// Waits until the statuses show the remote's buttons as `buttons` (the press reached the loop).
pub(crate) fn wait_buttons_seen(h: &mut Hil, buttons: u16) {
    wait_status(h, &format!("buttons {buttons:#06x} in the status"), Duration::from_secs(3), |s| {
        s.remote_buttons == buttons
    });
}

fn walking(h: &mut Hil) {
    h.wait_for(Duration::from_secs(10), "the robot walking", |o| {
        o.truth().is_some_and(|t| t.u_true[1].abs() > 0.05)
    });
}

/// Tracking and walking, resuming by `ctl` after a transient input hold (a stale input on a
/// loaded machine, which is not what these tests test).
fn tracking_and_walking(h: &mut Hil) {
    for _ in 0..5 {
        h.wait_for(Duration::from_secs(10), "walking, or an input hold", |o| {
            let Some(s) = o.last_status() else { return false };
            let walking = o.truth().is_some_and(|t| t.u_true[1].abs() > 0.05);
            (walking && state(s) == ControllerState::Tracking)
                || (state(s) == ControllerState::Hold && s.hold_causes & INPUT_CAUSES != 0)
        });
        if state(&status(h)) == ControllerState::Tracking {
            return;
        }
        h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(15));
    }
    panic!("not tracking after 5 resumes: {:?}", status(h));
}

/// Waits for the first takeover hold after `before` takeovers (resuming by `ctl` when a
/// transient input hold came first: a takeover counts only while tracking).
fn takeover_hold(h: &mut Hil, before: u32) -> ControllerStatus {
    for _ in 0..5 {
        let s = wait_status(h, "a takeover (or an input) hold", Duration::from_secs(3), |s| {
            s.remote_takeovers > before
                || (state(s) == ControllerState::Hold && s.hold_causes & INPUT_CAUSES != 0)
        });
        if s.remote_takeovers > before {
            return *h.obs.statuses.iter().find(|s| s.remote_takeovers > before).unwrap();
        }
        h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(15));
    }
    panic!("no takeover after 5 resumes: {:?}", status(h));
}

/// Hold causes of unhealthy inputs and of a loaded machine (late cycles, a stalled loop).
const INPUT_CAUSES: u32 = ControllerStatus::HOLD_POSE_STALE
    | ControllerStatus::HOLD_GNSS_QUALITY
    | ControllerStatus::HOLD_ROBOT_LINK
    | ControllerStatus::HOLD_IMU
    | ControllerStatus::HOLD_DEADLINE
    | ControllerStatus::HOLD_STALL;

pub(crate) fn standing(h: &mut Hil, after_ns: u64) {
    h.wait_for(Duration::from_secs(2), "the robot standing", |o| {
        o.truth().is_some_and(|t| t.t_ns > after_ns && t.u_true.iter().all(|v| v.abs() < 1e-9))
    });
}

fn launch(name: &str) -> Hil {
    let mut h = common::launch(name, Scenario::FieldCircle, &["[fake_go1]\nvelocity_tau_s = 0.0\n"], 5);
    h.start_tracking();
    walking(&mut h);
    h
}

fn finish(mut h: Hil) {
    let bad = h.stack.shutdown(Duration::from_secs(3));
    assert!(bad.is_empty(), "processes that did not exit 0 on SIGTERM: {bad:?}");
}

#[test]
fn remote_pause_holds_in_the_cycle_seen_resume_is_refused_while_unhealthy_and_sticks_take_over() {
    let _x = common::shared();
    let mut h = launch("remote_pause");
    let mut remote = Remote::new(&h);
    remote.release();
    wait_buttons_seen(&mut h, 0);
    let seen_from = h.obs.statuses.len();

    // pause: the very status that first shows the combination is a hold with the remote's cause
    remote.buttons(PAUSE);
    let s = wait_status(&mut h, "a remote pause hold", Duration::from_secs(3), |s| {
        state(s) == ControllerState::Hold
    });
    let first =
        *h.obs.statuses[seen_from..].iter().find(|s| s.remote_buttons & PAUSE == PAUSE).expect("seen");
    assert_eq!(state(&first), ControllerState::Hold, "the pause was seen in a cycle that still tracked");
    assert_ne!(first.hold_causes & ControllerStatus::HOLD_REMOTE_PAUSE, 0, "causes {:#x}", first.hold_causes);
    assert_eq!(first.u, [0.0; 4]);
    assert_eq!(s.remote_pauses, 1);
    standing(&mut h, s.t_ns);
    remote.release();
    wait_buttons_seen(&mut h, 0);

    // resume refused while the GNSS driver is dead (pose stale)
    assert!(h.stack.kill("obqac-gps"));
    wait_status(&mut h, "pose stale", Duration::from_secs(3), |s| {
        s.hold_causes & ControllerStatus::HOLD_POSE_STALE != 0
    });
    remote.buttons(RESUME);
    let s = wait_status(&mut h, "a refused remote resume", Duration::from_secs(3), |s| s.remote_refused >= 1);
    assert_eq!((state(&s), s.remote_resumes), (ControllerState::Hold, 0));
    remote.release();
    wait_buttons_seen(&mut h, 0);
    h.stack.start("obqac-gps").unwrap();

    // resume once healthy: a press each second until one is accepted (healthy_before_resume_s)
    let mut presses = 0;
    while status(&h).remote_resumes == 0 {
        presses += 1;
        assert!(presses <= 20, "no remote resume accepted after {presses} presses");
        remote.buttons(RESUME);
        let before = status(&h);
        let s = wait_status(&mut h, "a remote resume outcome", Duration::from_secs(3), |s| {
            s.remote_resumes + s.remote_refused > before.remote_resumes + before.remote_refused
        });
        remote.release();
        wait_buttons_seen(&mut h, 0);
        if s.remote_resumes == 0 {
            h.run_for(Duration::from_millis(500));
        }
    }
    // the accepted resume went to tracking in its own cycle
    let resumed = *h.obs.statuses.iter().rev().find(|s| s.remote_resumes == 1).unwrap();
    let first = h.obs.statuses.iter().find(|s| s.remote_resumes == 1).unwrap();
    assert!(
        state(first) == ControllerState::Tracking || first.hold_causes & INPUT_CAUSES != 0,
        "resume accepted but not tracking: {first:?}"
    );
    assert_eq!(resumed.remote_refused, status(&h).remote_refused);
    tracking_and_walking(&mut h);

    // takeover: a stick beyond the deadband (0.3) holds; one inside it does not
    remote.sticks([0.0, 0.2, 0.0, 0.0]);
    wait_buttons_seen(&mut h, 0);
    h.run_for(Duration::from_millis(500));
    let s = status(&h);
    assert_eq!(s.remote_takeovers, 0, "a stick inside the deadband took over");
    tracking_and_walking(&mut h);
    remote.sticks([0.0, 0.0, 0.6, 0.0]);
    let s = takeover_hold(&mut h, 0);
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_REMOTE_TAKEOVER, 0, "causes {:#x}", s.hold_causes);
    assert_eq!(s.remote_takeovers, 1);
    assert_eq!(TakeoverCause::from_u8(s.remote_last_takeover), TakeoverCause::Stick);
    standing(&mut h, s.t_ns);
    // the takeover is an operator hold: no auto resume, and ctl resume works as usual
    remote.sticks([0.0; 4]);
    h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(10));
    tracking_and_walking(&mut h);
    let s = status(&h);
    assert_eq!((s.remote_pauses, s.remote_resumes, s.remote_takeovers), (1, 1, 1));
    assert!(s.power_w.is_finite() && s.power_w > 0.0, "power {}", s.power_w);
    drop(remote);
    finish(h);
}

#[test]
fn an_all_zero_remote_block_changes_nothing_and_a_garbled_one_holds_and_never_resumes() {
    let _x = common::shared();
    let mut h = launch("remote_garbage");
    let mut remote = Remote::new(&h);
    remote.send(RemoteInput { mode: RemoteInputMode::Raw as u8, raw: [0; 40], ..RemoteInput::default() });
    h.run_for(Duration::from_secs(2));
    let s = status(&h);
    assert_eq!((s.remote_pauses, s.remote_takeovers, s.remote_invalid, s.remote_resumes), (0, 0, 0, 0));
    assert!(
        h.obs.statuses.iter().all(|s| s.hold_causes & !INPUT_CAUSES == 0),
        "a hold not caused by an input"
    );
    tracking_and_walking(&mut h);

    // random bytes in every HighState: implausible sticks hold (any doubt means hold) ...
    remote.send(RemoteInput { mode: RemoteInputMode::Random as u8, ..RemoteInput::default() });
    let s = takeover_hold(&mut h, 0);
    assert!(s.remote_invalid > 0);
    assert_eq!(TakeoverCause::from_u8(s.remote_last_takeover), TakeoverCause::Implausible);
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_REMOTE_TAKEOVER, 0, "causes {:#x}", s.hold_causes);
    // ... and never resume, however long it lasts
    h.run_for(Duration::from_secs(4));
    let s = status(&h);
    assert_eq!((state(&s), s.remote_resumes), (ControllerState::Hold, 0));
    assert!(s.remote_invalid > 10, "implausible blocks counted: {}", s.remote_invalid);
    // the resume buttons exactly, but NaN sticks: still no resume
    let mut raw = [0u8; 40];
    raw[2..4].copy_from_slice(&RESUME.to_le_bytes());
    raw[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    remote.send(RemoteInput { mode: RemoteInputMode::Raw as u8, raw, ..RemoteInput::default() });
    h.run_for(Duration::from_secs(2));
    let s = status(&h);
    assert_eq!((state(&s), s.remote_resumes), (ControllerState::Hold, 0));
    drop(remote);
    finish(h);
}

/// `obqac fake-remote --config FILE ARGS...` started against the stack (it holds its input for
/// `--for` seconds, then releases and exits).
fn fake_remote(h: &Hil, args: &[&str]) -> Child {
    fake_remote_command(h, args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap()
}

/// `obqac fake-remote --config FILE ARGS...`, not started yet.
fn fake_remote_command(h: &Hil, args: &[&str]) -> Command {
    let mut cmd = Command::new(obqac::stack::test_binary("obqac"));
    cmd.arg("fake-remote").arg("--config").arg(&h.stack.config_path).args(args);
    cmd
}

/// Waits (polling the stack) for `child` to exit 0 within 10 s.
fn exits_ok(h: &mut Hil, mut child: Child) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            assert!(status.success(), "obqac fake-remote: {status}: {err}");
            return;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "obqac fake-remote did not exit");
        h.run_for(Duration::from_millis(20));
    }
}

#[test]
fn obqac_fake_remote_presses_pause_and_resume_and_moves_a_stick_on_the_fake_go1() {
    let _x = common::shared();
    let mut h = launch("remote_cli");
    // a name that is no button is refused before anything is sent (exit status 2)
    let out = fake_remote_command(&h, &["--press", "L1+NOPE"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`NOPE` is not a button name"));
    let out = fake_remote_command(&h, &["--sticks", "0,0.5"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("4 values"));
    assert_eq!(status(&h).remote_buttons, 0, "nothing was sent");

    // the pause combination, held for a second: a remote pause hold, then released
    let cli = fake_remote(&h, &["--press", "L1+X", "--for", "1"]);
    let s = wait_status(&mut h, "a remote pause from obqac fake-remote", Duration::from_secs(5), |s| {
        s.remote_pauses == 1
    });
    assert_eq!(state(&s), ControllerState::Hold);
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_REMOTE_PAUSE, 0, "causes {:#x}", s.hold_causes);
    assert_eq!(s.remote_buttons, PAUSE);
    exits_ok(&mut h, cli);
    wait_buttons_seen(&mut h, 0);
    assert_eq!(state(&status(&h)), ControllerState::Hold, "a pause holds until a resume");

    // the resume combination: pressed until accepted (inputs healthy long enough)
    let mut presses = 0;
    while status(&h).remote_resumes == 0 {
        presses += 1;
        assert!(presses <= 20, "no remote resume accepted after {presses} presses");
        let before = status(&h);
        let cli = fake_remote(&h, &["--press", "L1+Y", "--for", "0.5"]);
        wait_status(&mut h, "a remote resume outcome", Duration::from_secs(5), |s| {
            s.remote_resumes + s.remote_refused > before.remote_resumes + before.remote_refused
        });
        exits_ok(&mut h, cli);
        wait_buttons_seen(&mut h, 0);
    }
    tracking_and_walking(&mut h);

    // a stick beyond the deadband: a takeover, its cause the stick
    let cli = fake_remote(&h, &["--sticks", "0,0,-0.6,0", "--for", "3"]);
    let s = takeover_hold(&mut h, 0);
    assert_ne!(s.hold_causes & ControllerStatus::HOLD_REMOTE_TAKEOVER, 0, "causes {:#x}", s.hold_causes);
    assert_eq!(TakeoverCause::from_u8(s.remote_last_takeover), TakeoverCause::Stick);
    exits_ok(&mut h, cli);
    h.ctl_until_accepted(CtlCommand::Resume, Duration::from_secs(10));
    tracking_and_walking(&mut h);

    // garbage in every HighState: an implausible block holds and is named the cause
    let cli = fake_remote(&h, &["--garbage", "--for", "3"]);
    let s = takeover_hold(&mut h, 1);
    assert_eq!(TakeoverCause::from_u8(s.remote_last_takeover), TakeoverCause::Implausible);
    exits_ok(&mut h, cli);
    let s = status(&h);
    // random buttons may also count as pauses (a hold either way), never as a resume
    assert_eq!((state(&s), s.remote_resumes), (ControllerState::Hold, 1));
    assert!(s.remote_pauses >= 1 && s.remote_invalid > 0);
    finish(h);
}
