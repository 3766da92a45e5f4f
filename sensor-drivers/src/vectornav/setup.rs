//! The optional device configuration (`imu.configure_device`) as a state machine: after every
//! (re)open the register writes of [`super::command`] are sent one at a time; each waits up to
//! `imu.reply_timeout_s` for the sensor's echo, is sent again when none came (a `$VNERR` counts
//! as no confirmation), and after [`ATTEMPTS`] sends it is given up and the next one follows.
//!
//! Pure: the time (monotonic nanoseconds) and the decoded replies are passed in, the bytes to
//! write come out; nothing here reads a clock, logs or touches a port. The command lines are
//! built once, in [`DeviceSetup::new`].

#![forbid(unsafe_code)]

use super::ascii::RegisterReply;
use super::command::WriteRegister;

/// Sends of one register write before it is given up.
pub const ATTEMPTS: u32 = 3;

/// What the driver must do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action<'a> {
    /// Write [`DeviceSetup::awaited_line`] to the device: send number `attempt` (1 = first) of
    /// `write`.
    Send {
        /// The register write.
        write: &'a WriteRegister,
        /// 1 for the first send, up to [`ATTEMPTS`].
        attempt: u32,
    },
    /// `write` was sent [`ATTEMPTS`] times without a confirmation; it is skipped.
    GaveUp {
        /// The register write.
        write: &'a WriteRegister,
    },
}

/// What a reply from the device meant for the write being awaited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyOutcome<'a> {
    /// The reply echoes the awaited write: it is done.
    Confirmed(&'a WriteRegister),
    /// `$VNERR` while `write` was awaited: it is sent again after the timeout, like a lost reply.
    Rejected {
        /// The register write.
        write: &'a WriteRegister,
        /// The `$VNERR` code.
        code: u8,
    },
}

/// The write that was sent and is waiting for its echo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Awaiting {
    index: usize,
    sent_ns: u64,
    attempts: u32,
}

/// The register writes of the device configuration and where they stand.
#[derive(Debug, Clone)]
pub struct DeviceSetup {
    writes: Vec<WriteRegister>,
    lines: Vec<Vec<u8>>,
    timeout_ns: u64,
    /// Index of the next write not sent yet since the last [`DeviceSetup::restart`].
    next: usize,
    awaiting: Option<Awaiting>,
}

impl DeviceSetup {
    /// The configuration of `writes`, each awaited for `reply_timeout_s`. Idle until the first
    /// [`DeviceSetup::restart`] (the port is not open yet).
    pub fn new(writes: Vec<WriteRegister>, reply_timeout_s: f64) -> Self {
        let lines = writes.iter().map(WriteRegister::line).collect();
        let next = writes.len();
        Self { writes, lines, timeout_ns: (reply_timeout_s * 1e9) as u64, next, awaiting: None }
    }

    /// The port (re)opened: a device that may have been power-cycled needs every write again.
    pub fn restart(&mut self) {
        self.next = 0;
        self.awaiting = None;
    }

    /// True when every write since the last restart was confirmed or given up (and before the
    /// first restart).
    pub fn is_done(&self) -> bool {
        self.awaiting.is_none() && self.next >= self.writes.len()
    }

