//! `obqac-fake-go2`: the fake Go1's body model and battery ([`obqac_unitree::fake_go1::body`])
//! behind the Go2's DDS interface. It serves the sport service's `Move`, `StopMove` and
//! `BalanceStand` (any other API, posture changes included, is refused and counted), publishes
//! `rt/sportmodestate`, `rt/lowstate` and `rt/wirelesscontroller` (the simulated remote's
//! `RemoteInput`), injects the scripted faults of `[fake_go2]`, and publishes its true pose as
//! `GroundTruth` (simulation only). Its odometry frame is the world ENU frame.

pub mod run;

pub use run::{FakeError, FakeStats, run};
