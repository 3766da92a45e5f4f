//! `[ros2]`: the ROS 2 face's domain, namespace, network interface, rate and its two input switches.

use obqac_ipc::config::schema::{Allowed, Apply, Keys, key};
use obqac_ipc::config::{ConfigError, ConfigFile, Validate};
use serde::{Deserialize, Serialize};

/// The largest `ros2.rate_hz` (the controller's own rate caps it further).
pub const MAX_RATE_HZ: f64 = 100.0;

/// The largest DDS domain id that maps to valid UDP ports (the RTPS port formula, ROS 2's limit).
pub const MAX_DOMAIN_ID: i64 = 232;

/// Where a route from ROS 2 is written unless `ros2.route_file` says otherwise.
pub const DEFAULT_ROUTE_FILE: &str = "/var/lib/obqac/ros2-route.csv";

/// `[ros2]`: the ROS 2 face (`obqac-ros2`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: i64,
    /// Namespace of every topic and service but `/tf`.
    pub namespace: String,
    /// The network interface DDS uses (empty: every interface).
    pub network_interface: String,
    /// Messages per second per topic, at most the controller's rate.
    pub rate_hz: f64,
    /// Accept a `nav_msgs/Path` on `<ns>/route` as the new route.
    pub accept_routes: bool,
    /// The waypoint file a route from ROS 2 is written to: `[path] csv_file` of the controller.
    pub route_file: String,
    /// Serve `<ns>/start`, `<ns>/stop` and `<ns>/resume`.
    pub accept_commands: bool,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            domain_id: 0,
            namespace: "/obqac".into(),
            network_interface: String::new(),
            rate_hz: 20.0,
            accept_routes: false,
            route_file: DEFAULT_ROUTE_FILE.into(),
            accept_commands: false,
        }
    }
}

impl Ros2Config {
    /// `[ros2]` of `file`, validated, including against the controller's rate.
    pub fn from_file(file: &ConfigFile) -> Result<Self, ConfigError> {
        let cfg: Self = file.section("ros2")?;
        let controller: obqac_core::setup::ControllerConfig = file.section("controller")?;
        let controller_hz = 1.0 / controller.period_s;
        if cfg.rate_hz > controller_hz * (1.0 + 1e-9) {
            return Err(ConfigError::invalid(
                "ros2.rate_hz",
                cfg.rate_hz,
                format!("must be at most the controller's rate 1 / controller.period_s = {controller_hz} Hz"),
            ));
        }
        if cfg.accept_routes {
            let path: obqac_core::path::PathConfig = file.section("path")?;
            let names_it =
                path.csv_file.as_deref().is_some_and(|f| f == std::path::Path::new(&cfg.route_file));
            if path.kind != obqac_core::path::PathKind::Csv || !names_it {
                return Err(ConfigError::invalid(
                    "ros2.accept_routes",
                    true,
                    format!(
                        "needs [path] kind = \"csv\" and csv_file = ros2.route_file ({:?}): the controller runs the routes it is sent from that file",
                        cfg.route_file
                    ),
                ));
            }
        }
        Ok(cfg)
    }
}

/// A ROS 2 namespace: `/` or `/` followed by `/`-separated tokens of letters, digits and `_`, each
/// starting with a letter or `_`, no `__`, no trailing `/` (ROS 2's name rules).
pub fn valid_namespace(ns: &str) -> bool {
    if ns == "/" {
        return true;
    }
    let Some(rest) = ns.strip_prefix('/') else { return false };
    !ns.contains("__")
        && rest.split('/').all(|t| {
            let mut c = t.chars();
            c.next().is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
                && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        })
}

/// A Linux interface name: 1 to 15 bytes, no `/`, no whitespace.
fn valid_interface(name: &str) -> bool {
    name.is_empty()
        || (name.len() <= 15
            && !name.contains('/')
            && !name.chars().any(|c| c.is_whitespace() || c.is_control()))
}

impl Validate for Ros2Config {
    fn validate(&self) -> Result<(), ConfigError> {
        ROS2_KEYS.integer("domain_id", self.domain_id)?;
        if !valid_namespace(&self.namespace) {
            return Err(ConfigError::invalid(
                "ros2.namespace",
                &self.namespace,
                ROS2_KEYS.get("namespace").allowed.describe(),
            ));
        }
        if !valid_interface(&self.network_interface) {
            return Err(ConfigError::invalid(
                "ros2.network_interface",
                &self.network_interface,
                ROS2_KEYS.get("network_interface").allowed.describe(),
            ));
        }
        if self.route_file.is_empty() || !std::path::Path::new(&self.route_file).is_absolute() {
            return Err(ConfigError::invalid(
                "ros2.route_file",
                &self.route_file,
                ROS2_KEYS.get("route_file").allowed.describe(),
            ));
        }
        ROS2_KEYS.number("rate_hz", self.rate_hz)
    }
}

