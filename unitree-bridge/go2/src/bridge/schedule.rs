//! The Go2 bridge's decisions as a pure state machine: time and the newest command in, the sport
//! requests to send out. Never reads a clock, touches DDS or logs, so every rule is unit-tested.
//!
//! Rules: the robot walks only on a command that the watchdog ([`decide`]) passes; a new command
//! sample is sent at once and then re-sent every period while it stays fresh. Anything else (no
//! command yet, stale, expired, hold, not finite, shutdown) is zero: `StopMove` once when the
//! verdict turns to zero, then `Move` zero every period.

#![forbid(unsafe_code)]

use obqac_ipc::VelocityCommand;
use obqac_unitree::bridge::{Decision, ZeroReason, decide};

use crate::config::{Go2Config, VelocityLimits};

/// One sport request to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SportCall {
    /// `Move` at `(vx, vy, vyaw)`, clamped to the limits.
    Move([f64; 3]),
    /// `StopMove`.
    StopMove,
}

/// What to send after a step: `StopMove` first when both are set.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sends {
    /// `StopMove` now.
    pub stop_move: bool,
    /// `Move` now.
    pub move_at: Option<[f64; 3]>,
    /// The verdict differs from the previous one (walking, or zero for another reason).
    pub verdict_changed: bool,
}

impl Sends {
    /// The calls in the order they go out.
    pub fn calls(&self) -> impl Iterator<Item = SportCall> {
        self.stop_move.then_some(SportCall::StopMove).into_iter().chain(self.move_at.map(SportCall::Move))
    }
}

/// Where the bridge is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Commanding the robot.
    Running,
    /// Zero until `until_ns`, whatever the commands say.
    Stopping {
        /// The end of the shutdown zeroing.
        until_ns: u64,
    },
    /// Nothing more is sent.
    Stopped,
}

/// The schedule's state between steps.
#[derive(Debug, Clone)]
pub struct Schedule {
    period_ns: u64,
    timeout_ns: u64,
    shutdown_ns: u64,
    limits: VelocityLimits,
    phase: Phase,
    newest: Option<VelocityCommand>,
    next_send_ns: u64,
    /// The previous verdict: `None` before the first step, `Some(None)` walking.
    verdict: Option<Option<ZeroReason>>,
}

impl Schedule {
    /// A schedule from a validated `[go2]` section.
    pub fn new(cfg: &Go2Config) -> Self {
        Self {
            period_ns: cfg.period_ns(),
            timeout_ns: (cfg.command_timeout_s * 1e9) as u64,
            shutdown_ns: (cfg.shutdown_zero_s * 1e9) as u64,
            limits: cfg.limits(),
            phase: Phase::Running,
            newest: None,
            next_send_ns: 0,
            verdict: None,
        }
    }

    /// Where the bridge is.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The verdict of the previous step: `None` walking, `Some(reason)` zero.
    pub fn verdict(&self) -> Option<ZeroReason> {
        self.verdict.flatten()
    }

    /// When the caller must step again even if nothing arrives: the next periodic send, or the
    /// moment the walking command goes stale or expires, whichever is first.
    pub fn wake_at_ns(&self) -> Option<u64> {
        if self.phase == Phase::Stopped {
            return None;
        }
        let stale =
            self.newest.as_ref().filter(|_| self.verdict == Some(None)).map(|c| {
                c.t_computed_ns.saturating_add(self.timeout_ns).min(c.valid_until_ns).saturating_add(1)
            });
        Some(stale.map_or(self.next_send_ns, |s| s.min(self.next_send_ns)))
    }

