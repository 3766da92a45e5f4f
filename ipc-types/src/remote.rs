//! The Go1 wireless remote as the stack sees it in [`crate::RobotState`]: the button bits of the
//! SDK's `xKeySwitchUnion` (`joystick.h`), their names as the configuration writes them
//! (`"L1+Y"`), the combinations Unitree's own firmware uses (which ours must not clash with), and
//! the plausibility rule for a decoded block. The bridge's codec decodes the bytes with these
//! bits; the controller reads `[remote]` combinations with these names.

/// Button bits of `xKeySwitchUnion` (GCC packs the bit-fields from bit 0 on little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Buttons(pub u16);

impl Buttons {
    /// R1.
    pub const R1: u16 = 1 << 0;
    /// L1.
    pub const L1: u16 = 1 << 1;
    /// START.
    pub const START: u16 = 1 << 2;
    /// SELECT.
    pub const SELECT: u16 = 1 << 3;
    /// R2.
    pub const R2: u16 = 1 << 4;
    /// L2.
    pub const L2: u16 = 1 << 5;
    /// F1.
    pub const F1: u16 = 1 << 6;
    /// F2.
    pub const F2: u16 = 1 << 7;
    /// A.
    pub const A: u16 = 1 << 8;
    /// B.
    pub const B: u16 = 1 << 9;
    /// X.
    pub const X: u16 = 1 << 10;
    /// Y.
    pub const Y: u16 = 1 << 11;
    /// D-pad up.
    pub const UP: u16 = 1 << 12;
    /// D-pad right.
    pub const RIGHT: u16 = 1 << 13;
    /// D-pad down.
    pub const DOWN: u16 = 1 << 14;
    /// D-pad left.
    pub const LEFT: u16 = 1 << 15;

    /// Every button's name as written in `[remote]`, in bit order.
    pub const NAMES: [(&'static str, u16); 16] = [
        ("R1", Self::R1),
        ("L1", Self::L1),
        ("START", Self::START),
        ("SELECT", Self::SELECT),
        ("R2", Self::R2),
        ("L2", Self::L2),
        ("F1", Self::F1),
        ("F2", Self::F2),
        ("A", Self::A),
        ("B", Self::B),
        ("X", Self::X),
        ("Y", Self::Y),
        ("UP", Self::UP),
        ("RIGHT", Self::RIGHT),
        ("DOWN", Self::DOWN),
        ("LEFT", Self::LEFT),
    ];

    /// True when every bit of `mask` is set.
    pub fn pressed(self, mask: u16) -> bool {
        self.0 & mask == mask
    }
}

/// Combinations the Go1's own firmware acts on: stand/lock (L2+A), damping, the remote's
/// emergency stop (L2+B), the mode switches (L1+L2+START, L2+START, L2+SELECT), the posture
/// combinations (L2+X, L2+Y) and the R2 gait combinations (R2+A, R2+B, R2+X, R2+Y). Not verified
/// on a robot: Unitree documents them only in its manual, for firmware versions that differ. A
/// `[remote]` combination may not contain one of these, nor be contained in one, so pressing
/// either never also triggers the other.
pub const UNITREE_COMBOS: [(&str, u16); 11] = [
    ("L2+A", Buttons::L2 | Buttons::A),
    ("L2+B", Buttons::L2 | Buttons::B),
    ("L2+X", Buttons::L2 | Buttons::X),
    ("L2+Y", Buttons::L2 | Buttons::Y),
    ("L2+START", Buttons::L2 | Buttons::START),
    ("L2+SELECT", Buttons::L2 | Buttons::SELECT),
    ("L1+L2+START", Buttons::L1 | Buttons::L2 | Buttons::START),
    ("R2+A", Buttons::R2 | Buttons::A),
    ("R2+B", Buttons::R2 | Buttons::B),
    ("R2+X", Buttons::R2 | Buttons::X),
    ("R2+Y", Buttons::R2 | Buttons::Y),
];

/// Why a combination string is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ComboError {
    /// The string names no button.
    #[error("names no button")]
    Empty,
    /// A name that is not a button of `joystick.h`.
    #[error(
        "`{0}` is not a button name (R1, L1, START, SELECT, R2, L2, F1, F2, A, B, X, Y, UP, RIGHT, DOWN, LEFT)"
    )]
    UnknownButton(String),
    /// The same button twice.
    #[error("names `{0}` twice")]
    Repeated(&'static str),
    /// More buttons than a hand presses at once.
    #[error("has more than 3 buttons")]
    TooMany,
    /// Contains or is contained in one of Unitree's own combinations.
    #[error("clashes with Unitree's own {0}")]
    ClashesWithUnitree(&'static str),
}

/// Parses `"L1+Y"` (button names joined by `+`, case-sensitive as in `joystick.h`) into its bits.
pub fn parse_combo(text: &str) -> Result<u16, ComboError> {
    let mut bits = 0u16;
    let mut count = 0usize;
    for word in text.split('+').map(str::trim) {
        if word.is_empty() {
            return Err(ComboError::Empty);
        }
        let Some((name, bit)) = Buttons::NAMES.iter().find(|(n, _)| *n == word) else {
            return Err(ComboError::UnknownButton(word.chars().take(20).collect()));
        };
        if bits & bit != 0 {
            return Err(ComboError::Repeated(name));
        }
        bits |= bit;
        count += 1;
        if count > 3 {
            return Err(ComboError::TooMany);
        }
    }
    if let Some((name, _)) = UNITREE_COMBOS.iter().find(|(_, c)| bits & c == *c || c & bits == bits) {
        return Err(ComboError::ClashesWithUnitree(name));
    }
    Ok(bits)
}

/// The names of the bits of `bits`, joined by `+` (`"none"` for 0).
pub fn combo_name(bits: u16) -> String {
    let names: Vec<&str> = Buttons::NAMES.iter().filter(|(_, b)| bits & b != 0).map(|(n, _)| *n).collect();
    if names.is_empty() { "none".into() } else { names.join("+") }
}

/// A stick value a real remote can report: finite and within -1..1 (with a little slack for the
/// remote's own calibration).
pub fn stick_plausible(v: f32) -> bool {
    v.is_finite() && v.abs() <= 1.01
}

/// Why a remote takeover held the controller (in `ControllerStatus::remote_last_takeover`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum TakeoverCause {
    /// No takeover since start.
    #[default]
    None = 0,
    /// A stick beyond `remote.stick_deadband` while tracking.
    Stick = 1,
    /// An implausible remote block (a stick not finite or beyond 1) while tracking.
    Implausible = 2,
}

