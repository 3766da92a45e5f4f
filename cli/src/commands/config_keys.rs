//! `obqac config keys [SECTION]`: the declaration of every configuration key (default, allowed
//! values, how a running stack takes a new value, meaning), from the same declarations the
//! validators and the controller's reload use.

use clap::Args;

use super::CliError;
use super::config_check::{DECLARATIONS, declarations};
use obqac_core::config::schema::Keys;

/// Arguments of `obqac config keys`.
#[derive(Args, Debug, Clone)]
pub struct ConfigKeysArgs {
    /// Only this section (default: every section).
    pub section: Option<String>,
}

/// Runs `obqac config keys`.
pub fn run(args: &ConfigKeysArgs) -> Result<(), CliError> {
    let chosen: Vec<&Keys> = match &args.section {
        None => DECLARATIONS.to_vec(),
        Some(name) => vec![declarations(name).ok_or_else(|| {
            let known: Vec<&str> = DECLARATIONS.iter().map(|k| k.section).collect();
            CliError::Usage(format!("unknown section [{name}] (known sections: {})", known.join(", ")))
        })?],
    };
    for keys in chosen {
        crate::out!("{}", render(keys));
    }
    Ok(())
}

/// One section as text: a header, then per key its name, default, allowed values, how it applies
/// and what it means.
pub fn render(keys: &Keys) -> String {
    let mut text = format!("[{}]\n", keys.section);
    for k in keys.keys {
        text += &format!(
            "  {} = {}\n      {}; {}; {}\n",
            k.name,
            k.default.unwrap_or("(none)"),
            k.allowed.describe(),
            k.apply.name(),
            k.meaning
        );
    }
    text
}
