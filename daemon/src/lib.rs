//! The controller daemon's runtime (`obqac-controller`): pose assembly, the state machine, the
//! real-time loop on an absolute time grid, deadlines, reload, telemetry, the recorder and the
//! systemd protocol (through [`obqac_ipc::sd_notify`]).
//!
//! Threads: the **loop thread** (`obqac-rt`, pinned, SCHED_FIFO when permitted) owns every iceoryx2
//! port and runs [`engine::Engine`] once per period; the **main thread** owns the signals, the
//! reload (parse, validate, build), the recorder and all log output. They share only atomics
//! ([`telemetry::Shared`]) and three bounded lock-free SPSC rings (records out, prepared
//! configurations in, retired configurations out).

pub mod driver_watch;
pub mod engine;
pub mod event_log;
pub mod loop_timer;
pub mod pose;
pub mod prepared;
pub mod recorder;
pub mod reload;
pub mod remote;
pub mod runtime;
pub mod safety;
pub mod state_machine;
pub mod supervisor;
pub mod telemetry;
pub mod view;
