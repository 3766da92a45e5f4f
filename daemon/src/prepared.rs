//! Everything the loop needs from the configuration, validated and built off the real-time thread:
//! the daemon's sections, the controller, the reference and the scratch buffers. Built once at
//! start-up and again on every reload, then handed to the loop whole.

use obqac_core::config::schema::Keys;
use obqac_core::control::distilled::DISTILLED_KEYS;
use obqac_core::control::lqr::LQR_KEYS;
use obqac_core::control::mpc::inmpc::INMPC_KEYS;
use obqac_core::control::mpc::nmpc::NMPC_KEYS;
use obqac_core::control::rl::RL_KEYS;
use obqac_core::path::PATH_KEYS;
use obqac_core::setup::{CONTROLLER_KEYS, LIMITS_KEYS, OBQAC_KEYS};
use obqac_ipc::config::{ConfigError, ConfigFile, IPC_KEYS, IpcConfig, check_range};

use super::pose::PoseConfig;
use super::recorder::{RECORDER_KEYS, RecorderConfig};
use super::remote::{REMOTE_KEYS, RemoteConfig, RemoteRules};
use super::state_machine::StateConfig;
use obqac_core::control::{BuildError, Controller, ControllerSpec};
use obqac_core::geo::Datum;
use obqac_core::model::State;
use obqac_core::path::{PathError, Reference};
use obqac_core::setup::{ControlSetup, ControllerConfig, ControllerKind};

/// A configuration the daemon cannot run with.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// A section is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The controller cannot be built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The path cannot be built.
    #[error(transparent)]
    Path(#[from] PathError),
    /// A point of the route lies outside the fence minus its margin.
    #[error(
        "path: reference point {index} at ({east:.3}, {north:.3}) m ENU (lat {lat_deg:.7}, lon {lon_deg:.7}) \
         is outside the geofence minus geofence.margin_m = {margin_m} m: the route must stay inside the fence"
    )]
    RouteOutsideFence {
        /// Index of the first such reference sample.
        index: usize,
        /// East, m.
        east: f64,
        /// North, m.
        north: f64,
        /// Latitude, degrees.
        lat_deg: f64,
        /// Longitude, degrees.
        lon_deg: f64,
        /// `geofence.margin_m`.
        margin_m: f64,
    },
}

/// The daemon's validated sections.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonConfig {
    /// `[ipc]`.
    pub ipc: IpcConfig,
    /// `[controller]`, `[path]`, `[limits]`, `[obqac]`.
    pub setup: ControlSetup,
    /// `[recorder]`.
    pub recorder: RecorderConfig,
    /// `[gps] antenna_lever_arm_m` (forward, left, up), m.
    pub lever_arm_flu: [f64; 3],
    /// `[remote]`.
    pub remote: RemoteConfig,
    /// The site's datum (`[gps]`, or the route's first point): fixed for the process's life, as
    /// the GPS driver converts its fixes about the datum it started with.
    pub datum: Datum,
    /// `[geofence]`.
    pub geofence: obqac_core::geo::GeofenceConfig,
    /// `[gps] max_jump_m`, m.
    pub max_jump_m: f64,
    /// `[gps] jump_settle_s`, s.
    pub jump_settle_s: f64,
}

/// Reads a number of `[gps]` that the controller uses (`max_jump_m`, `jump_settle_s`), without
/// the section's other keys; `default` when absent.
pub fn gps_number(file: &ConfigFile, key: &str, default: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    let name = format!("gps.{key}");
    let Some(v) = file.get("gps", key) else { return Ok(default) };
    let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let x =
        x.ok_or_else(|| ConfigError::invalid(&name, v, format!("must be a finite number in [{lo}, {hi}]")))?;
    check_range(&name, x, lo, hi)?;
    Ok(x)
}

/// Reads `[gps] antenna_lever_arm_m` (owned by the GPS driver's section) without its other keys.
pub fn lever_arm(file: &ConfigFile) -> Result<[f64; 3], ConfigError> {
    const KEY: &str = "gps.antenna_lever_arm_m";
    let Some(v) = file.get("gps", "antenna_lever_arm_m") else { return Ok([0.0; 3]) };
    let bad = || ConfigError::invalid(KEY, v, "must be [forward, left, up] in metres, each within +-10");
    let arr = v.as_array().ok_or_else(bad)?;
    if arr.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(arr) {
        *o = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)).ok_or_else(bad)?;
        check_range(KEY, *o, -10.0, 10.0)?;
    }
    Ok(out)
}