    /// One step at `now_ns`, with the newest command sample that arrived since the previous one.
    pub fn step(&mut self, now_ns: u64, sample: Option<VelocityCommand>) -> Sends {
        let new_sample = sample.is_some();
        if let Some(s) = sample {
            self.newest = Some(s);
        }
        let decision = match self.phase {
            Phase::Running => decide(self.newest.as_ref(), now_ns, self.timeout_ns),
            Phase::Stopping { until_ns } if now_ns < until_ns => Decision::Zero(ZeroReason::Shutdown),
            Phase::Stopping { .. } | Phase::Stopped => {
                self.phase = Phase::Stopped;
                return Sends::default();
            }
        };
        let verdict = match decision {
            Decision::Walk { .. } => None,
            Decision::Zero(r) => Some(r),
        };
        let changed = self.verdict != Some(verdict);
        let was_zero = matches!(self.verdict, Some(Some(_)));
        self.verdict = Some(verdict);
        let due = now_ns >= self.next_send_ns;
        let mut out = Sends { verdict_changed: changed, ..Sends::default() };
        match decision {
            Decision::Walk { u, .. } if due || changed || new_sample => out.move_at = Some(self.clamp(u)),
            Decision::Zero(_) if changed && !was_zero => {
                out.stop_move = true;
                out.move_at = Some([0.0; 3]);
            }
            Decision::Zero(_) if due => out.move_at = Some([0.0; 3]),
            _ => {}
        }
        if out.move_at.is_some() {
            self.next_send_ns = now_ns.saturating_add(self.period_ns);
        }
        out
    }

    /// A stop request at `now_ns`: `StopMove` and zero at once (even if zero already), then zero
    /// every period for the shutdown time.
    pub fn stop(&mut self, now_ns: u64) -> Sends {
        if self.phase == Phase::Running {
            self.phase = Phase::Stopping { until_ns: now_ns.saturating_add(self.shutdown_ns) };
        }
        self.verdict = Some(Some(ZeroReason::Shutdown));
        self.next_send_ns = now_ns.saturating_add(self.period_ns);
        Sends { stop_move: true, move_at: Some([0.0; 3]), verdict_changed: true }
    }

    /// A sport service appeared (a new reader of our requests): while zero it gets a `StopMove`
    /// of its own, since one sent before it was there is lost (the topic is volatile).
    pub fn service_appeared(&mut self, now_ns: u64) -> Sends {
        if self.phase == Phase::Stopped || !matches!(self.verdict, Some(Some(_))) {
            return Sends::default();
        }
        self.next_send_ns = now_ns.saturating_add(self.period_ns);
        Sends { stop_move: true, move_at: Some([0.0; 3]), verdict_changed: false }
    }

