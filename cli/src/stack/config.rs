//! The configuration file of a launched stack: the scenario's controller, path and limits, plus
//! loopback addresses, pseudo-terminal links, a private iceoryx2 prefix and the simulated robot's
//! start pose, all in the one file every process reads.

use std::path::PathBuf;

use obqac_ipc::ConfigFile;

use obqac_core::model::State;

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
        let mut spec = Self {
            run_dir,
            prefix: prefix.to_string(),
            robot_port,
            bridge_port,
            file: scenario_file.clone(),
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
        f.set("gps", "device", gps_link.as_str());
        f.set("imu", "device", imu_link.as_str());
        for (key, v) in ["datum_lat_deg", "datum_lon_deg", "datum_height_m"].iter().zip(DEMO_DATUM) {
            f.set("gps", key, v);
        }
        f.set("recorder", "dir", rec_dir.as_str());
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
