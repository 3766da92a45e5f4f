//! Publish and receive through real iceoryx2 shared memory, in a private prefix.

use std::time::Duration;

use obqac_ipc::cleanup::PrefixGuard;
use obqac_ipc::services::{GNSS_FIX, VELOCITY_COMMAND};
use obqac_ipc::{
    ControllerState, GnssFix, IpcConfig, TopicPublisher, TopicSubscriber, VelocityCommand, create_node,
    mono_ns,
};

/// A private prefix and its guard; the guard must outlive every node of the prefix (declare it first).
fn private_ipc(tag: &str) -> (PrefixGuard, IpcConfig) {
    let guard = PrefixGuard::new(format!("t_{tag}_{}", std::process::id()));
    let ipc = guard.ipc();
    (guard, ipc)
}

#[test]
fn newest_sample_reaches_a_subscriber_and_wakes_it() {
    let (_guard, ipc) = private_ipc("pubsub");
    let node = create_node(&ipc, "test_pub").unwrap();
    let sub_node = create_node(&ipc, "test_sub").unwrap();
    let publisher = TopicPublisher::new(&node, GNSS_FIX).unwrap();
    let subscriber = TopicSubscriber::new(&sub_node, GNSS_FIX).unwrap();
    for seq in 1..=3 {
        let fix = GnssFix { seq, quality: 4, ..GnssFix::default() };
        publisher.publish(fix).unwrap();
    }
    assert!(subscriber.wait(Duration::from_millis(500)));
    let newest = subscriber.latest().unwrap().unwrap();
    assert_eq!(newest.seq, 3);
    assert_eq!(subscriber.latest().unwrap(), None);
}

#[test]
fn prefixes_isolate_stacks() {
    let (_guard_a, ipc_a) = private_ipc("iso_a");
    let (_guard_b, ipc_b) = private_ipc("iso_b");
    let a = create_node(&ipc_a, "a").unwrap();
    let b = create_node(&ipc_b, "b").unwrap();
    let publisher = TopicPublisher::new(&a, VELOCITY_COMMAND).unwrap();
    let subscriber = TopicSubscriber::new(&b, VELOCITY_COMMAND).unwrap();
    publisher.publish(VelocityCommand::hold(1, mono_ns(), 1, ControllerState::Idle)).unwrap();
    assert!(!subscriber.wait(Duration::from_millis(50)));
    assert_eq!(subscriber.latest().unwrap(), None);
}

#[test]
fn hold_commands_are_never_applicable() {
    let now = mono_ns();
    let hold = VelocityCommand::hold(1, now, 1_000_000, ControllerState::Tracking);
    assert!(!hold.is_applicable(now));
    let go = VelocityCommand { hold: 0, u: [0.1, 0.2, 0.0, 0.0], valid_until_ns: now + 10, ..hold };
    assert!(go.is_applicable(now));
    assert!(!go.is_applicable(now + 11));
    let nan = VelocityCommand { u: [f64::NAN, 0.0, 0.0, 0.0], ..go };
    assert!(!nan.is_applicable(now));
}

#[test]
fn ages_of_never_past_and_slightly_future_stamps() {
    use obqac_ipc::{NEVER, age_ns};
    assert_eq!(age_ns(0, 100), NEVER);
    assert_eq!(age_ns(40, 100), 60);
    // stamped by another core just after the reader took its clock
    assert_eq!(age_ns(100_500, 100_000), 0);
    assert_eq!(age_ns(200_000_000, 1_000), NEVER);
}