impl DaemonConfig {
    /// Reads and validates every section the daemon uses.
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let setup = ControlSetup::from_file(file)?;
        // A geographic path resolved the datum already (reading the route once is enough).
        let datum = match setup.path.datum {
            Some(d) => d,
            None => obqac_core::geo::site::datum(file)?,
        };
        Ok(Self {
            ipc: file.section("ipc")?,
            setup,
            recorder: file.section("recorder")?,
            lever_arm_flu: lever_arm(file)?,
            remote: file.section("remote")?,
            datum,
            geofence: file.section("geofence")?,
            max_jump_m: gps_number(file, "max_jump_m", 0.3, 0.0, 100.0)?,
            jump_settle_s: gps_number(file, "jump_settle_s", 2.0, 0.0, 60.0)?,
        })
    }

    /// `[controller]`.
    pub fn controller(&self) -> &ControllerConfig {
        &self.setup.controller
    }

    /// The running value of `section.key` (`None`: absent, e.g. `controller.core` unpinned).
    fn value_of(&self, section: &str, key: &str) -> Option<toml::Value> {
        let table = match section {
            "ipc" => toml::Value::try_from(&self.ipc),
            "controller" => toml::Value::try_from(self.controller()),
            "recorder" => toml::Value::try_from(&self.recorder),
            _ => return None,
        }
        .ok()?;
        table.get(key).cloned()
    }

    /// The declared restart-only keys (`section.key`) whose value differs between `self`
    /// (running) and `new`: they take effect only after a restart.
    pub fn restart_only_changes(&self, new: &DaemonConfig) -> Vec<String> {
        restart_only_keys()
            .filter(|(s, k)| self.value_of(s, k) != new.value_of(s, k))
            .map(|(s, k)| format!("{s}.{k}"))
            .collect()
    }

    /// Overwrites the restart-only keys of `file` with the running values (so that a reload
    /// applies everything else and the running loop keeps its period, core, prefix, recorder).
    pub fn pin_restart_only(&self, file: &mut ConfigFile) {
        for (section, key) in restart_only_keys() {
            match self.value_of(section, key) {
                Some(v) => file.set(section, key, v),
                None => file.remove(section, key),
            }
        }
    }
}

/// The sections `obqac-controller` reads, as declared.
pub const DAEMON_SECTIONS: [&Keys; 13] = [
    &IPC_KEYS,
    &CONTROLLER_KEYS,
    &PATH_KEYS,
    &LIMITS_KEYS,
    &OBQAC_KEYS,
    &NMPC_KEYS,
    &INMPC_KEYS,
    &LQR_KEYS,
    &RL_KEYS,
    &DISTILLED_KEYS,
    &RECORDER_KEYS,
    &REMOTE_KEYS,
    &obqac_core::geo::GEOFENCE_KEYS,
];

/// `(section, key)` of every declared restart-only key of the daemon's sections.
fn restart_only_keys() -> impl Iterator<Item = (&'static str, &'static str)> {
    DAEMON_SECTIONS.into_iter().flat_map(|keys| keys.restart_only().map(|k| (keys.section, k.name)))
}

/// A configuration ready for the loop.
pub struct Prepared {
    /// The validated sections.
    pub cfg: DaemonConfig,
    /// The controller's description.
    pub spec: ControllerSpec,
    /// A fresh controller.
    pub controller: Box<dyn Controller>,
    /// The reference trajectory (unanchored).
    pub reference: Reference,
    /// Preview the controller needs.
    pub preview: usize,
    /// Scratch space for the anchored reference window (capacity `preview + 1`).
    pub window: Vec<State>,
    /// The effective configuration as TOML (recorded for replay).
    pub toml: String,
    /// Generation (1 at start-up, +1 per applied reload), set by the reload thread.
    pub generation: u64,
    /// Digest of the file this configuration was read from ([`ConfigFile::digest`]).
    pub source_digest: u64,
    /// Path of that file, as `CtlReply::config_origin` carries it.
    pub source_origin: [[u8; 32]; 4],
    /// A gap between cycles longer than this latches a stall hold, ns.
    pub max_stall_ns: u64,
    /// Loop settings derived from the sections.
    pub pose: PoseConfig,
    /// State-machine settings.
    pub state: StateConfig,
    /// `[remote]` as bits.
    pub remote: RemoteRules,
    /// Freshness limit of the robot state (the remote block rides on it), ns.
    pub robot_max_age_ns: u64,
    /// The indexed geofence (None: no fence).
    pub fence: Option<obqac_core::geo::Fence>,
    /// The safety net's settings.
    pub safety: crate::safety::SafetyConfig,
}

fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

