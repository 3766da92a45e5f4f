//! Shared set-up of the hardware-in-the-loop tests.

#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

pub mod live_client;

use obqac::stack::{GO2_PROCESSES, Observer, PROCESSES, Stack, StackSpec};
use obqac_core::sim::run::{Start, trial_rng};
use obqac_core::sim::{Experiment, Scenario};
use obqac_ipc::cleanup::PrefixGuard;
use obqac_ipc::{ConfigFile, ControllerState, CtlCommand, CtlOutcome};

/// Values every HIL stack uses on top of the scenario: realistic sensor noise and actuator lag, no
/// real-time priority (tests share two cores), and freshness limits that tolerate a loaded CI
/// machine (the fault tests tighten what they test).
pub const HIL_BASE: &str = "\
[fake_sensors]\ngps_noise_m = [0.01, 0.01, 0.02]\nheading_noise_rad = 0.005\ngps_rate_hz = 50.0\n\
[fake_go1]\nvelocity_tau_s = 0.1\n\
[sim]\nnoise_pos_sigma_m = 0.01\nnoise_heading_sigma_rad = 0.005\nactuator_tau_s = 0.1\n\
[controller]\npriority = 0\nimu_max_age_s = 0.25\ngnss_max_age_s = 0.5\nrobot_max_age_s = 0.3\n";

/// The stacks of this test binary: one exclusive or up to `SHARED_STACKS` shared at a time.
static STACKS: Stacks = Stacks {
    held: Mutex::new(Held { shared: 0, exclusive: false, exclusive_waiting: 0 }),
    changed: Condvar::new(),
};

/// Shared stacks that may run at once. Each is seven processes at 20-500 Hz but uses only a few per
/// cent of a core (a 2-core machine stays 80-95 % idle through the HIL tests with four at once);
/// four match the workspace's four test threads (.cargo/config.toml).
const SHARED_STACKS: u32 = 4;

struct Stacks {
    held: Mutex<Held>,
    changed: Condvar,
}

struct Held {
    shared: u32,
    exclusive: bool,
    /// Exclusive tests waiting for the shared ones to end: no new shared stack starts meanwhile,
    /// or with four test threads the shared tests would keep the machine and starve them.
    exclusive_waiting: u32,
}

/// A slot of [`STACKS`], given back on drop (also when the test panics).
pub struct StackSlot {
    exclusive: bool,
}

impl Stacks {
    fn take(&'static self, exclusive: bool) -> StackSlot {
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        if exclusive {
            held.exclusive_waiting += 1;
            held = self
                .changed
                .wait_while(held, |h| h.exclusive || h.shared > 0)
                .unwrap_or_else(|e| e.into_inner());
            held.exclusive_waiting -= 1;
            held.exclusive = true;
        } else {
            let busy = |h: &mut Held| h.exclusive || h.exclusive_waiting > 0 || h.shared >= SHARED_STACKS;
            held = self.changed.wait_while(held, busy).unwrap_or_else(|e| e.into_inner());
            held.shared += 1;
        }
        StackSlot { exclusive }
    }
}

impl Drop for StackSlot {
    fn drop(&mut self) {
        let mut held = STACKS.held.lock().unwrap_or_else(|e| e.into_inner());
        if self.exclusive {
            held.exclusive = false;
        } else {
            held.shared -= 1;
        }
        STACKS.changed.notify_all();
    }
}

/// The machine for this test's stack alone: for the tests whose assertions are about the loop's
/// timing or a watchdog's latency (deadline misses, the zero-velocity time of a kill). Cargo
/// already runs the test binaries one after another.
pub fn exclusive() -> StackSlot {
    STACKS.take(true)
}

/// A slot beside other shared stacks (at most `SHARED_STACKS` in all): for the tests whose timing
/// margins hold with other stacks on the machine (the safety net's two-period bound was measured at
/// 11-51 ms of 106 ms under a parallel build; the tracking comparisons run with limits that cause
/// no hold; the fault tests whose bounds are seconds).
pub fn shared() -> StackSlot {
    STACKS.take(false)
}

/// Makes sure the stack's binaries exist next to the test binary (built here when this test crate
/// runs alone).
pub fn ensure_binaries() {
    for p in PROCESSES.iter().chain(&GO2_PROCESSES) {
        obqac::stack::test_binary(p);
    }
}

