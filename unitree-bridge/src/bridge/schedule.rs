//! The bridge loop's decisions as a pure state machine, fed by the I/O shell ([`super::run`](mod@super::run)) once
//! per wake-up. Given the time, what arrived since the previous step (send-timer expirations, the
//! newest command sample, whether a valid HighState came and when the newest did), it decides
//! whether a HighCmd goes out now and which one (and, when it is zero, why: [`ZeroReason`]),
//! whether a `RobotState` is published, whether the robot link counts as lost, and when the shell
//! must wake up next.
//!
//! Must never: touch a socket, read a clock (time is an argument), log, or allocate. Every rule of
//! the loop is unit-tested here with made-up times.
//!
//! Protocol with the shell: [`Schedule::step`] (or [`Schedule::stop`]) returns what to do; when it
//! returns an [`Outgoing`] datagram, the shell sends it and reports the time `send_to` returned with
//! [`Schedule::sent`], since the spacing of immediate sends and the end of the shutdown are
//! measured from there. Then it sleeps until the send timer fires, a command or a datagram
//! arrives, or [`Schedule::wake_at_ns`] passes.

#![forbid(unsafe_code)]

use obqac_ipc::VelocityCommand;

use super::command::{CmdBuilder, Decision, ZeroReason, decide};
use super::config::BridgeConfig;
use super::state::link_lost;
use crate::codec::{HIGH_CMD_LEN, HighCmd, WireCrc};

/// Immediate sends closer than this to the previous send wait for it, so a flood of command samples
/// cannot flood the robot (at most 10 kHz).
pub const MIN_SEND_GAP_NS: u64 = 100_000;

/// `RobotState` is published at least this often even without HighState, to report link loss.
pub const STATE_HEARTBEAT_NS: u64 = 20_000_000;

/// The times of `[bridge]` the schedule works with, in ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// Send period (`rate_hz`).
    pub period_ns: u64,
    /// A command older than this is stale (`command_timeout_s`).
    pub command_timeout_ns: u64,
    /// No valid HighState for this long is link loss (`link_loss_timeout_s`).
    pub link_loss_timeout_ns: u64,
    /// Zero velocity goes out this long after a stop request (`shutdown_zero_s`).
    pub shutdown_zero_ns: u64,
}

impl Timing {
    /// From a validated `[bridge]` section.
    pub fn new(cfg: &BridgeConfig) -> Self {
        Self {
            period_ns: cfg.period_ns(),
            command_timeout_ns: (cfg.command_timeout_s * 1e9) as u64,
            link_loss_timeout_ns: (cfg.link_loss_timeout_s * 1e9) as u64,
            shutdown_zero_ns: (cfg.shutdown_zero_s * 1e9) as u64,
        }
    }
}

/// What the shell observed since the previous step.
#[derive(Debug, Clone, Copy, Default)]
pub struct Tick {
    /// Monotonic time of this step, read after everything below was received.
    pub now_ns: u64,
    /// Expirations of the send timer since the previous step (0: it did not fire; more than 1: the
    /// loop was late and the periods in between are skipped).
    pub expirations: u64,
    /// The newest command sample received since the previous step, if any.
    pub sample: Option<VelocityCommand>,
    /// Monotonic time of the newest valid HighState, 0 when none yet.
    pub last_rx_ns: u64,
    /// A valid HighState arrived since the previous step.
    pub new_state: bool,
}

/// A HighCmd to send now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outgoing {
    /// The watchdog's verdict: walk with the command, or zero and why.
    pub decision: Decision,
    /// The datagram's fields: the verdict with the limits and the hold behaviour applied.
    pub cmd: HighCmd,
    /// The send-grid deadline this datagram serves, when it is a periodic send.
    pub slot_ns: Option<u64>,
    /// `t_computed_ns` of the newest command sample when this datagram is the first sent since it
    /// arrived (its command-to-wire latency counts).
    pub first_of_sample_ns: Option<u64>,
    /// The verdict differs from the previous datagram's (walking, or zero for another reason); true
    /// for the first datagram.
    pub verdict_changed: bool,
    crc: WireCrc,
}