/// Refuses a route (an absolutely anchored path) with a reference sample outside the fence minus
/// the margin, naming the first. A `start_pose` path is placed only at start, so its samples are
/// not known here; the loop's own check holds it at the fence.
fn check_route_in_fence(
    cfg: &DaemonConfig,
    reference: &Reference,
    fence: &obqac_core::geo::Fence,
) -> Result<(), PrepareError> {
    if cfg.setup.path.anchor != obqac_core::path::Anchor::Absolute {
        return Ok(());
    }
    let last = reference.last_index.min(reference.poses().len().saturating_sub(1));
    for (index, p) in reference.poses()[..=last].iter().enumerate() {
        let (east, north) = (p[1], p[2]);
        if !fence.clear([east, north]) {
            let (lat_deg, lon_deg, _) = cfg.datum.to_geodetic([east, north, 0.0]);
            return Err(PrepareError::RouteOutsideFence {
                index,
                east,
                north,
                lat_deg,
                lon_deg,
                margin_m: fence.margin_m(),
            });
        }
    }
    Ok(())
}

impl Prepared {
    /// Validates `file` completely and builds the controller and the reference.
    /// `kind` overrides `[controller] kind` (replay with another controller).
    pub fn from_file(file: &ConfigFile, kind: Option<ControllerKind>) -> Result<Self, PrepareError> {
        let cfg = DaemonConfig::from_file(file)?;
        let c = cfg.controller();
        let kind = kind.unwrap_or(c.kind);
        let spec = ControllerSpec::from_config(kind, file, None)?;
        let controller = spec.build(cfg.setup.limits.limits(), c.period_s)?;
        let preview = controller.preview();
        let reference = cfg.setup.path.reference(c.period_s, preview + 1)?;
        let pose = PoseConfig::new(c, cfg.lever_arm_flu);
        let fence = obqac_core::geo::fence::from_config(file, &cfg.datum)?;
        if let Some(f) = &fence {
            check_route_in_fence(&cfg, &reference, f)?;
        }
        let safety = crate::safety::SafetyConfig {
            max_path_error_m: c.max_path_error_m,
            min_battery_soc: c.min_battery_soc,
            warn_battery_soc: c.warn_battery_soc,
            max_tilt_rad: c.max_tilt_rad,
            max_jump_m: cfg.max_jump_m,
            jump_settle_ns: ns(cfg.jump_settle_s),
            imu_tilt: c.pose_source == obqac_core::setup::PoseSource::GnssImu,
        };
        let state = StateConfig {
            healthy_before_resume_ns: ns(c.healthy_before_resume_s),
            auto_resume: c.auto_resume,
            overrun_burst: c.overrun_burst,
        };
        Ok(Self {
            spec,
            controller,
            reference,
            preview,
            window: Vec::with_capacity(preview + 1),
            toml: file.to_toml(),
            generation: 1,
            source_digest: file.digest(),
            source_origin: obqac_ipc::origin_bytes(&file.origin),
            max_stall_ns: ns(c.max_stall()),
            pose,
            state,
            remote: cfg.remote.rules()?,
            robot_max_age_ns: ns(c.robot_max_age_s),
            fence,
            safety,
            cfg,
        })
    }

    /// Period, ns.
    pub fn period_ns(&self) -> u64 {
        ns(self.cfg.controller().period_s)
    }

    /// Compute budget, ns.
    pub fn budget_ns(&self) -> u64 {
        ns(self.cfg.controller().budget())
    }

    /// Lateness limit, ns.
    pub fn max_lateness_ns(&self) -> u64 {
        ns(self.cfg.controller().max_lateness_s)
    }

    /// Command validity, ns.
    pub fn valid_for_ns(&self) -> u64 {
        ns(self.cfg.controller().command_valid_for())
    }