    /// `u = (omega_z, v_x, v_y, v_z)` as `Move`'s `(x, y, z)`, within the limits.
    fn clamp(&self, u: [f64; 4]) -> [f64; 3] {
        let l = &self.limits;
        [u[1].clamp(-l.backward, l.forward), u[2].clamp(-l.lateral, l.lateral), u[0].clamp(-l.yaw, l.yaw)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::ControllerState;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn cmd(t: u64, u: [f64; 4]) -> VelocityCommand {
        VelocityCommand {
            seq: 1,
            t_computed_ns: t,
            valid_until_ns: t + 500 * MS,
            u,
            body_height_m: f64::NAN,
            ..VelocityCommand::default()
        }
    }

    fn schedule() -> Schedule {
        Schedule::new(&Go2Config::default())
    }

    #[test]
    fn zero_until_the_first_command_is_stop_move_then_zero_move_at_the_rate() {
        let mut s = schedule();
        let first = s.step(1_000 * MS, None);
        assert_eq!(first.calls().collect::<Vec<_>>(), [SportCall::StopMove, SportCall::Move([0.0; 3])]);
        assert_eq!(s.step(1_010 * MS, None), Sends::default(), "not due yet");
        let again = s.step(1_020 * MS, None);
        assert_eq!(again.calls().collect::<Vec<_>>(), [SportCall::Move([0.0; 3])], "no second StopMove");
        assert_eq!(s.wake_at_ns(), Some(1_040 * MS));
    }

    #[test]
    fn a_command_is_sent_at_once_then_at_the_rate_and_clamped() {
        let mut s = schedule();
        s.step(0, None);
        let t = 5 * MS;
        let out = s.step(t, Some(cmd(t, [9.0, 0.4, -9.0, 0.0])));
        assert_eq!(out.calls().collect::<Vec<_>>(), [SportCall::Move([0.4, -0.6, 2.0])]);
        assert!(out.verdict_changed);
        assert_eq!(s.step(t + 10 * MS, None), Sends::default());
        assert_eq!(s.step(t + 20 * MS, None).move_at, Some([0.4, -0.6, 2.0]));
        // a new sample goes out at once, between periods
        assert_eq!(
            s.step(t + 25 * MS, Some(cmd(t + 25 * MS, [0.0, -5.0, 0.0, 0.0]))).move_at,
            Some([-1.0, 0.0, 0.0])
        );
    }

    #[test]
    fn stale_expired_hold_and_nan_stop_with_one_stop_move() {
        let t = 100 * MS;
        let mut s = schedule();
        s.step(t, Some(cmd(t, [0.0, 0.5, 0.0, 0.0])));
        assert_eq!(s.wake_at_ns(), Some(t + 20 * MS), "the next send");
        assert!(s.step(t + 95 * MS, None).move_at.is_some());
        assert_eq!(
            s.wake_at_ns(),
            Some(t + 100 * MS + 1),
            "wakes when the command goes stale, before the next send"
        );
        let stale = s.step(t + 101 * MS, None);
        assert!(stale.stop_move && stale.move_at == Some([0.0; 3]));
        assert_eq!(s.verdict(), Some(ZeroReason::Stale));
        for (c, why) in [
            (VelocityCommand { valid_until_ns: t + 1, ..cmd(t, [0.0, 0.5, 0.0, 0.0]) }, ZeroReason::Expired),
            (VelocityCommand::hold(2, t, 200 * MS, ControllerState::Hold), ZeroReason::Hold),
            (cmd(t, [0.0, f64::NAN, 0.0, 0.0]), ZeroReason::NotFinite),
        ] {
            let mut s = schedule();
            s.step(t, Some(cmd(t, [0.0, 0.5, 0.0, 0.0])));
            let out = s.step(t + 2, Some(c));
            assert_eq!(
                out.calls().collect::<Vec<_>>(),
                [SportCall::StopMove, SportCall::Move([0.0; 3])],
                "{why:?}"
            );
            assert_eq!(s.verdict(), Some(why));
        }
    }

    #[test]
    fn shutdown_is_stop_move_then_zero_for_the_shutdown_time_whatever_comes() {
        let t = 10 * MS;
        let mut s = schedule();
        s.step(t, Some(cmd(t, [0.0, 0.5, 0.0, 0.0])));
        let out = s.stop(t + MS);
        assert_eq!(out.calls().collect::<Vec<_>>(), [SportCall::StopMove, SportCall::Move([0.0; 3])]);
        let later = s.step(t + 21 * MS, Some(cmd(t + 21 * MS, [0.0, 0.5, 0.0, 0.0])));
        assert_eq!(later.calls().collect::<Vec<_>>(), [SportCall::Move([0.0; 3])]);
        assert_eq!(s.step(t + 102 * MS, None), Sends::default());
        assert_eq!(s.phase(), Phase::Stopped);
        assert_eq!(s.wake_at_ns(), None);
    }

    #[test]
    fn a_service_that_appears_while_zero_gets_its_own_stop_move() {
        let mut s = schedule();
        assert_eq!(s.service_appeared(0), Sends::default(), "nothing before the first verdict");
        s.step(0, None);
        let out = s.service_appeared(5 * MS);
        assert_eq!(out.calls().collect::<Vec<_>>(), [SportCall::StopMove, SportCall::Move([0.0; 3])]);
        s.step(10 * MS, Some(cmd(10 * MS, [0.0, 0.5, 0.0, 0.0])));
        assert_eq!(s.service_appeared(11 * MS), Sends::default(), "walking: no StopMove");
    }

    proptest! {
        #[test]
        fn never_above_the_limits_and_zero_whenever_the_watchdog_says_so(
            u in proptest::array::uniform4(any::<f64>()), dt in 0u64..1_000_000_000, hold in any::<bool>(),
        ) {
            let mut s = schedule();
            let c = VelocityCommand { hold: hold as u8, ..cmd(MS, u) };
            let out = s.step(MS + dt, Some(c));
            let [x, y, z] = out.move_at.unwrap();
            prop_assert!((-1.0..=1.5).contains(&x) && y.abs() <= 0.6 && z.abs() <= 2.0);
            if hold || dt > 100 * MS || !u.iter().all(|v| v.is_finite()) {
                prop_assert_eq!([x, y, z], [0.0; 3]);
                prop_assert!(out.stop_move);
            }
        }
    }
}