impl TakeoverCause {
    /// Decodes the byte form (unknown bytes read as [`Self::None`]).
    pub fn from_u8(b: u8) -> Self {
        match b {
            1 => Self::Stick,
            2 => Self::Implausible,
            _ => Self::None,
        }
    }

    /// Lower-case name (`none`, `stick`, `implausible_block`).
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Stick => "stick",
            Self::Implausible => "implausible_block",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combinations_parse_to_their_bits_and_back() {
        assert_eq!(parse_combo("L1+Y"), Ok(Buttons::L1 | Buttons::Y));
        assert_eq!(parse_combo(" L1 + X "), Ok(Buttons::L1 | Buttons::X));
        assert_eq!(combo_name(Buttons::L1 | Buttons::Y), "L1+Y");
        assert_eq!(combo_name(0), "none");
    }

    #[test]
    fn bad_combinations_say_why() {
        assert_eq!(parse_combo(""), Err(ComboError::Empty));
        assert_eq!(parse_combo("L1+"), Err(ComboError::Empty));
        assert!(matches!(parse_combo("L3"), Err(ComboError::UnknownButton(_))));
        assert!(matches!(parse_combo("l1+y"), Err(ComboError::UnknownButton(_))));
        assert_eq!(parse_combo("A+A"), Err(ComboError::Repeated("A")));
        assert_eq!(parse_combo("L1+R1+X+Y"), Err(ComboError::TooMany));
    }

    #[test]
    fn unitree_combinations_and_their_parts_and_supersets_are_refused() {
        assert_eq!(parse_combo("L2+B"), Err(ComboError::ClashesWithUnitree("L2+B")));
        assert_eq!(parse_combo("L1+L2+B"), Err(ComboError::ClashesWithUnitree("L2+B")));
        assert_eq!(parse_combo("L2"), Err(ComboError::ClashesWithUnitree("L2+A")));
        assert_eq!(parse_combo("START"), Err(ComboError::ClashesWithUnitree("L2+START")));
        assert_eq!(parse_combo("L1+L2"), Err(ComboError::ClashesWithUnitree("L1+L2+START")));
        assert!(parse_combo("L1+X").is_ok() && parse_combo("L1+Y").is_ok());
    }

    #[test]
    fn takeover_causes_round_trip_through_their_byte() {
        for c in [TakeoverCause::None, TakeoverCause::Stick, TakeoverCause::Implausible] {
            assert_eq!(TakeoverCause::from_u8(c as u8), c);
        }
        assert_eq!(TakeoverCause::from_u8(200), TakeoverCause::None);
        assert_eq!(TakeoverCause::Implausible.name(), "implausible_block");
    }

    #[test]
    fn sticks_outside_the_range_or_not_finite_are_implausible() {
        assert!(stick_plausible(0.0) && stick_plausible(-1.0) && stick_plausible(1.0));
        assert!(!stick_plausible(f32::NAN) && !stick_plausible(2.0) && !stick_plausible(f32::INFINITY));
    }
}
