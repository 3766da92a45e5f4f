//! The deadline rules of the loop, driven through the engine with a controlled clock: a cycle that
//! wakes later than `max_lateness_s` or computes longer than the budget publishes hold in that same
//! cycle; a burst of `overrun_burst` such cycles latches a fault.

use obqac_daemon::engine::Engine;
use obqac_daemon::prepared::Prepared;
use obqac_daemon::telemetry::Shared;
use obqac_ipc::{ConfigFile, ControllerState, CtlCommand, CtlRequest, RobotState};

const TS_NS: u64 = 50_000_000;

fn engine() -> Engine {
    let text = "[controller]\npose_source = \"odometry\"\nhealthy_before_resume_s = 0.0\nmax_lateness_s = 0.01\n\
                overrun_burst = 3\n[path]\nkind = \"circle\"\nanchor = \"start_pose\"\n";
    Engine::new(Box::new(Prepared::from_file(&ConfigFile::parse(text, "t.toml").unwrap(), None).unwrap()))
}

/// One cycle at grid time `now`, waking `late_ns` late, with fresh odometry at the origin; the
/// controller's step takes 1 us.
fn cycle(e: &mut Engine, now: u64, late_ns: u64, cmd: Option<CtlCommand>) -> obqac_ipc::VelocityCommand {
    cycle_computing(e, now, late_ns, cmd, 1_000)
}

/// As [`cycle`], with a controller step that takes `step_ns` by the engine's clock: the clock
/// reads `start` at the step's start (its first reading in a tracking cycle) and `step_ns` more
/// at its end; every reading after that advances 1 us.
fn cycle_computing(
    e: &mut Engine,
    now: u64,
    late_ns: u64,
    cmd: Option<CtlCommand>,
    step_ns: u64,
) -> obqac_ipc::VelocityCommand {
    e.inputs.robot = Some(RobotState {
        t_rx_ns: now - 1_000_000,
        imu_rpy: [0.0, 0.0, 0.0],
        body_height: 0.29,
        ..RobotState::default()
    });
    e.begin_cycle(now);
    if let Some(c) = cmd {
        let r =
            e.handle_request(&CtlRequest { seq: 1, command: c as u8, _pad: [0; 7] }, now, &Shared::default());
        assert_eq!(r.outcome, 0, "{c:?}");
    }
    let start = now + late_ns + 10_000;
    let readings = std::cell::Cell::new(0u64);
    e.end_cycle(now, now + late_ns, || {
        let n = readings.get();
        readings.set(n + 1);
        match n {
            0 => start,
            n => start + step_ns + (n - 1) * 1_000,
        }
    })
    .command
}

/// Three healthy cycles from `t0`, the operator's start, then 20 cycles tracking on time; returns
/// the next cycle's index.
fn tracking_on_time(e: &mut Engine, t0: u64) -> u64 {
    for i in 0..3 {
        cycle(e, t0 + i * TS_NS, 50_000, None);
    }
    cycle(e, t0 + 3 * TS_NS, 50_000, Some(CtlCommand::Start));
    let mut k = 4;
    for _ in 0..20 {
        assert_eq!(cycle(e, t0 + k * TS_NS, 50_000, None).hold, 0, "tracking on time");
        k += 1;
    }
    k
}

#[test]
fn a_late_wake_up_publishes_hold_in_that_cycle_and_a_burst_latches_a_fault() {
    let mut e = engine();
    let t0 = 1_000_000_000;
    let mut k = tracking_on_time(&mut e, t0);
    // one wake-up 11 ms late: hold in that cycle, tracking goes on afterwards
    let late = cycle(&mut e, t0 + k * TS_NS, 11_000_000, None);
    k += 1;
    assert_eq!((late.hold, late.u), (1, [0.0; 4]));
    let next = cycle(&mut e, t0 + k * TS_NS, 50_000, None);
    k += 1;
    assert_eq!(next.hold, 0);
    assert_eq!(ControllerState::from_u8(next.state), ControllerState::Tracking);
    // 9 ms late is within the limit
    assert_eq!(cycle(&mut e, t0 + k * TS_NS, 9_000_000, None).hold, 0);
    k += 1;
    // three late cycles in a row latch a fault
    let mut last = next;
    for _ in 0..3 {
        last = cycle(&mut e, t0 + k * TS_NS, 20_000_000, None);
        k += 1;
        assert_eq!(last.hold, 1);
    }
    assert_eq!(ControllerState::from_u8(last.state), ControllerState::Fault);
    assert_eq!(cycle(&mut e, t0 + k * TS_NS, 50_000, None).hold, 1, "a latched fault keeps holding");
}

#[test]
fn a_step_over_the_compute_budget_publishes_hold_in_that_cycle_and_a_burst_latches_a_fault() {
    let mut e = engine();
    let budget = e.prepared().budget_ns();
    let t0 = 1_000_000_000;
    let mut k = tracking_on_time(&mut e, t0);
    // a step just within the budget moves the robot
    let within = cycle_computing(&mut e, t0 + k * TS_NS, 50_000, None, budget);
    k += 1;
    assert_eq!(within.hold, 0, "a step of exactly the budget is within it");
    // one step over the budget: its result is not sent, hold in that cycle, tracking goes on
    let over = cycle_computing(&mut e, t0 + k * TS_NS, 50_000, None, budget + 1_000);
    k += 1;
    assert_eq!((over.hold, over.u), (1, [0.0; 4]));
    let next = cycle(&mut e, t0 + k * TS_NS, 50_000, None);
    k += 1;
    assert_eq!(next.hold, 0);
    assert_eq!(ControllerState::from_u8(next.state), ControllerState::Tracking);
    // three in a row latch a fault
    let mut last = next;
    for _ in 0..3 {
        last = cycle_computing(&mut e, t0 + k * TS_NS, 50_000, None, 2 * budget);
        k += 1;
        assert_eq!(last.hold, 1);
    }
    assert_eq!(ControllerState::from_u8(last.state), ControllerState::Fault);
}