impl Outgoing {
    /// Why the datagram is zero velocity, `None` when it walks.
    pub fn zero_reason(&self) -> Option<ZeroReason> {
        match self.decision {
            Decision::Walk { .. } => None,
            Decision::Zero(r) => Some(r),
        }
    }

    /// Encodes the datagram (all 129 bytes) with the configured CRC form.
    pub fn encode(&self, out: &mut [u8; HIGH_CMD_LEN]) {
        self.cmd.encode_into(out, self.crc);
    }
}

/// What to do after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// Send this HighCmd now, then report the time with [`Schedule::sent`].
    pub send: Option<Outgoing>,
    /// Send-timer periods skipped because the loop was late (the `overruns` counter).
    pub skipped_slots: u64,
    /// Publish a `RobotState` with this sequence number.
    pub publish_seq: Option<u64>,
    /// No valid HighState within the link-loss timeout (also before the first one).
    pub link_lost: bool,
    /// `link_lost` differs from the previous step's, or this is the first step.
    pub link_changed: bool,
}

/// Where the bridge is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Commanding the robot.
    Running,
    /// Stop requested: zero velocity on the grid until `until_ns`.
    Stopping {
        /// A send completing at or after this ends the shutdown.
        until_ns: u64,
    },
    /// The shutdown zeroing is over: nothing more is sent.
    Stopped,
}

/// The loop's state between steps.
#[derive(Debug, Clone)]
pub struct Schedule {
    timing: Timing,
    builder: CmdBuilder,
    phase: Phase,
    /// The newest command sample received.
    newest: Option<VelocityCommand>,
    /// Deadline of the next send-grid slot.
    next_slot_ns: u64,
    /// When the previous datagram left (0 before the first).
    last_send_ns: u64,
    /// An immediate send is due (new sample, or the verdict turned between walking and zero).
    pending: bool,
    /// The previous datagram walked.
    walking: bool,
    /// The newest sample has not been sent yet.
    sample_unsent: bool,
    /// The previous datagram's verdict: `None` walking, `Some(reason)` zero.
    last_verdict: Option<Option<ZeroReason>>,
    /// The previous step's link verdict.
    last_link_lost: Option<bool>,
    last_publish_ns: u64,
    state_seq: u64,
}

impl Schedule {
    /// A schedule whose first send-grid slot is one period after `start_ns`, sending zero velocity
    /// until the first command.
    pub fn new(cfg: &BridgeConfig, start_ns: u64) -> Self {
        let timing = Timing::new(cfg);
        Self {
            timing,
            builder: CmdBuilder::new(cfg),
            phase: Phase::Running,
            newest: None,
            next_slot_ns: start_ns + timing.period_ns,
            last_send_ns: 0,
            pending: false,
            walking: false,
            sample_unsent: false,
            last_verdict: None,
            last_link_lost: None,
            last_publish_ns: 0,
            state_seq: 0,
        }
    }

    /// The times it works with.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// Where the bridge is in its life.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The newest command sample received.
    pub fn newest(&self) -> Option<&VelocityCommand> {
        self.newest.as_ref()
    }

    /// Deadline of the next send-grid slot (the shell's timer fires then).
    pub fn next_slot_ns(&self) -> u64 {
        self.next_slot_ns
    }

    /// When the shell must wake up even if the send timer has not fired and nothing arrived: for a
    /// deferred immediate send, the moment the walking command goes stale or expires (so the zero
    /// goes out then, not up to a period later), and while stopping two periods after the last
    /// send in case the timer does not fire. `None`: only the timer or an arrival.
    pub fn wake_at_ns(&self) -> Option<u64> {
        match self.phase {
            Phase::Running => {
                let deferred = self.pending.then_some(self.last_send_ns + MIN_SEND_GAP_NS);
                let goes_stale = self.newest.as_ref().filter(|_| self.walking).map(|c| {
                    c.t_computed_ns
                        .saturating_add(self.timing.command_timeout_ns)
                        .min(c.valid_until_ns)
                        .saturating_add(1)
                });
                deferred.into_iter().chain(goes_stale).min()
            }
            Phase::Stopping { .. } => Some(self.last_send_ns + 2 * self.timing.period_ns),
            Phase::Stopped => None,
        }
    }

