//! `[remote]`: the operator's hand on the robot through the Go1's own wireless remote, which the
//! bridge decodes into every [`obqac_ipc::RobotState`]. A pause combination holds the controller in
//! the cycle it is seen; moving a stick beyond the deadband while tracking holds it (takeover: the
//! operator wants control back); a resume combination resumes exactly as `obqac ctl resume` does.
//!
//! [`RemoteWatch`] is pure and allocation-free (it runs on the loop thread). It judges only fresh
//! robot states it has not seen before, and it never lets a doubtful block resume: a resume needs
//! a plausible block with exactly the resume buttons (no other button) in [`RESUME_CONFIRM`]
//! consecutive new robot states, after a state without them (a press, not a held or stuck bit
//! pattern); an implausible block (a stick not finite or beyond 1) counts as a takeover.

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};
use obqac_ipc::config::{ConfigError, Validate};
use obqac_ipc::remote::{combo_name, parse_combo, stick_plausible};
use serde::{Deserialize, Serialize};

/// New robot states in a row that must show the resume combination before it resumes.
pub const RESUME_CONFIRM: u8 = 2;

/// `[remote]` as written in the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteConfig {
    /// Button combination that pauses (holds), e.g. `"L1+X"`.
    pub pause: String,
    /// Button combination that resumes, e.g. `"L1+Y"`.
    pub resume: String,
    /// A stick beyond this magnitude while tracking holds the controller (takeover), 0..1.
    pub stick_deadband: f64,
}

impl Default for RemoteConfig {
    fn default() -> Self {
        Self { pause: "L1+X".into(), resume: "L1+Y".into(), stick_deadband: 0.3 }
    }
}

impl RemoteConfig {
    /// The rules the loop applies.
    pub fn rules(&self) -> Result<RemoteRules, ConfigError> {
        let combo = |name: &str, text: &str| {
            parse_combo(text).map_err(|e| {
                ConfigError::invalid(
                    REMOTE_KEYS.dotted(name),
                    format!("\"{text}\""),
                    format!("{}: {e}", REMOTE_KEYS.get(name).allowed.describe()),
                )
            })
        };
        let pause = combo("pause", &self.pause)?;
        let resume = combo("resume", &self.resume)?;
        if pause & resume == pause || pause & resume == resume {
            return Err(ConfigError::invalid(
                "remote.resume",
                format!("\"{}\"", self.resume),
                format!(
                    "must neither contain nor be contained in remote.pause (\"{}\"), so one press is never both",
                    self.pause
                ),
            ));
        }
        REMOTE_KEYS.number("stick_deadband", self.stick_deadband)?;
        Ok(RemoteRules { pause, resume, deadband: self.stick_deadband as f32 })
    }
}

impl Validate for RemoteConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.rules().map(drop)
    }
}

/// The validated `[remote]` as bits (plain `Copy` data for the loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteRules {
    /// Pause button bits.
    pub pause: u16,
    /// Resume button bits.
    pub resume: u16,
    /// Stick deadband.
    pub deadband: f32,
}

impl Default for RemoteRules {
    fn default() -> Self {
        RemoteConfig::default().rules().expect("the default [remote] is valid")
    }
}

impl RemoteRules {
    /// `"L1+X"` of the pause bits (for logs).
    pub fn pause_name(&self) -> String {
        combo_name(self.pause)
    }
}

/// What one new robot state's remote block asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Seen {
    /// The pause combination was just pressed (its rising edge).
    pub pause: bool,
    /// A stick is beyond the deadband, or the block is implausible.
    pub takeover: bool,
    /// The block is implausible (a stick not finite or beyond 1).
    pub invalid: bool,
    /// The resume combination was pressed (confirmed, once per press).
    pub resume: bool,
    /// A stick is beyond the deadband now (a resume then is refused).
    pub sticks_out: bool,
}

/// Edge and confirmation state of the remote, carried from cycle to cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RemoteWatch {
    last_seq: Option<u64>,
    pause_down: bool,
    resume_armed: bool,
    resume_streak: u8,
}

impl RemoteWatch {
    /// Judges the remote block of the robot state numbered `seq` (call only with fresh states).
    /// A state seen before asks for nothing.
    pub fn observe(&mut self, rules: &RemoteRules, seq: u64, buttons: u16, sticks: [f32; 4]) -> Seen {
        if self.last_seq == Some(seq) {
            return Seen::default();
        }
        self.last_seq = Some(seq);
        if !sticks.iter().all(|v| stick_plausible(*v)) {
            self.resume_armed = false;
            self.resume_streak = 0;
            return Seen { takeover: true, invalid: true, ..Seen::default() };
        }
        let sticks_out = sticks.iter().any(|v| v.abs() > rules.deadband);
        let pause_now = buttons & rules.pause == rules.pause;
        let pause = pause_now && !self.pause_down;
        self.pause_down = pause_now;
        let mut resume = false;
        if buttons == rules.resume {
            if self.resume_armed {
                self.resume_streak = self.resume_streak.saturating_add(1);
                if self.resume_streak >= RESUME_CONFIRM {
                    resume = true;
                    self.resume_armed = false;
                    self.resume_streak = 0;
                }
            }
        } else {
            self.resume_streak = 0;
            self.resume_armed = buttons & rules.resume != rules.resume;
        }
        Seen { pause, takeover: sticks_out, invalid: false, resume, sticks_out }
    }
}

