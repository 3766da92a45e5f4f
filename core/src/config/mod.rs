//! The stack's one configuration file: loading, section lookup, and the validation helpers every
//! section uses, so every error names the key and the allowed range in the same words.
//!
//! One TOML file configures the whole stack, one section per concern ([`SECTIONS`]). Each binary reads
//! the sections it needs; a section it does not know is still checked against [`SECTIONS`], so a typo
//! in a section name is an error everywhere. Unknown keys inside a section are errors too
//! (`#[serde(deny_unknown_fields)]` on every section type).

pub mod schema;

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Every section the stack knows. The one list of them.
pub const SECTIONS: &[&str] = &[
    "ipc",
    "controller",
    "path",
    "limits",
    "obqac",
    "nmpc",
    "inmpc",
    "lqr",
    "rl",
    "distilled",
    "sim",
    "gps",
    "imu",
    "bridge",
    "fake_go1",
    "go2",
    "fake_go2",
    "robot",
    "fake_sensors",
    "recorder",
    "live",
    "ros2",
    "remote",
    "geofence",
];

/// Where the installed stack keeps its configuration.
pub const DEFAULT_CONFIG_PATH: &str = "/etc/obqac/obqac.toml";

/// A configuration problem, always naming the file or key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {reason}")]
    Read {
        /// File path.
        path: PathBuf,
        /// OS error.
        reason: String,
    },
    /// The file is not valid TOML, or a section does not match its schema (unknown key, wrong type).
    #[error("{context}: {reason}")]
    Syntax {
        /// File, or file and section.
        context: String,
        /// The TOML parser's message (names the key and line).
        reason: String,
    },
    /// A section name that the stack does not know.
    #[error("unknown section [{0}] (known sections: {known})", known = SECTIONS.join(", "))]
    UnknownSection(String),
    /// A plain `key = value` at the top of the file, outside every section.
    #[error(
        "{origin}: `{key}` is a top-level key; every key belongs to a section ({known})",
        known = SECTIONS.join(", ")
    )]
    TopLevelKey {
        /// File.
        origin: String,
        /// The key.
        key: String,
    },
    /// The file is larger than [`MAX_CONFIG_BYTES`].
    #[error("config file {path}: larger than the limit of {limit} bytes")]
    TooLarge {
        /// File path.
        path: PathBuf,
        /// [`MAX_CONFIG_BYTES`].
        limit: u64,
    },
    /// A key the file does not set has a default that does not fit the keys it does set.
    #[error(
        "{key} = {value} is its default (the file does not set it), which does not fit the keys set in \
         [{section}] ({set}): {allowed}; set {key} to a value that fits"
    )]
    DefaultInvalid {
        /// Dotted key whose default does not fit.
        key: String,
        /// The default value.
        value: String,
        /// What is allowed.
        allowed: String,
        /// The section.
        section: String,
        /// The keys the file sets in that section, with their values.
        set: String,
    },
    /// A value outside its allowed range.
    #[error("{key} = {value}: {allowed}")]
    Invalid {
        /// Dotted key, e.g. `bridge.rate_hz`.
        key: String,
        /// The offending value as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

/// The largest configuration file read, bytes.
pub const MAX_CONFIG_BYTES: u64 = 1024 * 1024;

/// Words of values and parser messages are echoed at most this long (a huge value is cut).
const MAX_ECHO_CHARS: usize = 60;

/// Lines of messages are echoed at most this long (after `MAX_ECHO_CHARS` per word).
const MAX_LINE_CHARS: usize = 1000;

/// `text` with every word (a run without spaces) longer than `MAX_ECHO_CHARS` cut, with an
/// ellipsis and its length, and every line cut at `MAX_LINE_CHARS`: a huge value is not
/// repeated, while a list of short key names (an unknown key's "expected one of ...") stays whole.
pub fn shorten(text: &str) -> String {
    let cut = |s: &str, max: usize| {
        let n = s.chars().count();
        if n > max {
            format!("{}... ({n} characters)", s.chars().take(max).collect::<String>())
        } else {
            s.to_string()
        }
    };
    text.lines()
        .map(|line| {
            let words: Vec<String> = line.split(' ').map(|w| cut(w, MAX_ECHO_CHARS)).collect();
            cut(&words.join(" "), MAX_LINE_CHARS)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

impl ConfigError {
    /// Shorthand for [`ConfigError::Invalid`] (the value is shortened for the message).
    pub fn invalid(key: impl Into<String>, value: impl ToString, allowed: impl Into<String>) -> Self {
        Self::Invalid { key: key.into(), value: shorten(&value.to_string()), allowed: allowed.into() }
    }
}

/// Checks a value of a section; implemented by every section type.
pub trait Validate {
    /// Returns the first problem found, naming the key with the section prefix.
    fn validate(&self) -> Result<(), ConfigError>;
}

/// A parsed configuration file whose section names were checked.
#[derive(Debug, Clone, Default)]
pub struct ConfigFile {
    /// Where it came from (for messages), or `<inline>`.
    pub origin: String,
    table: toml::Table,
    digest: u64,
}

/// FNV-1a 64 of `bytes`: identifies which version of a file a daemon runs (not a security hash).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3))
}

impl ConfigFile {
    /// Reads (at most [`MAX_CONFIG_BYTES`]) and parses a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        use std::io::Read;
        let read_err =
            |e: std::io::Error| ConfigError::Read { path: path.to_path_buf(), reason: e.to_string() };
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(read_err)?
            .take(MAX_CONFIG_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(read_err)?;
        if text.len() as u64 > MAX_CONFIG_BYTES {
            return Err(ConfigError::TooLarge { path: path.to_path_buf(), limit: MAX_CONFIG_BYTES });
        }
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses TOML text; `origin` is used in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError::Syntax {
            context: origin.to_string(),
            reason: shorten(&e.to_string()),
        })?;
        for (name, value) in &table {
            if !value.is_table() {
                return Err(ConfigError::TopLevelKey { origin: origin.to_string(), key: shorten(name) });
            }
            if !SECTIONS.contains(&name.as_str()) {
                return Err(ConfigError::UnknownSection(shorten(name)));
            }
        }
        Ok(Self { origin: origin.to_string(), table, digest: fnv1a64(text.as_bytes()) })
    }

    /// [`fnv1a64`] of the text the file was parsed from (overrides set later do not change it).
    pub fn digest(&self) -> u64 {
        self.digest
    }

    /// Lays `top` over `self`: keys of `top` replace those of `self`, section by section.
    pub fn overlay(&mut self, top: &ConfigFile) {
        for (name, value) in &top.table {
            match (self.table.get_mut(name), value) {
                (Some(toml::Value::Table(base)), toml::Value::Table(over)) => {
                    for (k, v) in over {
                        base.insert(k.clone(), v.clone());
                    }
                }
                _ => {
                    self.table.insert(name.clone(), value.clone());
                }
            }
        }
        self.origin = top.origin.clone();
    }

    /// Sets one key (used for command-line overrides). The section must be one of [`SECTIONS`].
    pub fn set(&mut self, section: &str, key: &str, value: impl Into<toml::Value>) {
        debug_assert!(SECTIONS.contains(&section), "section [{section}] missing from SECTIONS");
        let entry =
            self.table.entry(section.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = entry {
            t.insert(key.to_string(), value.into());
        }
    }

    /// Removes one key, if present.
    pub fn remove(&mut self, section: &str, key: &str) {
        if let Some(toml::Value::Table(t)) = self.table.get_mut(section) {
            t.remove(key);
        }
    }

    /// The raw value of `section.key`, if present.
    pub fn get(&self, section: &str, key: &str) -> Option<&toml::Value> {
        self.table.get(section)?.get(key)
    }

    /// The file as TOML text (for recordings and `config show`).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.table).unwrap_or_default()
    }

    /// True when the file has the section.
    pub fn has(&self, section: &str) -> bool {
        self.table.contains_key(section)
    }

    /// Deserialises one section (defaults where absent) and validates it.
    pub fn section<T>(&self, name: &str) -> Result<T, ConfigError>
    where
        T: DeserializeOwned + Default + Validate,
    {
        debug_assert!(SECTIONS.contains(&name), "section [{name}] missing from SECTIONS");
        let value: T = match self.table.get(name) {
            None => T::default(),
            Some(v) => T::deserialize(v.clone()).map_err(|e| ConfigError::Syntax {
                context: format!("{} [{name}]", self.origin),
                reason: shorten(&e.to_string()),
            })?,
        };
        value.validate().map_err(|e| self.blame_set_keys(name, e))?;
        Ok(value)
    }

    /// An out-of-range key that the file does not set is a default that the keys it does set
    /// made invalid (`period_s = 0.005` alone against the default `max_lateness_s = 0.01`): say so,
    /// naming the keys that are set, instead of blaming a value the user never wrote.
    fn blame_set_keys(&self, section: &str, e: ConfigError) -> ConfigError {
        let ConfigError::Invalid { key, value, allowed } = e else { return e };
        let Some(rest) = key.strip_prefix(section).and_then(|k| k.strip_prefix('.')) else {
            return ConfigError::Invalid { key, value, allowed };
        };
        let bare = rest.split(['[', ' ']).next().unwrap_or(rest);
        let table = self.table.get(section).and_then(|t| t.as_table());
        if table.is_some_and(|t| t.contains_key(bare)) {
            return ConfigError::Invalid { key, value, allowed };
        }
        let set = match table {
            Some(t) if !t.is_empty() => t
                .iter()
                .map(|(k, v)| format!("{k} = {}", shorten(&v.to_string())))
                .collect::<Vec<_>>()
                .join(", "),
            _ => "none".into(),
        };
        ConfigError::DefaultInvalid { key, value, allowed, section: section.to_string(), set }
    }
}

/// Loads the file at `path`, or an empty configuration (all defaults) when `path` is `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<ConfigFile, ConfigError> {
    match path {
        Some(p) => ConfigFile::load(p),
        None => {
            Ok(ConfigFile { origin: "<defaults>".into(), table: toml::Table::new(), digest: fnv1a64(b"") })
        }
    }
}

/// `lo <= v <= hi` and finite, else an error naming `key`.
pub fn check_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, v, format!("must be a finite number in [{lo}, {hi}]")))
    }
}

