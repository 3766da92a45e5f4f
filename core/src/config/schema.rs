//! One declaration per configuration key: its name, default, allowed values, how a running stack
//! takes a new value, and a one-line meaning. The section validators check ranges through it
//! ([`Keys::number`], [`Keys::integer`], ...), the controller's reload takes its "needs a restart"
//! list from it, `obqac config keys` prints it, and a test holds `systemd/obqac.toml` (the
//! documented example) to it.

use super::ConfigError;

/// How a running stack takes a new value of a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Apply {
    /// `obqac-controller` applies it on SIGHUP (reload).
    Reload,
    /// `obqac-controller` reads it on SIGHUP but keeps the running value until it restarts.
    Restart,
    /// Read when its process starts (a driver, the bridge, a fake, or one `obqac` command); that
    /// process has no reload.
    Start,
}

impl Apply {
    /// Name in `obqac config keys`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Reload => "reload",
            Self::Restart => "restart-only",
            Self::Start => "at start",
        }
    }
}

/// The values a key allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowed {
    /// A finite number in `[lo, hi]`, or `(lo, hi]` when `open_lo` (each element, for an array).
    Number {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// `lo` itself is excluded.
        open_lo: bool,
    },
    /// An integer in `lo..=hi`.
    Integer {
        /// Lower bound.
        lo: i64,
        /// Upper bound.
        hi: i64,
    },
    /// `true` or `false`.
    Bool,
    /// One of these names (TOML strings).
    OneOf(&'static [&'static str]),
    /// What the words say; the section's validator checks it (a rule relative to another key, a
    /// path, a list).
    Rule(&'static str),
}

impl Allowed {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Self::Number { lo, hi, open_lo: false }
    }

    /// `(0, hi]`.
    pub const fn positive(hi: f64) -> Self {
        Self::Number { lo: 0.0, hi, open_lo: true }
    }

    /// `lo..=hi`.
    pub const fn int(lo: i64, hi: i64) -> Self {
        Self::Integer { lo, hi }
    }

    /// The words of an error message and of `obqac config keys`.
    pub fn describe(&self) -> String {
        match *self {
            Self::Number { lo, hi, open_lo } => {
                format!("must be a finite number in {}{lo}, {hi}]", if open_lo { "(" } else { "[" })
            }
            Self::Integer { lo, hi } => format!("must be an integer in [{lo}, {hi}]"),
            Self::Bool => "true or false".into(),
            Self::OneOf(names) => {
                format!("one of {}", names.iter().map(|n| format!("\"{n}\"")).collect::<Vec<_>>().join(", "))
            }
            Self::Rule(words) => words.into(),
        }
    }
}

/// One key of a section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    /// Name within its section.
    pub name: &'static str,
    /// The default as TOML text (`"0.05"`, `"\"obqac\""`, `"[1.0, 1.0]"`), or `None` when the key has
    /// no fixed default (absent means the rule in `meaning`).
    pub default: Option<&'static str>,
    /// What values it allows.
    pub allowed: Allowed,
    /// How a running stack takes a new value.
    pub apply: Apply,
    /// One line on what it means.
    pub meaning: &'static str,
}

/// Shorthand for a [`Key`] declaration.
pub const fn key(
    name: &'static str,
    default: Option<&'static str>,
    allowed: Allowed,
    apply: Apply,
    meaning: &'static str,
) -> Key {
    Key { name, default, allowed, apply, meaning }
}

/// The declared keys of one section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keys {
    /// Section name (one of [`super::SECTIONS`]).
    pub section: &'static str,
    /// Its keys, in the order of the documented example.
    pub keys: &'static [Key],
}