/// A launched stack with its observer and the experiment it runs.
pub struct Hil {
    pub stack: Stack,
    pub obs: Observer,
    pub exp: Experiment,
    pub start: obqac_core::model::State,
    /// Dropped last (after the processes were killed and the observer's node closed): removes
    /// what the prefix left in shared memory and fails the test if anything stays.
    _guard: PrefixGuard,
}

/// Launches `scenario` with `HIL_BASE` and then each of `extras` (TOML) laid over it, the robot
/// starting at a random start of `seed`.
pub fn launch(name: &str, scenario: Scenario, extras: &[&str], seed: u64) -> Hil {
    ensure_binaries();
    let mut user = ConfigFile::parse(HIL_BASE, "hil base").unwrap();
    for extra in extras {
        user.overlay(&ConfigFile::parse(extra, name).unwrap());
    }
    let exp = Experiment::new(Some(scenario), &user).unwrap();
    let start = Start::Random.pose(&exp.reference, &exp.sim, &mut trial_rng(seed, 0));
    let run_dir: PathBuf = std::env::temp_dir().join(format!("obqac-hil-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run_dir);
    let prefix = format!("t_hil_{name}_{}", std::process::id());
    let spec = StackSpec::new(run_dir, &prefix, &exp.file, start).unwrap();
    let guard = PrefixGuard::new(&prefix);
    let stack = Stack::launch(spec).unwrap();
    let obs = Observer::new(&prefix).unwrap();
    Hil { stack, obs, exp, start, _guard: guard }
}

impl Hil {
    /// Polls for `d`, failing if a process died.
    pub fn run_for(&mut self, d: Duration) {
        let t0 = Instant::now();
        while t0.elapsed() < d {
            self.alive();
            self.obs.poll_for(Duration::from_millis(10)).unwrap();
        }
    }

    /// Panics with the log of any process that ended.
    pub fn alive(&mut self) {
        if let Err(e) = self.stack.check_alive() {
            panic!("{e}");
        }
    }

    /// Polls until `cond` holds, or panics after `timeout` with `what`.
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        what: &str,
        mut cond: impl FnMut(&mut Observer) -> bool,
    ) -> Duration {
        let t0 = Instant::now();
        loop {
            self.alive();
            self.obs.poll().unwrap();
            if cond(&mut self.obs) {
                return t0.elapsed();
            }
            assert!(
                t0.elapsed() < timeout,
                "timed out after {timeout:?} waiting for {what}; run dir {}",
                self.stack.spec.run_dir.display()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The controller's newest state.
    pub fn state(&self) -> Option<ControllerState> {
        self.obs.last_status().map(|s| ControllerState::from_u8(s.state))
    }

    /// Sends `command` until the daemon accepts it (inputs healthy long enough), or panics.
    pub fn ctl_until_accepted(&mut self, command: CtlCommand, timeout: Duration) {
        let t0 = Instant::now();
        loop {
            self.alive();
            self.obs.poll().unwrap();
            if let Ok(r) = self.obs.ctl(command)
                && r.outcome == CtlOutcome::Accepted as u8
            {
                return;
            }
            assert!(t0.elapsed() < timeout, "{command:?} not accepted within {timeout:?}");
            self.obs.poll_for(Duration::from_millis(50)).unwrap();
        }
    }

    /// Waits for the first status, then starts tracking.
    pub fn start_tracking(&mut self) {
        self.wait_for(Duration::from_secs(30), "the first controller status", |o| o.last_status().is_some());
        self.ctl_until_accepted(CtlCommand::Start, Duration::from_secs(30));
        self.wait_for(Duration::from_secs(5), "tracking", |o| {
            o.last_status().is_some_and(|s| ControllerState::from_u8(s.state) == ControllerState::Tracking)
        });
    }

    /// Speed of the fake robot's body, from its ground truth (planar, m/s, plus |yaw rate|).
    pub fn robot_speed(&self) -> f64 {
        self.obs.truth().map_or(f64::NAN, |t| t.u_true[1].hypot(t.u_true[2]) + t.u_true[0].abs())
    }
}

impl Drop for Hil {
    /// Kills what is left and removes the run folder, unless the test failed (then the logs, the
    /// configuration and the recording stay for the post-mortem, and the path is in the message).
    fn drop(&mut self) {
        for p in self.stack.spec.processes() {
            self.stack.kill(p);
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.stack.spec.run_dir);
        }
    }
}