    /// The next action at `now_ns`, if any. Call until it returns `None`: after a write is given
    /// up the next one is sent at once.
    pub fn poll(&mut self, now_ns: u64) -> Option<Action<'_>> {
        if let Some(a) = &mut self.awaiting {
            if now_ns.saturating_sub(a.sent_ns) < self.timeout_ns {
                return None;
            }
            let write = &self.writes[a.index];
            if a.attempts >= ATTEMPTS {
                self.awaiting = None;
                return Some(Action::GaveUp { write });
            }
            a.attempts += 1;
            a.sent_ns = now_ns;
            return Some(Action::Send { write, attempt: a.attempts });
        }
        let index = self.next;
        let write = self.writes.get(index)?;
        self.next += 1;
        self.awaiting = Some(Awaiting { index, sent_ns: now_ns, attempts: 1 });
        Some(Action::Send { write, attempt: 1 })
    }

    /// The command line (`$VNWRG,...*hh\r\n`) of the write being awaited: what the last
    /// [`Action::Send`] asks to write.
    pub fn awaited_line(&self) -> Option<&[u8]> {
        self.awaiting.map(|a| self.lines[a.index].as_slice())
    }

    /// A register reply arrived: it confirms the awaited write if it echoes it. Other replies
    /// (another register, other values, nothing awaited) change nothing.
    pub fn on_register(&mut self, reply: &RegisterReply) -> Option<ReplyOutcome<'_>> {
        let a = self.awaiting?;
        let write = &self.writes[a.index];
        if !write.confirmed_by(reply) {
            return None;
        }
        self.awaiting = None;
        Some(ReplyOutcome::Confirmed(write))
    }

    /// `$VNERR,<code>` arrived: the awaited write (if any) is sent again after the timeout.
    pub fn on_device_error(&mut self, code: u8) -> Option<ReplyOutcome<'_>> {
        let a = self.awaiting?;
        Some(ReplyOutcome::Rejected { write: &self.writes[a.index], code })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vectornav::ascii::{AsciiMessage, parse};
    use crate::vectornav::command::binary_output_setup;

    const MS: u64 = 1_000_000;

    fn reply(body: &str) -> RegisterReply {
        match parse(body.as_bytes()) {
            Ok(AsciiMessage::Register(r)) => r,
            other => panic!("{body}: {other:?}"),
        }
    }

    /// The setup of the README: `$VNWRG,06,0` then `$VNWRG,75,1,8,01,1139`, 200 ms per reply.
    fn setup() -> DeviceSetup {
        let mut s = DeviceSetup::new(binary_output_setup(1, 8, 0x1139), 0.2);
        s.restart();
        s
    }

    /// Every action until `poll` returns none, as `(register, attempt)`; attempt 0 = given up.
    /// Each send writes the line of the write it names.
    fn actions(s: &mut DeviceSetup, now_ns: u64) -> Vec<(u16, u32)> {
        let mut out = vec![];
        while let Some(a) = s.poll(now_ns) {
            out.push(match a {
                Action::Send { write, attempt } => {
                    let (register, line) = (write.register, write.line());
                    assert_eq!(s.awaited_line(), Some(line.as_slice()));
                    (register, attempt)
                }
                Action::GaveUp { write } => (write.register, 0),
            });
            assert!(out.len() < 100, "poll does not settle: {out:?}");
        }
        out
    }

    #[test]
    fn nothing_is_sent_before_the_port_opens() {
        let mut s = DeviceSetup::new(binary_output_setup(1, 8, 0x1139), 0.2);
        assert!(s.is_done());
        assert_eq!(actions(&mut s, 5_000 * MS), []);
    }

    #[test]
    fn writes_go_one_at_a_time_each_after_the_echo_of_the_one_before() {
        let mut s = setup();
        assert_eq!(actions(&mut s, 0), [(6, 1)]);
        assert_eq!(actions(&mut s, 10 * MS), [], "waits for the echo");
        let first = s.writes[0].clone();
        assert_eq!(s.on_register(&reply("VNWRG,06,0")), Some(ReplyOutcome::Confirmed(&first)));
        assert_eq!(actions(&mut s, 20 * MS), [(75, 1)]);
        assert!(!s.is_done());
        // The device's echo, formatted its own way.
        assert!(
            matches!(s.on_register(&reply("VNWRG,75,1,8,1,1139")), Some(ReplyOutcome::Confirmed(w)) if w.register == 75)
        );
        assert!(s.is_done());
        assert_eq!(actions(&mut s, 10_000 * MS), []);
    }

    #[test]
    fn an_unanswered_write_is_sent_three_times_then_given_up_and_the_next_follows() {
        let mut s = setup();
        assert_eq!(actions(&mut s, 0), [(6, 1)]);
        assert_eq!(actions(&mut s, 199 * MS), [], "not before the reply timeout");
        assert_eq!(actions(&mut s, 200 * MS), [(6, 2)]);
        assert_eq!(actions(&mut s, 399 * MS), [], "the timeout runs from the last send");
        assert_eq!(actions(&mut s, 400 * MS), [(6, 3)]);
        assert_eq!(actions(&mut s, 600 * MS), [(6, 0), (75, 1)]);
        assert_eq!(actions(&mut s, 800 * MS), [(75, 2)]);
        // A late echo of the given-up write confirms nothing.
        assert_eq!(s.on_register(&reply("VNWRG,06,0")), None);
        assert_eq!(actions(&mut s, 1_000 * MS), [(75, 3)]);
        assert_eq!(actions(&mut s, 1_200 * MS), [(75, 0)]);
        assert!(s.is_done());
    }

    #[test]
    fn a_device_error_is_reported_and_retried_after_the_timeout() {
        let mut s = setup();
        actions(&mut s, 0);
        let first = s.writes[0].clone();
        assert_eq!(s.on_device_error(7), Some(ReplyOutcome::Rejected { write: &first, code: 7 }));
        assert_eq!(actions(&mut s, 100 * MS), [], "not at once");
        assert_eq!(actions(&mut s, 200 * MS), [(6, 2)]);
        assert_eq!(s.on_register(&reply("VNWRG,06,0")).map(|_| ()), Some(()));
        assert_eq!(actions(&mut s, 200 * MS), [(75, 1)]);
    }

    #[test]
    fn only_the_echo_of_the_awaited_write_confirms_it() {
        let mut s = setup();
        actions(&mut s, 0);
        actions(&mut s, 0);
        assert_eq!(s.on_register(&reply("VNRRG,06,0")), None, "a read reply");
        assert_eq!(s.on_register(&reply("VNWRG,75,1,8,01,1139")), None, "another register");
        s.on_register(&reply("VNWRG,06,0"));
        actions(&mut s, MS);
        assert_eq!(s.on_register(&reply("VNWRG,75,1,16,01,1139")), None, "other values");
        assert_eq!(s.on_register(&reply("VNWRG,06,0")), None, "a write already confirmed");
        assert!(!s.is_done());
    }

    #[test]
    fn replies_while_nothing_is_awaited_change_nothing() {
        let mut s = DeviceSetup::new(binary_output_setup(1, 8, 0x1139), 0.2);
        assert_eq!(s.on_register(&reply("VNWRG,06,0")), None);
        assert_eq!(s.on_device_error(3), None);
        assert!(s.is_done());
    }

    #[test]
    fn a_reopen_starts_over_with_the_first_write() {
        let mut s = setup();
        actions(&mut s, 0);
        s.on_register(&reply("VNWRG,06,0"));
        assert_eq!(actions(&mut s, 10 * MS), [(75, 1)]);
        s.restart();
        // The awaited write is forgotten: its echo (from before the reopen) confirms nothing.
        assert_eq!(s.on_register(&reply("VNWRG,75,1,8,01,1139")), None);
        assert_eq!(actions(&mut s, 20 * MS), [(6, 1)]);
        s.on_register(&reply("VNWRG,06,0"));
        assert_eq!(actions(&mut s, 30 * MS), [(75, 1)]);
    }
}