impl Keys {
    /// The declaration of `name`. Panics when the key is not declared: a validator that checks an
    /// undeclared key is a programming error, which the declaration tests catch.
    pub fn get(&self, name: &str) -> &'static Key {
        self.keys
            .iter()
            .find(|k| k.name == name)
            .unwrap_or_else(|| panic!("{}.{name} is not declared", self.section))
    }

    /// `section.name`.
    pub fn dotted(&self, name: &str) -> String {
        format!("{}.{name}", self.section)
    }

    /// Checks a number against the declared [`Allowed::Number`] range of `name`.
    pub fn number(&self, name: &str, v: f64) -> Result<(), ConfigError> {
        self.number_as(&self.dotted(name), self.get(name), v)
    }

    /// Checks every element of an array key; elements are named `name[i]`, or `name[i] (label)`
    /// when `labels` are given.
    pub fn numbers(&self, name: &str, values: &[f64], labels: Option<&[&str]>) -> Result<(), ConfigError> {
        let k = self.get(name);
        for (i, v) in values.iter().enumerate() {
            let shown = match labels.and_then(|l| l.get(i)) {
                Some(label) => format!("{}[{i}] ({label})", self.dotted(name)),
                None => format!("{}[{i}]", self.dotted(name)),
            };
            self.number_as(&shown, k, *v)?;
        }
        Ok(())
    }

    fn number_as(&self, shown: &str, k: &Key, v: f64) -> Result<(), ConfigError> {
        let Allowed::Number { lo, hi, open_lo } = k.allowed else {
            panic!("{} is not declared as a number", self.dotted(k.name));
        };
        let above = if open_lo { v > lo } else { v >= lo };
        if v.is_finite() && above && v <= hi {
            Ok(())
        } else {
            Err(ConfigError::invalid(shown, v, k.allowed.describe()))
        }
    }

    /// Checks an integer against the declared [`Allowed::Integer`] range of `name`.
    pub fn integer(&self, name: &str, v: i64) -> Result<(), ConfigError> {
        let k = self.get(name);
        let Allowed::Integer { lo, hi } = k.allowed else {
            panic!("{} is not declared as an integer", self.dotted(name));
        };
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(self.dotted(name), v, k.allowed.describe()))
        }
    }

    /// An error for `name` whose message is the declared rule.
    pub fn broken(&self, name: &str, value: impl ToString) -> ConfigError {
        ConfigError::invalid(self.dotted(name), value, self.get(name).allowed.describe())
    }

    /// The keys that need a restart of `obqac-controller`.
    pub fn restart_only(&self) -> impl Iterator<Item = &'static Key> + use<> {
        self.keys.iter().filter(|k| k.apply == Apply::Restart)
    }

    /// The declared default of `name` as a TOML value (`None`: no fixed default).
    pub fn default_value(&self, name: &str) -> Option<toml::Value> {
        let text = self.get(name).default?;
        let doc: toml::Table = format!("v = {text}").parse().expect("declared defaults are TOML");
        doc.get("v").cloned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEMO: Keys = Keys {
        section: "bridge",
        keys: &[
            key("rate_hz", Some("500.0"), Allowed::closed(50.0, 1000.0), Apply::Start, "Send rate, Hz."),
            key("timeout_s", Some("0.1"), Allowed::positive(1.0), Apply::Reload, "Timeout, s."),
            key("level", Some("238"), Allowed::int(0, 255), Apply::Restart, "Level flag."),
            key("v", Some("[1.0, 2.0]"), Allowed::positive(10.0), Apply::Reload, "Maxima."),
        ],
    };

    #[test]
    fn checks_use_the_declared_range_and_name_it() {
        assert!(DEMO.number("rate_hz", 50.0).is_ok());
        let e = DEMO.number("rate_hz", 5000.0).unwrap_err().to_string();
        assert_eq!(e, "bridge.rate_hz = 5000: must be a finite number in [50, 1000]");
        let e = DEMO.number("timeout_s", 0.0).unwrap_err().to_string();
        assert_eq!(e, "bridge.timeout_s = 0: must be a finite number in (0, 1]");
        assert!(DEMO.number("timeout_s", f64::NAN).is_err());
        let e = DEMO.integer("level", 256).unwrap_err().to_string();
        assert_eq!(e, "bridge.level = 256: must be an integer in [0, 255]");
        let e = DEMO.numbers("v", &[1.0, -1.0], Some(&["a", "b"])).unwrap_err().to_string();
        assert!(e.starts_with("bridge.v[1] (b) = -1: "), "{e}");
    }

    #[test]
    fn restart_only_keys_and_defaults_come_from_the_declarations() {
        assert_eq!(DEMO.restart_only().map(|k| k.name).collect::<Vec<_>>(), ["level"]);
        assert_eq!(DEMO.default_value("level"), Some(toml::Value::Integer(238)));
        assert!(DEMO.default_value("v").unwrap().is_array());
    }

    #[test]
    #[should_panic(expected = "bridge.nope is not declared")]
    fn an_undeclared_key_is_a_programming_error() {
        let _ = DEMO.number("nope", 1.0);
    }
}