    /// One wake-up of the loop.
    ///
    /// Running: a HighCmd goes out on every send-grid slot, and at once (but at least
    /// [`MIN_SEND_GAP_NS`] after the previous one) when a new command sample arrived or the verdict
    /// turned between walking and zero. Stopping: zero velocity ([`ZeroReason::Shutdown`]) on
    /// every wake-up, whatever the commands say; nothing is published. Stopped: nothing.
    pub fn step(&mut self, t: &Tick) -> Plan {
        match self.phase {
            Phase::Running => self.running(t),
            Phase::Stopping { .. } => Plan {
                send: Some(self.outgoing(Decision::Zero(ZeroReason::Shutdown), None, None)),
                ..self.quiet()
            },
            Phase::Stopped => self.quiet(),
        }
    }

    /// A stop request at `now_ns`: from now on zero velocity for `shutdown_zero_s`, starting with
    /// the datagram returned (sent at once, not on the grid).
    pub fn stop(&mut self, now_ns: u64) -> Outgoing {
        if self.phase == Phase::Running {
            self.phase = Phase::Stopping { until_ns: now_ns + self.timing.shutdown_zero_ns };
        }
        self.outgoing(Decision::Zero(ZeroReason::Shutdown), None, None)
    }

    /// The datagram of the previous plan left at `t_sent_ns` (the time `send_to` returned, whether
    /// it succeeded or not).
    pub fn sent(&mut self, t_sent_ns: u64) {
        self.last_send_ns = t_sent_ns;
        if matches!(self.phase, Phase::Stopping { until_ns } if t_sent_ns >= until_ns) {
            self.phase = Phase::Stopped;
        }
    }

    fn running(&mut self, t: &Tick) -> Plan {
        let now = t.now_ns;
        let period = self.timing.period_ns;
        // The timer counts the periods since it last fired: serve the newest, skip the rest.
        let (slot_ns, skipped_slots) = match t.expirations {
            0 => (None, 0),
            n => {
                let deadline = self.next_slot_ns + (n - 1) * period;
                self.next_slot_ns += n * period;
                (Some(deadline), n - 1)
            }
        };
        if let Some(c) = t.sample {
            self.newest = Some(c);
            self.pending = true;
            self.sample_unsent = true;
        }

        let decision = decide(self.newest.as_ref(), now, self.timing.command_timeout_ns);
        let walk = matches!(decision, Decision::Walk { .. });
        if walk != self.walking {
            self.pending = true;
        }
        let immediate = self.pending && now >= self.last_send_ns + MIN_SEND_GAP_NS;
        let send = if slot_ns.is_some() || immediate {
            self.walking = walk;
            self.pending = false;
            let first_of_sample_ns = if std::mem::take(&mut self.sample_unsent) {
                self.newest.map(|c| c.t_computed_ns)
            } else {
                None
            };
            Some(self.outgoing(decision, slot_ns, first_of_sample_ns))
        } else {
            None
        };

        let lost = link_lost(t.last_rx_ns, now, self.timing.link_loss_timeout_ns);
        let link_changed = self.last_link_lost != Some(lost);
        self.last_link_lost = Some(lost);
        let publish_seq = (t.new_state || now >= self.last_publish_ns + STATE_HEARTBEAT_NS).then(|| {
            self.state_seq += 1;
            self.last_publish_ns = now;
            self.state_seq
        });
        Plan { send, skipped_slots, publish_seq, link_lost: lost, link_changed }
    }

