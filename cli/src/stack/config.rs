//! The configuration file of a launched stack: the scenario's controller, path and limits, plus
//! loopback addresses, pseudo-terminal links, a private iceoryx2 prefix and the simulated robot's
//! start pose, all in the one file every process reads.

use std::path::PathBuf;
use std::sync::Arc;

use obqac_core::config::schema::{Allowed, Apply, Keys, key};
use obqac_ipc::dds_domain::DomainLease;
use obqac_ipc::{ConfigError, ConfigFile, Validate};
use serde::Deserialize;

use obqac_core::model::State;

/// Which robot the stack drives, and so which bridge and fake robot it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RobotKind {
    /// The Go1: `obqac-bridge` (high-level UDP), `obqac-fake-go1`.
    #[default]
    Go1,
    /// The Go2 EDU: `obqac-go2-bridge` (DDS), `obqac-fake-go2`.
    Go2,
}

impl RobotKind {
    /// Name in the file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Go1 => "go1",
            Self::Go2 => "go2",
        }
    }

    /// The processes of a stack with this robot, in start order.
    pub fn processes(self) -> &'static [&'static str] {
        match self {
            Self::Go1 => &super::PROCESSES,
            Self::Go2 => &super::GO2_PROCESSES,
        }
    }

    /// Its bridge.
    pub fn bridge(self) -> &'static str {
        self.processes()[4]
    }

    /// Its fake robot.
    pub fn fake(self) -> &'static str {
        self.processes()[0]
    }
}

/// The declared keys of `[robot]`.
pub const ROBOT_KEYS: Keys = Keys {
    section: "robot",
    keys: &[key(
        "kind",
        Some("\"go1\""),
        Allowed::OneOf(&["go1", "go2"]),
        Apply::Start,
        "The robot: \"go1\" (obqac-bridge, UDP) or \"go2\" (obqac-go2-bridge, DDS; the Go2 EDU); picks the bridge and the fake robot of obqac demo and the HIL launcher",
    )],
};

/// `[robot]` as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// The robot.
    pub kind: RobotKind,
}

impl Validate for RobotConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
}

/// Where the simulated site is (any datum works; this one is a field near Zurich).
pub const DEMO_DATUM: [f64; 3] = [47.3769, 8.5417, 408.0];

/// Everything that differs between two stacks on one machine, and the scenario they run.
#[derive(Debug, Clone)]
pub struct StackSpec {
    /// Folder for the config, logs, pseudo-terminal links and recordings.
    pub run_dir: PathBuf,
    /// iceoryx2 prefix, unique per stack.
    pub prefix: String,
    /// Loopback UDP port of the fake Go1.
    pub robot_port: u16,
    /// Loopback UDP port of the bridge.
    pub bridge_port: u16,
    /// The merged configuration (scenario, user file, stack keys).
    pub file: ConfigFile,
    /// The robot (`[robot] kind`).
    pub robot: RobotKind,
    /// The DDS domain of a Go2 stack, held while the stack lives.
    pub domain: Option<Arc<DomainLease>>,
}

impl StackSpec {
    /// A stack running `scenario_file` (the scenario's values with the user's file laid over them)
    /// with the simulated robot starting at `start`.
    pub fn new(
        run_dir: PathBuf,
        prefix: &str,
        scenario_file: &ConfigFile,
        start: State,
    ) -> std::io::Result<Self> {
        let robot_port = super::free_udp_port()?;
        let mut bridge_port = super::free_udp_port()?;
        while bridge_port == robot_port {
            bridge_port = super::free_udp_port()?;
        }
        let robot = scenario_file.section::<RobotConfig>("robot").map_err(std::io::Error::other)?.kind;
        let domain = match robot {
            RobotKind::Go1 => None,
            RobotKind::Go2 => Some(Arc::new(
                DomainLease::take()
                    .ok_or_else(|| std::io::Error::other("every leased DDS domain id is held"))?,
            )),
        };
        let mut spec = Self {
            run_dir,
            prefix: prefix.to_string(),
            robot_port,
            bridge_port,
            file: scenario_file.clone(),
            robot,
            domain,
        };
        spec.apply_stack_keys(start);
        Ok(spec)
    }

    fn apply_stack_keys(&mut self, start: State) {
        let (robot, bridge) =
            (format!("127.0.0.1:{}", self.robot_port), format!("127.0.0.1:{}", self.bridge_port));
        let gps_link = self.run_dir.join("gps.pty").display().to_string();
        let imu_link = self.run_dir.join("imu.pty").display().to_string();
        let rec_dir = self.run_dir.join("recordings").display().to_string();
        let f = &mut self.file;
        f.set("ipc", "prefix", self.prefix.as_str());
        f.set("fake_go1", "bind_addr", robot.as_str());
        f.set("fake_go1", "initial_pose", toml_array(&<[f64; 4]>::from(start)));
        f.set("bridge", "robot_addr", robot.as_str());
        f.set("bridge", "bind_addr", bridge.as_str());
        f.set("fake_sensors", "gps_link", gps_link.as_str());
        f.set("fake_sensors", "imu_link", imu_link.as_str());
        f.set("fake_sensors", "use_ground_truth", true);
        // Until the fake robot's first ground truth arrives the fake sensors follow their script:
        // standing at the robot's start, not at the origin (a jump the GNSS checks would see).
        f.set("fake_sensors", "start_pose", toml_array(&<[f64; 4]>::from(start)));
        f.set("gps", "device", gps_link.as_str());
        f.set("imu", "device", imu_link.as_str());
        for (key, v) in ["datum_lat_deg", "datum_lon_deg", "datum_height_m"].iter().zip(DEMO_DATUM) {
            f.set("gps", key, v);
        }
        f.set("recorder", "dir", rec_dir.as_str());
        if let Some(d) = &self.domain {
            f.set("go2", "domain_id", i64::from(d.id));
            f.set("go2", "network_interface", "lo");
            f.set("fake_go2", "initial_pose", toml_array(&<[f64; 4]>::from(start)));
        }
    }

    /// The processes of this stack, in start order.
    pub fn processes(&self) -> &'static [&'static str] {
        self.robot.processes()
    }

    /// Sets one key of the stack's file (for tests and flags).
    pub fn set(&mut self, section: &str, key: &str, value: impl Into<toml::Value>) -> &mut Self {
        self.file.set(section, key, value);
        self
    }

    /// The file's text.
    pub fn toml(&self) -> String {
        self.file.to_toml()
    }
}

/// A TOML array of floats.
pub fn toml_array(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Before the fake robot's first ground truth the fake sensors follow their script; the stack
    /// puts its start at the robot's, so the first fixes and the first truth agree (no jump).
    #[test]
    fn the_fake_sensors_script_starts_where_the_robot_does() {
        let start = State::new(0.3, 7.5, 4.25, 0.29);
        let dir = std::env::temp_dir().join(format!("obqac-spec-start-{}", std::process::id()));
        let spec = StackSpec::new(dir, "t_spec_start", &ConfigFile::default(), start).unwrap();
        let sensors: obqac_sensors::config::FakeSensorsConfig = spec.file.section("fake_sensors").unwrap();
        assert_eq!(sensors.trajectory, obqac_sensors::config::Trajectory::Static);
        assert_eq!(sensors.start_pose, <[f64; 4]>::from(start));
        assert_eq!(spec.file.get("fake_go1", "initial_pose"), spec.file.get("fake_sensors", "start_pose"));
    }
}
