//! A reload: read the file, validate it completely and build the next configuration, off the
//! loop thread; the restart-only keys keep their running values.

use std::path::Path;

use obqac_ipc::ConfigFile;
use obqac_ipc::config::ConfigError;

use super::prepared::{DaemonConfig, PrepareError, Prepared};

/// The hold-cause names, as `ctl status` and `obqac report` show them.
pub use super::event_log::cause_names;

/// A successfully prepared reload.
pub struct Reloaded {
    /// Ready for the loop.
    pub prepared: Box<Prepared>,
    /// Changed keys that only take effect after a restart (their running values were kept).
    pub restart_only: Vec<String>,
}

/// Reads `path`, validates it completely and builds the next configuration; the restart-only keys
/// keep the `running` values.
pub fn prepare_reload(
    path: &Path,
    running: &DaemonConfig,
    generation: u64,
) -> Result<Reloaded, PrepareError> {
    let mut file = ConfigFile::load(path)?;
    let candidate = DaemonConfig::from_file(&file)?;
    if candidate.datum != running.datum {
        let why = format!(
            "the site's datum would move from {:?} to {:?} (a new route with gps.datum = \"route_start\", or \
             new datum keys); the GPS driver converts fixes about the datum it started with: restart the stack",
            running.datum, candidate.datum
        );
        return Err(ConfigError::invalid("gps.datum", "(changed)", why).into());
    }
    let restart_only = running.restart_only_changes(&candidate);
    running.pin_restart_only(&mut file);
    let mut prepared = Box::new(Prepared::from_file(&file, None)?);
    prepared.generation = generation;
    Ok(Reloaded { prepared, restart_only })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn write(dir: &Path, text: &str) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let p = dir.join("obqac.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn valid_reload_applies_reloadable_keys_and_names_restart_only_ones() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_{}", std::process::id()));
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        let p = write(&dir, "[controller]\nbudget_s = 0.01\ncore = 1\nperiod_s = 0.02\n[obqac]\nk = 0.5\n");
        let r = prepare_reload(&p, &running, 2).unwrap();
        assert_eq!(r.restart_only, ["controller.period_s", "controller.core"]);
        assert_eq!(r.prepared.generation, 2);
        assert_eq!(r.prepared.cfg.controller().budget_s, Some(0.01));
        assert_eq!(r.prepared.cfg.controller().period_s, 0.05, "period kept");
        assert_eq!(r.prepared.cfg.controller().core, None, "core kept");
        assert_eq!(r.prepared.period_ns(), 50_000_000);
        // the recorded effective config is the pinned one
        assert!(r.prepared.toml.contains("period_s = 0.05"), "{}", r.prepared.toml);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn invalid_reload_is_rejected_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_bad_{}", std::process::id()));
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        for (text, key) in [
            ("[obqac]\nk = 2.0\n", "obqac.k"),
            ("[controller]\nbudget_s = 1.0\n", "controller.budget_s"),
            ("[path]\nspeed_mps = 0.9\n", "path.speed_mps"),
            ("[bogus]\n", "unknown section [bogus]"),
            ("[controller\n", "TOML"),
        ] {
            let p = write(&dir, text);
            let e = prepare_reload(&p, &running, 2).err().expect(text).to_string();
            assert!(e.contains(key) || (key == "TOML" && e.contains("obqac.toml")), "{text}: {e}");
        }
        let e = prepare_reload(&dir.join("missing.toml"), &running, 2).err().unwrap().to_string();
        assert!(e.contains("cannot read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The shipped policy of `kind` loads on reload; a truncated one, one of another version and
    /// one whose numbers are `short` (a replacement in the shipped text) are each refused naming
    /// the file and the problem. Leaves `dir` in place for the caller's further checks.
    fn bad_policies_are_rejected(
        dir: &Path,
        kind: &str,
        shipped: &str,
        short: (&str, &str),
        short_msg: &str,
    ) {
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        // The shipped policy loads.
        let p = write(dir, &format!("[controller]\nkind = \"{kind}\"\n"));
        assert_eq!(prepare_reload(&p, &running, 2).unwrap().prepared.controller.name(), kind);
        let truncated = &shipped[..shipped.len() / 2];
        let wrong_version = shipped.replacen("version = 1", "version = 7", 1);
        let short_text = shipped.replacen(short.0, short.1, 1);
        for (name, text, what) in [
            ("truncated.toml", truncated, "truncated.toml: "),
            ("version.toml", wrong_version.as_str(), "this build reads version 1"),
            ("short.toml", short_text.as_str(), short_msg),
        ] {
            let policy = dir.join(name);
            std::fs::write(&policy, text).unwrap();
            let p =
                write(dir, &format!("[controller]\nkind = \"{kind}\"\n[{kind}]\npolicy = {:?}\n", policy));
            let e = prepare_reload(&p, &running, 2).err().expect(name).to_string();
            assert!(e.contains(&policy.display().to_string()) && e.contains(what), "{name}: {e}");
        }
    }

    #[test]
    fn a_bad_rl_policy_is_rejected_naming_the_file_and_the_problem() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_rl_{}", std::process::id()));
        let shipped = obqac_core::control::rl::policy::SHIPPED_TEXT;
        bad_policies_are_rejected(
            &dir,
            "rl",
            shipped,
            ("b4 = [", "b4 = [0.5, "),
            "actor.b4 has 2 numbers, expected 1",
        );
        let running = DaemonConfig::from_file(&ConfigFile::parse("", "t").unwrap()).unwrap();
        let p = write(&dir, "[controller]\nkind = \"rl\"\n[rl]\npolicy = \"/nonexistent/p.toml\"\n");
        let e = prepare_reload(&p, &running, 2).err().unwrap().to_string();
        assert!(e.contains("/nonexistent/p.toml: cannot be read"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_distilled_policy_is_rejected_naming_the_file_and_the_key() {
        let dir = std::env::temp_dir().join(format!("obqac_reload_distilled_{}", std::process::id()));
        let shipped = obqac_core::control::distilled::policy::SHIPPED_TEXT;
        bad_policies_are_rejected(&dir, "distilled", shipped, ("b = [", "b = [0.5, "), "layer[0].b has");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