/// The declared keys of `[remote]`.
pub const REMOTE_KEYS: Keys = Keys {
    section: "remote",
    keys: &[
        key(
            "pause",
            Some("\"L1+X\""),
            Allowed::Rule(
                "button names of joystick.h joined by + (R1, L1, START, SELECT, R2, L2, F1, F2, A, B, X, Y, UP, RIGHT, DOWN, LEFT), at most 3, not containing or contained in one of Unitree's own combinations (L2+A, L2+B, L2+X, L2+Y, L2+START, L2+SELECT, L1+L2+START, R2+A, R2+B, R2+X, R2+Y)",
            ),
            Apply::Reload,
            "Remote button combination that pauses tracking (hold in the cycle it is seen)",
        ),
        key(
            "resume",
            Some("\"L1+Y\""),
            Allowed::Rule(
                "as remote.pause, and neither containing nor contained in remote.pause; pressed alone (no other button)",
            ),
            Apply::Reload,
            "Remote button combination that resumes after a hold, as `obqac ctl resume` (refused while inputs are unhealthy)",
        ),
        key(
            "stick_deadband",
            Some("0.3"),
            Allowed::closed(0.02, 0.9),
            Apply::Reload,
            "A remote stick beyond this magnitude (of 1) while tracking holds the controller: the operator takes over",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;
    use obqac_ipc::remote::Buttons as B;

    fn rules() -> RemoteRules {
        RemoteRules::default()
    }

    fn parse(text: &str) -> Result<RemoteRules, ConfigError> {
        obqac_ipc::ConfigFile::parse(text, "t.toml").unwrap().section::<RemoteConfig>("remote")?.rules()
    }

    #[test]
    fn defaults_are_l1_x_and_l1_y() {
        let r = rules();
        assert_eq!((r.pause, r.resume), (B::L1 | B::X, B::L1 | B::Y));
        assert_eq!(r.pause_name(), "L1+X");
    }

    #[test]
    fn bad_values_name_their_key_and_rule() {
        for (text, start) in [
            ("pause = \"L2+B\"", "remote.pause = \"L2+B\": button names"),
            ("pause = \"L1+Q\"", "remote.pause = \"L1+Q\""),
            ("resume = \"L1+X\"", "remote.resume"),
            ("resume = \"L1\"\npause = \"L1+X\"", "remote.resume"),
            ("stick_deadband = 0.0", "remote.stick_deadband = 0: must be a finite number in [0.02, 0.9]"),
            ("stick_deadband = nan", "remote.stick_deadband"),
        ] {
            let e = parse(&format!("[remote]\n{text}\n")).unwrap_err().to_string();
            assert!(e.starts_with(start), "{text}: {e}");
        }
        let e = parse("[remote]\npause = \"L2+B\"\n").unwrap_err().to_string();
        assert!(e.contains("clashes with Unitree's own L2+B"), "{e}");
        assert!(parse("[remote]\nbogus = 1\n").unwrap_err().to_string().contains("bogus"));
    }

    #[test]
    fn a_pause_press_is_one_edge() {
        let (r, mut w) = (rules(), RemoteWatch::default());
        assert!(w.observe(&r, 1, r.pause, [0.0; 4]).pause);
        assert!(!w.observe(&r, 2, r.pause | B::A, [0.0; 4]).pause, "still held");
        assert!(!w.observe(&r, 2, 0, [0.0; 4]).pause, "a state seen before asks nothing");
        assert!(!w.observe(&r, 3, 0, [0.0; 4]).pause);
        assert!(w.observe(&r, 4, r.pause, [0.0; 4]).pause);
    }

    #[test]
    fn resume_needs_release_then_two_states_of_exactly_its_buttons() {
        let (r, mut w) = (rules(), RemoteWatch::default());
        // held since before we looked: never a resume
        for seq in 1..10 {
            assert!(!w.observe(&r, seq, r.resume, [0.0; 4]).resume);
        }
        assert!(!w.observe(&r, 10, 0, [0.0; 4]).resume);
        assert!(!w.observe(&r, 11, r.resume, [0.0; 4]).resume, "one state is not enough");
        assert!(w.observe(&r, 12, r.resume, [0.0; 4]).resume);
        assert!(!w.observe(&r, 13, r.resume, [0.0; 4]).resume, "once per press");
        // with another button pressed too: not a resume
        w.observe(&r, 14, 0, [0.0; 4]);
        for seq in 15..20 {
            assert!(!w.observe(&r, seq, r.resume | B::R1, [0.0; 4]).resume);
        }
    }

    #[test]
    fn sticks_take_over_and_implausible_blocks_never_resume() {
        let (r, mut w) = (rules(), RemoteWatch::default());
        assert!(!w.observe(&r, 1, 0, [0.29, -0.29, 0.0, 0.0]).takeover);
        let s = w.observe(&r, 2, 0, [0.0, 0.0, 0.0, -0.31]);
        assert!(s.takeover && s.sticks_out && !s.invalid);
        for (seq, bad) in [(3, f32::NAN), (4, 7.5), (5, f32::INFINITY), (6, -1.5)] {
            let s = w.observe(&r, seq, r.resume, [0.0, bad, 0.0, 0.0]);
            assert!(s.takeover && s.invalid && !s.resume, "{bad}");
        }
        // an implausible state between release and press disarms the resume
        w.observe(&r, 7, 0, [0.0; 4]);
        w.observe(&r, 8, r.resume, [f32::NAN; 4]);
        w.observe(&r, 9, r.resume, [0.0; 4]);
        assert!(!w.observe(&r, 10, r.resume, [0.0; 4]).resume);
    }

    #[test]
    fn random_blocks_do_not_resume() {
        use rand::{Rng, SeedableRng};
        let (r, mut w) = (rules(), RemoteWatch::default());
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for seq in 0..200_000u64 {
            let sticks: [f32; 4] = std::array::from_fn(|_| f32::from_bits(rng.r#gen()));
            assert!(!w.observe(&r, seq, rng.r#gen(), sticks).resume, "seq {seq}");
        }
    }
}