/// The declared keys of `[ros2]`.
pub const ROS2_KEYS: Keys = Keys {
    section: "ros2",
    keys: &[
        key(
            "domain_id",
            Some("0"),
            Allowed::int(0, MAX_DOMAIN_ID),
            Apply::Start,
            "DDS domain of the ROS 2 network (ROS_DOMAIN_ID)",
        ),
        key(
            "namespace",
            Some("\"/obqac\""),
            Allowed::Rule(
                "\"/\" or /name[/name...], names of letters, digits and _ not starting with a digit, no \"__\"",
            ),
            Apply::Start,
            "Namespace of the topics and services (/tf is always /tf)",
        ),
        key(
            "network_interface",
            Some("\"\""),
            Allowed::Rule("an interface name of at most 15 characters, or \"\" for every interface"),
            Apply::Start,
            "The network interface DDS announces and multicasts on (e.g. the robot network's eth0); \"\": every interface",
        ),
        key(
            "rate_hz",
            Some("20.0"),
            Allowed::closed(0.1, MAX_RATE_HZ),
            Apply::Start,
            "Messages per second per topic; at most the controller's rate (1 / controller.period_s)",
        ),
        key(
            "accept_routes",
            Some("false"),
            Allowed::Bool,
            Apply::Start,
            "Accept a nav_msgs/Path on <namespace>/route as the new route, through the checks of a reload; needs [path] kind = \"csv\" and csv_file = route_file (off unless the network is trusted)",
        ),
        key(
            "route_file",
            Some("\"/var/lib/obqac/ros2-route.csv\""),
            Allowed::Rule("an absolute path"),
            Apply::Start,
            "The waypoint file a route from ROS 2 is written to ([path] csv_file of the controller)",
        ),
        key(
            "accept_commands",
            Some("false"),
            Allowed::Bool,
            Apply::Start,
            "Serve the std_srvs/Trigger services <namespace>/start, /stop and /resume (as obqac ctl; off unless the network is trusted)",
        ),
    ],
};

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Ros2Config, ConfigError> {
        let file = ConfigFile::parse(text, "t").unwrap();
        let cfg = Ros2Config::from_file(&file)?;
        cfg.validate()?;
        Ok(cfg)
    }

    #[test]
    fn defaults_are_the_declared_ones() {
        assert_eq!(parse("").unwrap(), Ros2Config::default());
        assert_eq!(ROS2_KEYS.default_value("rate_hz"), Some(toml::Value::Float(20.0)));
        assert_eq!(ROS2_KEYS.default_value("namespace"), Some(toml::Value::String("/obqac".into())));
    }

    #[test]
    fn bad_values_name_the_key_and_the_range() {
        for (text, want) in [
            ("[ros2]\ndomain_id = 233\n", "ros2.domain_id"),
            ("[ros2]\ndomain_id = -1\n", "ros2.domain_id"),
            ("[ros2]\nnamespace = \"obqac\"\n", "ros2.namespace"),
            ("[ros2]\nnamespace = \"/obqac/\"\n", "ros2.namespace"),
            ("[ros2]\nnamespace = \"/9lives\"\n", "ros2.namespace"),
            ("[ros2]\nnamespace = \"/a__b\"\n", "ros2.namespace"),
            ("[ros2]\nnetwork_interface = \"a very long interface\"\n", "ros2.network_interface"),
            ("[ros2]\nrate_hz = 0.0\n", "ros2.rate_hz"),
            ("[ros2]\nrate_hz = 50.0\n", "ros2.rate_hz"),
            ("[ros2]\nmystery = 1\n", "mystery"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
        assert!(parse("[ros2]\nnamespace = \"/\"\n").is_ok());
        let routes = "[ros2]\naccept_routes = true\nroute_file = \"/tmp/r.csv\"\n";
        let e = parse(routes).unwrap_err().to_string();
        assert!(e.contains("ros2.accept_routes") && e.contains("csv_file"), "{e}");
        let elsewhere = format!("{routes}[path]\nkind = \"csv\"\ncsv_file = \"/tmp/other.csv\"\n");
        assert!(parse(&elsewhere).unwrap_err().to_string().contains("ros2.accept_routes"));
        assert!(
            parse("[ros2]\nroute_file = \"relative.csv\"\n")
                .unwrap_err()
                .to_string()
                .contains("ros2.route_file")
        );
        assert!(parse("[ros2]\nnamespace = \"/site_a/go2\"\nnetwork_interface = \"eth0\"\n").is_ok());
    }
}