/// `v > 0` and finite (and at most `hi`), else an error naming `key`.
pub fn check_positive(key: &str, v: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, v, format!("must be a finite number in (0, {hi}]")))
    }
}

/// Checks scripted time windows `[[t_start, t_end], ...]` (the simulated robot's and sensors'
/// faults): each start in [0, 1e6] s, each end a finite time after its start.
pub fn check_windows(key: &str, w: &[[f64; 2]]) -> Result<(), ConfigError> {
    for (i, [a, b]) in w.iter().enumerate() {
        check_range(&format!("{key}[{i}][0]"), *a, 0.0, 1e6)?;
        if !(b.is_finite() && b > a) {
            return Err(ConfigError::invalid(
                format!("{key}[{i}][1]"),
                b,
                "must be a finite time after the start",
            ));
        }
    }
    Ok(())
}

/// True when `t` lies in one of the windows (start included, end excluded).
pub fn in_windows(windows: &[[f64; 2]], t: f64) -> bool {
    windows.iter().any(|[a, b]| t >= *a && t < *b)
}

/// Integer `lo <= v <= hi`, else an error naming `key`.
pub fn check_int(key: &str, v: i64, lo: i64, hi: i64) -> Result<(), ConfigError> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, v, format!("must be an integer in [{lo}, {hi}]")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Default, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Demo {
        rate_hz: f64,
    }
    impl Validate for Demo {
        fn validate(&self) -> Result<(), ConfigError> {
            if self.rate_hz == 0.0 { Ok(()) } else { check_positive("bridge.rate_hz", self.rate_hz, 1000.0) }
        }
    }

    #[test]
    fn unknown_section_is_an_error_naming_it() {
        let err = ConfigFile::parse("[brigde]\nrate_hz = 1\n", "t.toml").unwrap_err();
        assert_eq!(err, ConfigError::UnknownSection("brigde".into()));
        assert!(err.to_string().contains("known sections: ipc"));
    }

    #[test]
    fn unknown_key_is_an_error_naming_the_key() {
        let f = ConfigFile::parse("[bridge]\nrate_hzz = 1.0\n", "t.toml").unwrap();
        let msg = f.section::<Demo>("bridge").unwrap_err().to_string();
        assert!(msg.contains("rate_hzz"), "{msg}");
        assert!(msg.contains("t.toml [bridge]"), "{msg}");
    }

    #[test]
    fn out_of_range_names_key_and_range() {
        let f = ConfigFile::parse("[bridge]\nrate_hz = 5000.0\n", "t.toml").unwrap();
        let msg = f.section::<Demo>("bridge").unwrap_err().to_string();
        assert_eq!(msg, "bridge.rate_hz = 5000: must be a finite number in (0, 1000]");
    }

    #[test]
    fn overlay_replaces_keys_and_keeps_the_rest() {
        let mut base = ConfigFile::parse("[bridge]\nrate_hz = 1.0\n[ipc]\nprefix = \"a\"\n", "base").unwrap();
        let top = ConfigFile::parse("[ipc]\nprefix = \"b\"\n", "top.toml").unwrap();
        base.overlay(&top);
        base.set("bridge", "extra", 2);
        assert_eq!(base.get("ipc", "prefix").and_then(|v| v.as_str()), Some("b"));
        assert_eq!(base.get("bridge", "rate_hz").and_then(|v| v.as_float()), Some(1.0));
        assert_eq!(base.get("bridge", "extra").and_then(|v| v.as_integer()), Some(2));
        assert_eq!(base.origin, "top.toml");
    }

    #[test]
    fn plain_value_at_top_level_is_rejected_as_a_top_level_key() {
        let e = ConfigFile::parse("ipc = 3\n", "t.toml").unwrap_err().to_string();
        assert!(e.starts_with("t.toml: `ipc` is a top-level key"), "{e}");
        let e = ConfigFile::parse("speed = 3\n", "t.toml").unwrap_err().to_string();
        assert!(e.contains("`speed` is a top-level key") && !e.contains("unknown section"), "{e}");
    }

    #[derive(Debug, Default, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Pair {
        period_s: f64,
        lateness_s: f64,
    }
    impl Validate for Pair {
        fn validate(&self) -> Result<(), ConfigError> {
            check_range("bridge.lateness_s", self.lateness_s, 0.0, self.period_s)
        }
    }

    #[test]
    fn a_default_made_invalid_by_a_set_key_names_the_set_key() {
        let f = ConfigFile::parse("[bridge]\nperiod_s = -1.0\n", "t.toml").unwrap();
        let e = f.section::<Pair>("bridge").unwrap_err().to_string();
        assert!(e.starts_with("bridge.lateness_s = 0 is its default (the file does not set it)"), "{e}");
        assert!(e.contains("[bridge] (period_s = -1.0)"), "{e}");
        // a value the user did set is blamed as before
        let f = ConfigFile::parse("[bridge]\nperiod_s = 1.0\nlateness_s = 2.0\n", "t.toml").unwrap();
        let e = f.section::<Pair>("bridge").unwrap_err().to_string();
        assert_eq!(e, "bridge.lateness_s = 2: must be a finite number in [0, 1]");
    }

    #[test]
    fn huge_values_are_not_echoed_in_full() {
        let long = "9".repeat(5000);
        let f = ConfigFile::parse(&format!("[bridge]\nrate_hz = \"{long}\"\n"), "t.toml").unwrap();
        let e = f.section::<Demo>("bridge").unwrap_err().to_string();
        assert!(e.len() < 400, "{} characters: {e}", e.len());
        for text in [format!("[bridge]\nrate_hz = \"{long}\n"), format!("[bridge]\nrate_hz = {long}.0\n")] {
            let e = ConfigFile::parse(&text, "t.toml").unwrap_err().to_string();
            assert!(e.len() < 1500, "{} characters: {e}", e.len());
        }
        let e = ConfigError::invalid("a.b", &long, "short").to_string();
        assert!(e.contains("(5000 characters)") && e.len() < 200, "{e}");
    }

    #[test]
    fn a_file_over_the_size_limit_is_refused() {
        let p = std::env::temp_dir().join(format!("obqac_cfg_big_{}.toml", std::process::id()));
        std::fs::write(&p, "#".repeat(MAX_CONFIG_BYTES as usize + 10)).unwrap();
        let e = ConfigFile::load(&p).unwrap_err();
        std::fs::remove_file(&p).unwrap();
        assert!(matches!(e, ConfigError::TooLarge { .. }), "{e}");
    }
}