    /// Injected extra compute, ns.
    pub fn debug_extra_ns(&self) -> u64 {
        ns(self.cfg.controller().debug_extra_compute_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> ConfigFile {
        ConfigFile::parse(text, "t.toml").unwrap()
    }

    #[test]
    fn defaults_build_and_derive_the_budget() {
        let p = Prepared::from_file(&file(""), None).unwrap();
        assert_eq!(p.period_ns(), 50_000_000);
        assert_eq!(p.budget_ns(), 25_000_000);
        assert_eq!(p.valid_for_ns(), 100_000_000);
        assert_eq!(p.window.capacity(), p.preview + 1);
        assert!(p.reference.poses().len() > p.reference.last_index + p.preview);
        assert_eq!(p.cfg.lever_arm_flu, [0.0; 3]);
    }

    #[test]
    fn every_controller_key_is_validated_with_its_name() {
        let cases = [
            ("priority = 100", "controller.priority"),
            ("budget_s = 0.06", "controller.budget_s"),
            ("max_lateness_s = -1.0", "controller.max_lateness_s"),
            ("overrun_burst = 0", "controller.overrun_burst"),
            ("gnss_max_age_s = 0.0", "controller.gnss_max_age_s"),
            ("imu_max_age_s = inf", "controller.imu_max_age_s"),
            ("robot_max_age_s = -0.1", "controller.robot_max_age_s"),
            ("min_gnss_quality = 6", "controller.min_gnss_quality"),
            ("healthy_before_resume_s = 100.0", "controller.healthy_before_resume_s"),
            ("command_valid_for_s = 0.0", "controller.command_valid_for_s"),
            ("debug_extra_compute_s = -0.01", "controller.debug_extra_compute_s"),
            ("z_constant_m = 2.0", "controller.z_constant_m"),
            ("pose_source = \"gps\"", "pose_source"),
            ("z_source = \"sonar\"", "z_source"),
            ("bogus = 1", "bogus"),
        ];
        for (line, key) in cases {
            let e = Prepared::from_file(&file(&format!("[controller]\n{line}\n")), None).err().unwrap();
            assert!(e.to_string().contains(key), "{line}: {e}");
        }
    }

    #[test]
    fn lever_arm_comes_from_the_gps_section() {
        let f = file("[gps]\nantenna_lever_arm_m = [0.2, 0, 0.35]\nother_driver_key = 1\n");
        assert_eq!(lever_arm(&f).unwrap(), [0.2, 0.0, 0.35]);
        for bad in ["[1.0, 2.0]", "[1.0, 2.0, 30.0]", "\"x\"", "[1.0, \"a\", 2.0]"] {
            let f = file(&format!("[gps]\nantenna_lever_arm_m = {bad}\n"));
            assert!(lever_arm(&f).unwrap_err().to_string().starts_with("gps.antenna_lever_arm_m"), "{bad}");
        }
    }

    #[test]
    fn restart_only_keys_are_named_and_pinned() {
        let old = DaemonConfig::from_file(&file("")).unwrap();
        let mut f = file(
            "[controller]\ncore = 1\npriority = 10\nperiod_s = 0.1\nbudget_s = 0.02\n[ipc]\nprefix = \"other\"\n\
             [recorder]\ncsv = true\n",
        );
        let new = DaemonConfig::from_file(&f).unwrap();
        assert_eq!(
            old.restart_only_changes(&new),
            ["ipc.prefix", "controller.period_s", "controller.core", "controller.priority", "recorder.csv"]
        );
        old.pin_restart_only(&mut f);
        let pinned = DaemonConfig::from_file(&f).unwrap();
        assert!(old.restart_only_changes(&pinned).is_empty());
        // the reloadable key survives
        assert_eq!(pinned.controller().budget_s, Some(0.02));
    }

    #[test]
    fn effective_toml_round_trips() {
        let p = Prepared::from_file(&file("[obqac]\nk = 0.95\n[path]\nkind = \"circle\"\n"), None).unwrap();
        let again = Prepared::from_file(&ConfigFile::parse(&p.toml, "rec").unwrap(), None).unwrap();
        assert_eq!(again.cfg, p.cfg);
        assert_eq!(again.reference, p.reference);
    }

    #[test]
    fn daemon_md_names_the_declared_restart_only_keys() {
        const DOC: &str = include_str!("../DAEMON.md");
        let declared: Vec<String> = restart_only_keys().map(|(s, k)| format!("{s}.{k}")).collect();
        let paragraph: Vec<&str> = DOC
            .lines()
            .skip_while(|l| !l.starts_with("Restart-only keys"))
            .take_while(|l| !l.is_empty())
            .collect();
        let paragraph = paragraph.join(" ");
        let listed: Vec<&str> = paragraph.split('`').skip(1).step_by(2).collect();
        assert_eq!(listed, declared, "DAEMON.md's list of restart-only keys");
        // the [controller] table marks the same keys R
        let marked: Vec<String> = DOC
            .lines()
            .filter_map(|l| l.strip_prefix("| `")?.split_once("` (R) |"))
            .map(|(k, _)| format!("controller.{k}"))
            .collect();
        let controller: Vec<&String> = declared.iter().filter(|k| k.starts_with("controller.")).collect();
        assert_eq!(marked.iter().collect::<Vec<_>>(), controller, "DAEMON.md's [controller] table");
    }
}
