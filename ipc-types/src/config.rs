//! The stack's one configuration file. The loader, the error type and the validation helpers are
//! [`obqac_core::config`] (re-exported here, so every process reads the file the same way); this
//! module adds the `[ipc]` section.

use obqac_core::config::schema::{Allowed, Apply, Keys, key};
use serde::{Deserialize, Serialize};

pub use obqac_core::config::*;

/// `[ipc]`: how the processes of one stack find each other.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// iceoryx2 file prefix: stacks with different prefixes never see each other.
    pub prefix: String,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self { prefix: "obqac".into() }
    }
}

impl Validate for IpcConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let ok = !self.prefix.is_empty()
            && self.prefix.len() <= 64
            && self.prefix.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
        if ok { Ok(()) } else { Err(IPC_KEYS.broken("prefix", &self.prefix)) }
    }
}

/// The declared keys of `[ipc]`.
pub const IPC_KEYS: Keys = Keys {
    section: "ipc",
    keys: &[key(
        "prefix",
        Some("\"obqac\""),
        Allowed::Rule("1..64 characters of [A-Za-z0-9_.-]"),
        Apply::Restart,
        "iceoryx2 file prefix: stacks with different prefixes never see each other",
    )],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_section_gives_defaults() {
        let f = ConfigFile::parse("", "t.toml").unwrap();
        assert_eq!(f.section::<IpcConfig>("ipc").unwrap().prefix, "obqac");
    }

    #[test]
    fn bad_prefix_is_rejected() {
        let f = ConfigFile::parse("[ipc]\nprefix = \"a/b\"\n", "t.toml").unwrap();
        assert!(f.section::<IpcConfig>("ipc").unwrap_err().to_string().starts_with("ipc.prefix"));
    }
}