    fn outgoing(
        &mut self,
        decision: Decision,
        slot_ns: Option<u64>,
        first_of_sample_ns: Option<u64>,
    ) -> Outgoing {
        let verdict = match decision {
            Decision::Walk { .. } => None,
            Decision::Zero(r) => Some(r),
        };
        let verdict_changed = self.last_verdict != Some(verdict);
        self.last_verdict = Some(verdict);
        Outgoing {
            decision,
            cmd: self.builder.high_cmd(&decision),
            slot_ns,
            first_of_sample_ns,
            verdict_changed,
            crc: self.builder.crc(),
        }
    }

    /// A plan that sends and publishes nothing and reports the link as it was.
    fn quiet(&self) -> Plan {
        Plan {
            send: None,
            skipped_slots: 0,
            publish_seq: None,
            link_lost: self.last_link_lost.unwrap_or(true),
            link_changed: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::config::{Gait, HoldBehaviour};
    use crate::codec::mode;
    use obqac_ipc::ControllerState;

    const MS: u64 = 1_000_000;
    /// Start of every test's clock; the grid's first slot is one period later.
    const T0: u64 = 1_000 * MS;

    /// 500 Hz, command timeout 100 ms, link loss 500 ms, shutdown zero 100 ms (the defaults).
    fn schedule() -> Schedule {
        Schedule::new(&BridgeConfig::default(), T0)
    }

    fn walk(t_computed_ns: u64, u: [f64; 4], valid_for_ns: u64) -> VelocityCommand {
        VelocityCommand {
            seq: 1,
            t_computed_ns,
            valid_until_ns: t_computed_ns + valid_for_ns,
            u,
            body_height_m: f64::NAN,
            ..VelocityCommand::default()
        }
    }

    fn at(now_ns: u64) -> Tick {
        Tick { now_ns, ..Tick::default() }
    }

    fn slot(now_ns: u64) -> Tick {
        Tick { now_ns, expirations: 1, ..Tick::default() }
    }

    fn with(now_ns: u64, c: VelocityCommand) -> Tick {
        Tick { now_ns, sample: Some(c), ..Tick::default() }
    }

    /// Steps and acknowledges the send (if any) as completed 10 us later.
    fn step_sent(s: &mut Schedule, t: Tick) -> Plan {
        let plan = s.step(&t);
        if plan.send.is_some() {
            s.sent(t.now_ns + 10_000);
        }
        plan
    }

    #[test]
    fn before_the_first_command_each_slot_sends_zero_because_there_is_no_command() {
        let mut s = schedule();
        assert_eq!(s.step(&at(T0 + MS)).send, None, "nothing between slots");
        let first = step_sent(&mut s, slot(T0 + 2 * MS)).send.expect("a datagram on the slot");
        assert_eq!(first.zero_reason(), Some(ZeroReason::NoCommand));
        assert_eq!(first.slot_ns, Some(T0 + 2 * MS));
        assert_eq!((first.cmd.mode, first.cmd.velocity, first.cmd.yaw_speed), (mode::WALK, [0.0; 2], 0.0));
        assert!(first.verdict_changed, "the first datagram is a change");
        let second = step_sent(&mut s, slot(T0 + 4 * MS)).send.unwrap();
        assert_eq!((second.zero_reason(), second.verdict_changed), (Some(ZeroReason::NoCommand), false));
        assert_eq!(s.wake_at_ns(), None, "nothing to wake for but the timer");
    }

    #[test]
    fn a_new_sample_goes_out_at_once_once_and_then_on_the_slots() {
        let mut s = schedule();
        let c =
            VelocityCommand { body_height_m: 0.25, ..walk(T0 + 500_000, [0.1, 0.5, -0.2, 0.0], 200 * MS) };
        let tx = step_sent(&mut s, with(T0 + 600_000, c)).send.expect("sent at once, no slot");
        assert_eq!(tx.decision, Decision::Walk { u: c.u, body_height_m: 0.25 });
        assert!((tx.cmd.body_height - (0.25 - 0.28)).abs() < 1e-6, "height relative to the default");
        assert_eq!((tx.slot_ns, tx.first_of_sample_ns, tx.verdict_changed), (None, Some(T0 + 500_000), true));
        assert_eq!((tx.cmd.velocity, tx.cmd.yaw_speed), ([0.5, -0.2], 0.1));
        assert_eq!(s.step(&at(T0 + MS)).send, None, "a sample is sent at once only once");
        let on_slot = step_sent(&mut s, slot(T0 + 2 * MS)).send.unwrap();
        assert_eq!((on_slot.zero_reason(), on_slot.first_of_sample_ns), (None, None));
        assert!(!on_slot.verdict_changed);
    }

    #[test]
    fn a_stale_command_is_zeroed_with_reason_stale_exactly_when_it_goes_stale() {
        let mut s = schedule();
        let t_c = T0 + 300_000;
        step_sent(&mut s, with(t_c, walk(t_c, [0.0, 0.4, 0.0, 0.0], 10_000 * MS)));
        let stale_at = t_c + 100 * MS + 1;
        assert_eq!(s.wake_at_ns(), Some(stale_at), "wakes exactly when the command goes stale");
        let tx = step_sent(&mut s, at(stale_at - 1)).send;
        assert_eq!(tx, None, "still fresh at the timeout itself: nothing to send between slots");
        let tx = step_sent(&mut s, at(stale_at)).send.expect("zero goes out at once, not on the slot");
        assert_eq!((tx.zero_reason(), tx.verdict_changed, tx.slot_ns), (Some(ZeroReason::Stale), true, None));
        assert_eq!((tx.cmd.velocity, tx.cmd.yaw_speed), ([0.0; 2], 0.0));
        assert_eq!(s.wake_at_ns(), None, "no longer walking: no stale wake-up");
        let tx = step_sent(&mut s, slot(T0 + 102 * MS)).send.unwrap();
        assert_eq!((tx.zero_reason(), tx.verdict_changed), (Some(ZeroReason::Stale), false));
    }

    #[test]
    fn an_expiring_command_is_zeroed_with_reason_expired_when_valid_until_passes() {
        let mut s = schedule();
        let t_c = T0 + 300_000;
        step_sent(&mut s, with(t_c, walk(t_c, [0.0, 0.4, 0.0, 0.0], 30 * MS)));
        assert_eq!(s.wake_at_ns(), Some(t_c + 30 * MS + 1), "valid_until comes before the timeout");
        let tx = step_sent(&mut s, at(t_c + 30 * MS + 1)).send.expect("zero at once");
        assert_eq!(tx.zero_reason(), Some(ZeroReason::Expired));
    }

    #[test]
    fn hold_and_non_finite_commands_are_zero_with_their_reason() {
        let mut s = schedule();
        let hold = VelocityCommand::hold(1, T0, 200 * MS, ControllerState::Hold);
        let tx = step_sent(&mut s, with(T0 + 200_000, hold)).send.unwrap();
        assert_eq!(tx.zero_reason(), Some(ZeroReason::Hold));
        let nan = walk(T0 + MS, [0.0, f64::NAN, 0.0, 0.0], 200 * MS);
        let tx = step_sent(&mut s, with(T0 + MS, nan)).send.expect("a new sample goes out at once");
        assert_eq!((tx.zero_reason(), tx.verdict_changed), (Some(ZeroReason::NotFinite), true));
    }

    #[test]
    fn zero_is_mode_2_with_zero_velocity_or_mode_1_stand_as_configured() {
        for (hold_behaviour, want_mode) in
            [(HoldBehaviour::ZeroVelocity, mode::WALK), (HoldBehaviour::Stand, mode::FORCE_STAND)]
        {
            let cfg = BridgeConfig { hold_behaviour, ..BridgeConfig::default() };
            let mut s = Schedule::new(&cfg, T0);
            let hold = VelocityCommand::hold(1, T0, 200 * MS, ControllerState::Hold);
            let tx = step_sent(&mut s, with(T0, hold)).send.unwrap();
            assert_eq!(tx.zero_reason(), Some(ZeroReason::Hold));
            assert_eq!(
                (tx.cmd.mode, tx.cmd.velocity, tx.cmd.yaw_speed),
                (want_mode, [0.0; 2], 0.0),
                "{cfg:?}"
            );
            let stop = s.stop(T0 + MS);
            assert_eq!(stop.cmd.mode, want_mode, "the shutdown zero follows hold_behaviour too");
            // a walking command still walks in mode 2 whatever the hold behaviour
            let mut s = Schedule::new(&cfg, T0);
            let tx = step_sent(&mut s, with(T0, walk(T0, [0.0, 0.2, 0.0, 0.0], 200 * MS))).send.unwrap();
            assert_eq!((tx.cmd.mode, tx.cmd.velocity[0]), (mode::WALK, 0.2));
        }
    }

    #[test]
    fn the_configured_and_gait_limits_are_applied_to_what_goes_out() {
        let cfg = BridgeConfig { max_forward_mps: 0.8, max_yaw_rate_rps: 1.0, ..BridgeConfig::default() };
        let mut s = Schedule::new(&cfg, T0);
        let tx = step_sent(&mut s, with(T0, walk(T0, [9.0, 9.0, -9.0, 9.0], 200 * MS))).send.unwrap();
        assert_eq!((tx.cmd.velocity, tx.cmd.yaw_speed), ([0.8, -1.0], 1.0));
        let tx =
            step_sent(&mut s, with(T0 + MS, walk(T0 + MS, [-9.0, -9.0, 9.0, 0.0], 200 * MS))).send.unwrap();
        assert_eq!((tx.cmd.velocity, tx.cmd.yaw_speed), ([-1.1, 1.0], -1.0));
        let stair = BridgeConfig { gait: Gait::ClimbStair, ..BridgeConfig::default() };
        let mut s = Schedule::new(&stair, T0);
        let tx = step_sent(&mut s, with(T0, walk(T0, [2.0, 1.0, 1.0, 0.0], 200 * MS))).send.unwrap();
        assert_eq!((tx.cmd.gait_type, tx.cmd.velocity, tx.cmd.yaw_speed), (3, [0.25, 0.15], 0.7));
    }

    #[test]
    fn immediate_sends_are_at_least_the_minimum_gap_apart() {
        let mut s = schedule();
        let t1 = T0 + 200_000;
        let plan = s.step(&with(t1, walk(t1, [0.0, 0.1, 0.0, 0.0], 200 * MS)));
        assert!(plan.send.is_some());
        s.sent(t1 + 5_000);
        // a second sample 20 us later must wait for the gap, counted from when the first left
        let t2 = t1 + 20_000;
        let second = walk(t2, [0.0, 0.2, 0.0, 0.0], 200 * MS);
        assert_eq!(s.step(&with(t2, second)).send, None, "deferred");
        assert_eq!(s.wake_at_ns(), Some(t1 + 5_000 + MIN_SEND_GAP_NS));
        assert_eq!(s.step(&at(t1 + 5_000 + MIN_SEND_GAP_NS - 1)).send, None, "not a nanosecond early");
        let tx = s.step(&at(t1 + 5_000 + MIN_SEND_GAP_NS)).send.expect("the deferred send");
        assert_eq!((tx.cmd.velocity[0], tx.first_of_sample_ns), (0.2, Some(t2)));
    }

    #[test]
    fn a_periodic_slot_is_not_held_back_by_the_gap_and_serves_a_pending_sample() {
        let mut s = schedule();
        let t1 = T0 + 2 * MS - 50_000;
        step_sent(&mut s, with(t1, walk(t1, [0.0, 0.1, 0.0, 0.0], 200 * MS)));
        let t2 = t1 + 20_000;
        assert_eq!(s.step(&with(t2, walk(t2, [0.0, 0.2, 0.0, 0.0], 200 * MS))).send, None);
        let tx = s.step(&slot(T0 + 2 * MS)).send.expect("the slot sends, gap or not");
        assert_eq!(
            (tx.slot_ns, tx.first_of_sample_ns, tx.cmd.velocity[0]),
            (Some(T0 + 2 * MS), Some(t2), 0.2)
        );
        s.sent(T0 + 2 * MS + 10_000);
        assert_eq!(s.wake_at_ns(), Some(t2 + 100 * MS + 1), "no deferred send left, only the stale wake-up");
    }

    #[test]
    fn slots_follow_the_absolute_grid_and_missed_periods_are_skipped_not_replayed() {
        let mut s = schedule();
        let period = 2 * MS;
        assert_eq!(s.next_slot_ns(), T0 + period);
        let mut sends = 0;
        // one second of timer expirations at 500 Hz, each step a little late: 500 datagrams
        for k in 1..=500u64 {
            let plan = step_sent(&mut s, slot(T0 + k * period + 30_000));
            assert_eq!(plan.send.unwrap().slot_ns, Some(T0 + k * period), "slot {k}");
            assert_eq!(plan.skipped_slots, 0);
            sends += 1;
        }
        assert_eq!(sends, 500);
        // the loop was 3 periods late: one datagram for the newest slot, 2 skipped
        let late = T0 + 503 * period + 100_000;
        let plan = step_sent(&mut s, Tick { expirations: 3, ..at(late) });
        assert_eq!((plan.send.unwrap().slot_ns, plan.skipped_slots), (Some(T0 + 503 * period), 2));
        assert_eq!(s.next_slot_ns(), T0 + 504 * period);
    }

    #[test]
    fn link_loss_is_flagged_after_the_timeout_and_does_not_stop_a_fresh_command() {
        let mut s = schedule();
        let plan = s.step(&at(T0));
        assert_eq!((plan.link_lost, plan.link_changed), (true, true), "lost before the first HighState");
        let plan = s.step(&Tick { last_rx_ns: T0 + MS, new_state: true, ..at(T0 + MS) });
        assert_eq!((plan.link_lost, plan.link_changed), (false, true));
        let plan = s.step(&Tick { last_rx_ns: T0 + MS, ..at(T0 + 501 * MS) });
        assert_eq!((plan.link_lost, plan.link_changed), (false, false), "at the timeout itself: up");
        let t = T0 + 501 * MS + 1;
        let c = walk(t, [0.0, 0.3, 0.0, 0.0], 200 * MS);
        let plan = step_sent(&mut s, Tick { last_rx_ns: T0 + MS, ..with(t, c) });
        assert_eq!((plan.link_lost, plan.link_changed), (true, true));
        let tx = plan.send.expect("the command still goes out");
        assert_eq!((tx.zero_reason(), tx.cmd.velocity[0]), (None, 0.3), "link loss alone does not zero");
        let plan = s.step(&Tick { last_rx_ns: T0 + MS, ..at(t + MS) });
        assert_eq!((plan.link_lost, plan.link_changed), (true, false));
    }

    #[test]
    fn robot_state_is_published_for_every_new_state_and_at_least_every_20_ms() {
        let mut s = schedule();
        assert_eq!(s.step(&at(T0)).publish_seq, Some(1), "at once at start-up");
        assert_eq!(s.step(&at(T0 + 19 * MS)).publish_seq, None);
        assert_eq!(s.step(&at(T0 + 20 * MS)).publish_seq, Some(2), "heartbeat without HighState");
        let state = Tick { new_state: true, last_rx_ns: T0 + 21 * MS, ..at(T0 + 21 * MS) };
        assert_eq!(s.step(&state).publish_seq, Some(3), "every new HighState");
        assert_eq!(s.step(&Tick { now_ns: T0 + 21 * MS + 1, ..state }).publish_seq, Some(4));
        assert_eq!(s.step(&at(T0 + 40 * MS)).publish_seq, None, "20 ms counted from the last publish");
    }

    #[test]
    fn shutdown_sends_zero_at_once_and_on_every_wake_up_for_shutdown_zero_s_then_stops() {
        let mut s = schedule();
        step_sent(&mut s, with(T0, walk(T0, [0.0, 0.6, 0.0, 0.0], 10_000 * MS)));
        let stop_at = T0 + 5 * MS;
        let first = s.stop(stop_at);
        assert_eq!(first.zero_reason(), Some(ZeroReason::Shutdown));
        assert_eq!((first.cmd.velocity, first.slot_ns), ([0.0; 2], None));
        assert_eq!(s.phase(), Phase::Stopping { until_ns: stop_at + 100 * MS });
        s.sent(stop_at + 10_000);
        assert_eq!(s.wake_at_ns(), Some(stop_at + 10_000 + 4 * MS), "two periods if the timer is silent");
        let mut last = stop_at;
        let mut sends = 1;
        for k in 1.. {
            let now = stop_at + k * 2 * MS;
            // the controller keeps commanding: only the stop counts now
            let plan =
                s.step(&Tick { expirations: 1, ..with(now, walk(now, [0.0, 0.6, 0.0, 0.0], 200 * MS)) });
            assert_eq!((plan.publish_seq, plan.skipped_slots), (None, 0), "nothing but zero while stopping");
            assert_eq!(plan.send.unwrap().zero_reason(), Some(ZeroReason::Shutdown));
            sends += 1;
            s.sent(now);
            last = now;
            if s.phase() == Phase::Stopped {
                break;
            }
            assert!(now < stop_at + 100 * MS, "stopping beyond shutdown_zero_s");
        }
        assert_eq!(last, stop_at + 100 * MS, "ends with the first send at or after shutdown_zero_s");
        assert_eq!(sends, 51);
        assert_eq!(s.step(&slot(last + 2 * MS)).send, None, "nothing after the stop");
        assert_eq!(s.wake_at_ns(), None);
    }

    #[test]
    fn the_verdict_changes_only_when_walking_or_the_zero_reason_changes() {
        let mut s = schedule();
        let changes: Vec<bool> = [
            slot(T0 + 2 * MS),                                                   // no command: change
            slot(T0 + 4 * MS),                                                   // same
            with(T0 + 5 * MS, walk(T0 + 5 * MS, [0.0, 0.1, 0.0, 0.0], 20 * MS)), // walking: change
            with(T0 + 6 * MS, walk(T0 + 6 * MS, [0.0, 0.2, 0.0, 0.0], 2 * MS)),  // still walking
            at(T0 + 8 * MS + 1),                                                 // expired: change
            with(T0 + 9 * MS, VelocityCommand::hold(2, T0 + 9 * MS, 20 * MS, ControllerState::Hold)), // hold: change
        ]
        .into_iter()
        .map(|t| step_sent(&mut s, t).send.expect("each of these sends").verdict_changed)
        .collect();
        assert_eq!(changes, [true, false, true, false, true, true]);
    }

    #[test]
    fn the_datagram_is_the_command_builders_encoding() {
        let cfg = BridgeConfig { level_flag: 0, encrypt_crc: true, ..BridgeConfig::default() };
        let mut s = Schedule::new(&cfg, T0);
        let tx = s.step(&with(T0, walk(T0, [0.1, 0.3, 0.0, 0.0], 200 * MS))).send.unwrap();
        let mut ours = [0u8; HIGH_CMD_LEN];
        tx.encode(&mut ours);
        let mut reference = [0u8; HIGH_CMD_LEN];
        CmdBuilder::new(&cfg).encode(&tx.decision, &mut reference);
        assert_eq!(ours, reference);
        let d = HighCmd::decode(&ours).unwrap();
        assert_eq!((d.crc, d.packet.header.level_flag, d.packet.velocity[0]), (WireCrc::Encrypted, 0, 0.3));
    }
}
